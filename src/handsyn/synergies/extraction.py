r"""Synergy extraction by PCA: postural (spatial) synergies and time-varying synergies.

* :class:`PosturalSynergies` — PCA of joint-angle postures (n_samples, n_joints): Santello et al. (1998),
  West & Hogan, Wu & Asada §III Eqs. (1)–(3). Mean-centred by default.
* :class:`TimeVaryingSynergies` — PCA of the *cascaded* velocity matrix of Olikkal et al. (2024) §3.2: each row is
  one gesture's profile with its 11 joints laid one after the other (11 T columns), and each principal direction,
  folded back to (11, T), is a synergy :math:`S_i(t)` of Eq. (2), :math:`M(t) = \sum_i A_i S_i(t - t_i)`.

The number kept follows Eq. (3): the smallest m with :math:`\sum_{i\le m}\lambda_i / \sum_i \lambda_i \ge`
``variance_threshold`` (default 0.98), unless ``n_synergies`` fixes it. ``joint_groups`` fits each group of joints
on its own ("sub-synergies", e.g. thumb vs fingers, Wu & Asada Table I): every component then lives on its
group's joints only (zeros elsewhere) and its variance ratio is relative to its group's variance.
"""
from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from sklearn.base import BaseEstimator, TransformerMixin
from sklearn.utils.validation import check_is_fitted

from handsyn.errors import InputError
from handsyn.estimators import ShapedInputMixin
from handsyn.synergies._checks import as_profiles

__all__ = ["n_for_variance", "principal_directions", "PosturalSynergies", "TimeVaryingSynergies",
           "THUMB_FINGER_GROUPS"]

THUMB_FINGER_GROUPS: dict[str, tuple[str, ...]] = {
    "thumb": ("thumb_mcp", "thumb_ip"),
    "fingers": ("index_mcp", "index_pip", "middle_mcp", "middle_pip", "ring_mcp", "ring_pip",
                "pinky_mcp", "pinky_pip"),
}
"""Thumb vs finger sub-synergies over :data:`~handsyn.hand.angles.PAPER_JOINTS` (the wrist stays out)."""


def n_for_variance(explained_variance_ratio: np.ndarray, threshold: float) -> int:
    """Eq. (3): the smallest m whose cumulative variance ratio reaches ``threshold``.

    Parameters
    ----------
    explained_variance_ratio : ndarray, shape (n_components,)
        Ratios in decreasing order, summing to 1 (or less).
    threshold : float
        In (0, 1].
    """
    _check_threshold(threshold)
    cum = np.cumsum(np.asarray(explained_variance_ratio, dtype=float))
    # a tiny tolerance so a threshold of exactly 1.0 is met despite rounding
    return int(min(np.searchsorted(cum, threshold - 1e-12) + 1, cum.size))


def principal_directions(X: np.ndarray, center: bool = True) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """SVD-based PCA with a deterministic sign.

    Parameters
    ----------
    X : ndarray, shape (n_samples, n_features)
    center : bool
        Subtract the column means first (PCA); False gives the uncentred SVD of X.

    Returns
    -------
    components : ndarray, shape (r, n_features)
        Orthonormal directions, r = min(n_samples, n_features); each one's largest-magnitude entry is positive.
    variance : ndarray, shape (r,)
        Singular values squared / (n_samples - 1) when centred, / n_samples when not.
    mean : ndarray, shape (n_features,)
        The subtracted mean (zeros when ``center`` is False).
    """
    X = np.asarray(X, dtype=float)
    mean = X.mean(axis=0) if center else np.zeros(X.shape[1])
    _, s, vt = np.linalg.svd(X - mean, full_matrices=False)
    signs = np.sign(vt[np.arange(vt.shape[0]), np.argmax(np.abs(vt), axis=1)])
    signs[signs == 0] = 1.0
    dof = max(X.shape[0] - 1, 1) if center else X.shape[0]
    return vt * signs[:, None], s ** 2 / dof, mean


def _check_threshold(threshold: float) -> None:
    if isinstance(threshold, bool) or not isinstance(threshold, (int, float, np.floating)) \
            or not np.isfinite(threshold) or not 0.0 < float(threshold) <= 1.0:
        raise InputError(f"variance_threshold: must be in (0, 1], got {threshold!r}")


