"""Export and import fitted scikit-learn estimators as JSON parameters + NumPy arrays (no pickle).

Only a whitelist of estimators is supported; each is rebuilt from its constructor parameters and its learned
attributes, so loading never runs code from the file. :class:`~sklearn.pipeline.Pipeline` is supported when
every step is.
"""
from __future__ import annotations

from typing import Any

import numpy as np
from sklearn.base import ClassifierMixin
from sklearn.discriminant_analysis import LinearDiscriminantAnalysis
from sklearn.linear_model import LogisticRegression
from sklearn.neighbors import KNeighborsClassifier
from sklearn.neural_network import MLPClassifier
from sklearn.pipeline import Pipeline
from sklearn.preprocessing import LabelBinarizer, StandardScaler

from handsyn.errors import ModelFileError, excerpt, shorten

__all__ = ["export_estimator", "import_estimator", "SUPPORTED_ESTIMATORS"]

# class -> learned attributes stored as arrays (lists of arrays are stored element by element)
_ATTRS: dict[type, tuple[str, ...]] = {
    StandardScaler: ("mean_", "scale_", "var_", "n_features_in_", "n_samples_seen_"),
    LogisticRegression: ("coef_", "intercept_", "classes_", "n_features_in_", "n_iter_"),
    MLPClassifier: ("coefs_", "intercepts_", "classes_", "n_layers_", "n_outputs_", "n_features_in_",
                    "n_iter_", "t_"),
    LinearDiscriminantAnalysis: ("coef_", "intercept_", "classes_", "means_", "priors_", "scalings_", "xbar_",
                                 "explained_variance_ratio_", "n_features_in_"),
    KNeighborsClassifier: ("_fit_X", "_y", "classes_"),
}
_STR_ATTRS: dict[type, tuple[str, ...]] = {MLPClassifier: ("out_activation_",)}
# the LDA's learned attributes depend on its solver: lsqr and eigen (which allow shrinkage) have no xbar_
_LDA_ATTRS: dict[str, tuple[str, ...]] = {
    "svd": _ATTRS[LinearDiscriminantAnalysis],
    "lsqr": ("coef_", "intercept_", "classes_", "means_", "priors_", "covariance_", "n_features_in_"),
    "eigen": ("coef_", "intercept_", "classes_", "means_", "priors_", "covariance_", "scalings_",
              "explained_variance_ratio_", "n_features_in_"),
}
SUPPORTED_ESTIMATORS: dict[str, type] = {c.__name__: c for c in (*_ATTRS, Pipeline)}


def _learned_attrs(est: Any) -> tuple[str, ...]:
    """Names of the learned attributes stored for ``est`` (an estimator built from its parameters)."""
    if type(est) is LinearDiscriminantAnalysis:
        return _LDA_ATTRS[est.solver]
    return _ATTRS[type(est)]


def _check_json(name: str, value: Any) -> Any:
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    if isinstance(value, (list, tuple)) and all(v is None or isinstance(v, (bool, int, float, str)) for v in value):
        return list(value)
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"parameter {name}={value!r} cannot be stored in a model file")


