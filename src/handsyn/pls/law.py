r"""PLS control laws (Wu & Asada, paper 001 §IV): robot joints from human joints, ``y = x A + b``.

Partial least squares finds pairs of unit directions (v in the human joint space, w in the robot joint space)
whose latent variables covary most (Eq. 5), deflates, and repeats; the regression on the first ``k`` latent
variables is an affine law ``y = x A + b`` (Eq. 6, with the means folded into ``b``). The law is fitted with
scikit-learn's :class:`~sklearn.cross_decomposition.PLSRegression` (NIPALS, no scaling: the paper mean-centres
only) and stored as ``A`` (n_inputs, n_outputs) and ``b`` (n_outputs,), so a prediction is one matrix product.

Sub-synergy groups ("thumb -> robot thumb, fingers -> robot finger", Table II) fit one law per group and assemble
them block-wise: an output joint belongs to exactly one group and is predicted from that group's inputs only.

The law file is a :mod:`handsyn.persist` container of kind ``"pls-control-law"``, version 1 (see
:meth:`PLSControlLaw.save`).
"""
from __future__ import annotations

import fnmatch
import os
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from sklearn.base import BaseEstimator, RegressorMixin
from sklearn.cross_decomposition import PLSRegression
from sklearn.utils.validation import check_array, check_is_fitted, validate_data

from handsyn.errors import InputError, ModelFileError, excerpt, finite_float
from handsyn.estimators import ShapedInputMixin
from handsyn.persist.declared import (Array, Param, Schema, Value, flag, json_object, list_of, load_declared, names,
                                     optional, save_declared, text)

__all__ = ["LAW_KIND", "LAW_KIND_VERSION", "LAW_SCHEMA", "PLSControlLaw", "GroupVariance", "parse_groups",
           "error_summary", "UNITS", "MAX_ANGLE"]

LAW_KIND = "pls-control-law"
LAW_KIND_VERSION = 1
UNITS = ("deg", "rad")
#: Largest |joint angle| accepted in paired postures (either unit): 1e6 deg is 2,778 turns. Larger values are a
#: wrong column or unit, and near 1e308 their squares overflow inside the SVD.
MAX_ANGLE = 1e6


@dataclass(frozen=True)
class GroupVariance:
    """Variance explained per PLS component of one group (Table II form), fractions in [0, 1].

    Attributes
    ----------
    name : str
    inputs, outputs : tuple of str
    x, y, joint : ndarray (k,)
        Share of the centred input / output / input+output sum of squares explained by each component (the
        joint share with both sides in the input unit).
    """

    name: str
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    x: np.ndarray
    y: np.ndarray
    joint: np.ndarray


def parse_groups(specs: Sequence[str], inputs: Sequence[str], outputs: Sequence[str]
                 ) -> list[tuple[str, tuple[str, ...], tuple[str, ...]]]:
    """Parse ``"[NAME:]HUMAN_PATTERNS=ROBOT_PATTERNS"`` group specifications.

    Patterns are comma-separated shell wildcards (``T_*,PA=rt_*``), matched against the input and output names.

    Returns
    -------
    list of (name, input names, output names)

    Raises
    ------
    InputError
        A malformed spec, a pattern matching nothing, an output claimed by two groups or by none.
    """
    groups = []
    seen: dict[str, str] = {}
    for i, spec in enumerate(specs):
        name, _, body = spec.rpartition(":") if ":" in spec.split("=")[0] else ("", "", spec)
        name = name or f"group{i + 1}"
        if body.count("=") != 1:
            raise InputError(f"group {spec!r}: expected HUMAN_PATTERNS=ROBOT_PATTERNS, e.g. 'thumb:T_*=rt_*'")
        left, right = body.split("=")
        ins = _match(left, inputs, spec, "human")
        outs = _match(right, outputs, spec, "robot")
        for o in outs:
            if o in seen:
                raise InputError(f"group {spec!r}: robot joint {o!r} is already predicted by group {seen[o]!r}")
            seen[o] = name
        groups.append((name, ins, outs))
    missing = [o for o in outputs if o not in seen]
    if groups and missing:
        raise InputError(f"robot joints {', '.join(missing)} are in no group; every robot joint needs one")
    return groups