def _resolve_groups(joint_groups: Mapping[str, Sequence[int | str]] | None, n_joints: int,
                    joint_names: Sequence[str] | None) -> dict[str, np.ndarray]:
    if joint_groups is None:
        return {"all": np.arange(n_joints)}
    if not joint_groups:
        raise InputError("joint_groups: is empty; pass None to fit all joints together")
    names = list(joint_names) if joint_names is not None else None
    out: dict[str, np.ndarray] = {}
    seen: set[int] = set()
    for group, members in joint_groups.items():
        idx = []
        for m in members:
            if isinstance(m, str):
                if names is None or m not in names:
                    raise InputError(f"joint_groups[{group!r}]: unknown joint {m!r}"
                                     + (f" (known: {', '.join(names)})" if names else " (no joint_names given)"))
                idx.append(names.index(m))
            elif isinstance(m, (int, np.integer)) and 0 <= int(m) < n_joints:
                idx.append(int(m))
            else:
                raise InputError(f"joint_groups[{group!r}]: joint index {m!r} is outside 0..{n_joints - 1}")
        if not idx:
            raise InputError(f"joint_groups[{group!r}]: has no joints")
        overlap = seen.intersection(idx)
        if overlap:
            raise InputError(f"joint_groups[{group!r}]: joints {sorted(overlap)} are already in another group")
        seen.update(idx)
        out[str(group)] = np.array(sorted(idx))
    return out


class _GroupedPCA(ShapedInputMixin, BaseEstimator):
    """PCA over (n, n_joints, width) data, per joint group, with Eq. (3) selection."""

    _input_name = "X (postures, shape (n_samples, n_joints))"

    def __init__(self, n_synergies: int | None, variance_threshold: float, center: bool,
                 joint_groups: Mapping[str, Sequence[int | str]] | None, joint_names: Sequence[str] | None) -> None:
        # the one place the parameters are stored; each subclass's signature gives its own defaults
        self.n_synergies = n_synergies
        self.variance_threshold = variance_threshold
        self.center = center
        self.joint_groups = joint_groups
        self.joint_names = joint_names

    def _fit_blocks(self, data: np.ndarray, what: str) -> None:
        # data: (n, n_joints, width) where width is 1 (postures) or T (profiles); ``what`` names it in messages
        if self.joint_names is not None and len(self.joint_names) != data.shape[1]:
            raise InputError(f"{what}: has {data.shape[1]} joints but joint_names has {len(self.joint_names)}")
        if self.n_synergies is None:
            _check_threshold(self.variance_threshold)
        elif isinstance(self.n_synergies, bool) or not isinstance(self.n_synergies, (int, np.integer)) \
                or self.n_synergies < 1:
            raise InputError(f"n_synergies: must be a positive integer or None, got {self.n_synergies!r}")
        n, n_joints, width = data.shape
        groups = _resolve_groups(self.joint_groups, n_joints, self.joint_names)
        comps, var, ratio, group_of, mean = [], [], [], [], np.zeros((n_joints, width))
        full_ratio = {}
        for gname, idx in groups.items():
            block = data[:, idx, :].reshape(n, -1)
            c, v, m = principal_directions(block, center=self.center)
            total = v.sum()
            if total <= 0:
                raise InputError(f"{type(self).__name__}: the training data of group {gname!r} has no variance "
                                 "(all samples identical or zero)")
            r = v / total
            k = n_for_variance(r, self.variance_threshold) if self.n_synergies is None else int(self.n_synergies)
            if k > c.shape[0]:
                raise InputError(f"n_synergies={k} exceeds the {c.shape[0]} components the data of group "
                                 f"{gname!r} allows ({n} samples x {block.shape[1]} features)")
            full = np.zeros((k, n_joints, width))
            full[:, idx, :] = c[:k].reshape(k, idx.size, width)
            comps.append(full)
            var.append(v[:k])
            ratio.append(r[:k])
            group_of += [gname] * k
            mean[idx, :] = m.reshape(idx.size, width)
            full_ratio[gname] = r
        self.components_full_ = np.concatenate(comps)
        self.explained_variance_ = np.concatenate(var)
        self.explained_variance_ratio_ = np.concatenate(ratio)
        self.component_group_ = np.array(group_of)
        self.groups_ = {g: idx.tolist() for g, idx in groups.items()}
        self.all_explained_variance_ratio_ = full_ratio
        self.mean_full_ = mean
        self.n_synergies_ = int(self.components_full_.shape[0])
        self.n_features_in_ = n_joints


