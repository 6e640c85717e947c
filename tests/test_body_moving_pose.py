"""The moving-pose body recogniser: skeleton tree, bone normalisation, descriptors, frame votes, model files."""
from __future__ import annotations

import io
import json
import zipfile
from pathlib import Path

import numpy as np
import pytest
from sklearn.base import clone
from sklearn.exceptions import NotFittedError
from sklearn.utils.estimator_checks import check_get_params_invariance, check_no_attributes_set_in_init

from conftest import shared_path
from handsyn.body.skeletons import KINECT_V1_JOINTS, MSR3D_ACTION_SETS, read_msr3d, read_skeleton_npz
from handsyn.errors import InputError, ModelFileError
from handsyn.evaluation import subject_splits
from handsyn.body import (BodySequenceRecognizer, BodyStreamRecognizer, DecisionGate, RecognisedGesture,
                          load_body_model, save_body_model)
from handsyn.body.moving_pose import (MovingPoseClassifier, bone_normalised, moving_pose_descriptors,
                                      reference_bone_lengths, skeleton_parents)

FIXTURE = Path(__file__).parent / "fixtures" / "skeletons" / "msr3d_small.npz"


def test_skeleton_tree_follows_the_kinect_bones():
    parents, order = skeleton_parents(KINECT_V1_JOINTS)
    name = dict(enumerate(KINECT_V1_JOINTS))
    assert name[parents[KINECT_V1_JOINTS.index("left_hand")]] == "left_wrist"
    assert name[parents[KINECT_V1_JOINTS.index("head")]] == "shoulder_center"
    assert parents[KINECT_V1_JOINTS.index("hip_center")] == -1
    seen = set()
    for j in order:  # every parent comes before its children
        assert parents[j] < 0 or parents[j] in seen
        seen.add(j)
    assert sorted(order) == list(range(len(KINECT_V1_JOINTS)))
    # a skeleton without wrists hangs the hands from the elbows; an unknown joint hangs from the hip centre
    names = ["hip_center", "spine", "shoulder_center", "left_elbow", "left_hand", "neck"]
    p, _ = skeleton_parents(names)
    assert [names[i] if i >= 0 else None for i in p] == [None, "hip_center", "spine", "shoulder_center",
                                                          "left_elbow", "hip_center"]
    with pytest.raises(InputError, match="needs joint\\(s\\) hip_center"):
        skeleton_parents(["spine", "shoulder_center"])


def test_bone_normalisation_sets_lengths_and_keeps_directions():
    s = read_skeleton_npz(FIXTURE)
    seq = s.sequences[0][np.isfinite(s.sequences[0]).all(axis=(1, 2))]
    parents, order = skeleton_parents(s.joints)
    ref = reference_bone_lengths(s.sequences, s.joints)
    torso = (s.joints.index("shoulder_center"), s.joints.index("hip_center"))
    assert ref[parents < 0] == 0 and (ref[parents >= 0] > 0).all()
    out = bone_normalised(seq, parents, order, ref)
    child = np.flatnonzero(parents >= 0)
    bones = out[:, child] - out[:, parents[child]]
    np.testing.assert_allclose(np.linalg.norm(bones, axis=2), np.broadcast_to(ref[child], bones.shape[:2]))
    raw = seq[:, child] - seq[:, parents[child]]
    cos = np.sum(bones * raw, axis=2) / np.linalg.norm(bones, axis=2) / np.linalg.norm(raw, axis=2)
    np.testing.assert_allclose(cos, 1.0)
    np.testing.assert_allclose(out[:, s.joints.index("hip_center")], 0.0)
    # a bigger person somewhere else in the room has the same normalised pose
    np.testing.assert_allclose(bone_normalised(1.3 * seq + [0.4, -0.2, 1.0], parents, order, ref), out, atol=1e-12)
    # torso units: the training data's median hip-to-shoulder-centre distance is close to 1
    frames = np.concatenate(s.sequences)
    frames = frames[np.isfinite(frames).all(axis=(1, 2))]
    t = np.median(np.linalg.norm(frames[:, torso[0]] - frames[:, torso[1]], axis=1))
    assert ref[s.joints.index("spine")] * t < t * 1.01


