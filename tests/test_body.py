"""Body gestures: fused features, LMNN, the energy classifier, sequence recognition, model files, live streams."""
from __future__ import annotations

import hashlib
import json
import zipfile
from pathlib import Path

import numpy as np
import pytest
from sklearn.datasets import load_wine
from sklearn.decomposition import PCA
from sklearn.model_selection import StratifiedKFold, cross_val_score
from sklearn.preprocessing import MinMaxScaler

from conftest import shared_path
from handsyn.body.skeletons import MSR3D_ACTION_SETS, read_msr3d, read_skeleton_npz
from handsyn.errors import InputError, ModelFileError
from handsyn.body import (BodySequenceRecognizer, BodyStreamRecognizer, EnergyClassifier, FusedFeatures,
                          LMNN, fuse_inputs, key_frames, lmnn_loss_grad, load_body_model, metric_knn,
                          save_body_model, target_neighbours)
from handsyn.body.pose import POSE_JOINTS, pose_landmarks_to_joints

FIXTURE = Path(__file__).parent / "fixtures" / "skeletons" / "msr3d_small.npz"


def _brute_lmnn(L, X, y, T, mu):
    Z = X @ L.T
    total = 0.0
    for i in range(len(X)):
        for j in T[i]:
            dij = np.sum((Z[i] - Z[j]) ** 2)
            total += (1 - mu) * dij
            for l in range(len(X)):
                if y[l] != y[i]:
                    total += mu * max(0.0, 1 + dij - np.sum((Z[i] - Z[l]) ** 2))
    return total


def test_lmnn_objective_and_gradient_match_brute_force():
    rng = np.random.default_rng(3)
    X, y = rng.normal(size=(24, 4)), rng.integers(0, 3, 24)
    L = rng.normal(size=(3, 4))
    T = target_neighbours(X, y, 2)
    loss, grad, _ = lmnn_loss_grad(L, X, y, T, mu=0.4)
    assert loss == pytest.approx(_brute_lmnn(L, X, y, T, 0.4), rel=1e-12)
    eps, num = 1e-6, np.zeros_like(L)
    for idx in np.ndindex(L.shape):
        E = np.zeros_like(L)
        E[idx] = eps
        num[idx] = (_brute_lmnn(L + E, X, y, T, 0.4) - _brute_lmnn(L - E, X, y, T, 0.4)) / (2 * eps)
    np.testing.assert_allclose(grad, num, atol=1e-4 * np.abs(num).max())


def test_lmnn_pulls_targets_inside_the_margin_of_impostors():
    X, y = load_wine(return_X_y=True)
    X = MinMaxScaler().fit_transform(X)
    m = LMNN(k=3).fit(X, y)
    T = m.targets_
    L0 = PCA().fit(X).components_  # the starting map
    loss0, _, _ = lmnn_loss_grad(L0, X, y, T)
    assert m.loss_ < 0.5 * loss0
    # defining property, checked directly: in the learned space most training points have every target
    # neighbour closer than the nearest impostor
    Z = m.transform(X)
    D = ((Z[:, None] - Z[None]) ** 2).sum(-1)
    far_target = D[np.arange(len(X))[:, None], T].max(1)
    near_impostor = np.where(y[:, None] != y[None], D, np.inf).min(1)
    De = ((X[:, None] - X[None]) ** 2).sum(-1)
    before = np.mean(De[np.arange(len(X))[:, None], T].max(1) < np.where(y[:, None] != y[None], De, np.inf).min(1))
    assert np.mean(far_target < near_impostor) > max(before, 0.9)


def _brute_energy(clf, x):
    Zt = clf.lmnn_.transform(x[None])[0]
    Z, yc, mu, k = clf.train_z_, clf.train_y_, clf.mu, clf.k
    d = ((Z - Zt) ** 2).sum(1)
    E = []
    for c in range(len(clf.classes_)):
        tgt = np.sort(d[yc == c])[:k]
        e = (1 - mu) * tgt.sum()
        e += mu * sum(max(0.0, 1 + dj - dl) for dj in tgt for dl in d[yc != c])
        e += mu * sum(max(0.0, 1 + dij - d[i]) for i in np.flatnonzero(yc != c) for dij in clf.train_target_d_[i])
        E.append(e)
    return np.array(E)


