"""``method="auto"``: the body recogniser picks its method by subject-disjoint inner cross-validation."""
from __future__ import annotations

import json
import logging
import zipfile
from pathlib import Path

import numpy as np
import pytest
from conftest import rewrite_model_file

from handsyn.body.skeletons import read_skeleton_npz
from handsyn.errors import InputError, ModelFileError
from handsyn.body import AUTO_CANDIDATES, BodySequenceRecognizer, load_body_model, save_body_model

FIXTURE = Path(__file__).parent / "fixtures" / "skeletons" / "msr3d_small.npz"


@pytest.fixture(scope="module")
def split():
    s = read_skeleton_npz(FIXTURE)  # real MSRAction3D skeletons: 3 actions, subjects 1-6
    return s.subset(s.subjects <= 4), s.subset(s.subjects > 4)


@pytest.fixture(scope="module")
def auto_model(split):
    tr, _ = split
    return BodySequenceRecognizer().fit(tr.sequences, tr.labels, tr.joints, ids=tr.ids, subjects=tr.subjects)


def _loso_accuracy(method, data):
    """Leave-one-subject-out accuracy (%) pooled over the held-out sequences, written out longhand."""
    right = 0
    for subj in np.unique(data.subjects):
        tr, te = data.subset(data.subjects != subj), data.subset(data.subjects == subj)
        pred = BodySequenceRecognizer(method).fit(tr.sequences, tr.labels, tr.joints).predict(te.sequences, te.joints)
        right += int(np.sum(pred == te.labels))
    return 100.0 * right / len(data)


def test_auto_picks_the_best_inner_score_and_refits_it(split, auto_model):
    tr, te = split
    m = auto_model
    assert m.method == "auto" and set(m.inner_scores_) == set(AUTO_CANDIDATES)
    for c in AUTO_CANDIDATES:  # the recorded inner scores are the leave-one-subject-out accuracies
        assert m.inner_scores_[c] == pytest.approx(_loso_accuracy(c, tr))
    best = max(m.inner_scores_.values())
    assert m.chosen_method_ == next(c for c in AUTO_CANDIDATES if m.inner_scores_[c] == best)
    assert "leave one subject out, 4 subjects (4 folds)" in m.selection_
    # the final model is the chosen method refitted on all the training data
    direct = BodySequenceRecognizer(m.chosen_method_).fit(tr.sequences, tr.labels, tr.joints)
    np.testing.assert_allclose(m.predict_proba(te.sequences, te.joints), direct.predict_proba(te.sequences, te.joints))
    assert np.mean(m.predict(te.sequences, te.joints) == te.labels) >= 0.6  # subjects 5-6 unseen; chance 1/3


def test_auto_model_file_is_the_chosen_model_plus_the_record(split, auto_model, tmp_path):
    _, te = split
    path = save_body_model(auto_model, tmp_path / "auto.hsm", {"format": "skeleton-npz"})
    with zipfile.ZipFile(path) as z:
        params = json.loads(z.read("manifest.json"))["params"]
    assert params["method"] == auto_model.chosen_method_
    assert params["auto"]["inner_scores"] == pytest.approx(auto_model.inner_scores_)
    m2, meta = load_body_model(path)
    assert meta == {"format": "skeleton-npz"}
    assert (m2.method, m2.chosen_method_, m2.selection_) == ("auto", auto_model.chosen_method_, auto_model.selection_)
    assert m2.inner_scores_ == pytest.approx(auto_model.inner_scores_)
    np.testing.assert_allclose(m2.predict_proba(te.sequences, te.joints),
                               auto_model.predict_proba(te.sequences, te.joints))



def test_auto_record_is_validated_on_load(auto_model, tmp_path):
    path = save_body_model(auto_model, tmp_path / "auto.hsm")
    other = next(c for c in AUTO_CANDIDATES if c != auto_model.chosen_method_)

    def bad_score(p):
        p["auto"]["inner_scores"][other] = 130.0

    def not_a_candidate(p):
        p["auto"]["candidates"] = [other]
        p["auto"]["inner_scores"] = {}

    for i, (edit, msg) in enumerate([(bad_score, "accuracies 0-100"), (not_a_candidate, "is not one of the auto")]):
        with pytest.raises(ModelFileError, match=msg):
            load_body_model(rewrite_model_file(path, tmp_path / f"bad{i}.hsm", lambda m: edit(m["params"])))


def test_one_subject_or_none_falls_back_to_the_compact_model_and_says_so(split, caplog, tmp_path):
    tr, te = split
    one = tr.subset(tr.subjects == 1)
    with caplog.at_level(logging.WARNING, logger="handsyn.body.sequences"):
        m = BodySequenceRecognizer().fit(one.sequences, one.labels, one.joints, subjects=one.subjects)
    assert m.chosen_method_ == "moving-pose-prototypes" and m.inner_scores_ == {}
    assert "only one subject (1)" in m.selection_ and "fell back to moving-pose-prototypes" in caplog.text
    np.testing.assert_allclose(m.predict_proba(te.sequences, te.joints),
                               BodySequenceRecognizer("moving-pose-prototypes").fit(one.sequences, one.labels, one.joints)
                               .predict_proba(te.sequences, te.joints))
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger="handsyn.body.sequences"):
        m = BodySequenceRecognizer().fit(one.sequences, one.labels, one.joints)
    assert m.chosen_method_ == "moving-pose-prototypes" and "no subjects given" in caplog.text
    m2, _ = load_body_model(save_body_model(m, tmp_path / "fb.hsm"))
    assert m2.chosen_method_ == "moving-pose-prototypes" and m2.inner_scores_ == {} and "no subjects given" in m2.selection_


def test_auto_rejects_unknown_candidates(split):
    tr, _ = split
    with pytest.raises(InputError, match="auto candidates"):
        BodySequenceRecognizer(candidates=("moving-pose", "nope")).fit(tr.sequences, tr.labels, tr.joints,
                                                                       subjects=tr.subjects)
