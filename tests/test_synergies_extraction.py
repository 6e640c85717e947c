"""PCA synergy estimators (postural, time-varying, sub-synergies), Eq. (3) selection, Eq. (5) and the reconstructor."""
from __future__ import annotations

import numpy as np
import pytest
from sklearn.decomposition import PCA
from sklearn.utils.estimator_checks import parametrize_with_checks

from handsyn.errors import InputError
from handsyn.hand.angles import PAPER_JOINTS
from handsyn.synergies import (
    THUMB_FINGER_GROUPS,
    PosturalSynergies,
    SparseSynergyReconstructor,
    TimeVaryingSynergies,
    default_reconstructor,
    gaussian_bell,
    n_for_variance,
    reconstruction_error,
    shift_profile,
    synthetic_gesture_postures,
    synthetic_gesture_profiles,
)


def _postures() -> np.ndarray:
    rng = np.random.default_rng(7)
    base = np.array(list(synthetic_gesture_postures().values()))
    return base + rng.normal(scale=3.0, size=base.shape)


def test_postural_synergies_match_sklearn_pca():
    X = _postures()
    ours = PosturalSynergies(n_synergies=5).fit(X)
    ref = PCA(n_components=5, svd_solver="full").fit(X)
    np.testing.assert_allclose(ours.explained_variance_ratio_, ref.explained_variance_ratio_, rtol=1e-10)
    np.testing.assert_allclose(ours.explained_variance_, ref.explained_variance_, rtol=1e-10)
    np.testing.assert_allclose(np.abs(np.sum(ours.components_ * ref.components_, axis=1)), 1.0, atol=1e-10)
    scores = ours.transform(X)
    np.testing.assert_allclose(scores.var(axis=0, ddof=1), ref.explained_variance_, rtol=1e-10)
    full = PosturalSynergies(n_synergies=11).fit(X)
    np.testing.assert_allclose(full.inverse_transform(full.transform(X)), X, atol=1e-9)


@parametrize_with_checks([PosturalSynergies(n_synergies=1)])
def test_postural_synergies_pass_scikit_learn_estimator_checks(estimator, check):
    check(estimator)


def test_eq3_keeps_the_fewest_components_reaching_the_threshold():
    r = np.array([0.6, 0.2, 0.15, 0.05])
    assert n_for_variance(r, 0.6) == 1
    assert n_for_variance(r, 0.8) == 2
    assert n_for_variance(r, 0.81) == 3
    assert n_for_variance(r, 1.0) == 4
    X = _postures()
    m = PosturalSynergies(variance_threshold=0.9).fit(X)
    cum = np.cumsum(m.all_explained_variance_ratio_["all"])
    assert cum[m.n_synergies_ - 1] >= 0.9 > cum[m.n_synergies_ - 2]


@pytest.mark.parametrize("bad", [0.0, -0.1, 1.5, float("nan"), True])
def test_variance_threshold_outside_0_1_is_refused(bad):
    with pytest.raises(InputError, match=r"variance_threshold: must be in \(0, 1\]"):
        PosturalSynergies(variance_threshold=bad).fit(_postures())
    with pytest.raises(InputError, match=r"variance_threshold: must be in \(0, 1\]"):
        SparseSynergyReconstructor(variance_threshold=bad).fit(synthetic_gesture_profiles(20)[1])


def test_thumb_vs_finger_sub_synergies():
    X = _postures()
    m = PosturalSynergies(variance_threshold=0.95, joint_groups=THUMB_FINGER_GROUPS, joint_names=PAPER_JOINTS).fit(X)
    thumb = [PAPER_JOINTS.index(j) for j in THUMB_FINGER_GROUPS["thumb"]]
    fingers = [PAPER_JOINTS.index(j) for j in THUMB_FINGER_GROUPS["fingers"]]
    wrist = PAPER_JOINTS.index("wrist_cmc")
    for comp, group in zip(m.components_, m.component_group_):
        outside = fingers if group == "thumb" else thumb
        assert np.all(comp[outside] == 0) and comp[wrist] == 0
        assert np.linalg.norm(comp) == pytest.approx(1.0)
    # each group on its own equals a PCA of just those columns
    ref = PCA(svd_solver="full").fit(X[:, fingers])
    got = m.explained_variance_ratio_[m.component_group_ == "fingers"]
    np.testing.assert_allclose(got, ref.explained_variance_ratio_[:got.size], rtol=1e-10)
    with pytest.raises(InputError, match="already in another group"):
        PosturalSynergies(joint_groups={"a": [0, 1], "b": [1, 2]}).fit(X)
    with pytest.raises(InputError, match="unknown joint 'thumbs'"):
        PosturalSynergies(joint_groups={"a": ["thumbs"]}, joint_names=PAPER_JOINTS).fit(X)


