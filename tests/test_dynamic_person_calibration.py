"""Per-person calibration of a dynamic model's garbage threshold (:mod:`handsyn.gestures.dynamic.person_calibration`,
``handsyn calibrate-seq``): a new user's few recordings of taught gestures re-set the threshold; the calibrated
model file round-trips and its new keys are checked on load; bad calibration data is one clear error. On the small
SHREC'17 fixture, and on real SHREC'17 people the model never saw (skipped without shared data)."""
from __future__ import annotations

import json
import math
import zipfile
from pathlib import Path

import numpy as np
import pytest
from conftest import one_error_line, shared_path
from test_dynamic_openset import TAUGHT, TEST_SUBJECTS, TRAIN_SUBJECTS, _params, _rewrite

from handsyn.datasets.shrec17 import read_shrec17
from handsyn.errors import InputError, ModelFileError
from handsyn.gestures.dynamic import DynamicGestureModel, calibrate_to_person
from handsyn.gestures.dynamic.person_calibration import adapted_means, person_threshold

FIX = Path(__file__).parent / "fixtures" / "shrec17"


def auroc(known: np.ndarray, untaught: np.ndarray) -> float:
    """Probability that an untaught sequence scores above a known one (ties half)."""
    d = np.asarray(untaught)[:, None] - np.asarray(known)[None, :]
    return float(np.mean(d > 0) + 0.5 * np.mean(d == 0))


@pytest.fixture(scope="module")
def fixture_model():
    """A temporal model trained on the fixture's subjects 2, 3, 4; subject 25's recordings are the new user's."""
    s = read_shrec17(FIX)
    tr = [x for x in s if x.subject != 25]
    new = [x for x in s if x.subject == 25]
    m = DynamicGestureModel("temporal").fit([x.landmarks for x in tr], [x.label14 for x in tr],
                                            groups=[x.subject for x in tr])
    return m, [x.landmarks for x in new], [x.label14 for x in new]


def test_threshold_is_re_set_from_the_persons_mean_and_the_file_round_trips(fixture_model, tmp_path):
    m, X, y = fixture_model
    r = m.rejection_
    assert r["calibration"] == "subjects" and math.isfinite(r["person_offset"]) and math.isfinite(r["known_mean"])
    before = dict(r)
    c = calibrate_to_person(m, X, y, person="ann", adapt_means=False)   # the threshold alone
    assert m.rejection_ == before                                 # the input model is unchanged
    nov = m.novelty(X)
    p = c.rejection_["person"]
    assert p == {"n_sequences": len(X), "mean": pytest.approx(nov.mean()), "base_threshold": r["threshold"],
                 "rule": "within-person", "adapted": False, "name": "ann"}
    assert np.array_equal(c.novelty(X), nov) and c.scorer_.base_means is None
    assert c.threshold == pytest.approx(nov.mean() + r["person_offset"] * math.sqrt(1 + 1 / len(X)))
    assert c.threshold != m.threshold
    # the other rule, where no within-person offset is stored: the stored point moved by the person's offset
    t, rule = person_threshold({**r, "person_offset": None}, nov)
    assert rule == "shift" and t == pytest.approx(r["threshold"] + nov.mean() - r["known_mean"])
    back = DynamicGestureModel.load(c.save(tmp_path / "ann.zip"))
    assert back.rejection_ == c.rejection_ and back.threshold == c.threshold
    base = m.predict(X, threshold=math.inf)[0]
    assert np.array_equal(back.predict(X)[0], np.where(nov > c.threshold, "garbage", base))
    # calibrating again starts from the training point, not from the previous person's
    again = calibrate_to_person(back, X[:3], y[:3], adapt_means=False)
    assert again.rejection_["person"]["base_threshold"] == r["threshold"] and "name" not in again.rejection_["person"]
    assert again.threshold == pytest.approx(nov[:3].mean() + r["person_offset"] * math.sqrt(1 + 1 / 3))


def _scipy_distance(F_list, means, precisions):
    """The distance novelty recomputed with SciPy: sum over spaces of log(min over classes of squared Mahalanobis)."""
    from scipy.spatial.distance import mahalanobis

    return np.array([sum(np.log(min(mahalanobis(F[i], mu, P) ** 2 for mu in M))
                         for F, M, P in zip(F_list, means, precisions)) for i in range(len(F_list[0]))])