def test_descriptor_is_smoothed_pose_velocity_and_acceleration():
    x = np.random.default_rng(0).normal(size=(12, 4))
    d = moving_pose_descriptors(x, 7.5, 6.0)
    assert d.shape == (12, 12)
    t = 6
    sm = [(x[u - 2] + 4 * x[u - 1] + 6 * x[u] + 4 * x[u + 1] + x[u + 2]) / 16 for u in range(t - 2, t + 3)]
    np.testing.assert_allclose(d[t, :4], sm[2])
    np.testing.assert_allclose(d[t, 4:8], 7.5 * (sm[3] - sm[1]))
    np.testing.assert_allclose(d[t, 8:], 6.0 * (sm[4] + sm[0] - 2 * sm[2]))
    still = moving_pose_descriptors(np.ones((2, 3)), 7.5, 6.0)  # a still pose: no velocity, no acceleration
    np.testing.assert_allclose(still, np.hstack([np.ones((2, 3)), np.zeros((2, 6))]))


def test_classifier_follows_estimator_conventions_and_votes():
    s = read_skeleton_npz(FIXTURE)
    X = [q[np.isfinite(q).all(axis=(1, 2))] for q in s.sequences]
    est = MovingPoseClassifier(s.joints, n_neighbors=3)
    check_no_attributes_set_in_init("MovingPoseClassifier", est)
    check_get_params_invariance("MovingPoseClassifier", est)
    with pytest.raises(NotFittedError):
        est.predict(X[:1])
    params = repr(est.get_params())
    assert est.fit(X, s.labels) is est and repr(est.get_params()) == params
    assert len(est.frames_) == sum(len(q) for q in X) and est.frames_.shape[1] == 9 * len(s.joints)
    votes = est.frame_votes(X[0])
    assert votes.shape == (len(X[0]), 3) and (votes.sum(1) == 3).all()
    p = est.predict_proba(X)
    np.testing.assert_allclose(p.sum(1), 1.0)
    np.testing.assert_allclose(p[0], votes.sum(0) / votes.sum())
    # a training sequence's own frames are among its nearest: it is recognised
    assert np.mean(est.predict(X) == s.labels) > 0.9
    again = clone(est)
    with pytest.raises(NotFittedError):
        again.predict(X[:1])
    np.testing.assert_array_equal(again.fit(X, s.labels).predict_proba(X), p)
    with pytest.raises(InputError, match="sequence 0: shape"):
        est.predict([X[0][:, :5]])
    with pytest.raises(InputError, match="n_neighbors must be a positive integer"):
        MovingPoseClassifier(s.joints, n_neighbors=0).fit(X, s.labels)


@pytest.fixture(scope="module")
def msr_as1():
    s = read_msr3d(shared_path("kinect_skeletons", "MSRAction3D"), actions=MSR3D_ACTION_SETS["AS1"])
    return s, s.subjects % 2 == 1


def test_moving_pose_on_unseen_subjects_and_its_model_file(msr_as1, tmp_path):
    s, tr = msr_as1
    trs = [s.sequences[i] for i in np.flatnonzero(tr)]
    tes = [s.sequences[i] for i in np.flatnonzero(~tr)]
    m = BodySequenceRecognizer("moving-pose").fit(trs, s.labels[tr], s.joints)
    assert m.method == m.chosen_method_ == "moving-pose"
    pred = m.predict(tes, s.joints)
    assert np.mean(pred == s.labels[~tr]) > 0.85  # AS1 cross-subject (odd subjects train, even test)
    perm = np.random.default_rng(0).permutation(len(s.joints))
    assert list(m.predict([q[:, perm] for q in tes], [s.joints[i] for i in perm])) == list(pred)
    path = save_body_model(m, tmp_path / "mp.hsm", {"format": "msr3d"})
    m2, meta = load_body_model(path)
    assert meta == {"format": "msr3d"} and m2.method == "moving-pose" and m2.n_neighbors == 5
    np.testing.assert_array_equal(m2.predict_proba(tes, s.joints), m.predict_proba(tes, s.joints))


def _rewrite(path: Path, out: Path, edit) -> Path:
    with zipfile.ZipFile(path) as z:
        manifest, raw = json.loads(z.read("manifest.json")), z.read("arrays.npz")
    with np.load(io.BytesIO(raw)) as a:
        arrays = {k: a[k] for k in a.files}
    edit(manifest, arrays)
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    with zipfile.ZipFile(out, "w") as z:
        z.writestr("manifest.json", json.dumps(manifest))
        z.writestr("arrays.npz", buf.getvalue())
    return out


