"""Features F1-F5, filter/compression/dictionary, the HMM and temporal classifiers on real SHREC'17 sequences
(the bundled fixture, tests/fixtures/shrec17: train on subjects 2, 3, 4, test on subject 25), saved models and
bad input."""
from __future__ import annotations

import json
import zipfile

import numpy as np
import pytest
from _fuzz import write_zip, zip_members

from handsyn.datasets.shrec17 import read_shrec17
from handsyn.errors import InputError, ModelFileError
from handsyn.evaluation import confusion_table
from handsyn.gestures.dynamic import (GARBAGE, DynamicGestureModel, GestureDictionary, apply_margin, compress,
                                      histogram_filter, margin_tradeoff, sequence_features, static_features)
from handsyn.gestures.dynamic.features import KEY_DISTANCE_PAIRS, key_distances, path_distance_features, path_features
from handsyn.gestures.dynamic.hmm_classifier import HMMGestureClassifier
from handsyn.gestures.dynamic.quantize import calibrate_threshold, kmeans_silhouette
from handsyn.gestures.dynamic.temporal import descriptor_length

GESTURES = [3, 5, 7, 8]  # Expand, Rotation CW, Swipe Right, Swipe Left
TRAIN_SUBJECTS = [2, 3, 4]
TEST_SUBJECTS = [25]


@pytest.fixture(scope="module")
def subset(shrec17_root):
    root = shrec17_root
    tr = read_shrec17(root, gestures=GESTURES, subjects=TRAIN_SUBJECTS)
    te = read_shrec17(root, gestures=GESTURES, subjects=TEST_SUBJECTS)
    return ([s.landmarks for s in tr], [s.label14 for s in tr], [s.landmarks for s in te],
            np.array([str(s.label14) for s in te]))


def test_features_are_scale_free_and_discretised(subset):
    lm = subset[0][0]
    f = sequence_features(lm)
    assert f.shape == (len(lm), 18)
    np.testing.assert_allclose(sequence_features(lm * 3.7 + 1.0), f, atol=1e-9)  # metres or millimetres alike
    np.testing.assert_allclose(np.linalg.norm(f[:, 9:12], axis=1), 1.0)          # F3 unit palm normal
    assert (f[:, 5:9] >= 0).all() and (f[:, 5:9] <= np.pi).all()                 # F2 angles
    d = sequence_features(lm, discrete=True)
    np.testing.assert_array_equal(d[:, :9], f[:, :9])
    assert set(np.unique(d[:, 9:])) <= {-1.0, 0.0, 1.0}
    # a swipe right moves the palm: F5 is non-zero in most frames
    assert np.mean(np.abs(d[:, 15:]).sum(1) > 0) > 0.3
    assert static_features(lm[:, :, :2]).shape == (len(lm), 9)
    pf = path_features(lm)
    assert pf.shape == (len(lm), 81)
    np.testing.assert_allclose(pf[:, :18], f)
    palm0 = pf[0, 18:].reshape(21, 3)[[0, 5, 9, 13, 17]].mean(0)
    np.testing.assert_allclose(palm0, 0.0, atol=1e-12)  # paths start at the first frame's palm centre


def test_histogram_filter_and_compression():
    ids = np.array([0, 0, 0, 0, 1, 0, 0, 0, 0, 2, 2, 2, 2, 2, 2, 0, 2, 2, 2])
    out = histogram_filter(ids, 9)
    assert 1 not in out and out[:6].tolist() == [0] * 6           # sporadic ID removed
    np.testing.assert_array_equal(compress(out), [0, 2])
    np.testing.assert_array_equal(compress(np.array([3, 3, 1, 1, 3])), [3, 1, 3])


def test_dictionary_threshold_and_kmeans_silhouette():
    d = GestureDictionary(threshold=0.5)
    np.testing.assert_array_equal(d.add(np.array([[0.0, 0.0], [5.0, 0.0]])), [0, 1])
    np.testing.assert_array_equal(d.add(np.array([[0.2, 0.1], [9.0, 9.0]])), [0, 2])   # near entry reused
    np.testing.assert_array_equal(d.freeze().lookup(np.array([[5.1, 0.0], [20.0, 0.0]]), unknown=99), [1, 99])
    rng = np.random.default_rng(0)
    X = np.concatenate([rng.normal(c, 0.1, (20, 2)) for c in ((0, 0), (3, 0), (0, 3))])
    cent, lab = kmeans_silhouette(X, 2, 6)
    assert len(cent) == 3 and len(np.unique(lab[:20])) == 1


# 4 classes, chance 0.25. Measured on the fixture: temporal 0.625 on held-out subject 25; the HMMs fit their 23
# training sequences (1.0) but need more than 3 training subjects to generalise (0.25 / 0.125 on subject 25;
# their subject-disjoint numbers on the full data are in docs/results/dynamic)
@pytest.mark.parametrize("method,on,min_acc", [("hmm", "train", 0.9), ("hmm-global", "train", 0.9),
                                               ("temporal", "held-out subject", 0.5)])
