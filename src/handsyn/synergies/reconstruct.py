r"""Sparse reconstruction of gestures from a bank of time-shifted synergies (Olikkal et al. 2024 §3.3).

:class:`SparseSynergyReconstructor` learns time-varying synergies from training profiles (Eq. 2, Eq. 3), builds
the bank of their time shifts, and codes any profile g as the sparse c of Eq. (4), solved exactly by
:mod:`handsyn.synergies.sparse`. The reconstruction is ``c @ bank``; its error is Eq. (5),

.. math:: err = \frac{\sum (M - X)^2}{\sum M^2}, \qquad accuracy = 1 - err.
"""
from __future__ import annotations

import copy
import functools

from collections.abc import Mapping, Sequence

import numpy as np
from sklearn.base import BaseEstimator, TransformerMixin
from sklearn.utils.validation import check_is_fitted

from handsyn.errors import InputError, excerpt
from handsyn.estimators import ShapedInputMixin
from handsyn.hand.angles import PAPER_JOINTS
from handsyn.synergies._checks import as_profile, as_profiles
from handsyn.synergies.bank import build_bank, paper_shifts
from handsyn.synergies.extraction import TimeVaryingSynergies
from handsyn.synergies.gesture_table import synthetic_gesture_profiles
from handsyn.synergies.profiles import DEFAULT_N_SAMPLES, N_JOINTS
from handsyn.synergies.sparse import GramProblem, SparseCode, solve_l1_gram

__all__ = ["reconstruction_error", "reconstruction_accuracy", "SparseSynergyReconstructor",
           "default_reconstructor"]


def reconstruction_error(original: np.ndarray, reconstructed: np.ndarray) -> float:
    """Eq. (5): ``Σ(M − X)² / Σ M²`` over all joints and samples.

    Raises
    ------
    InputError
        Shapes differ, or the original is all zero (the error is undefined).
    """
    M = np.asarray(original, dtype=float)
    X = np.asarray(reconstructed, dtype=float)
    if M.shape != X.shape:
        raise InputError(f"reconstruction_error: shapes differ, {M.shape} vs {X.shape}")
    denom = float(np.sum(M ** 2))
    if denom <= 0:
        raise InputError("reconstruction_error: the original profile is all zero, Eq. (5) is undefined")
    return float(np.sum((M - X) ** 2) / denom)


def reconstruction_accuracy(original: np.ndarray, reconstructed: np.ndarray) -> float:
    """1 − :func:`reconstruction_error`."""
    return 1.0 - reconstruction_error(original, reconstructed)


