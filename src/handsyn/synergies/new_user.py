r"""Postural synergies for a new user from a gallery of other people (Kim et al., paper 003 §2.1), and baselines.

All methods share one interface: :meth:`NewUserSynergies.fit` on a gallery (subjects, samples, joints), then
:meth:`~NewUserSynergies.adapt` on a new user's few *adaptation* samples (and their sample indices, which the
Tucker model needs) gives :class:`UserSynergies`: an offset and ``k`` synergies; a posture's coefficients are its
least-squares fit (Eq. 6) and its reconstruction Eq. 7.

Methods
-------
``tucker``
    The paper's multi-factor model. The gallery tensor joints x samples x subjects (raw angles, as in the paper)
    is decomposed by HOOI (Eqs. 1–2) at ranks (joints, ``tucker_rank``, subjects); ``Ĝ = G ×1 A1`` (Eq. 3); the
    user's factor ``p`` is the exact L1 fit of Eq. 4 over the adaptation samples' rows of ``A2`` (a linear
    programme, :func:`~handsyn.synergies.l1_fit.l1_fit`); the user's synergies are the first ``k`` columns of
    ``Ĝ ×3 pᵀ`` (Eq. 5), with no offset.
``pca``
    PCA of the pooled gallery (offset: the gallery mean).
``rpca``
    Robust PCA: principal component pursuit on the pooled gallery, then PCA of its low-rank part.
``user-pca``
    PCA of the new user's adaptation samples alone (offset: their mean).
``auto`` (recommended)
    Gallery and user combined: a least-absolute-deviation (L1) subspace, fitted by iteratively reweighted least
    squares, over the user's adaptation samples plus gallery postures carrying a total weight ``w`` relative to
    the user's samples, either *re-centred* (each gallery subject's deviations from its mean, added to the user's
    mean: the gallery shapes the synergies only) or *raw* (the gallery also pulls the offset, which helps when the
    user's few samples give a poor mean). ``w`` and the gallery form are chosen by nested leave-one-subject-out
    validation *inside the gallery* at the same adaptation step (never on the new user). The L1 criterion matches
    the mean-absolute-error score.
"""
from __future__ import annotations

import os
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from sklearn.base import BaseEstimator, clone
from sklearn.utils.validation import check_is_fitted

from handsyn.datasets.public import read_npz
from handsyn.errors import InputError
from handsyn.estimators import ShapedInputMixin
from handsyn.evaluation import every_nth_splits
from handsyn.synergies.l1_fit import l1_fit
from handsyn.synergies.rpca import principal_component_pursuit
from handsyn.synergies.tucker import hooi, mode_product

__all__ = ["METHODS", "UserSynergies", "NewUserSynergies", "l1_subspace",
           "evaluate_left_out", "evaluate_in_gallery", "ADAPT_STEP", "load_subject_recordings", "AUTO_CANDIDATES"]

METHODS: tuple[str, ...] = ("tucker", "pca", "rpca", "user-pca", "auto")
ADAPT_STEP = 16
"""The protocol: a user adapts from every 16th sample of their recording and is scored on all the others."""
AUTO_CANDIDATES: tuple[tuple[float, str], ...] = (
    (0.0, "recentred"), (0.3, "recentred"), (1.0, "recentred"), (3.0, "recentred"),
    (0.3, "raw"), (1.0, "raw"), (3.0, "raw"))
"""(gallery weight, gallery form) pairs the nested validation of ``auto`` chooses from."""
AUTO_FORMS = ("recentred", "raw")
MAX_GALLERY_ROWS = 2000


@dataclass(frozen=True)
class UserSynergies:
    """One person's synergies: ``offset`` (n_joints,) and ``basis`` (n_joints, k), in the data's unit."""

    offset: np.ndarray
    basis: np.ndarray

    @property
    def n_synergies(self) -> int:
        return int(self.basis.shape[1])

    def coefficients(self, postures: np.ndarray) -> np.ndarray:
        """Eq. 6: least-squares coefficients (n, k) of postures (n, n_joints)."""
        Q = np.asarray(postures, dtype=float)
        if Q.ndim != 2 or Q.shape[1] != self.offset.size:
            raise InputError(f"postures must be (n, {self.offset.size}), got {Q.shape}")
        return np.linalg.lstsq(self.basis, (Q - self.offset).T, rcond=None)[0].T

    def reconstruct(self, postures: np.ndarray) -> np.ndarray:
        """Eq. 7: postures (n, n_joints) rebuilt from their ``k`` coefficients."""
        return self.offset + self.coefficients(postures) @ self.basis.T

    def mean_absolute_error(self, postures: np.ndarray) -> float:
        """Mean |reconstruction - posture| over all joints and samples, in the data's unit."""
        return float(np.mean(np.abs(self.reconstruct(postures) - np.asarray(postures, dtype=float))))