def _match(patterns: str, names: Sequence[str], spec: str, side: str) -> tuple[str, ...]:
    out: list[str] = []
    for pat in (p.strip() for p in patterns.split(",")):
        if not pat:
            continue
        hit = [n for n in names if fnmatch.fnmatchcase(n, pat)]
        if not hit:
            raise InputError(f"group {spec!r}: {side} pattern {pat!r} matches none of {', '.join(names)}")
        out += [n for n in hit if n not in out]
    if not out:
        raise InputError(f"group {spec!r}: no {side} joints given")
    return tuple(out)


class PLSControlLaw(ShapedInputMixin, RegressorMixin, BaseEstimator):
    """Affine PLS control law ``y = x A + b``, whole or per sub-synergy group.

    Parameters
    ----------
    n_components : int
        PLS components per group (clipped, with a warning, to a group's number of inputs).
    groups : sequence of str, optional
        Group specs ``"[NAME:]HUMAN=ROBOT"`` (see :func:`parse_groups`); None: one law from all inputs.
    input_names, output_names : sequence of str, optional
        Joint names (default ``x0..``, ``y0..``).
    input_unit, output_unit : {"deg", "rad"}
        Units of X and Y (stored in the law file; the robot mapping converts the runtime's degrees).

    Attributes
    ----------
    coef_ : ndarray (n_inputs, n_outputs)
        ``A``.
    intercept_ : ndarray (n_outputs,)
        ``b``.
    input_names_, output_names_ : tuple of str
    groups_ : list of (name, inputs, outputs)
    variance_ : list of GroupVariance
    n_components_ : list of int
        Components actually used per group.
    """

    _input_name = "PLS control law"
    _multi_output = True  # Y holds one column per robot joint

    def __init__(self, n_components: int = 3, groups: Sequence[str] | None = None,
                 input_names: Sequence[str] | None = None, output_names: Sequence[str] | None = None,
                 input_unit: str = "deg", output_unit: str = "rad") -> None:
        self.n_components = n_components
        self.groups = groups
        self.input_names = input_names
        self.output_names = output_names
        self.input_unit = input_unit
        self.output_unit = output_unit

    def fit(self, X: np.ndarray, Y: np.ndarray) -> PLSControlLaw:
        """Fit on paired postures ``X`` (n_samples, n_inputs) and ``Y`` (n_samples, n_outputs)."""
        if Y is None:
            raise InputError("PLSControlLaw requires y to be passed, but the target y is None (robot postures)")
        try:  # scikit-learn's type checks (complex, sparse, empty, n_features_in_); handsyn's own for the rest
            X = validate_data(self, X, dtype=np.float64, ensure_all_finite=False, ensure_min_samples=2)
            Y = check_array(Y, dtype=np.float64, ensure_2d=False, ensure_all_finite=False, input_name="y")
        except ValueError as exc:
            raise InputError(f"PLS control law: {exc}") from None
        self._flat_output = Y.ndim == 1  # a 1-D target gets 1-D predictions, as in scikit-learn's regressors
        X, Y = _pair(X, Y)
        n, p = X.shape
        q = Y.shape[1]
        self.input_names_ = _names(self.input_names, p, "x", "input_names")
        self.output_names_ = _names(self.output_names, q, "y", "output_names")
        for unit, what in ((self.input_unit, "input_unit"), (self.output_unit, "output_unit")):
            if unit not in UNITS:
                raise InputError(f"{what} must be one of {', '.join(UNITS)}, got {unit!r}")
        k = int(self.n_components)
        if k < 1:
            raise InputError(f"n_components must be at least 1, got {k}")
        if n < k + 1:
            raise InputError(f"{n} paired samples cannot support {k} PLS components; give at least {k + 1}")
        groups = (parse_groups(self.groups, self.input_names_, self.output_names_) if self.groups
                  else [("all", self.input_names_, self.output_names_)])
        A = np.zeros((p, q))
        b = np.zeros(q)
        self.variance_, self.n_components_ = [], []
        for name, ins, outs in groups:
            ii = [self.input_names_.index(s) for s in ins]
            oo = [self.output_names_.index(s) for s in outs]
            kg = min(k, len(ii))
            if kg < k:
                warnings.warn(f"group {name!r} has {len(ii)} inputs: using {kg} PLS components, not {k}",
                              stacklevel=2)
            Ag, bg, var = _fit_block(X[:, ii], Y[:, oo], kg, _unit_factor(self.output_unit, self.input_unit))
            A[np.ix_(ii, oo)] = Ag
            b[oo] = bg
            self.variance_.append(GroupVariance(name, tuple(ins), tuple(outs), *var))
            self.n_components_.append(kg)
        self.coef_, self.intercept_ = A, b
        self.groups_ = [(n_, tuple(i_), tuple(o_)) for n_, i_, o_ in groups]
        return self

    def predict(self, X: np.ndarray) -> np.ndarray:
        """Outputs (n_samples, n_outputs) for inputs (n_samples, n_inputs), or (n_outputs,) for one (n_inputs,)."""
        A = getattr(self, "coef_", None)
        if A is None:  # sklearn's check_is_fitted costs more than the product itself
            check_is_fitted(self, "coef_")
        if isinstance(X, (list, tuple)) and np.ndim(X) == 1 or isinstance(X, np.ndarray) and X.ndim == 1 \
                and X.dtype.kind in "biuf":
            x = np.asarray(X, dtype=np.float64)  # one posture (the live loop): the cheap checks only
            self._check_width(x.shape)
            if not np.isfinite(x).all():
                raise InputError(f"the posture holds NaN or inf: {x.tolist()}")
        else:
            if isinstance(X, np.ndarray):
                self._check_width(X.shape)
            try:
                x = validate_data(self, X, dtype=np.float64, reset=False)
            except ValueError as exc:
                raise InputError(f"PLS control law: {exc}") from None
        out = x @ A + self.intercept_
        return out.ravel() if out.ndim == 2 and getattr(self, "_flat_output", False) else out

    def _check_width(self, shape: tuple[int, ...]) -> None:
        p = self.coef_.shape[0]
        if len(shape) in (1, 2) and shape[-1] != p:
            raise InputError(f"the law takes {p} inputs ({', '.join(self.input_names_)}), got shape {shape} "
                             f"(X has {shape[-1]} features, but PLSControlLaw is expecting {p} features as input)")

    # ---- evaluation -------------------------------------------------------------------------------------------
    def errors(self, X: np.ndarray, Y: np.ndarray) -> np.ndarray:
        """Signed prediction errors ``predict(X) - Y`` (n_samples, n_outputs), in the output unit."""
        X, Y = _pair(X, Y)
        if Y.shape[1] != self.coef_.shape[1]:
            raise InputError(f"Y has {Y.shape[1]} columns, the law predicts {self.coef_.shape[1]}")
        return self.predict(X).reshape(Y.shape) - Y

    # ---- persistence ------------------------------------------------------------------------------------------
    def save(self, path: str | os.PathLike[str], extra: dict[str, Any] | None = None) -> Path:
        """Write the law file (kind ``pls-control-law`` v1, declared by :data:`LAW_SCHEMA`).

        params: ``input_names``, ``output_names``, ``input_unit``, ``output_unit``, ``n_components``,
        ``n_components_used``, ``group_specs`` (the ``groups`` parameter), ``groups`` (name, inputs, outputs),
        ``variance`` (per group: x, y, joint lists), ``flat_output``, plus ``extra`` (e.g. the training data's
        description and held-out errors). arrays: ``coef`` (n_inputs, n_outputs) float64, ``intercept``
        (n_outputs,) float64.
        """
        check_is_fitted(self, "coef_")
        return save_declared(self, path, LAW_SCHEMA, extra=dict(extra or {}))

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> PLSControlLaw:
        """Read a law file, checking names, units and array shapes/dtypes (raises :class:`ModelFileError`)."""
        return load_declared(path, LAW_SCHEMA)


