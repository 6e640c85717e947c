"""The two-model body novelty (handsyn.body.novelty): its terms, its calibration, the model file and the live path.

Real skeletons: ``tests/fixtures/skeletons/utkinect_openni15_small.npz`` (UTKinect subjects 1-4 cut to the 15 OpenNI
joints; see SOURCE.md there).
"""
from __future__ import annotations

import io
import zipfile
from pathlib import Path

import numpy as np
import pytest
from conftest import rewrite_model_file

from handsyn.body.live import BodyStreamRecognizer
from handsyn.body.model_file import load_body_model, save_body_model
from handsyn.body.novelty import (TWO_MODEL_WEIGHTS, combine_terms, lda_term, lda_train_margin, prototype_term,
                                  robust_scaling)
from handsyn.body.rejection import REJECT_LABEL, calibrate_threshold
from handsyn.body.sequences import BodySequenceRecognizer
from handsyn.body.skeletons import read_skeleton_npz
from handsyn.errors import InputError, ModelFileError

OPENNI = Path(__file__).parent / "fixtures" / "skeletons" / "utkinect_openni15_small.npz"
UNTAUGHT = ["clap_hands", "wave_hands", "throw"]


@pytest.fixture(scope="module")
def openni():
    return read_skeleton_npz(OPENNI)


@pytest.fixture(scope="module")
def models(openni):
    """Both compact methods, taught 7 of the 10 actions by subjects 1-3, calibrated (two-model novelty)."""
    tr = openni.subset((openni.subjects <= 3) & ~np.isin(openni.labels, UNTAUGHT))
    return {m: BodySequenceRecognizer(m).fit(tr.sequences, tr.labels, tr.joints, subjects=tr.subjects)
            for m in ("moving-pose-prototypes", "temporal-lda")}


# -- the terms ------------------------------------------------------------------------------------------------------
def test_prototype_term_is_relative_to_the_models_own_training_confidence():
    d = np.array([[1.0, 2.0, 4.0], [3.0, 2.0, 4.0]])
    pred = np.array([0, 0])
    # row 0: 1/2 - 1 = -0.5, over 1 - 0.5: -1 (as confident as on its training data); row 1: 3/2 - 1 = 0.5 -> 1
    np.testing.assert_allclose(prototype_term(d, pred, train_ratio=0.5), [-1.0, 1.0])


def test_lda_term_reads_the_named_class_against_the_best_other():
    z = np.array([[5.0, 1.0, 0.0], [1.0, 5.0, 0.0]])
    np.testing.assert_allclose(lda_term(z, np.array([0, 0]), train_margin=2.0), [-2.0, 2.0])
    assert lda_train_margin(z) == 4.0


def test_robust_scaling_and_combination():
    t = np.column_stack([np.arange(9.0), np.zeros(9)])          # the second term is constant: scale 1
    centre, scale = robust_scaling(t)
    np.testing.assert_allclose(centre, [4.0, 0.0])
    np.testing.assert_allclose(scale, [4.0 / 1.349, 1.0])
    nov = combine_terms(t, centre, scale, np.array(TWO_MODEL_WEIGHTS))
    assert nov[4] == pytest.approx(0.5) and np.all(np.diff(nov) > 0) and np.all((nov > 0) & (nov < 1))


def test_calibration_with_terms_needs_their_weights(openni):
    tr = openni.subset(openni.subjects <= 3)
    fit = lambda xs, ys: BodySequenceRecognizer("temporal-lda", reject=False)._fit(xs, ys, tr.joints, None, None)  # noqa: E731
    score = lambda m, xs: (m.predict(xs, tr.joints), np.zeros((len(xs), 2)))  # noqa: E731
    with pytest.raises(InputError, match="2 novelty terms need as many weights"):
        calibrate_threshold(fit, score, tr.sequences, tr.labels, tr.subjects)


# -- the model -------------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("method, partner", [("moving-pose-prototypes", "temporal-lda"),
                                             ("temporal-lda", "moving-pose-prototypes")])
def test_two_model_novelty_on_real_untaught_actions_and_an_unseen_subject(openni, models, method, partner):
    m = models[method]
    assert m.reject_novelty_ == "two-model" and m.partner_.chosen_method_ == partner
    assert "two-model novelty" in m.reject_how_ and 0.0 < m.reject_threshold_ < 1.0
    te = openni.subset(openni.subjects == 4)
    nov = m.novelty(te.sequences, te.joints)
    assert np.all((nov > 0) & (nov < 1))
    pred = m.predict_open(te.sequences, te.joints)
    assert np.array_equal(pred[pred != REJECT_LABEL], m.predict(te.sequences, te.joints)[pred != REJECT_LABEL])
    is_new = np.isin(te.labels, UNTAUGHT)
    assert np.mean(nov[is_new]) > np.mean(nov[~is_new])                     # the untaught score as less familiar
    assert np.mean(pred[is_new] == REJECT_LABEL) > np.mean(pred[~is_new] == REJECT_LABEL)
    assert np.all(m.predict_open(te.sequences, te.joints, threshold=0.0) == REJECT_LABEL)
    assert np.all(m.predict_open(te.sequences, te.joints, threshold=1.0) != REJECT_LABEL)