def test_adapted_means_move_to_the_person_and_the_mean_novelty_is_leave_one_out(fixture_model, tmp_path):
    """Default: the class means of the distance move to the person, ``(mu + sum f) / (1 + n)``; the threshold's
    person mean is each recording scored against means adapted without it; recomputed here with SciPy."""
    from handsyn.gestures.dynamic.openset import feature_spaces, palm_path_descriptors

    m, X, y = fixture_model
    c = calibrate_to_person(m, X, y, person="ann")
    sc = m.scorer_
    pl = sc.path_lda
    F = feature_spaces(m.classifier_, m._features(X, None)) + \
        [(palm_path_descriptors(X) - pl["mean"]) / pl["scale"] @ pl["coef"].T]
    lab = np.asarray(y, dtype=str)
    idx = [list(sc.known).index(v) for v in lab]

    def means_without(skip):
        out = []
        for Fs, mu in zip(F, sc.means):
            mu2 = mu.copy()
            for k, name in enumerate(sc.known):
                rows = [i for i in range(len(X)) if idx[i] == k and i != skip]
                if rows:
                    mu2[k] = (mu[k] + Fs[rows].sum(0)) / (1 + len(rows))
            out.append(mu2)
        return out

    for a, b in zip(c.scorer_.means, means_without(None)):
        np.testing.assert_allclose(a, b, rtol=1e-10, atol=1e-12)
    for a, b in zip(c.scorer_.base_means, sc.means):
        assert np.array_equal(a, b)
    loo = np.array([_scipy_distance([Fs[i:i + 1] for Fs in F], means_without(i), sc.precisions)[0]
                    for i in range(len(X))])
    p = c.rejection_["person"]
    assert p["adapted"] is True and p["mean"] == pytest.approx(loo.mean(), rel=1e-9)
    assert p["mean"] < m.novelty(X).mean()                        # the person's own gestures are less novel now
    # the offset measured for adapted means at training, for the fewest recordings of one gesture (capped at 3)
    offsets = m.rejection_["person_offset_adapted"]
    assert offsets and set(offsets) <= {"1", "2", "3"} and all(math.isfinite(v) for v in offsets.values())
    k = min(min(list(lab).count(v) for v in set(lab)), max(map(int, offsets)))   # capped at the largest measured
    assert c.threshold == pytest.approx(loo.mean() + offsets[str(k)])
    assert calibrate_to_person(m, X, y, adapt_means=False).threshold == pytest.approx(
        m.novelty(X).mean() + m.rejection_["person_offset"] * math.sqrt(1 + 1 / len(X)))
    np.testing.assert_allclose(c.novelty(X), _scipy_distance(F, c.scorer_.means, sc.precisions), rtol=1e-9)
    # the file keeps both sets of means; calibrating the calibrated model again starts from the training ones
    back = DynamicGestureModel.load(c.save(tmp_path / "ann.zip"))
    assert back.rejection_ == c.rejection_
    for a, b in zip(back.scorer_.means + back.scorer_.base_means, c.scorer_.means + c.scorer_.base_means):
        assert np.array_equal(a, b)
    again, fresh = calibrate_to_person(back, X[:4], y[:4]), calibrate_to_person(m, X[:4], y[:4])
    assert again.threshold == fresh.threshold
    for a, b in zip(again.scorer_.means, fresh.scorer_.means):
        assert np.array_equal(a, b)
    plain = calibrate_to_person(back, X, y, adapt_means=False)   # back to the training means
    assert np.array_equal(plain.novelty(X), m.novelty(X)) and plain.scorer_.base_means is None
    with pytest.raises(InputError, match="adapt_means must be True or False, got 'yes'"):
        calibrate_to_person(m, X, y, adapt_means="yes")
    # the input model is untouched, down to its arrays
    before = [a.copy() for a in m.scorer_.means + m.scorer_.precisions]
    c2 = calibrate_to_person(m, X, y)
    c2.scorer_.precisions[0][0, 0] += 1.0
    for a, b in zip(m.scorer_.means + m.scorer_.precisions, before):
        assert np.array_equal(a, b)
    for bad in (-1.0, float("nan"), "1"):
        with pytest.raises(InputError, match="weight must be a finite number >= 0"):
            adapted_means(sc.means, F, np.zeros(len(X), dtype=int), weight=bad)