def _group(g: Any) -> tuple[str, tuple[str, ...], tuple[str, ...]]:
    if not isinstance(g, dict) or not isinstance(g.get("name"), str):
        raise ValueError(f"must be a {{name, inputs, outputs}} object, got {excerpt(g)}")
    return g["name"], _str_list(g.get("inputs"), "group inputs"), _str_list(g.get("outputs"), "group outputs")


def _extra(e: Any) -> dict[str, Any]:
    if not isinstance(e, dict):
        raise ValueError(f"must be an object, got {type(e).__name__}")
    for key in ("training_errors", "held_out_errors"):
        if e.get(key) is not None:
            _check_summary(e[key], key)
    if not isinstance(e.get("split", ""), str):
        raise ValueError("'split' must be a string")
    return dict(e)


def _finish_law(law: PLSControlLaw) -> None:
    """Groups, variance and component counts against each other; the arrays against the joint names."""
    ins, outs, groups = law.input_names, law.output_names, law.groups_
    if len(groups) != len(law.variance_):
        raise ValueError(f"{len(groups)} groups but {len(law.variance_)} variance entries")
    law.variance_ = [GroupVariance(str(v.get("name")) if isinstance(v, dict) else "", g[1], g[2], *_shares(v))
                     for v, g in zip(law.variance_, groups)]
    used = law.n_components_
    if used is None:
        used = [law.n_components] * len(groups)
    if len(used) != len(groups):
        raise ValueError(f"'n_components_used' must list one count per group ({len(groups)})")
    law.n_components_ = list(used)
    for name, arr, shape in (("coef", law.coef_, (len(ins), len(outs))), ("intercept", law.intercept_, (len(outs),))):
        if arr.shape != shape:
            raise ModelFileError(f"array {name!r} has dtype {arr.dtype} and shape {arr.shape}, expected float and "
                                 f"{shape} for {len(ins)} inputs and {len(outs)} outputs")
        # a gain or offset beyond any joint angle (MAX_ANGLE) is no control law; near 1e308 predict gave inf
        if np.abs(arr).max(initial=0.0) > MAX_ANGLE:
            raise ModelFileError(f"array {name!r} holds {np.abs(arr).max():.3g}, beyond +-{MAX_ANGLE:g}")
    law.input_names_, law.output_names_ = tuple(ins), tuple(outs)
    law.n_features_in_ = len(ins)