def _top(C: np.ndarray, k: int) -> np.ndarray:
    w, V = np.linalg.eigh(C)
    V = V[:, ::-1][:, :k]
    return V * np.where(V[np.argmax(np.abs(V), axis=0), np.arange(k)] < 0, -1.0, 1.0)


def l1_subspace(Y: np.ndarray, k: int, weights: np.ndarray | None = None, n_iter: int = 30,
                eps: float = 1e-3) -> UserSynergies:
    """An offset and ``k`` directions minimising the weighted absolute error of least-squares reconstructions.

    Iteratively reweighted least squares: start from weighted PCA; then repeat (coefficients by least squares as
    in Eq. 6; each joint's offset and loadings by weighted least squares with weights ``w_n / max(|e_nj|, eps)``).

    Parameters
    ----------
    Y : ndarray (n, p)
    k : int
    weights : ndarray (n,), optional
        Row weights (default 1).
    n_iter : int
    eps : float
        Floor of |residual| in the weights, in the data's unit (1e-3 rad = 0.06 deg).
    """
    Y = np.asarray(Y, dtype=float)
    n, p = Y.shape
    w = np.ones(n) if weights is None else np.asarray(weights, dtype=float)
    m = (w @ Y) / w.sum()
    Yc = Y - m
    V = _top((Yc * w[:, None]).T @ Yc / w.sum(), k)
    for _ in range(n_iter):
        C = (Y - m) @ np.linalg.pinv(V).T                                   # (n, k), Eq. 6
        E = Y - m - C @ V.T
        W = w[:, None] / np.maximum(np.abs(E), eps)                          # (n, p)
        A = np.concatenate([np.ones((n, 1)), C], axis=1)                    # (n, k+1)
        G = np.einsum("ni,nj,np->pij", A, A, W)                              # (p, k+1, k+1)
        r = np.einsum("ni,np->pi", A, W * Y)                                 # (p, k+1)
        sol = np.linalg.solve(G + 1e-12 * np.eye(k + 1), r[..., None])[..., 0]
        m, V = sol[:, 0], np.linalg.qr(sol[:, 1:])[0]
    return UserSynergies(m, V)