def test_moving_pose_model_file_is_validated(tmp_path):
    s = read_skeleton_npz(FIXTURE)
    m = BodySequenceRecognizer("moving-pose", n_neighbors=3).fit(s.sequences, s.labels, s.joints)
    p = save_body_model(m, tmp_path / "m.hsm")

    def narrow(_, a):
        a["mp.frames"] = a["mp.frames"][:, :10]

    def bad_label(_, a):
        a["mp.frame_labels"][0] = 7

    def bad_k(man, _):
        man["params"]["n_neighbors"] = 0

    for edit, msg in ((narrow, "inconsistent moving-pose arrays"), (bad_label, "inconsistent moving-pose arrays")):
        with pytest.raises(ModelFileError, match=msg):
            load_body_model(_rewrite(p, tmp_path / "bad.hsm", edit))
    with pytest.raises(ModelFileError, match="n_neighbors must be a positive integer"):
        load_body_model(_rewrite(p, tmp_path / "bad.hsm", bad_k))


def test_live_stream_decisions_match_the_window_prediction():
    s = read_skeleton_npz(FIXTURE)
    tr = s.subjects <= 4
    m = BodySequenceRecognizer("moving-pose").fit([s.sequences[i] for i in np.flatnonzero(tr)], s.labels[tr],
                                                  s.joints)
    stream = np.concatenate([s.sequences[i] for i in np.flatnonzero(~tr)[:3]])
    stream = stream[np.isfinite(stream).all(axis=(1, 2))]
    for window, hop in ((10, 1), (12, 3), (9, 20)):
        live = BodyStreamRecognizer(m, s.joints, window=window, hop=hop, source="test")
        out = [live.push(f, t / 15) for t, f in enumerate(stream)]
        made = [t for t, g in enumerate(out) if g is not None]
        assert made and made[0] == max(window, hop) - 1
        assert all((t - made[0]) % hop == 0 for t in made)
        for t in made:   # the kept votes of interior frames give exactly the window's own scores
            g = out[t]
            p = m.predict_proba([stream[t - window + 1:t + 1]], s.joints)[0]
            np.testing.assert_allclose([g.scores[c] for c in m.classes_], p, atol=1e-12)
            assert g.label == m.classes_[p.argmax()] and g.n_frames == window
        assert len(live._votes) <= window
        live.reset()
        assert live.push(stream[0], 0.0) is None and not live._votes


def test_decision_gate_needs_agreeing_confident_decisions():
    g = [RecognisedGesture(lab, sc, float(i), "t") for i, (lab, sc) in
         enumerate([("wave", 0.95), ("wave", 0.95), ("clap", 0.99), ("wave", 0.95), ("wave", 0.92), ("wave", 0.5),
                    ("wave", 0.97), ("wave", 0.97), ("wave", 0.97)])]
    gate = DecisionGate(min_score=0.9, hold=2)
    passed = [gate.update(x) is not None for x in g]
    assert passed == [False, True, False, False, True, False, False, True, True]
    assert all(DecisionGate().update(x) is x for x in g)   # the defaults pass every decision
    gate.reset()
    assert gate.update(g[0]) is None
    for bad, msg in (({"min_score": 1.5}, "min_score must be in"), ({"hold": 0}, "hold must be a positive")):
        with pytest.raises(InputError, match=msg):
            DecisionGate(**bad)


def test_odd_loso_folds_never_touch_the_even_subjects():
    s = np.repeat(np.arange(1, 11), 3)
    folds = list(subject_splits(s, "odd-loso"))
    assert len(folds) == 5
    for (tr, te), v in zip(folds, (1, 3, 5, 7, 9)):
        assert set(s[te]) == {v} and set(s[tr]) == {1, 3, 5, 7, 9} - {v}
    with pytest.raises(InputError, match="at least 2 odd-numbered"):
        subject_splits(np.array([1, 2, 4]), "odd-loso")


def test_neighbour_search_matches_scikit_learn():
    from sklearn.neighbors import NearestNeighbors

    s = read_skeleton_npz(FIXTURE)
    X = [q[np.isfinite(q).all(axis=(1, 2))] for q in s.sequences]
    est = MovingPoseClassifier(s.joints, n_neighbors=5).fit(X[:20], s.labels[:20])
    Q = np.vstack([est.frame_descriptors(q) for q in X[20:]])
    ours = est.neighbours(Q)
    dist, ref = NearestNeighbors(n_neighbors=5, algorithm="brute").fit(est.frames_.astype(float)).kneighbors(Q)
    mine = np.sort(np.linalg.norm(Q[:, None] - est.frames_[ours].astype(float), axis=2), axis=1)
    np.testing.assert_allclose(mine, dist, rtol=1e-9, atol=1e-9)   # the same k distances (ties may swap indices)
    assert np.mean([set(a) == set(b) for a, b in zip(ours, ref)]) > 0.99