def test_energy_classifier_matches_its_definition_and_classifies_real_data():
    X, y = load_wine(return_X_y=True)
    X = MinMaxScaler().fit_transform(X)
    clf = EnergyClassifier().fit(X[::2], y[::2])
    for x in X[1::2][:5]:
        np.testing.assert_allclose(clf.energies(x[None])[0], _brute_energy(clf, x), rtol=1e-10)
    cv = StratifiedKFold(5, shuffle=True, random_state=0)
    assert cross_val_score(EnergyClassifier(), X, y, cv=cv).mean() > 0.93
    assert cross_val_score(metric_knn("lmnn"), X, y, cv=cv).mean() > 0.93
    for dist in ("euclidean", "pca", "lda"):
        assert cross_val_score(metric_knn(dist), X, y, cv=cv).mean() > 0.85
    with pytest.raises(InputError, match="unknown distance 'cosine'"):
        metric_knn("cosine")


def test_fused_features_are_the_papers_eq5_to_8():
    joints = ("head", "shoulder_center", "right_shoulder", "right_elbow", "right_hand")
    rng = np.random.default_rng(0)
    frames, hand = rng.normal(size=(10, 5, 3)), rng.uniform(0, 90, size=(10, 15))
    X = fuse_inputs(frames, hand)
    f = FusedFeatures(joint_names=joints, n_hand=15).fit(X[:6])
    out = f.transform(X)
    order = [0, 2, 3, 4]  # head, right shoulder, right elbow, right hand
    raw = np.hstack([hand, (frames[:, order] - frames[:, [1]]).reshape(10, -1)])
    lo, hi = raw[:6].min(0), raw[:6].max(0)
    np.testing.assert_allclose(out, (raw - lo) / (hi - lo))
    assert out.shape == (10, 27) and out[:6].min() == 0 and out[:6].max() == 1
    with pytest.raises(InputError, match="needs joint\\(s\\) right_hand"):
        FusedFeatures(joint_names=joints[:4]).fit(fuse_inputs(frames[:, :4]))
    bad = X.copy()
    bad[3, 0] = np.nan
    with pytest.raises(InputError, match="hold NaN or inf \\(first: row 3\\)"):
        f.transform(bad)


def test_key_frame_is_the_peak_and_skips_lost_frames():
    joints = ("head", "right_shoulder", "right_elbow", "right_hand", "shoulder_center")
    seq = np.zeros((7, 5, 3))
    seq[:, 3, 1] = [0, 0.1, 0.5, 0.9, 0.4, 0.2, 0]  # the hand rises and falls
    seq[3] = np.nan  # ... but the peak frame is lost
    kf = key_frames(seq, joints, smooth=1)
    assert kf.shape == (1, 5, 3) and kf[0, 3, 1] == 0.5
    # a one-frame tracking glitch is not the peak once the joints are median-filtered over 5 frames
    glitch = np.zeros((9, 5, 3))
    glitch[:, 3, 1] = [0, 0.1, 0.2, 0.3, 0.35, 0.3, 2.0, 0.2, 0.1]
    assert key_frames(glitch, joints, smooth=1)[0, 3, 1] == 2.0
    assert key_frames(glitch, joints)[0, 3, 1] == pytest.approx(0.3)
    with pytest.raises(InputError, match="no frame where all of"):
        key_frames(np.full((3, 5, 3), np.nan), joints)


@pytest.fixture(scope="module")
def msr_as1():
    s = read_msr3d(shared_path("kinect_skeletons", "MSRAction3D"), actions=MSR3D_ACTION_SETS["AS1"])
    return s, s.subjects % 2 == 1