def export_estimator(est: Any, prefix: str = "est") -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """Describe a fitted estimator as JSON parameters and named arrays.

    Parameters
    ----------
    est : estimator
        A fitted estimator of a class in :data:`SUPPORTED_ESTIMATORS`.
    prefix : str
        Prefix of the array names (lets several estimators share one file).

    Returns
    -------
    spec : dict
        JSON description: ``class``, ``params``, ``attrs`` and, for pipelines, ``steps``.
    arrays : dict of str to ndarray
        Learned arrays keyed ``f"{prefix}.{attr}"``.
    """
    cls = type(est)
    if cls is Pipeline:
        steps, arrays = [], {}
        for i, (name, step) in enumerate(est.steps):
            spec, arr = export_estimator(step, f"{prefix}.{i}")
            steps.append({"name": name, **spec})
            arrays.update(arr)
        return {"class": "Pipeline", "steps": steps}, arrays
    if cls not in _ATTRS:
        raise TypeError(f"{cls.__name__} cannot be saved; supported: {', '.join(sorted(SUPPORTED_ESTIMATORS))}")
    params = {k: _check_json(k, v) for k, v in est.get_params(deep=False).items()}
    arrays: dict[str, np.ndarray] = {}
    attrs: dict[str, Any] = {}
    for attr in _learned_attrs(est):
        value = getattr(est, attr)
        if isinstance(value, list):
            attrs[attr] = {"list": len(value)}
            for j, v in enumerate(value):
                arrays[f"{prefix}.{attr}.{j}"] = np.asarray(v)
        else:
            attrs[attr] = {"array": True}
            arrays[f"{prefix}.{attr}"] = np.asarray(value)
    for attr in _STR_ATTRS.get(cls, ()):
        attrs[attr] = {"str": str(getattr(est, attr))}
    return {"class": cls.__name__, "params": params, "attrs": attrs}, arrays


def _restore_scalar(arr: np.ndarray) -> Any:
    return arr.item() if arr.ndim == 0 else arr


def import_estimator(spec: dict[str, Any], arrays: dict[str, np.ndarray], prefix: str = "est",
                     classifier: bool = False) -> Any:
    """Rebuild an estimator written by :func:`export_estimator`.

    The constructor parameters are validated (scikit-learn's own parameter checks) and every learned array is
    checked for dtype and shape against the others, so a damaged file fails here, not at the first prediction.

    Parameters
    ----------
    classifier : bool
        The caller needs a classifier (``classes_``, ``predict_proba``): a pipeline must end with one.

    Raises
    ------
    ModelFileError
        Unknown class, bad parameters, a missing array or arrays that do not fit together.
    """
    est = _import(spec, arrays, prefix)
    if classifier and not isinstance(est.steps[-1][1] if isinstance(est, Pipeline) else est, ClassifierMixin):
        raise ModelFileError(f"estimator {prefix!r} is a {type(est).__name__}, not a classifier"
                             + (" (the pipeline does not end with one)" if isinstance(est, Pipeline) else ""))
    return est