def test_methods_learn_real_gestures_and_round_trip(subset, tmp_path, method, on, min_acc):
    Xtr, ytr, Xte, yte = subset
    m = DynamicGestureModel(method).fit(Xtr, ytr)
    if on == "train":
        assert np.mean(m.predict(Xtr, margin=0.0)[0] == np.array([str(v) for v in ytr])) >= min_acc
    labels, score = m.predict(Xte, margin=0.0)
    if on == "held-out subject":
        assert np.mean(labels == yte) >= min_acc
    path = m.save(tmp_path / "m.zip")
    m2 = DynamicGestureModel.load(path)
    l2, s2 = m2.predict(Xte, margin=0.0)
    np.testing.assert_array_equal(l2, labels)
    np.testing.assert_allclose(s2, score, rtol=1e-12)
    with zipfile.ZipFile(path) as zf:
        assert sorted(zf.namelist()) == ["arrays.npz", "manifest.json"]


def test_bad_input_and_corrupt_models(subset, tmp_path):
    Xtr, ytr, Xte, _ = subset
    m = DynamicGestureModel("temporal").fit(Xtr, ytr)
    with pytest.raises(InputError, match="has 1 frame"):
        m.predict([Xte[0][:1]])
    bad = Xte[0].copy()
    bad[4, 3] = np.nan
    with pytest.raises(InputError, match=r"1 of \d+ frames hold NaN or infinite values \(first: frame 4\); drop"):
        m.predict([bad])
    with pytest.raises(InputError, match=r"22-joint skeletons: map them"):
        m.predict([np.zeros((30, 22, 3))])
    with pytest.raises(InputError, match="reserved"):
        DynamicGestureModel("temporal").fit(Xtr[:3], ["a", "garbage", "b"])
    lstm = DynamicGestureModel("lstm")  # scikit-learn convention: parameters are checked by fit, not __init__
    assert lstm.get_params()["method"] == "lstm"
    with pytest.raises(InputError, match="unknown dynamic gesture method 'lstm'"):
        lstm.fit(Xtr[:3], ytr[:3])
    with pytest.raises(InputError, match="unknown feature kind 'angles'"):
        DynamicGestureModel("temporal", features="angles").fit(Xtr[:3], ytr[:3])
    p = m.save(tmp_path / "ok.zip")
    (tmp_path / "junk.zip").write_bytes(p.read_bytes()[:200])
    with pytest.raises(ModelFileError, match="not a ZIP"):
        DynamicGestureModel.load(tmp_path / "junk.zip")
    # arrays removed -> named missing arrays
    with zipfile.ZipFile(p) as zf, zipfile.ZipFile(tmp_path / "noarr.zip", "w") as out:
        out.writestr("manifest.json", zf.read("manifest.json"))
    with pytest.raises(ModelFileError, match="arrays missing"):
        DynamicGestureModel.load(tmp_path / "noarr.zip")


def test_key_distances_in_hand_lengths(subset):
    lm = subset[0][0]
    kd = key_distances(lm)
    assert kd.shape == (len(lm), 20) and len(KEY_DISTANCE_PAIRS) == 20
    np.testing.assert_allclose(key_distances(lm * 1000.0), kd, rtol=1e-9)   # scale free
    a, b = KEY_DISTANCE_PAIRS[0]                                               # thumb tip - index tip
    assert (a, b) == (4, 8)
    scale = np.median(np.linalg.norm(lm[:, [5, 9, 13, 17]] - lm[:, :1], axis=-1).mean(1))
    np.testing.assert_allclose(kd[:, 0], np.linalg.norm(lm[:, 4] - lm[:, 8], axis=-1) / scale)
    pdf = path_distance_features(lm)
    np.testing.assert_allclose(pdf[:, :81], path_features(lm))
    np.testing.assert_allclose(pdf[:, 81:], kd)


def test_calibrated_dictionary_threshold_gives_the_asked_size():
    rng = np.random.default_rng(1)
    C = rng.normal(size=(400, 6))
    thr = calibrate_threshold(C, 50)
    d = GestureDictionary(thr)
    d.add(C)
    assert 35 <= len(d) <= 50                       # at most the target, and close to it
    d2 = GestureDictionary(thr * 0.9)
    d2.add(C)
    assert len(d2) > 50                             # a smaller threshold gives more entries
    assert calibrate_threshold(C[:10], 50) == 0.0   # fewer centroids than entries: every centroid its own
    # scaling the features scales the threshold: the dictionary follows the feature scale
    assert calibrate_threshold(C * 10.0, 50) == pytest.approx(10 * thr, rel=0.05)
    d.freeze()
    far = np.full((1, 6), 100.0)
    # with unknown=None the look-up is the nearest entry: brute force over the entries, which are rows of C
    entries = d.centroids_
    assert len(entries) == len(d) and all((np.abs(C - e).sum(1) == 0).any() for e in entries)
    probes = np.vstack([far, rng.normal(size=(50, 6)) * 3])
    brute = np.argmin(np.linalg.norm(entries[None] - probes[:, None], axis=-1), axis=1)
    np.testing.assert_array_equal(d.lookup(probes, unknown=None), brute)
    assert d.lookup(far, unknown=-1)[0] == -1