def test_adapted_offsets_simulate_the_calibration_on_held_out_subjects():
    """adapted_residuals: per subject and draw, k recordings of each gesture adapt the means, the residual is each
    other known recording's distance minus the calibration's leave-one-out mean; recomputed with SciPy."""
    from handsyn.gestures.dynamic.mean_adaptation import (OFFSET_DRAWS, OFFSET_KS, adapted_offsets,
                                                          adapted_residuals)

    rng = np.random.default_rng(3)
    base = [rng.normal(size=(3, 2)), rng.normal(size=(3, 1))]
    prec = [np.array([[2.0, 0.3], [0.3, 1.0]]), np.array([[0.5]])]
    index = np.array([0, 0, 1, 1, 2, 2, 0, 1, 2, 2, -1, 0, 0, 1, 1, 2, 2, 1])
    groups = np.array(["a"] * 11 + ["b"] * 7)
    spaces = [rng.normal(size=(len(index), 2)), rng.normal(size=(len(index), 1))]
    other = rng.normal(size=len(index))
    got = adapted_residuals(spaces, base, prec, index, groups, other, seed=7)

    def adapt(rows):
        out = []
        for F, mu in zip(spaces, base):
            mu2 = mu.copy()
            for c in range(3):
                r = [i for i in rows if index[i] == c]
                if r:
                    mu2[c] = (mu[c] + F[r].sum(0)) / (1 + len(r))
            out.append(mu2)
        return out

    draw = np.random.default_rng(7)
    want = {k: [] for k in OFFSET_KS}
    for g in ("a", "b"):
        mine = np.flatnonzero((groups == g) & (index >= 0))
        pools = [mine[index[mine] == c] for c in np.unique(index[mine])]
        for k in OFFSET_KS:
            for _ in range(OFFSET_DRAWS):
                cal = np.concatenate([draw.choice(v, min(k, len(v)), replace=False) for v in pools])
                ev = np.setdiff1d(mine, cal)
                if len(cal) < 3 or not len(ev):
                    continue
                loo = np.mean([_scipy_distance([F[i:i + 1] for F in spaces], adapt([j for j in cal if j != i]),
                                               prec)[0] for i in cal])
                d = _scipy_distance([F[ev] for F in spaces], adapt(list(cal)), prec)
                want[k].append(np.stack([d - loo, other[ev] - other[cal].mean()], axis=1))
    assert set(got) == {k for k in OFFSET_KS if want[k]} == {1, 2, 3}
    for k in got:
        np.testing.assert_allclose(got[k], np.concatenate(want[k]), rtol=1e-9, atol=1e-12)
    z = {"distance": (0.0, 2.0), "energy": (1.0, 4.0)}
    off = adapted_offsets([got], 0.9, z)
    for k in got:
        assert off[str(k)] == pytest.approx(np.quantile(got[k][:, 0] / 2.0 + got[k][:, 1] / 4.0, 0.9))
    assert adapted_offsets([{}], 0.9) is None


def test_a_certainty_score_has_no_means_to_adapt(tmp_path):
    """A model scored by certainty calibrates its threshold only; a file claiming adapted means for it is refused."""
    s = read_shrec17(FIX)
    tr = [x for x in s if x.subject != 25]
    X, y = [x.landmarks for x in s if x.subject == 25], [x.label14 for x in s if x.subject == 25]
    m = DynamicGestureModel("temporal-logreg").fit([x.landmarks for x in tr], [x.label14 for x in tr],
                                                   groups=[x.subject for x in tr])
    c = calibrate_to_person(m, X, y)
    assert c.rejection_["score"] == "certainty" and c.rejection_["person"]["adapted"] is False
    src = c.save(tmp_path / "c.zip")
    bad = _rewrite(src, tmp_path / "bad.zip",
                   lambda man, a: _params(man)["rejection"]["person"].update(adapted=True))
    with pytest.raises(ModelFileError, match="rejection.person.adapted.*must be false for a certainty score"):
        DynamicGestureModel.load(bad)


def test_threshold_origin_names_where_the_live_threshold_comes_from(fixture_model):
    m, X, y = fixture_model
    assert m.threshold_origin == "training subjects"
    c = calibrate_to_person(m, X, y, person="ann")
    assert c.threshold_origin == f"calibrated for ann from {len(X)} recordings"
    assert calibrate_to_person(m, X, y).threshold_origin == f"calibrated from {len(X)} recordings"
    assert c.set_threshold(2.0).threshold_origin == "set at run time"
    assert c.set_threshold(None).threshold_origin.startswith("calibrated for ann")
    assert DynamicGestureModel("temporal", rejection="margin").fit(X, y).threshold_origin == \
        "none: the margin rule alone"