def test_sequence_recogniser_on_unseen_subjects(msr_as1, tmp_path):
    s, tr = msr_as1
    trs = [s.sequences[i] for i in np.flatnonzero(tr)]
    tes = [s.sequences[i] for i in np.flatnonzero(~tr)]
    m = BodySequenceRecognizer("temporal-lda").fit(trs, s.labels[tr], s.joints)
    pred = m.predict(tes, s.joints)
    assert np.mean(pred == s.labels[~tr]) > 0.80  # AS1 cross-subject (odd subjects train, even test)
    # joints are found by name: the same skeletons with the joints in another order give the same answers
    perm = np.random.default_rng(0).permutation(len(s.joints))
    again = m.predict([q[:, perm] for q in tes], [s.joints[i] for i in perm])
    assert list(again) == list(pred)
    path = save_body_model(m, tmp_path / "b.hsm", {"format": "msr3d"})
    m2, meta = load_body_model(path)
    assert meta == {"format": "msr3d"}
    np.testing.assert_allclose(m2.predict_proba(tes, s.joints), m.predict_proba(tes, s.joints))


@pytest.mark.parametrize("method", ["keyframe-energy", "keyframe-knn", "temporal-logreg", "moving-pose"])
def test_other_methods_round_trip(method, tmp_path):
    s = read_skeleton_npz(FIXTURE)
    tr = s.subjects <= 4
    m = BodySequenceRecognizer(method).fit([s.sequences[i] for i in np.flatnonzero(tr)], s.labels[tr], s.joints)
    tes = [s.sequences[i] for i in np.flatnonzero(~tr)]
    pred = m.predict(tes, s.joints)
    assert np.mean(pred == s.labels[~tr]) >= 0.6  # 3 classes (chance 0.33), subjects 5-6 unseen
    m2, _ = load_body_model(save_body_model(m, tmp_path / "m.hsm"))
    assert list(m2.predict(tes, s.joints)) == list(pred)


def test_body_model_file_is_validated(tmp_path):
    s = read_skeleton_npz(FIXTURE)
    m = BodySequenceRecognizer("keyframe-energy").fit(s.sequences, s.labels, s.joints)
    p = save_body_model(m, tmp_path / "m.hsm")
    with zipfile.ZipFile(p) as z:
        manifest, arrays = json.loads(z.read("manifest.json")), z.read("arrays.npz")
    import io
    with np.load(io.BytesIO(arrays)) as a:
        arr = {k: a[k] for k in a.files}
    arr["lmnn.L"] = arr["lmnn.L"][:, :5]
    buf = io.BytesIO()
    np.savez(buf, **arr)
    bad = tmp_path / "bad.hsm"
    with zipfile.ZipFile(bad, "w") as z:
        z.writestr("manifest.json", json.dumps(manifest))
        z.writestr("arrays.npz", buf.getvalue())
    with pytest.raises(ModelFileError, match="inconsistent key-frame model arrays"):
        load_body_model(bad)


def test_bad_sequences_get_clear_errors():
    s = read_skeleton_npz(FIXTURE)
    m = BodySequenceRecognizer("temporal-lda").fit(s.sequences, s.labels, s.joints)
    one = [s.sequences[0][:1]]
    with pytest.raises(InputError, match="take1: 1 valid frame\\(s\\) \\(of 1\\); the temporal-lda method needs at least 2"):
        m.predict(one, s.joints, ids=["take1"])
    lost = s.sequences[0].copy()
    lost[:-1] = np.nan
    with pytest.raises(InputError, match="0: 1 valid frame\\(s\\) \\(of"):
        m.predict([lost], s.joints, ids=["0"])
    # a few lost frames are dropped, not fatal
    some = s.sequences[0].copy()
    some[::5] = np.nan
    assert m.predict([some], s.joints)[0] == m.predict([s.sequences[0]], s.joints)[0]
    upper = [j for j in s.joints if "knee" not in j]
    with pytest.raises(InputError, match="needs joint\\(s\\) left_knee, right_knee"):
        m.predict([s.sequences[0][:, [s.joints.index(j) for j in upper]]], upper)
    with pytest.raises(InputError, match="at least 2 gesture classes"):
        BodySequenceRecognizer().fit(s.sequences[:2], ["a", "a"], s.joints)