def _import(spec: dict[str, Any], arrays: dict[str, np.ndarray], prefix: str) -> Any:
    if not isinstance(spec, dict):
        raise ModelFileError(f"estimator {prefix!r}: description must be an object, got {excerpt(spec)}")
    name = spec.get("class")
    if name == "Pipeline":
        steps_spec = spec.get("steps")
        if not isinstance(steps_spec, list) or not steps_spec or \
                not all(isinstance(s, dict) and isinstance(s.get("name"), str) for s in steps_spec):
            raise ModelFileError(f"estimator {prefix!r}: a pipeline needs a list of named steps")
        steps = [(s["name"], _import(s, arrays, f"{prefix}.{i}")) for i, s in enumerate(steps_spec)]
        if len({n for n, _ in steps}) != len(steps):
            raise ModelFileError(f"estimator {prefix!r}: pipeline step names repeat")
        if not all(isinstance(e, StandardScaler) for _, e in steps[:-1]):
            raise ModelFileError(f"estimator {prefix!r}: only scalers may come before a pipeline's last step")
        pipe = Pipeline(steps)
        dims = [getattr(e, "n_features_in_", None) for _, e in steps]
        widths = [_output_width(e) for _, e in steps[:-1]]
        for i, (w, d) in enumerate(zip(widths, dims[1:])):
            if w is not None and d is not None and w != d:
                raise ModelFileError(f"estimator {prefix!r}: step {i} outputs {w} features, step {i + 1} expects {d}")
        return pipe
    cls = SUPPORTED_ESTIMATORS.get(name) if isinstance(name, str) else None
    if cls is None:
        raise ModelFileError(f"unknown estimator class {excerpt(name)} in model file")
    params, attrs = spec.get("params", {}), spec.get("attrs", {})
    if not isinstance(params, dict) or not isinstance(attrs, dict):
        raise ModelFileError(f"estimator {prefix!r}: 'params' and 'attrs' must be objects")
    try:
        est = cls(**params)
        est._validate_params()
    except (TypeError, ValueError) as exc:
        raise ModelFileError(f"bad parameters for {name}: {shorten(str(exc))}") from None
    expected = set(_learned_attrs(est)) | set(_STR_ATTRS.get(cls, ()))
    if set(attrs) != expected:
        raise ModelFileError(f"estimator {prefix!r} ({name}): learned attributes {excerpt(sorted(map(str, attrs)))}"
                             f", expected {', '.join(sorted(expected))}")
    getters: dict[str, Any] = {}
    for attr, how in attrs.items():
        if not isinstance(how, dict):
            raise ModelFileError(f"estimator {prefix!r}: attribute {attr!r} is described by {excerpt(how)}")
        try:
            if "list" in how:
                n = how["list"]
                if not isinstance(n, int) or isinstance(n, bool) or not 0 <= n <= 64:
                    raise ModelFileError(f"estimator {prefix!r}: attribute {attr!r} has {excerpt(n)} parts")
                value: Any = [arrays[f"{prefix}.{attr}.{j}"] for j in range(n)]
            elif "str" in how:
                if attr not in _STR_ATTRS.get(cls, ()) or not isinstance(how["str"], str):
                    raise ModelFileError(f"estimator {prefix!r}: attribute {attr!r} is not a string")
                value = how["str"]
            else:
                value = _restore_scalar(arrays[f"{prefix}.{attr}"])
        except KeyError as exc:
            raise ModelFileError(f"model file lacks array {excerpt(exc.args[0])}") from None
        getters[attr] = value
    where = f"estimator {prefix!r} ({name})"
    _check_state(cls, getters, where)
    if cls is KNeighborsClassifier:
        classes = np.asarray(getters["classes_"])
        try:
            est.fit(getters["_fit_X"], classes[getters["_y"]])
        except (ValueError, IndexError, TypeError) as exc:
            raise ModelFileError(f"{where}: {shorten(str(exc))}") from None
        return est
    for attr, value in getters.items():
        setattr(est, attr, value)
    if cls is MLPClassifier:
        lb = LabelBinarizer()
        try:   # classes_ of a type no classifier makes (e.g. floats of 1e308) fail here
            lb.fit(est.classes_)
        except ValueError as exc:
            raise ModelFileError(f"{where}: classes_ {excerpt(est.classes_)} are not class labels "
                                 f"({shorten(str(exc), 120)})") from None
        est._label_binarizer = lb
    return est


def _output_width(est: Any) -> int | None:
    """Features a transformer step outputs (StandardScaler keeps its input width)."""
    return getattr(est, "n_features_in_", None) if isinstance(est, StandardScaler) else None


def _int(v: Any, where: str, what: str, low: int = 0) -> int:
    if isinstance(v, (np.ndarray, np.generic)) and np.ndim(v) == 0:
        v = v.item()
    if not isinstance(v, (int, np.integer)) or isinstance(v, bool) or v < low:
        raise ModelFileError(f"{where}: {what} must be an integer >= {low}, got {excerpt(v)}")
    return int(v)


def _arr(v: Any, where: str, what: str, shape: tuple[int | None, ...], kinds: str = "f") -> np.ndarray:
    """``v`` as an array of one of ``kinds`` (int accepted for float) with ``shape`` (None: any length)."""
    a = np.asarray(v)
    ok_kind = a.dtype.kind in kinds or ("f" in kinds and a.dtype.kind in "iu")
    if not ok_kind or a.ndim != len(shape) or any(s is not None and s != d for s, d in zip(shape, a.shape)):
        want = "(" + ", ".join("n" if s is None else str(s) for s in shape) + ("," if len(shape) == 1 else "") + ")"
        raise ModelFileError(f"{where}: {what} has shape {a.shape} and dtype {a.dtype}, expected shape {want} "
                             f"of {'numbers' if 'f' in kinds else 'integers' if 'i' in kinds else 'labels'}")
    return a