def test_bad_calibration_data_is_an_input_error(fixture_model):
    m, X, y = fixture_model
    with pytest.raises(InputError, match=r"label\(s\) '9' are not taught gestures of the model \(taught: 1, 3, 5, "
                                         r"7, 8\)"):
        calibrate_to_person(m, X[:4], ["1", "3", "9", "1"])
    with pytest.raises(InputError, match=r"2 calibration recording\(s\); need at least 3"):
        calibrate_to_person(m, X[:2], y[:2])
    with pytest.raises(InputError, match="4 recordings but 3 labels"):
        calibrate_to_person(m, X[:4], y[:3])
    mm = DynamicGestureModel("temporal", rejection="margin").fit(X, y)
    with pytest.raises(InputError, match="margin rule alone"):
        calibrate_to_person(mm, X, y)


def test_cli_calibrate_seq(fixture_model, tmp_path, capsys):
    from handsyn.cli.main import main

    m, X, y = fixture_model
    model = m.save(tmp_path / "m.zip", metadata={"format": "shrec17"})
    out = tmp_path / "ann.zip"
    assert main(["calibrate-seq", str(model), str(FIX), "--format", "shrec17", "-o", str(out),
                 "--person", "ann"]) == 0
    said = capsys.readouterr().out
    c = DynamicGestureModel.load(out)
    assert c.rejection_["person"]["name"] == "ann" and c.rejection_["person"]["n_sequences"] == len(read_shrec17(FIX))
    assert f"garbage threshold {m.threshold:.4g} -> {c.threshold:.4g} (within-person, the novelty's class means " \
           f"moved to them, from " in said
    assert c.rejection_["person"]["adapted"] and c.scorer_.base_means is not None
    only = tmp_path / "ann_t.zip"
    assert main(["calibrate-seq", str(model), str(FIX), "--format", "shrec17", "-o", str(only),
                 "--threshold-only"]) == 0
    assert "(within-person, from " in capsys.readouterr().out
    t = DynamicGestureModel.load(only)
    assert not t.rejection_["person"]["adapted"] and t.scorer_.base_means is None
    for a, b in zip(t.scorer_.means, m.scorer_.means):
        np.testing.assert_array_equal(a, b)
    # bad input: one error line naming the problem, exit 2, nothing written
    s = [x for x in read_shrec17(FIX) if x.label14 != 8]   # a model not taught gesture 8: the folder holds it
    tmf = DynamicGestureModel("temporal").fit([x.landmarks for x in s], [x.label14 for x in s],
                                              groups=[x.subject for x in s]).save(tmp_path / "tm.zip")
    bad_out = tmp_path / "bad.zip"
    assert main(["calibrate-seq", str(tmf), str(FIX), "--format", "shrec17", "-o", str(bad_out)]) == 2
    line = one_error_line(capsys)
    assert str(FIX) in line and "label(s) '8' are not taught gestures of the model (taught: 1, 3, 5, 7)" in line
    assert not bad_out.exists()
    mm = DynamicGestureModel("temporal", rejection="margin").fit(X, y).save(tmp_path / "mm.zip")
    assert main(["calibrate-seq", str(mm), str(FIX), "--format", "shrec17", "-o", str(bad_out)]) == 2
    assert f"{mm}: has the margin rule alone" in one_error_line(capsys)
    assert main(["calibrate-seq", str(model), str(FIX), "--format", "history", "-o", str(bad_out)]) == 2
    assert "was trained on --format shrec17 data, not history" in one_error_line(capsys)


@pytest.mark.parametrize("key, change", [
    ("rejection.person.n_sequences", lambda r: r["person"].update(n_sequences=0)),
    ("rejection.person.mean", lambda r: r["person"].update(mean="low")),
    ("rejection.person.base_threshold", lambda r: r["person"].update(base_threshold=None)),
    ("rejection.person.rule", lambda r: r["person"].update(rule="guess")),
    ("rejection.person.name", lambda r: r["person"].update(name=[1])),
    ("rejection.person", lambda r: r.update(person=[1])),
    ("rejection.person_offset", lambda r: r.update(person_offset="x")),
    ("rejection.known_mean", lambda r: r.update(known_mean=None)),
    ("rejection.person.mean", lambda r: r["person"].update(mean=10 ** 400)),   # an integer past float range
    ("rejection.nested.quantile", lambda r: r.update(nested={"target": 0.95, "quantile": 10 ** 400})),
    ("rejection.person.adapted", lambda r: r["person"].update(adapted="yes")),
    ("rejection.person_offset_adapted", lambda r: r.update(person_offset_adapted={"1": "x"})),
    ("rejection.person_offset_adapted", lambda r: r.update(person_offset_adapted={"one": 1.0})),
    ("rejection.person_offset_adapted", lambda r: r.update(person_offset_adapted=[1.0])),
])
def test_corrupt_person_calibration_is_a_model_file_error(fixture_model, tmp_path, key, change):
    m, X, y = fixture_model
    src = calibrate_to_person(m, X, y, person="ann").save(tmp_path / "c.zip")
    if "params" not in json.loads(zipfile.ZipFile(src).read("manifest.json")):
        pytest.skip("manifest keeps the parameters elsewhere")
    bad = _rewrite(src, tmp_path / "bad.zip", lambda man, a: change(_params(man)["rejection"]))
    with pytest.raises(ModelFileError) as exc:
        DynamicGestureModel.load(bad)
    assert str(bad) in str(exc.value) and key in str(exc.value)