def test_live_stream_skips_and_counts_bad_frames():
    s = read_skeleton_npz(FIXTURE)
    tr = s.subjects <= 4
    m = BodySequenceRecognizer("temporal-lda").fit([s.sequences[i] for i in np.flatnonzero(tr)], s.labels[tr],
                                                   s.joints)
    live = BodyStreamRecognizer(m, s.joints, window=10, hop=3, source="test")
    seq = s.sequences[int(np.flatnonzero(~tr)[0])]
    good, decisions = [], []
    for t, frame in enumerate(seq):
        for bad in (np.full_like(frame, np.nan), frame[:5], "garbage"):  # lost, truncated, not numbers
            assert live.push(bad, t / 15) is None
        good.append(frame)
        g = live.push(frame, t / 15)
        if g is not None:
            decisions.append((g, np.stack(good[-10:])))
    assert live.counters.bad_frames == 3 * len(seq) and live.counters.frames == 4 * len(seq)
    assert decisions and live.counters.decisions == len(decisions)
    g, window = decisions[-1]
    assert g.label == m.predict([window], s.joints)[0] and g.source == "test" and g.n_frames == 10
    assert g.score == pytest.approx(max(g.scores.values())) and set(g.scores) == set(m.classes_)
    assert json.loads(json.dumps(g.to_dict()))["label"] == g.label


def test_pose_landmarks_map_to_kinect_style_joints():
    w = np.zeros((33, 3))
    w[11], w[12] = [0.2, -0.5, 0.0], [-0.2, -0.5, 0.0]   # MediaPipe: subject's left shoulder on the image right
    w[23], w[24] = [0.1, 0.0, 0.0], [-0.1, 0.0, 0.0]      # hips at the origin, y down
    j = dict(zip(POSE_JOINTS, pose_landmarks_to_joints(w)))
    np.testing.assert_allclose(j["shoulder_center"], [0, 0.5, 0])  # y up
    assert j["right_shoulder"][0] > j["left_shoulder"][0]          # subject's right has the larger x (as Kinect)
    with pytest.raises(InputError, match="expected \\(..., 33, 3\\)"):
        pose_landmarks_to_joints(np.zeros((21, 3)))


def test_camera_pose_path_on_a_real_photo(monkeypatch, tmp_path):
    from handsyn.body.pose import POSE_MODEL_SHA256, SHIPPED_POSE_MODEL_PATH, pose_sequence, resolve_pose_model
    from handsyn.errors import ModelNotFoundError

    photo = shared_path("hand_media", "thumbs_down.jpg")
    bogus = tmp_path / "pose_landmarker.task"
    bogus.write_bytes(b"not a model")
    monkeypatch.setenv("HANDSYN_POSE_MODEL", str(bogus))
    with pytest.raises(ModelNotFoundError, match="failed its checksum"):
        resolve_pose_model()
    monkeypatch.delenv("HANDSYN_POSE_MODEL")
    # shipped inside the package like the hand model: checked here with hashlib over the whole file, and its notice
    shipped = resolve_pose_model()
    assert shipped == SHIPPED_POSE_MODEL_PATH and shipped.stat().st_size == 9_398_198
    assert hashlib.sha256(shipped.read_bytes()).hexdigest() == POSE_MODEL_SHA256
    assert POSE_MODEL_SHA256 in (shipped.parent / "NOTICE.md").read_text()
    s = pose_sequence(photo)
    j = dict(zip(s.joints, s.sequences[0][0]))
    assert s.sequences[0].shape == (1, len(POSE_JOINTS), 3)
    assert j["head"][1] > j["shoulder_center"][1] > j["hip_center"][1]     # y up
    assert 0.2 < np.linalg.norm(j["left_shoulder"] - j["right_shoulder"]) < 0.6  # metres
    # camera-only fused input: pose skeleton + the hand landmarker's posture of the same frame
    from handsyn.capture import detect_landmarks
    from handsyn.body import hand_posture_by_frame

    table, _ = detect_landmarks(photo, num_hands=1)
    hand = table["handedness"].iloc[0]
    angles = hand_posture_by_frame(table, 1, hand)
    X = fuse_inputs(s.sequences[0], angles)
    assert X.shape == (1, 3 * len(POSE_JOINTS) + 15) and np.isfinite(X).all()
    assert np.isnan(hand_posture_by_frame(table, 1, "Left" if hand == "Right" else "Right")).all()