def _component_count(v: Any) -> int:
    if isinstance(v, bool) or not isinstance(v, int) or not 0 <= v <= 10_000:
        raise ValueError(f"must be a component count, got {excerpt(v)}")
    return v


#: The law file. ``input_names`` / ``output_names`` hold the fitted joint names (the parameters come back as
#: them); ``group_specs`` (the ``groups`` parameter) and ``flat_output`` are absent from files before 2026-12-25.
LAW_SCHEMA = Schema(PLSControlLaw, LAW_KIND, LAW_KIND_VERSION, (
    Param("input_names", names(as_tuple=True), get=lambda law: list(law.input_names_)),
    Param("output_names", names(as_tuple=True), get=lambda law: list(law.output_names_)),
    Param("input_unit", text(*UNITS)),
    Param("output_unit", text(*UNITS)),
    Param("n_components", _component_count, default=1),
    Param("groups", optional(names()), key="group_specs", default=None),
    Value("n_components_", optional(list_of(_component_count)), key="n_components_used",
          default=None),
    Value("groups_", list_of(_group, max_len=10_000), key="groups",
          encode=lambda gs: [{"name": n, "inputs": list(i), "outputs": list(o)} for n, i, o in gs]),
    Value("variance_", list_of(json_object(), max_len=10_000), key="variance",
          encode=lambda vs: [{"name": v.name, "x": v.x.tolist(), "y": v.y.tolist(), "joint": v.joint.tolist()}
                             for v in vs]),
    Value("_flat_output", flag(), key="flat_output", default=False),
    Value("extra_", _extra, key="extra", default={}, get=lambda law: getattr(law, "extra_", {})),
    Array("coef_", "f", 2),
    Array("intercept_", "f", 1),
), finish=_finish_law)