@pytest.mark.parametrize("key, change", [
    ("openset.base_means.0", lambda man, a: a.pop("openset.base_means.0")),
    ("openset.base_means.1", lambda man, a: a.update({"openset.base_means.1": a["openset.base_means.1"][:2]})),
    ("openset.base_means.0", lambda man, a: a.update({"openset.base_means.0": np.full_like(
        a["openset.base_means.0"], np.nan)})),
    ("openset.base_means.2", lambda man, a: a.update({"openset.base_means.2": a["openset.base_means.0"]})),
    ("openset.base_means", lambda man, a: _params(man)["rejection"]["person"].update(adapted=False)),
])
def test_corrupt_adapted_means_are_a_model_file_error(fixture_model, tmp_path, key, change):
    m, X, y = fixture_model
    src = calibrate_to_person(m, X, y).save(tmp_path / "c.zip")
    bad = _rewrite(src, tmp_path / "bad.zip", change)
    with pytest.raises(ModelFileError) as exc:
        DynamicGestureModel.load(bad)
    assert str(bad) in str(exc.value) and repr(key) in str(exc.value)


def test_models_written_before_have_no_person_keys_and_still_load(fixture_model, tmp_path):
    m, X, y = fixture_model

    def strip(man, a):
        for k in ("known_mean", "person_offset", "person_offset_adapted"):
            _params(man)["rejection"].pop(k)
    old = DynamicGestureModel.load(_rewrite(m.save(tmp_path / "m.zip"), tmp_path / "old.zip", strip))
    assert old.threshold == m.threshold
    with pytest.raises(InputError, match="trained before per-person calibration"):
        calibrate_to_person(old, X, y)


def test_new_people_of_real_shrec17_calibrated_from_two_recordings_of_each_gesture():
    """A temporal model taught six SHREC'17 gestures by 9 subjects; each of 2 new people calibrates it with 2 of
    their recordings of each taught gesture and is scored on their other recordings. The stored point lets only
    88 % of subject 26's known gestures pass (96 % of subject 25's); calibrated, each person's own known gestures
    pass near the 95 % target (measured 94 and 96 %), and with the class means moved to the person their known
    and untaught gestures come apart (AUROC 0.73 -> 0.79 and 0.59 -> 0.80); untaught rejected over the two,
    stored 15.1 %, threshold alone 8.1 %, threshold and class means 19.0 %."""
    root = shared_path("shrec17")
    tr = read_shrec17(root, gestures=list(TAUGHT), subjects=TRAIN_SUBJECTS)
    m = DynamicGestureModel("temporal").fit([s.landmarks for s in tr], [s.gesture for s in tr],
                                            groups=[s.subject for s in tr])
    rng = np.random.default_rng(0)
    stored, calibrated, rejected = [], [], []
    for person in TEST_SUBJECTS:
        te = read_shrec17(root, subjects=[person])
        X = [s.landmarks for s in te]
        truth = np.array([str(s.gesture) for s in te])
        cal = np.concatenate([rng.choice(np.flatnonzero(truth == c), 2, replace=False) for c in m.classes_])
        ev = np.setdiff1d(np.arange(len(X)), cal)
        c = calibrate_to_person(m, [X[i] for i in cal], truth[cal])
        nov, mine = m.novelty([X[i] for i in ev]), c.novelty([X[i] for i in ev])
        kn = np.isin(truth[ev], m.classes_)
        stored.append(np.mean(nov[kn] <= m.threshold))
        calibrated.append(np.mean(mine[kn] <= c.threshold))
        assert c.rejection_["person"]["rule"] == "within-person" and c.rejection_["person"]["n_sequences"] == 12
        assert auroc(mine[kn], mine[~kn]) > auroc(nov[kn], nov[~kn]) + 0.05
        t = calibrate_to_person(m, [X[i] for i in cal], truth[cal], adapt_means=False)
        rejected.append([np.mean(v[~kn] > thr) for v, thr in ((nov, m.threshold), (nov, t.threshold),
                                                               (mine, c.threshold))])
    stored_rej, threshold_rej, adapted_rej = np.mean(rejected, axis=0)   # over the two people
    assert adapted_rej > stored_rej + 0.03 and adapted_rej > threshold_rej + 0.05
    assert min(stored) < 0.90                                     # too strict for one of them
    assert all(0.90 <= v <= 1.0 for v in calibrated)
    assert abs(np.mean(calibrated) - 0.95) < abs(np.mean(stored) - 0.95) + 0.01