def test_time_varying_synergies_of_gaussian_profiles_are_posture_synergies_times_the_bell():
    names, P = synthetic_gesture_profiles(100)
    tv = TimeVaryingSynergies().fit(P)
    assert tv.synergies_.shape == (tv.n_synergies_, 11, 100)
    flat = tv.synergies_.reshape(tv.n_synergies_, -1)
    np.testing.assert_allclose(flat @ flat.T, np.eye(tv.n_synergies_), atol=1e-10)
    # every profile is (end posture) x (bell), so each synergy is rank one: (joint weights) x (bell)
    bell = gaussian_bell(100) / np.linalg.norm(gaussian_bell(100))
    for s in tv.synergies_:
        sv = np.linalg.svd(s, compute_uv=False)
        assert sv[1] < 1e-10 * sv[0]
        w = s @ bell
        np.testing.assert_allclose(s, np.outer(w, bell), atol=1e-12)
    # uncentred PCA of the cascaded matrix = uncentred PCA of the postures
    post = np.array(list(synthetic_gesture_postures().values()))
    pp = PosturalSynergies(n_synergies=tv.n_synergies_, center=False).fit(post)
    np.testing.assert_allclose(tv.explained_variance_ratio_, pp.explained_variance_ratio_, rtol=1e-9)


def test_time_varying_bad_input():
    with pytest.raises(InputError, match="the training set is empty"):
        TimeVaryingSynergies().fit(np.zeros((0, 11, 100)))
    with pytest.raises(InputError, match="zero-length"):
        TimeVaryingSynergies().fit(np.zeros((3, 11, 0)))
    P = synthetic_gesture_profiles(30)[1]
    P[2, 4, 7] = np.nan
    with pytest.raises(InputError, match=r"NaN .*index \[2, 4, 7\]"):
        TimeVaryingSynergies().fit(P)
    with pytest.raises(InputError, match="no variance"):
        TimeVaryingSynergies().fit(np.zeros((3, 11, 10)))
    with pytest.raises(InputError, match="has 10 joints, expected 11"):
        SparseSynergyReconstructor().fit(np.ones((3, 10, 20)))
    with pytest.raises(InputError, match="n_synergies=9 exceeds"):
        TimeVaryingSynergies(n_synergies=9).fit(synthetic_gesture_profiles(30)[1][:5])