def _str_list(value: Any, what: str) -> tuple[str, ...]:
    if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
        raise ValueError(f"{what!r} must be a list of names, got {excerpt(value)}")
    return tuple(value)


def _finite_list(value: Any, what: str) -> np.ndarray:
    if not isinstance(value, list) or len(value) > 10_000 or \
            not all(finite_float(v) is not None for v in value):
        raise ValueError(f"{what} must be a list of finite numbers, got {excerpt(value)}")
    return np.asarray(value, dtype=float)


def _shares(v: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A group's (x, y, joint) variance shares from a law file: lists of finite numbers of one length."""
    if not isinstance(v, dict):
        raise ValueError(f"a variance entry must be an object, got {excerpt(v)}")
    x, y, j = (_finite_list(v[k], f"variance {k!r}") for k in ("x", "y", "joint"))
    if not x.size == y.size == j.size:
        raise ValueError(f"variance of group {excerpt(v.get('name'))} has {x.size} / {y.size} / {j.size} "
                         f"x / y / joint shares; one per component each")
    return x, y, j


def _check_summary(e: Any, key: str) -> None:
    """An error summary of a law file (see :func:`error_summary`): the numbers ``pls report`` prints."""
    if not isinstance(e, dict):
        raise ValueError(f"{key!r} must be an object, got {excerpt(e)}")
    for k in ("within", "threshold", "mae", "rmse", "p95"):
        if finite_float(e.get(k)) is None:
            raise ValueError(f"{key}.{k} must be a finite number, got {excerpt(e.get(k))}")
    h = e.get("histogram")
    if h is not None:
        if not isinstance(h, dict):
            raise ValueError(f"{key}.histogram must be an object, got {excerpt(h)}")
        share = _finite_list(h.get("share"), f"{key}.histogram.share")
        edges = h.get("edges")
        if not isinstance(edges, list) or len(edges) != share.size + 1 or \
                not all(isinstance(x, (str, int, float)) and not isinstance(x, bool) for x in edges):
            raise ValueError(f"{key}.histogram.edges must list {share.size + 1} bin edges, got {excerpt(edges)}")


def _unit_factor(src: str, dst: str) -> float:
    return {("rad", "deg"): 180.0 / np.pi, ("deg", "rad"): np.pi / 180.0}.get((src, dst), 1.0)


def _fit_block(X: np.ndarray, Y: np.ndarray, k: int, y_to_x: float = 1.0
               ) -> tuple[np.ndarray, np.ndarray, tuple[np.ndarray, ...]]:
    """One PLS law: ``A`` (p, q), ``b`` (q,), and per-component variance shares (x, y, joint).

    ``y_to_x`` converts Y to X's unit for the joint (input + output) share, so degrees and radians do not mix.
    """
    xs = X.std(axis=0)
    # a constant column carries nothing to regress; sklearn would divide by its zero spread in its internals
    live_x = xs > 1e-12 * max(1.0, float(np.abs(X).max()))
    A = np.zeros((X.shape[1], Y.shape[1]))
    Xc, Yc = X - X.mean(axis=0), Y - Y.mean(axis=0)
    sx, sy = float(np.sum(Xc ** 2)), float(np.sum(Yc ** 2))
    if not live_x.any() or sy == 0.0:
        zero = np.zeros(k)
        return A, Y.mean(axis=0), (zero, zero, zero)
    k = min(k, int(live_x.sum()))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # sklearn warns on a constant Y column; its coefficients are then 0
        pls = PLSRegression(n_components=k, scale=False).fit(X[:, live_x], Y)
    A[live_x] = pls.coef_.T
    b = Y.mean(axis=0) - X.mean(axis=0) @ A
    T = Xc[:, live_x] @ pls.x_rotations_                                   # (n, k) scores
    tt = np.sum(T ** 2, axis=0)
    ex = tt * np.sum(pls.x_loadings_ ** 2, axis=0)                         # |t_a p_a^T|^2
    ey = tt * np.sum(pls.y_loadings_ ** 2, axis=0)                         # |t_a q_a^T|^2
    pad = np.zeros(max(0, k - ex.size))
    vx = np.concatenate([ex / sx, pad]) if sx > 0 else np.zeros(k)
    vy = np.concatenate([ey / sy, pad])
    f2 = y_to_x ** 2
    vj = np.concatenate([(ex + f2 * ey) / (sx + f2 * sy), pad])
    return A, b, (vx, vy, vj)


def _pair(X: np.ndarray, Y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    X = np.asarray(X, dtype=float)
    Y = np.asarray(Y, dtype=float)
    if Y.ndim == 1:
        Y = Y[:, None]
    if X.ndim != 2 or Y.ndim != 2:
        raise InputError(f"paired postures must be 2-D (samples, joints), got X {X.shape} and Y {Y.shape}")
    if X.shape[0] != Y.shape[0]:
        raise InputError(f"human and robot postures must pair row by row: {X.shape[0]} human rows vs "
                         f"{Y.shape[0]} robot rows")
    for arr, name in ((X, "human postures"), (Y, "robot postures")):
        bad = ~np.isfinite(arr)
        if bad.any():
            r, c = np.argwhere(bad)[0]
            raise InputError(f"{name} hold {int(bad.sum())} NaN or infinite values (first at row {r}, column {c})")
        big = np.abs(arr) > MAX_ANGLE
        if big.any():
            r, c = np.argwhere(big)[0]
            raise InputError(f"{name} hold {arr[r, c]:g} at row {r}, column {c}: beyond ±{MAX_ANGLE:g}, far larger "
                             f"than any joint angle in deg or rad")
    return X, Y


def _names(names: Sequence[str] | None, n: int, prefix: str, what: str) -> tuple[str, ...]:
    if names is None:
        return tuple(f"{prefix}{i}" for i in range(n))
    out = tuple(str(s) for s in names)
    if len(out) != n:
        raise InputError(f"{what} has {len(out)} names for {n} columns")
    if len(set(out)) != n:
        raise InputError(f"{what} has duplicate names")
    return out


def error_summary(errors: np.ndarray, threshold: float = 10.0) -> dict[str, Any]:
    """Summary of signed prediction errors (n_samples, n_outputs), in the unit of ``threshold`` (deg).

    Returns ``within`` (share of all |e| <= threshold, the paper's Fig. 8 figure), ``mae``, ``rmse``, ``p95``
    (overall), ``mae_per_output`` (list) and ``histogram``: the share of signed errors in each bin of
    ``HISTOGRAM_EDGES`` (deg; the outer bins are open), the distribution of Fig. 8.
    """
    signed = np.asarray(errors, dtype=float)
    e = np.abs(signed)
    counts = np.histogram(np.clip(signed, -1e300, 1e300), bins=np.array(HISTOGRAM_EDGES))[0]
    return {"within": float(np.mean(e <= threshold)), "threshold": float(threshold), "mae": float(e.mean()),
            "rmse": float(np.sqrt(np.mean(e ** 2))), "p95": float(np.percentile(e, 95)),
            "mae_per_output": e.mean(axis=0).tolist(),
            "histogram": {"edges": [str(x) for x in HISTOGRAM_EDGES], "share": (counts / e.size).tolist()}}


HISTOGRAM_EDGES: tuple[float, ...] = (-np.inf, -30.0, -20.0, -10.0, -5.0, 0.0, 5.0, 10.0, 20.0, 30.0, np.inf)