def test_thesis_pipeline_builds_a_compact_dictionary(subset):
    from handsyn.gestures.dynamic.dynamic_model import featurize

    Xtr, ytr, _, _ = subset
    F = featurize(Xtr, "f1f5-discrete")
    clf = HMMGestureClassifier(dictionary_size=40).fit(F, ytr)
    assert 30 <= len(clf.dictionary_) <= 40 and clf.threshold_ > 0
    syms = clf.symbolize(F)
    assert max(int(s.max()) for s in syms) < len(clf.dictionary_)   # nearest look-up: no "unknown" symbol
    with pytest.raises(InputError, match="dictionary_threshold must be a number or 'auto'"):
        HMMGestureClassifier(dictionary_threshold="big").fit(F, ytr)


def test_ensemble_learns_real_gestures_and_round_trips(subset, tmp_path):
    Xtr, ytr, Xte, yte = subset
    small = {"max_iter": 60, "hidden_layer_sizes": (64,)}  # keeps the test short; defaults: 300, (256,)
    m = DynamicGestureModel("temporal-ensemble", classifier_params=small).fit(Xtr, ytr)
    assert m.features is None and m.features_ == "paths-distances"
    labels, score = m.predict(Xte, margin=0.0)
    assert np.mean(labels == yte) >= 0.5   # held-out subject 25, 4 classes, chance 0.25 (measured 0.625)
    p = m.classifier_.predict_proba(m._features(Xte, None))
    np.testing.assert_allclose(p.sum(1), 1.0)
    m2 = DynamicGestureModel.load(m.save(tmp_path / "ens.zip"))
    l2, s2 = m2.predict(Xte, margin=0.0)
    np.testing.assert_array_equal(l2, labels)
    np.testing.assert_allclose(s2, score, rtol=1e-10)


def test_margin_rule_and_confusion_with_garbage():
    proba = np.array([[0.7, 0.2, 0.1], [0.45, 0.4, 0.15], [0.1, 0.1, 0.8]])
    labels, score, gap = apply_margin(proba, np.array(["next", "open", "stop"]), 0.10)
    assert labels.tolist() == ["next", GARBAGE, "stop"] and gap[1] == pytest.approx(0.05)
    t = confusion_table(["next", "open", "stop", GARBAGE], [*labels, GARBAGE], labels=["next", "open", "stop"],
                        garbage=GARBAGE, normalize=True)
    assert list(t.index) == list(t.columns) == ["next", "open", "stop", GARBAGE]
    assert t.loc["open", GARBAGE] == 100 and t.loc[GARBAGE, GARBAGE] == 100 and t.loc["next", "next"] == 100
    curve = margin_tradeoff(proba, ["next", "open", "stop"], ["next", "next", "stop"], margins=[0.0, 0.1, 0.9])
    assert curve["rejection_rate"].tolist() == pytest.approx([0.0, 1 / 3, 1.0])
    assert curve["accuracy_accepted"].iloc[1] == 1.0


def test_temporal_descriptor_duration_saved_and_checked(subset, tmp_path):
    """The landmark temporal default appends log(frames) to the descriptor; the flag is saved, a file whose flag
    does not match its arrays, or is not a boolean, is refused at load; a flag-less (older) file reads as False."""
    Xtr, ytr, Xte, _ = subset
    m = DynamicGestureModel("temporal").fit(Xtr, ytr)
    clf = m.classifier_
    assert clf.duration and clf.n_keyframes == 4 and m.features_ == "paths-distances"
    n_feat = clf.n_features_in_
    assert clf.coef_.shape[1] == descriptor_length(n_feat, 4, True) == 16 * n_feat + 1
    d = clf.descriptors(m._features(Xte[:1], None))
    assert d[0, -1] == pytest.approx(np.log(len(Xte[0])))      # last value: log of the frame count
    p = m.save(tmp_path / "t.hsm")
    m2 = DynamicGestureModel.load(p)
    np.testing.assert_allclose(m2.predict_proba(Xte), m.predict_proba(Xte), rtol=1e-12)
    members = zip_members(p)
    man = json.loads(members["manifest.json"])
    assert man["params"]["classifier"]["params"]["duration"] is True
    for value, match in (("yes", "duration must be true or false"), (False, "inconsistent LDA array shapes")):
        man["params"]["classifier"]["params"]["duration"] = value
        members["manifest.json"] = json.dumps(man).encode()
        (tmp_path / "bad.hsm").write_bytes(write_zip(members))
        with pytest.raises(ModelFileError, match=match):
            DynamicGestureModel.load(tmp_path / "bad.hsm")
    old = DynamicGestureModel("temporal", classifier_params={"n_keyframes": 8, "duration": False}).fit(Xtr, ytr)
    man_old = json.loads(zip_members(old.save(tmp_path / "old.hsm"))["manifest.json"])
    assert "duration" not in man_old["params"]["classifier"]["params"]    # same file layout as before the flag
    assert not DynamicGestureModel.load(tmp_path / "old.hsm").classifier_.duration
