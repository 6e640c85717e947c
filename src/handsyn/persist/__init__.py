"""Safe, versioned model files (no pickle).

A handsyn model file is a ZIP archive holding ``manifest.json`` (format name and version, the model kind and its
own version, JSON parameters) and ``arrays.npz`` (NumPy arrays, loaded with ``allow_pickle=False``). Nothing in it
is executed on load, so a model received from someone else is safe to open. See ``docs/formats.md``.

An estimator declares what its file holds once (:class:`Schema`: constructor parameters, fitted values and arrays,
nested estimators) and saves / loads with :func:`save_declared` / :func:`load_declared`, every value checked.
"""
from handsyn.persist.declared import Array, Estimator, Nested, Param, Schema, State, Value, load_declared, save_declared
from handsyn.persist.model_file import MODEL_FORMAT, MODEL_FORMAT_VERSION, LoadedModel, load_model, save_model
from handsyn.persist.sklearn_state import export_estimator, import_estimator

__all__ = [
    "MODEL_FORMAT",
    "MODEL_FORMAT_VERSION",
    "LoadedModel",
    "load_model",
    "save_model",
    "export_estimator",
    "import_estimator",
    "Schema",
    "Param",
    "Value",
    "Array",
    "Estimator",
    "Nested",
    "State",
    "save_declared",
    "load_declared",
]