def test_nested_target_chooses_the_quantile_on_the_training_subjects(tmp_path):
    """``nested_target``: a model trained on 2/3 of the training subjects scores the other third; the quantile of its
    held-out calibration scores at which 95 % of that third's known gestures pass is where this model's threshold
    sits (stored, checked on load; ``train dynamic --nested-target``)."""
    s = read_shrec17(FIX)
    X, y, g = [x.landmarks for x in s], [x.label14 for x in s], [x.subject for x in s]
    m = DynamicGestureModel("temporal", nested_target=True).fit(X, y, groups=g)
    plain = DynamicGestureModel("temporal").fit(X, y, groups=g)
    n = m.rejection_["nested"]
    assert n["target"] == 0.95 and n["held_out_subjects"] == 2 and m.rejection_["target"] == n["quantile"]
    assert n["quantiles"] == [n["quantile"]]
    # the inner model, built by hand: trained on subjects 4 and 25, scoring 2 and 3
    held = np.isin(g, [2, 3])
    inner = DynamicGestureModel("temporal").fit([x for x, h in zip(X, held) if not h],
                                                np.asarray(y)[~held], groups=np.asarray(g)[~held])
    cut = np.quantile(inner.novelty([x for x, h in zip(X, held) if h]), 0.95)
    assert n["quantile"] == pytest.approx(np.clip(np.mean(inner.calibration_scores_ <= cut), 0.5, 0.995))
    # the same held-out scores as the plain model, another quantile of them; the within-person offset unchanged
    assert m.rejection_["known_quantiles"] == plain.rejection_["known_quantiles"]
    assert m.threshold == pytest.approx(np.quantile(plain.calibration_scores_, n["quantile"]))
    assert m.rejection_["person_offset"] == plain.rejection_["person_offset"]
    back = DynamicGestureModel.load(m.save(tmp_path / "n.zip"))
    assert back.rejection_ == m.rejection_ and back.threshold == m.threshold
    bad = _rewrite(tmp_path / "n.zip", tmp_path / "bad.zip",
                   lambda man, a: _params(man)["rejection"]["nested"].update(quantile=1.5))
    with pytest.raises(ModelFileError, match="rejection.nested.quantile"):
        DynamicGestureModel.load(bad)
    with pytest.raises(InputError, match="nested_target must be True or False"):
        DynamicGestureModel("temporal", nested_target="yes").fit(X, y, groups=g)
    with pytest.raises(InputError, match="nested_splits must be an integer in 1..3"):
        DynamicGestureModel("temporal", nested_target=True, nested_splits=4).fit(X, y, groups=g)


def test_cli_train_dynamic_nested_target(tmp_path, capsys):
    from handsyn.cli.main import main

    out = tmp_path / "cli.zip"
    assert main(["train", "dynamic", "--data", str(FIX), "--format", "shrec17", "-o", str(out), "--method",
                 "temporal", "--nested-target", "--nested-splits", "3"]) == 0
    capsys.readouterr()
    r = DynamicGestureModel.load(out).rejection_
    n = r["nested"]
    assert n["target"] == 0.95 and r["target"] == n["quantile"] == pytest.approx(np.mean(n["quantiles"]))
    assert len(n["quantiles"]) == 3 and n["held_out_subjects"] == 4    # subjects 2 + 3, then 4, then 25
    assert main(["train", "dynamic", "--data", str(FIX), "--format", "shrec17", "-o", str(out),
                 "--nested-splits", "2"]) == 2
    assert "--nested-splits sets the inner splits of --nested-target" in one_error_line(capsys)