class PosturalSynergies(TransformerMixin, _GroupedPCA):
    """Postural (spatial) synergies: principal directions of joint-angle postures.

    Parameters
    ----------
    n_synergies : int, optional
        Keep this many per group; default: as many as ``variance_threshold`` needs (Eq. 3).
    variance_threshold : float
        In (0, 1]; default 0.98.
    center : bool
        Subtract the mean posture first (default True, as Santello and West & Hogan do).
    joint_groups : mapping of str to sequence of int or str, optional
        Fit each group of joints separately (sub-synergies). Names need ``joint_names``.
    joint_names : sequence of str, optional
        Names of the columns, for ``joint_groups`` and reports.

    Attributes
    ----------
    components_ : ndarray, shape (n_synergies_, n_joints)
        Unit synergy directions (rows), zero outside their group.
    explained_variance_ : ndarray, shape (n_synergies_,)
        Variance along each (units², e.g. rad² or deg²).
    explained_variance_ratio_ : ndarray, shape (n_synergies_,)
        Fraction of its group's variance (VAF).
    all_explained_variance_ratio_ : dict of str to ndarray
        Every component's ratio per group (also those not kept).
    mean_ : ndarray, shape (n_joints,)
    n_synergies_ : int
    component_group_ : ndarray of str, shape (n_synergies_,)
    """

    def __init__(self, n_synergies: int | None = None, variance_threshold: float = 0.98, center: bool = True,
                 joint_groups: Mapping[str, Sequence[int | str]] | None = None,
                 joint_names: Sequence[str] | None = None) -> None:
        super().__init__(n_synergies, variance_threshold, center, joint_groups, joint_names)

    def fit(self, X: np.ndarray, y: None = None) -> PosturalSynergies:
        """Fit on postures ``X`` of shape (n_samples, n_joints) (>= 2 samples, finite)."""
        X = self._validate(X, reset=True)
        self._fit_blocks(X[:, :, None], "X")
        self.components_ = self.components_full_[:, :, 0]
        self.mean_ = self.mean_full_[:, 0]
        return self

    def transform(self, X: np.ndarray) -> np.ndarray:
        """Synergy activations (scores) of postures: (n, n_joints) → (n, n_synergies_)."""
        check_is_fitted(self, "components_")
        X = self._check_X(X)
        return (X - self.mean_) @ self.components_.T

    def inverse_transform(self, scores: np.ndarray) -> np.ndarray:
        """Postures from activations: (n, n_synergies_) → (n, n_joints)."""
        check_is_fitted(self, "components_")
        S = np.asarray(scores, dtype=float)
        if S.ndim != 2 or S.shape[1] != self.n_synergies_:
            raise InputError(f"scores: expected shape (n, {self.n_synergies_}), got {S.shape}")
        return S @ self.components_ + self.mean_

    def _check_X(self, X: np.ndarray) -> np.ndarray:
        return self._validate(X, reset=False)

    def _validate(self, X: np.ndarray, reset: bool) -> np.ndarray:
        return self._validate_shaped(X, reset=reset, dtype=float, ensure_min_samples=2 if reset else 1)


class TimeVaryingSynergies(TransformerMixin, _GroupedPCA):
    """Time-varying synergies: PCA of the cascaded angular-velocity matrix (Olikkal et al. §3.2).

    Parameters
    ----------
    n_synergies : int, optional
        Keep this many (per group); default from ``variance_threshold`` (Eq. 3).
    variance_threshold : float
        In (0, 1]; default 0.98.
    center : bool
        Subtract the mean profile before the SVD. Default False: the synergies then span the profiles
        themselves, which is what the bank of Eq. (4) reconstructs (no mean term in Eq. 2).
    joint_groups, joint_names
        As in :class:`PosturalSynergies`.

    Attributes
    ----------
    synergies_ : ndarray, shape (n_synergies_, n_joints, T)
        Unit-norm synergies (deg/sample per unit activation), zero outside their group.
    explained_variance_ratio_ : ndarray, shape (n_synergies_,)
    mean_ : ndarray, shape (n_joints, T)
    n_synergies_ : int
    n_samples_ : int
        T.
    """

    _input_kind = "array3d"  # profiles (n_gestures, n_joints, T)

    def __init__(self, n_synergies: int | None = None, variance_threshold: float = 0.98, center: bool = False,
                 joint_groups: Mapping[str, Sequence[int | str]] | None = None,
                 joint_names: Sequence[str] | None = None) -> None:
        super().__init__(n_synergies, variance_threshold, center, joint_groups, joint_names)

    def fit(self, profiles: np.ndarray, y: None = None) -> TimeVaryingSynergies:
        """Fit on ``profiles`` of shape (n_gestures, n_joints, T) (>= 1 gesture; >= 2 when centred)."""
        P = as_profiles(profiles, None, "profiles")
        if self.center and P.shape[0] < 2:
            raise InputError("profiles: need at least 2 gestures for a centred PCA")
        self._fit_blocks(P, "profiles")
        self.synergies_ = self.components_full_
        self.mean_ = self.mean_full_
        self.n_samples_ = int(P.shape[2])
        return self

    def transform(self, profiles: np.ndarray) -> np.ndarray:
        """Projection of profiles (n, n_joints, T) onto the synergies (no time shifts): (n, n_synergies_)."""
        check_is_fitted(self, "synergies_")
        P = as_profiles(profiles, self.n_features_in_, "profiles", self.n_samples_)
        return (P - self.mean_).reshape(P.shape[0], -1) @ self.synergies_.reshape(self.n_synergies_, -1).T