def test_reconstructor_default_and_eq5():
    r = default_reconstructor()
    names, P = synthetic_gesture_profiles(100)
    assert r.n_synergies_ == 6 and np.sum(r.explained_variance_ratio_) >= 0.98
    assert r.bank_.shape == (30, 11, 100)
    np.testing.assert_allclose(r.bank_[6], shift_profile(r.synergies_[1], -10))
    g = P[names.index("E")]
    # Eq. (5), err = sum (M - X)^2 / sum M^2, on hand-worked numbers: (0 + 0 + 0 + 1) / (1 + 4 + 9 + 16) = 1/30
    M = np.array([[1.0, 2.0], [3.0, 4.0]])
    assert reconstruction_error(M, np.array([[1.0, 2.0], [3.0, 3.0]])) == pytest.approx(1 / 30, rel=1e-15)
    assert reconstruction_error(M, 0.5 * M) == pytest.approx(0.25, rel=1e-15)   # (M/2)^2 / M^2, any M
    assert reconstruction_error(M, M) == 0.0
    # Eq. (2): the reconstruction is the sparse code weighting the shifted synergies of the bank (done here by
    # shifting the synergies ourselves), and the accuracy is 1 - Eq. (5) of that sum, summed by hand
    code = r.encode(g)
    X, T = np.zeros_like(g), g.shape[1]
    for c, (k, d) in zip(code, [(k, d) for k in range(r.n_synergies_) for d in r.shifts_]):  # synergy-major
        X[:, max(d, 0):T + min(d, 0)] += c * r.synergies_[k][:, max(-d, 0):T - max(d, 0)]   # delayed by d
    np.testing.assert_allclose(r.reconstruct(g), X, atol=1e-9)
    acc = r.accuracy(g)
    err = sum((g[j, t] - X[j, t]) ** 2 for j in range(11) for t in range(100)) / sum(v * v for v in g.ravel())
    assert acc == pytest.approx(1 - err, rel=1e-9)
    assert 0.9 < acc < 1.0
    # more regularisation: sparser code, lower accuracy
    sparse = SparseSynergyReconstructor(l1_penalty=0.3).fit(P)
    assert np.count_nonzero(sparse.encode(g)) <= np.count_nonzero(r.encode(g))
    assert sparse.accuracy(g) < acc
    online = default_reconstructor(exclude="E")
    assert online.accuracy(g) < acc + 1e-9
    with pytest.raises(InputError, match="all zero"):
        reconstruction_error(np.zeros((11, 5)), np.zeros((11, 5)))
    with pytest.raises(InputError, match="has 90 samples, the model was fitted on 100"):
        r.encode(g[:, :90])
    with pytest.raises(InputError, match="has 10 joints, expected 11"):
        r.encode(g[:10])
    with pytest.raises(InputError, match="NaN"):
        r.encode(np.where(np.arange(100) == 3, np.nan, g))


def test_reconstructor_follows_scikit_learn_conventions():
    from sklearn.base import clone

    from sklearn.exceptions import NotFittedError

    est = SparseSynergyReconstructor(n_synergies=4, shifts=[-5, 0, 5], l1_penalty=0.02)
    assert clone(est).get_params() == est.get_params()
    P = synthetic_gesture_profiles(40)[1]
    for method in (est.transform, est.score, est.accuracy, est.encode):
        with pytest.raises(NotFittedError):  # not an AttributeError from a missing learned attribute
            method(P if method in (est.transform, est.score) else P[0])
    assert est.fit(P) is est and not hasattr(clone(est), "bank_")
    assert est.bank_.shape == (12, 11, 40) and est.n_synergies_ == 4
    assert est.score(P[:3]) == pytest.approx(np.mean([est.accuracy(p) for p in P[:3]]))
    assert est.transform(P[:2]).shape == (2, 12)


def test_reconstructor_with_thumb_and_finger_sub_synergies():
    names, P = synthetic_gesture_profiles(100)
    sub = SparseSynergyReconstructor(n_synergies=2, joint_groups=THUMB_FINGER_GROUPS).fit(P)
    assert sub.component_group_.tolist() == ["thumb", "thumb", "fingers", "fingers"]
    thumb = [PAPER_JOINTS.index(j) for j in THUMB_FINGER_GROUPS["thumb"]]
    for s, g in zip(sub.synergies_, sub.component_group_):
        touched = np.flatnonzero(np.abs(s).sum(axis=1))
        assert set(touched) <= set(thumb) if g == "thumb" else not set(touched) & set(thumb)
    # two thumb synergies span the two thumb joints: the thumb is rebuilt up to the l1 shrinkage
    g = P[names.index("M")]
    rec = sub.reconstruct(g)
    assert np.sum((rec[thumb] - g[thumb]) ** 2) / np.sum(g[thumb] ** 2) < 1e-2
    exact = SparseSynergyReconstructor(n_synergies=2, joint_groups=THUMB_FINGER_GROUPS, l1_penalty=1e-7).fit(P)
    rec_exact = exact.reconstruct(g)
    assert np.sum((rec_exact[thumb] - g[thumb]) ** 2) / np.sum(g[thumb] ** 2) < 1e-8
    # the wrist is in no group: not reconstructed
    assert np.all(rec[PAPER_JOINTS.index("wrist_cmc")] == 0)