def _check_lda(g: dict[str, Any], F: int, C: int, where: str) -> None:
    """The LDA's solver-dependent attributes (svd: xbar_, scalings_; lsqr: covariance_; eigen: both kinds)."""
    g["means_"] = _arr(g["means_"], where, "means_", (C, F))
    g["priors_"] = _arr(g["priors_"], where, "priors_", (C,))
    if not (np.isfinite(g["priors_"]).all() and (g["priors_"] > 0).all()):
        raise ModelFileError(f"{where}: priors_ must be positive")
    if "xbar_" in g:
        g["xbar_"] = _arr(g["xbar_"], where, "xbar_", (F,))
    if "covariance_" in g:
        g["covariance_"] = _arr(g["covariance_"], where, "covariance_", (F, F))
    if "scalings_" in g:
        g["scalings_"] = _arr(g["scalings_"], where, "scalings_", (F, None))
    if "explained_variance_ratio_" in g:
        g["explained_variance_ratio_"] = _arr(np.atleast_1d(g["explained_variance_ratio_"]), where,
                                              "explained_variance_ratio_", (None,))


def _check_state(cls: type, g: dict[str, Any], where: str) -> None:
    """Dtypes and shapes of one estimator's learned attributes, against each other."""
    if "n_features_in_" in g:
        g["n_features_in_"] = _int(g["n_features_in_"], where, "n_features_in_", 1)
    labels = "iufUb"
    if "classes_" in g:
        g["classes_"] = _arr(g["classes_"], where, "classes_", (None,), labels)
        if len(g["classes_"]) < 2 or len(np.unique(g["classes_"])) != len(g["classes_"]):
            raise ModelFileError(f"{where}: classes_ must list at least 2 distinct classes")
    if cls is StandardScaler:
        F = g["n_features_in_"]
        for a in ("mean_", "scale_", "var_"):
            g[a] = _arr(g[a], where, a, (F,))
        if not (g["scale_"] > 0).all():
            raise ModelFileError(f"{where}: scale_ must be positive")
    elif cls is LogisticRegression or cls is LinearDiscriminantAnalysis:
        F, C = g["n_features_in_"], len(g["classes_"])
        rows = 1 if C == 2 else C
        g["coef_"] = _arr(g["coef_"], where, "coef_", (rows, F))
        g["intercept_"] = _arr(g["intercept_"], where, "intercept_", (rows,))
        if cls is LinearDiscriminantAnalysis:
            _check_lda(g, F, C, where)
    elif cls is MLPClassifier:
        F, C = g["n_features_in_"], len(g["classes_"])
        coefs, inter = g["coefs_"], g["intercepts_"]
        n_layers = _int(g["n_layers_"], where, "n_layers_", 2)
        if len(coefs) != n_layers - 1 or len(inter) != n_layers - 1:
            raise ModelFileError(f"{where}: {len(coefs)} weight matrices for {n_layers} layers")
        width = F
        for i, (W, b) in enumerate(zip(coefs, inter)):
            W = _arr(W, where, f"coefs_[{i}]", (width, None))
            b = _arr(b, where, f"intercepts_[{i}]", (W.shape[1],))
            coefs[i], inter[i], width = W, b, W.shape[1]
        out = 1 if C == 2 else C
        if width != out or _int(g["n_outputs_"], where, "n_outputs_", 1) != out:
            raise ModelFileError(f"{where}: the last layer has {width} outputs for {C} classes")
        if g.get("out_activation_") not in ("logistic", "softmax"):
            raise ModelFileError(f"{where}: out_activation_ {excerpt(g.get('out_activation_'))} is not "
                                 "'logistic' or 'softmax'")
    elif cls is KNeighborsClassifier:
        X = _arr(g["_fit_X"], where, "_fit_X", (None, None))
        y = _arr(g["_y"], where, "_y", (X.shape[0],), "iu")
        if len(y) == 0 or y.min() < 0 or y.max() >= len(g["classes_"]):
            raise ModelFileError(f"{where}: _y indexes classes outside 0..{len(g['classes_']) - 1}")