class NewUserSynergies(ShapedInputMixin, BaseEstimator):
    """Fit synergies on a gallery of subjects, then adapt them to a new user.

    Parameters
    ----------
    method : {"tucker", "pca", "rpca", "user-pca", "auto"}
    n_synergies : int
        ``k``.
    tucker_rank : int
        Sample-mode Tucker rank ``J2`` (>= k); the joint and subject modes keep full rank.
    auto_weight : float, optional
        Gallery weight ``w`` for ``auto``; None chooses it and ``auto_gallery`` by nested leave-one-subject-out in
        the gallery among :data:`AUTO_CANDIDATES`.
    auto_gallery : {"recentred", "raw"}
        Gallery form for ``auto`` when ``auto_weight`` is given.
    step : int
        The protocol's adaptation step: a user adapts from every ``step``-th sample (16: 250 of 4000). The
        nested validation of ``auto`` and the ``evaluate_*`` functions use it.

    Attributes
    ----------
    n_subjects_, n_samples_, n_joints_ : int
    mean_ : ndarray (n_joints,)
        Pooled gallery mean.
    components_ : ndarray (n_joints, k)
        Gallery synergies (pca, rpca).
    core_ : ndarray (n_joints, J2, n_subjects)
        ``Ĝ = G ×1 A1`` (tucker).
    sample_factors_, subject_factors_ : ndarray (n_samples, J2), (n_subjects, n_subjects)
        ``A2`` and ``A3`` (tucker).
    tucker_error_ : float
        Relative Frobenius error of the Tucker fit.
    auto_weight_, auto_gallery_ : float, str
        The gallery weight and form used (auto).
    validation_ : dict
        Nested validation MAE per candidate "w/form" (auto, when chosen).
    """

    _input_kind = "array3d"  # a gallery (subjects, samples, joints)

    def __init__(self, method: str = "auto", n_synergies: int = 2, tucker_rank: int = 8,
                 auto_weight: float | None = None, auto_gallery: str = "recentred", step: int = ADAPT_STEP
                 ) -> None:
        self.method = method
        self.n_synergies = n_synergies
        self.tucker_rank = tucker_rank
        self.auto_weight = auto_weight
        self.auto_gallery = auto_gallery
        self.step = step

    def fit(self, gallery: np.ndarray, y: None = None) -> NewUserSynergies:
        """``gallery`` (n_subjects, n_samples, n_joints): the training subjects' aligned recordings; ``y`` is
        ignored (scikit-learn's signature)."""
        G = _gallery(gallery)
        if self.method not in METHODS:
            raise InputError(f"unknown method {self.method!r}; expected one of {', '.join(METHODS)}")
        S, N, J = G.shape
        k = int(self.n_synergies)
        if not 1 <= k <= J:
            raise InputError(f"n_synergies must be in 1..{J} (the number of joints), got {k}")
        self.n_subjects_, self.n_samples_, self.n_joints_ = S, N, J
        self.gallery_ = G
        pooled = G.reshape(-1, J)
        self.mean_ = pooled.mean(axis=0)
        if self.method == "pca":
            self.components_ = _top(np.cov(pooled.T, bias=True), k)
        elif self.method == "rpca":
            L, _, self.rpca_iter_ = principal_component_pursuit(pooled)
            self.mean_ = L.mean(axis=0)
            self.components_ = _top(np.cov(L.T, bias=True), k)
        elif self.method == "tucker":
            j2 = int(self.tucker_rank)
            if not k <= j2 <= N:
                raise InputError(f"tucker_rank must be in {k}..{N} (at least n_synergies), got {j2}")
            td = hooi(np.transpose(G, (2, 1, 0)), (J, j2, S))                  # joints x samples x subjects
            self.core_ = mode_product(td.core, td.factors[0], 0)                # Ĝ (J, J2, S), Eq. 3
            self.sample_factors_, self.subject_factors_ = td.factors[1], td.factors[2]
            self.tucker_error_ = td.error
        elif self.method == "auto":
            # thinned copies: neighbouring samples of a recording repeat each other, and the IRLS cost grows with rows
            thin = max(1, S * N // MAX_GALLERY_ROWS)
            self.within_ = np.concatenate([g - g.mean(axis=0) for g in G])[::thin]  # within-subject deviations
            self.raw_ = pooled[::thin]
            if self.auto_weight is not None:
                if self.auto_gallery not in AUTO_FORMS:
                    raise InputError(f"auto_gallery must be one of {', '.join(AUTO_FORMS)}, "
                                     f"got {self.auto_gallery!r}")
                self.auto_weight_, self.auto_gallery_ = float(self.auto_weight), self.auto_gallery
            elif S < 2:
                self.auto_weight_, self.auto_gallery_ = 0.0, "recentred"
            else:
                self.validation_ = self._nested_validation(G)
                best = min(self.validation_, key=self.validation_.get)
                w, form = best.split("/")
                self.auto_weight_, self.auto_gallery_ = float(w), form
        return self

    def _nested_validation(self, G: np.ndarray) -> dict[str, float]:
        scores = {}
        for w, form in AUTO_CANDIDATES:
            inner = NewUserSynergies("auto", self.n_synergies, auto_weight=w, auto_gallery=form, step=self.step)
            scores[f"{w:g}/{form}"] = float(np.mean(list(evaluate_left_out(G, inner).values())))
        return scores

    def adapt(self, samples: np.ndarray, sample_index: np.ndarray | None = None) -> UserSynergies:
        """Synergies for a new user from their adaptation samples.

        Parameters
        ----------
        samples : ndarray (n, n_joints)
            The user's postures.
        sample_index : ndarray (n,) of int, optional
            Which gallery sample each one repeats (same task and phase); needed by ``tucker``.
        """
        check_is_fitted(self, "mean_")
        F = np.asarray(samples, dtype=float)
        J, k = self.n_joints_, int(self.n_synergies)
        if F.ndim != 2 or F.shape[1] != J:
            raise InputError(f"the new user's samples must be (n, {J}) like the gallery, got {F.shape}")
        if not np.all(np.isfinite(F)):
            raise InputError("the new user's samples hold NaN or infinite values")
        if self.method in ("pca", "rpca"):
            return UserSynergies(self.mean_.copy(), self.components_.copy())
        if self.method == "tucker":
            if sample_index is None:
                raise InputError("the tucker method needs the gallery sample index of each adaptation sample")
            idx = np.asarray(sample_index, dtype=int)
            if idx.shape != (F.shape[0],) or idx.min(initial=0) < 0 or idx.max(initial=0) >= self.n_samples_:
                raise InputError(f"sample_index must be {F.shape[0]} indices in 0..{self.n_samples_ - 1}")
            D = np.einsum("ijs,nj->ins", self.core_, self.sample_factors_[idx]).reshape(-1, self.n_subjects_)
            p = l1_fit(D, F.T.ravel())                                           # Eq. 4
            return self.synergies_for_factor(p)
        if F.shape[0] < k + 1:
            raise InputError(f"{F.shape[0]} adaptation samples cannot give {k} synergies of the user's own; "
                             f"give at least {k + 1}")
        if self.method == "user-pca":
            m = F.mean(axis=0)
            return UserSynergies(m, _top(np.cov(F.T, bias=True), k))
        w = self.auto_weight_
        rows = F
        weights = np.ones(F.shape[0])
        if w > 0:
            gal = F.mean(axis=0) + self.within_ if self.auto_gallery_ == "recentred" else self.raw_
            rows = np.concatenate([F, gal])
            weights = np.concatenate([weights, np.full(gal.shape[0], w * F.shape[0] / gal.shape[0])])
        return l1_subspace(rows, k, weights)

    def synergies_for_factor(self, p: np.ndarray) -> UserSynergies:
        """Eq. 5 (tucker): the first ``k`` columns of ``Ĝ ×3 pᵀ`` for a subject factor ``p`` (n_subjects,)."""
        check_is_fitted(self, "core_")
        B = np.einsum("ijs,s->ij", self.core_, np.asarray(p, dtype=float))
        return UserSynergies(np.zeros(self.n_joints_), B[:, : int(self.n_synergies)])

    def gallery_subject(self, s: int, sample_index: np.ndarray) -> UserSynergies:
        """Synergies of gallery subject ``s`` (Fig. 6): its own Tucker factor, else adapted as a new user."""
        check_is_fitted(self, "mean_")
        if self.method == "tucker":
            return self.synergies_for_factor(self.subject_factors_[s])
        return self.adapt(self.gallery_[s][sample_index], sample_index)


def _gallery(X: np.ndarray) -> np.ndarray:
    G = np.asarray(X, dtype=float)
    if G.ndim != 3:
        raise InputError(f"the gallery must be (subjects, samples, joints), got shape {G.shape}")
    if G.shape[0] < 1 or G.shape[1] < 2:
        raise InputError(f"the gallery needs at least one subject with two samples, got shape {G.shape}")
    bad = ~np.isfinite(G)
    if bad.any():
        s, n, j = np.argwhere(bad)[0]
        raise InputError(f"the gallery holds {int(bad.sum())} NaN or infinite values (first: subject index {s}, "
                         f"sample {n}, joint {j})")
    return G


def evaluate_left_out(X: np.ndarray, model: NewUserSynergies, test: np.ndarray | None = None
                      ) -> dict[int, float]:
    """Protocol MAE per new user (in the data's unit).

    Without ``test``: leave one subject of ``X`` (subjects, samples, joints) out at a time, fit on the rest, adapt to
    it. With ``test`` (subjects, samples, joints): fit once on all of ``X``, adapt to each test subject. Keys are
    positions in ``X`` (left-out) or in ``test``. The adaptation step is ``model.step``.
    """
    X = _gallery(X)
    [(ad, sc)] = every_nth_splits(X.shape[1], model.step)
    out = {}
    if test is None:
        if X.shape[0] < 2:
            raise InputError("leave-one-subject-out needs at least two subjects")
        for u in range(X.shape[0]):
            m = clone(model).fit(np.delete(X, u, axis=0))
            out[u] = m.adapt(X[u][ad], ad).mean_absolute_error(X[u][sc])
        return out
    T = _gallery(test)
    if T.shape[1:] != X.shape[1:]:
        raise InputError(f"test subjects have (samples, joints) {T.shape[1:]}, the training subjects "
                         f"{X.shape[1:]}; they must match sample for sample")
    m = clone(model).fit(X)
    return {u: m.adapt(T[u][ad], ad).mean_absolute_error(T[u][sc]) for u in range(T.shape[0])}


def evaluate_in_gallery(X: np.ndarray, model: NewUserSynergies) -> dict[int, float]:
    """Protocol MAE of each training subject with the gallery holding all subjects (paper Fig. 6)."""
    X = _gallery(X)
    [(ad, sc)] = every_nth_splits(X.shape[1], model.step)
    m = clone(model).fit(X)
    return {s: m.gallery_subject(s, ad).mean_absolute_error(X[s][sc]) for s in range(X.shape[0])}


def load_subject_recordings(path: str | os.PathLike[str], subjects: Sequence[int] | None = None
                            ) -> tuple[np.ndarray, list[int], tuple[str, ...]]:
    """Read an NPZ in the ``reach_to_grasp.npz`` layout.

    ``X_by_subject`` (samples, joints, subjects), radians; optional ``subjects`` (subject numbers) and ``dof``
    (joint names).

    Parameters
    ----------
    path : path-like
    subjects : sequence of int, optional
        Keep these subject numbers, in this order.

    Returns
    -------
    X : ndarray (n_subjects, n_samples, n_joints)
    labels : list of int
    dof : tuple of str

    Raises
    ------
    InputError
        Missing file or array, wrong shape, a subject number that is not in the file, a subject with NaNs.
    """
    p = Path(path)
    if not p.is_file():
        raise InputError(f"{p}: file not found")
    npz = read_npz(p)
    if "X_by_subject" not in npz:
        raise InputError(f"{p}: no array 'X_by_subject' (samples, joints, subjects); it holds "
                         f"{', '.join(npz) or 'nothing'}")
    raw = npz["X_by_subject"]
    labels_arr = npz.get("subjects")
    dof = tuple(str(d) for d in npz["dof"]) if "dof" in npz else ()
    if raw.ndim != 3 or raw.dtype.kind not in "fiu":
        raise InputError(f"{p}: X_by_subject must be a numeric (samples, joints, subjects) array, got shape "
                         f"{raw.shape} dtype {raw.dtype}")
    n_subj = raw.shape[2]
    if labels_arr is None:
        warnings.warn(f"{p}: no 'subjects' array; numbering the subjects 1..{n_subj}", stacklevel=2)
        labels = list(range(1, n_subj + 1))
    else:
        labels = [int(v) for v in np.asarray(labels_arr).ravel()]
        if len(labels) != n_subj:
            raise InputError(f"{p}: 'subjects' lists {len(labels)} subjects, X_by_subject holds {n_subj}")
    if dof and len(dof) != raw.shape[1]:
        raise InputError(f"{p}: 'dof' names {len(dof)} joints, X_by_subject has {raw.shape[1]}")
    X = np.transpose(raw, (2, 0, 1)).astype(float)
    if subjects is not None:
        missing = [s for s in subjects if s not in labels]
        if missing:
            raise InputError(f"{p}: subject(s) {', '.join(map(str, missing))} not in the file; it holds subjects "
                             f"{', '.join(map(str, labels))}")
        pick = [labels.index(s) for s in subjects]
        X, labels = X[pick], [labels[i] for i in pick]
    for i, s in enumerate(labels):
        if not np.all(np.isfinite(X[i])):
            raise InputError(f"{p}: subject {s} has {int((~np.isfinite(X[i])).sum())} NaN or infinite angles")
    return X, labels, dof or tuple(f"j{i}" for i in range(X.shape[2]))