def test_without_second_opinion_or_calibration_the_novelty_is_the_models_own_ratio(openni):
    tr = openni.subset((openni.subjects <= 3) & ~np.isin(openni.labels, UNTAUGHT))
    m = BodySequenceRecognizer("moving-pose-prototypes", second_opinion=False).fit(
        tr.sequences, tr.labels, tr.joints, subjects=tr.subjects)
    assert m.reject_novelty_ == "ratio" and m.partner_ is None and np.isfinite(m.reject_threshold_)
    d = m.estimator_.sequence_distances(m._descriptor_input(tr.sequences[:5], tr.joints, None))
    np.testing.assert_allclose(m.novelty(tr.sequences[:5], tr.joints), np.sort(d, 1)[:, 0] / np.sort(d, 1)[:, 1])
    one = openni.subset(openni.subjects == 1)
    m1 = BodySequenceRecognizer("temporal-lda").fit(one.sequences, one.labels, one.joints, subjects=one.subjects)
    assert m1.reject_novelty_ == "ratio" and m1.partner_ is None and np.isnan(m1.reject_threshold_)


# -- model file --------------------------------------------------------------------------------------------------------

@pytest.mark.parametrize("method", ["moving-pose-prototypes", "temporal-lda"])
def test_two_model_file_round_trip_validation_and_old_files(openni, models, method, tmp_path):
    m = models[method]
    path = save_body_model(m, tmp_path / "m.hsm")
    assert path.stat().st_size <= 2 * 2 ** 20
    loaded, _ = load_body_model(path)
    te = openni.subset(openni.subjects == 4)
    assert loaded.reject_novelty_ == "two-model" and loaded.partner_.chosen_method_ == m.partner_.chosen_method_
    assert loaded.reject_threshold_ == m.reject_threshold_
    np.testing.assert_allclose(loaded.novelty(te.sequences, te.joints), m.novelty(te.sequences, te.joints),
                               atol=2e-3)   # float16 prototypes in the file
    assert np.mean(loaded.predict_open(te.sequences, te.joints) == m.predict_open(te.sequences, te.joints)) >= 0.95
    with zipfile.ZipFile(path) as z, np.load(io.BytesIO(z.read("arrays.npz"))) as arrays:
        assert any(n.startswith("partner.") for n in arrays.files)
    bad = [lambda q: q["reject"].update(novelty="energy"),
           lambda q: q["reject"].update(centre=[0.0]),
           lambda q: q["reject"].update(scale=[1.0, -1.0]),
           lambda q: q["reject"].update(weights=[1.0, "heavy"]),
           lambda q: q["reject"].update(train_scales=[0.0, 1.0]),
           lambda q: q["reject"].update(threshold=1.5),
           lambda q: q["reject"]["partner"].update(method=method),
           lambda q: q["reject"].pop("partner")]
    for i, edit in enumerate(bad):
        with pytest.raises(ModelFileError, match="reject|partner"):
            load_body_model(rewrite_model_file(path, tmp_path / f"bad{i}.hsm", lambda m: edit(m["params"])))

    def old(q):   # a file from before the two-model novelty: threshold and how only
        q["reject"] = {"threshold": 0.8, "how": "old"}
    legacy, _ = load_body_model(rewrite_model_file(path, tmp_path / "old.hsm", lambda m: old(m["params"])))
    assert legacy.reject_novelty_ == "ratio" and legacy.partner_ is None and legacy.reject_threshold_ == 0.8
    nov = legacy.novelty(te.sequences, te.joints)
    assert np.all((nov >= 0) & (nov <= 1)) and not np.allclose(nov, loaded.novelty(te.sequences, te.joints))


# -- live ---------------------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("method", ["moving-pose-prototypes", "temporal-lda"])
@pytest.mark.parametrize("hop", [1, 3])
def test_live_two_model_novelty_equals_the_models_on_the_window(openni, models, method, hop):
    m = models[method]
    frames = np.concatenate(openni.subset(openni.subjects == 4).sequences[:10])
    frames = frames[np.isfinite(frames).all(axis=(1, 2))]
    stream = BodyStreamRecognizer(m, openni.joints, window=20, hop=hop)
    checked = 0
    for k, f in enumerate(frames):
        g = stream.push(f, k / 15)
        if g is not None and checked < 12:
            win = [frames[k - 19:k + 1]]
            np.testing.assert_allclose(list(g.scores.values()), m.predict_proba(win, openni.joints)[0], atol=1e-5)
            np.testing.assert_allclose(g.novelty, m.novelty(win, openni.joints)[0], atol=1e-5)
            assert g.label == m.predict_open(win, openni.joints)[0]
            checked += 1
    assert checked == 12


@pytest.mark.parametrize("T", [2, 7, 20, 40, 90])
def test_live_descriptor_maps_give_the_temporal_descriptor(T):
    from handsyn.body.live import _descriptor_maps
    from handsyn.gestures.dynamic.temporal import temporal_descriptor

    x = np.random.default_rng(T).normal(size=(T, 6))
    R, A = _descriptor_maps(T, 32, 8)
    r, lin = R @ x, A @ x
    v = np.diff(r, axis=0) * 32
    d = np.concatenate([lin[:8].ravel(), lin[8], r.std(0), r.min(0), r.max(0), lin[9:].ravel(), np.abs(v).mean(0)])
    np.testing.assert_allclose(d, temporal_descriptor(x, 32, 8), atol=1e-12)
