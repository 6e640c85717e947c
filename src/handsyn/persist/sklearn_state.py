"""Export and import fitted scikit-learn estimators as JSON parameters + NumPy arrays (no pickle).

Only a whitelist of estimators is supported; each is rebuilt from its constructor parameters and its learned
attributes, so loading never runs code from the file. :class:`~sklearn.pipeline.Pipeline` is supported when
every step is.
"""
from __future__ import annotations

from typing import Any, Callable

import numpy as np
from sklearn.discriminant_analysis import LinearDiscriminantAnalysis
from sklearn.linear_model import LogisticRegression
from sklearn.neighbors import KNeighborsClassifier
from sklearn.neural_network import MLPClassifier
from sklearn.pipeline import Pipeline
from sklearn.preprocessing import LabelBinarizer, StandardScaler

from handsyn.errors import ModelFileError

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
SUPPORTED_ESTIMATORS: dict[str, type] = {c.__name__: c for c in (*_ATTRS, Pipeline)}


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
    for attr in _ATTRS[cls]:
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


def import_estimator(spec: dict[str, Any], arrays: dict[str, np.ndarray], prefix: str = "est") -> Any:
    """Rebuild an estimator written by :func:`export_estimator`.

    Raises
    ------
    ModelFileError
        Unknown class or a missing array.
    """
    name = spec.get("class")
    if name == "Pipeline":
        steps = [(s["name"], import_estimator(s, arrays, f"{prefix}.{i}")) for i, s in enumerate(spec["steps"])]
        return Pipeline(steps)
    cls = SUPPORTED_ESTIMATORS.get(str(name))
    if cls is None:
        raise ModelFileError(f"unknown estimator class {name!r} in model file")
    try:
        est = cls(**spec.get("params", {}))
    except TypeError as exc:
        raise ModelFileError(f"bad parameters for {name}: {exc}") from None
    getters: dict[str, Callable[[], Any]] = {}
    try:
        for attr, how in spec.get("attrs", {}).items():
            if "list" in how:
                value: Any = [arrays[f"{prefix}.{attr}.{j}"] for j in range(int(how["list"]))]
            elif "str" in how:
                value = str(how["str"])
            else:
                value = _restore_scalar(arrays[f"{prefix}.{attr}"])
            getters[attr] = value
    except KeyError as exc:
        raise ModelFileError(f"model file lacks array {exc.args[0]!r}") from None
    if cls is KNeighborsClassifier:
        classes = getters["classes_"]
        est.fit(getters["_fit_X"], np.asarray(classes)[getters["_y"]])
        return est
    for attr, value in getters.items():
        setattr(est, attr, value)
    if cls is MLPClassifier:
        lb = LabelBinarizer()
        lb.fit(est.classes_)
        est._label_binarizer = lb
    return est