class SparseSynergyReconstructor(ShapedInputMixin, TransformerMixin, BaseEstimator):
    """Time-varying synergies + time-shift bank + exact l1 sparse coding (Eq. 4).

    Parameters
    ----------
    n_synergies : int, optional
        Synergies to keep; default from ``variance_threshold`` (Eq. 3).
    variance_threshold : float
        In (0, 1]; default 0.98 (the paper's).
    shifts : sequence of int, optional
        Time shifts in samples; default :func:`~handsyn.synergies.bank.paper_shifts` of T (five).
    l1_penalty : float
        The l1 penalty of Eq. (4) (the paper's l): larger is sparser.
    l1_penalty_scale : {"relative", "absolute"}
        "relative" (default): the l used for a gesture is ``l × l_max(g)``, where l_max = 2 max|B g| is the
        smallest l that gives c = 0, so the trade-off does not depend on the gesture's amplitude or units.
        "absolute": ``l`` as given.
    tol : float
        KKT tolerance of the solver, relative to l.
    n_joints : int
        Joints per profile (11 for the paper's set).
    joint_groups : mapping of str to sequence of int or str, optional
        Learn sub-synergies per joint group (e.g. :data:`~handsyn.synergies.THUMB_FINGER_GROUPS`); names refer to
        :data:`~handsyn.hand.angles.PAPER_JOINTS` when ``n_joints`` is 11. ``n_synergies`` / the threshold then
        apply per group, and joints in no group are not reconstructed.

    Attributes
    ----------
    synergies_ : ndarray, shape (n_synergies_, n_joints, T)
    explained_variance_ratio_ : ndarray, shape (n_synergies_,)
    all_explained_variance_ratio_ : ndarray, shape (r,)
        Every component's ratio (for Eq. 3 curves).
    n_synergies_ : int
    component_group_ : ndarray of str, shape (n_synergies_,)
        Joint group of each synergy (``"all"`` without ``joint_groups``).
    shifts_ : ndarray of int, shape (n_shifts,)
    bank_ : ndarray, shape (n_synergies_ · n_shifts, n_joints, T)
    bank_index_ : ndarray of int, shape (n_bank, 2)
        (synergy, shift) of each bank row.
    n_samples_ : int
        T.
    last_code_ : SparseCode or None
        Solver details of the most recent :meth:`encode`.
    """

    _input_kind = "array3d"  # profiles (n_gestures, n_joints, T)

    def __init__(self, n_synergies: int | None = None, variance_threshold: float = 0.98,
                 shifts: Sequence[int] | None = None, l1_penalty: float = 0.01,
                 l1_penalty_scale: str = "relative", tol: float = 1e-10, n_joints: int = N_JOINTS,
                 joint_groups: Mapping[str, Sequence[int | str]] | None = None) -> None:
        self.n_synergies = n_synergies
        self.variance_threshold = variance_threshold
        self.shifts = shifts
        self.l1_penalty = l1_penalty
        self.l1_penalty_scale = l1_penalty_scale
        self.tol = tol
        self.n_joints = n_joints
        self.joint_groups = joint_groups

    def _check_solver_params(self) -> None:
        if self.l1_penalty_scale not in ("relative", "absolute"):
            raise InputError(f"l1_penalty_scale: must be 'relative' or 'absolute', got {excerpt(self.l1_penalty_scale)}")
        if isinstance(self.l1_penalty, bool) or not isinstance(self.l1_penalty, (int, float, np.floating)) \
                or not np.isfinite(self.l1_penalty) or self.l1_penalty <= 0:
            raise InputError(f"l1_penalty: must be a positive number, got {self.l1_penalty!r}")
        if isinstance(self.tol, bool) or not isinstance(self.tol, (int, float, np.floating)) \
                or not np.isfinite(self.tol) or self.tol <= 0:
            raise InputError(f"tol: must be a positive number, got {self.tol!r}")

    def fit(self, profiles: np.ndarray, y: None = None) -> SparseSynergyReconstructor:
        """Learn synergies and the bank from training profiles (n_gestures, n_joints, T)."""
        self._check_solver_params()
        P = as_profiles(profiles, self.n_joints, "profiles")
        names = PAPER_JOINTS if P.shape[1] == len(PAPER_JOINTS) else None
        tv = TimeVaryingSynergies(n_synergies=self.n_synergies, variance_threshold=self.variance_threshold,
                                  center=False, joint_groups=self.joint_groups, joint_names=names).fit(P)
        shifts = paper_shifts(P.shape[2]) if self.shifts is None else tuple(self.shifts)
        # with groups, each group's ratios are relative to that group; the full curve is the ungrouped one's
        all_ratio = tv.all_explained_variance_ratio_.get("all", tv.explained_variance_ratio_)
        self._set_state(tv.synergies_, tv.explained_variance_ratio_, all_ratio, shifts, tv.component_group_)
        return self

    def _set_state(self, synergies: np.ndarray, ratio: np.ndarray, all_ratio: np.ndarray,
                   shifts: Sequence[int], component_group: Sequence[str] | None = None) -> None:
        self._check_solver_params()  # also guards models rebuilt from a file
        self.synergies_ = np.asarray(synergies, dtype=float)
        k = self.synergies_.shape[0]
        self.component_group_ = np.array(["all"] * k if component_group is None else
                                         [str(g) for g in component_group])
        self.explained_variance_ratio_ = np.asarray(ratio, dtype=float)
        self.all_explained_variance_ratio_ = np.asarray(all_ratio, dtype=float)
        self.n_synergies_ = int(self.synergies_.shape[0])
        self.n_samples_ = int(self.synergies_.shape[2])
        self.n_features_in_ = int(self.synergies_.shape[1])
        self.bank_, self.bank_index_ = build_bank(self.synergies_, shifts)
        self.shifts_ = np.array([int(s) for s in shifts], dtype=int)
        flat = self.bank_.reshape(self.bank_.shape[0], -1)
        self._problem = GramProblem(flat)
        self.last_code_: SparseCode | None = None

    def _l_for(self, b: np.ndarray) -> float:
        if self.l1_penalty_scale == "absolute":
            return float(self.l1_penalty)
        lmax = 2.0 * float(np.max(np.abs(b)))
        if lmax <= 0:
            raise InputError("profile: is orthogonal to every synergy in the bank (or all zero); nothing to encode")
        return float(self.l1_penalty) * lmax

    def _check(self, profile: np.ndarray, name: str = "profile") -> np.ndarray:
        check_is_fitted(self, "bank_")
        return as_profile(profile, self.n_features_in_, name, self.n_samples_)

    def encode(self, profile: np.ndarray, warm_start: np.ndarray | None = None) -> np.ndarray:
        """Sparse code of one profile.

        Parameters
        ----------
        profile : ndarray, shape (n_joints, T)
            Degrees per sample.
        warm_start : ndarray, shape (n_bank,), optional
            A previous code (streams: the last frame's) to start the solver from.

        Returns
        -------
        ndarray, shape (n_bank,)
            Coefficients c of Eq. (4), in bank order (see ``bank_index_``).
        """
        g = self._check(profile).ravel()
        b = self._problem.bank @ g
        code = solve_l1_gram(self._problem.gram, b, float(g @ g), self._l_for(b), warm_start, self.tol)
        self.last_code_ = code
        return code.coef.copy()

    def transform(self, profiles: np.ndarray) -> np.ndarray:
        """Codes of several profiles: (n, n_joints, T) → (n, n_bank)."""
        check_is_fitted(self, "bank_")
        P = as_profiles(profiles, self.n_features_in_, "profiles", self.n_samples_)
        return np.stack([self.encode(p) for p in P])

    def decode(self, code: np.ndarray) -> np.ndarray:
        """Profile from a code: ``code @ bank`` → (n_joints, T)."""
        check_is_fitted(self, "bank_")
        c = np.asarray(code, dtype=float)
        if c.shape != (self.bank_.shape[0],):
            raise InputError(f"code: expected shape ({self.bank_.shape[0]},), got {c.shape}")
        return np.tensordot(c, self.bank_, axes=1)

    def reconstruct(self, profile: np.ndarray, warm_start: np.ndarray | None = None) -> np.ndarray:
        """Sparse reconstruction of a profile (n_joints, T) → (n_joints, T)."""
        return self.decode(self.encode(profile, warm_start))

    def accuracy(self, profile: np.ndarray) -> float:
        """1 − Eq. (5) error of the sparse reconstruction of ``profile``."""
        P = self._check(profile)
        return reconstruction_accuracy(P, self.reconstruct(P))

    def score(self, profiles: np.ndarray, y: None = None) -> float:
        """Mean :meth:`accuracy` over profiles (n, n_joints, T)."""
        check_is_fitted(self, "bank_")
        P = as_profiles(profiles, self.n_features_in_, "profiles", self.n_samples_)
        return float(np.mean([self.accuracy(p) for p in P]))


def default_reconstructor(exclude: str | None = None, n_samples: int = DEFAULT_N_SAMPLES,
                          **params: object) -> SparseSynergyReconstructor:
    """A reconstructor fitted on the paper's 28 synthetic gestures.

    Parameters
    ----------
    exclude : str, optional
        Leave this gesture out of training (the paper's online model: the posed gesture is never seen).
    n_samples : int
        T of the profiles.
    **params
        Hyper-parameters of :class:`SparseSynergyReconstructor`.
    """
    if params:
        _, profiles = synthetic_gesture_profiles(n_samples, exclude=exclude)
        return SparseSynergyReconstructor(**params).fit(profiles)  # type: ignore[arg-type]
    # a copy of the one fit per (exclude, n_samples): the live loop builds its pipeline twice (NumPy first, the
    # compiled one in a background thread), and the second must not run BLAS beside the first's thread-pool changes
    return copy.deepcopy(_fitted_default(exclude, n_samples))


@functools.lru_cache(maxsize=64)
def _fitted_default(exclude: str | None, n_samples: int) -> SparseSynergyReconstructor:
    _, profiles = synthetic_gesture_profiles(n_samples, exclude=exclude)
    return SparseSynergyReconstructor().fit(profiles)  # type: ignore[arg-type]
