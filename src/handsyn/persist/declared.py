"""One persistence for every handsyn estimator: a declaration of what its model file holds, and a generic save/load.

A class declares its file once, as a :class:`Schema`: the constructor parameters (:class:`Param`, read with
``get_params()``), the fitted ``*_`` attributes kept as JSON values (:class:`Value`) or as arrays (:class:`Array`,
with their dtype kind and rank), nested whitelisted scikit-learn estimators (:class:`Estimator`, through
:mod:`handsyn.persist.sklearn_state`) and nested handsyn objects with their own schema (:class:`Nested`). Then
:func:`save_declared` writes the :mod:`handsyn.persist` container (atomic, no pickle) and :func:`load_declared`
reads it back, checking

* every key: one missing (without a declared default), or one the schema does not know, is refused;
* every value: JSON values by their check (a small vocabulary: :func:`number`, :func:`text`, :func:`names`, ...),
  arrays by dtype kind and rank (NaN / inf and object arrays are refused by the container already);
* the object as a whole: the schema's ``finish`` hook checks the fields against each other and rebuilds derived
  state.

A bad file is one :class:`~handsyn.errors.ModelFileError` ``"<file>: malformed <kind> file ('<key>' <problem>)"``
(an array: ``"<file>: array '<key>' ..."``; a cross-field problem: the ``finish`` hook's words). The layout is flat: a
field's key is its attribute name without the trailing ``_`` unless declared otherwise, which is the layout the
hand-written loaders already wrote, so their files (kind versions unchanged) keep loading.

Why not ``skops.io``: it persists the whole ``__dict__`` of trusted types, so a loaded object is only as checked as
its types; handsyn wants each value's dtype, rank and cross-field consistency checked on load, one error naming
file and key, and its existing files (the shipped ``common`` model among them) readable unchanged. The idea kept
from it: a declared list of what may be built, nothing outside it.
"""
from __future__ import annotations

import copy
import os
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Union

import numpy as np

from handsyn.errors import InputError, ModelFileError, excerpt, finite_float, shorten
from handsyn.persist.model_file import load_model, save_model
from handsyn.persist.sklearn_state import export_estimator, import_estimator

__all__ = ["Schema", "Param", "Value", "Array", "Estimator", "Nested", "State", "save_declared", "load_declared",
           "REQUIRED", "KIND_VERSION", "number", "text", "flag", "names", "json_object", "any_of", "optional", "list_of"]

Check = Callable[[Any], Any]   # a JSON value -> the value to use; raises ValueError("must be ..., got ...")


class _Required:
    def __repr__(self) -> str:
        return "REQUIRED"


#: Default of a field every file must hold.
REQUIRED: Any = _Required()

#: Key of the file's kind version in the values a schema's ``build`` is given.
KIND_VERSION = "__kind_version__"


# -- value checks ---------------------------------------------------------------------------------------------
def number(*, positive: bool = False, low: float | None = None, high: float | None = None,
           integer: bool = False) -> Check:
    """A finite number (an integer when ``integer``), ``> 0`` when ``positive``, within ``[low, high]``."""
    what = ("a positive " if positive else "a ") + ("integer" if integer else "number")
    if low is not None or high is not None:
        what += f" in [{'-inf' if low is None else low}, {'inf' if high is None else high}]"

    def check(v: Any) -> Any:
        f = finite_float(v)
        if f is None or (integer and not isinstance(v, int)) or (positive and f <= 0) \
                or (low is not None and f < low) or (high is not None and f > high):
            raise ValueError(f"must be {what}, got {excerpt(v)}")
        return int(v) if integer else f
    return check


def text(*choices: str) -> Check:
    """A string; one of ``choices`` when given."""
    def check(v: Any) -> Any:
        if not isinstance(v, str) or (choices and v not in choices):
            want = " or ".join(map(repr, choices)) if choices else "a string"
            raise ValueError(f"must be {want}, got {excerpt(v)}")
        return v
    return check


def flag() -> Check:
    """``true`` or ``false``."""
    def check(v: Any) -> Any:
        if not isinstance(v, bool):
            raise ValueError(f"must be true or false, got {excerpt(v)}")
        return v
    return check


def names(*, distinct: bool = False, nonempty: bool = False, as_tuple: bool = False) -> Check:
    """A list of strings (names)."""
    def check(v: Any) -> Any:
        if not isinstance(v, list) or not all(isinstance(s, str) for s in v) or (nonempty and not v) \
                or (distinct and len(set(v)) != len(v)):
            raise ValueError(f"must be a list of {'distinct ' if distinct else ''}names, got {excerpt(v)}")
        return tuple(v) if as_tuple else list(v)
    return check


def json_object() -> Check:
    """A JSON object (dict); its content is the class's to check."""
    def check(v: Any) -> Any:
        if not isinstance(v, dict):
            raise ValueError(f"must be an object, got {excerpt(v)}")
        return dict(v)
    return check


def optional(inner: Check) -> Check:
    """``null`` or a value ``inner`` accepts."""
    def check(v: Any) -> Any:
        if v is None:
            return None
        try:
            return inner(v)
        except ValueError as exc:
            raise ValueError(f"{exc} (or null)") from None
    return check


def any_of(*checks: Check) -> Check:
    """The first of ``checks`` that accepts the value."""
    def check(v: Any) -> Any:
        problems = []
        for c in checks:
            try:
                return c(v)
            except ValueError as exc:
                problems.append(str(exc).split(", got ")[0].removeprefix("must be "))
        raise ValueError(f"must be {' or '.join(problems)}, got {excerpt(v)}")
    return check


def list_of(inner: Check, *, max_len: int = 100_000) -> Check:
    """A list whose every item ``inner`` accepts (the first bad item is named)."""
    def check(v: Any) -> Any:
        if not isinstance(v, list) or len(v) > max_len:
            raise ValueError(f"must be a list (at most {max_len} items), got {excerpt(v)}")
        out = []
        for i, item in enumerate(v):
            try:
                out.append(inner(item))
            except ValueError as exc:
                raise ValueError(f"item {i}: {exc}") from None
        return out
    return check


# -- declarations ---------------------------------------------------------------------------------------------
def _default_key(attr: str) -> str:
    return attr[:-1] if attr.endswith("_") and not attr.endswith("__") else attr


@dataclass(frozen=True)
class Param:
    """A constructor parameter, stored as JSON under ``key`` (default: its name).

    ``aliases``: older keys still read. ``default``: the value for files written before the key existed.
    ``get``: how to read it from the object (default ``get_params()[name]``, or the attribute).
    """

    name: str
    check: Check
    key: str | None = None
    aliases: tuple[str, ...] = ()
    default: Any = REQUIRED
    get: Callable[[Any], Any] | None = None

    @property
    def file_key(self) -> str:
        return self.key or self.name


@dataclass(frozen=True)
class Value:
    """A fitted attribute stored as JSON under ``key`` (default: the name without its trailing ``_``).

    ``attr`` None: a value that is no attribute (e.g. the training record), read by the schema's ``build``.
    ``encode``: the value as JSON (default: the value itself, NumPy scalars and arrays made plain).
    """

    attr: str | None
    check: Check
    key: str | None = None
    aliases: tuple[str, ...] = ()
    default: Any = REQUIRED
    get: Callable[[Any], Any] | None = None
    encode: Callable[[Any], Any] | None = None

    @property
    def file_key(self) -> str:
        assert self.key or self.attr
        return self.key or _default_key(self.attr or "")


_KINDS = {"f": ("fiu", np.float64, "numbers"), "i": ("iu", np.int64, "integers"), "U": ("U", str, "strings"),
          "b": ("b", bool, "booleans")}


@dataclass(frozen=True)
class Array:
    """A fitted array attribute stored in ``arrays.npz`` under ``key``, of dtype kind ``kind`` and rank ``ndim``.

    ``kind``: ``"f"`` float64 (integers accepted and converted), ``"i"`` int64, ``"U"`` strings, ``"b"`` bool.
    """

    attr: str | None
    kind: str
    ndim: int
    key: str | None = None
    default: Any = REQUIRED
    get: Callable[[Any], Any] | None = None

    def __post_init__(self) -> None:
        if self.kind not in _KINDS:
            raise ValueError(f"Array {self.attr!r}: kind must be one of {', '.join(_KINDS)}")

    @property
    def file_key(self) -> str:
        assert self.key or self.attr
        return self.key or _default_key(self.attr or "")


@dataclass(frozen=True)
class Estimator:
    """A fitted scikit-learn estimator of :data:`~handsyn.persist.sklearn_state.SUPPORTED_ESTIMATORS` (or a
    pipeline of them): its description as JSON under ``key``, its arrays prefixed ``key + "."``."""

    attr: str
    key: str | None = None
    classifier: bool = False
    get: Callable[[Any], Any] | None = None

    @property
    def file_key(self) -> str:
        return self.key or _default_key(self.attr)


@dataclass(frozen=True)
class Nested:
    """A handsyn object with its own :class:`Schema`, stored with its keys prefixed by ``prefix`` (``""``: flat,
    its keys beside the parent's). ``param``: it is a constructor parameter of the parent (else an attribute)."""

    attr: str
    schema: Schema
    prefix: str = ""
    param: bool = True
    get: Callable[[Any], Any] | None = None


@dataclass(frozen=True)
class State:
    """A fitted object that writes and reads its own state (``to_state`` / ``from_state`` style): its JSON
    description under ``key`` and its arrays under the names it chooses (e.g. a dynamic model's classifier, whose
    class the ``method`` parameter picks).

    ``export(obj) -> (spec, arrays)``: ``spec`` None writes no key (a part the object may lack).
    ``restore(spec, arrays, values, path) -> obj``: ``spec`` is None when the key is absent; ``arrays`` are all
    the file's arrays; ``values``: the fields decoded before this one. It checks what it reads; its
    ModelFileError / InputError / ValueError name the problem. An array no other field declares must be one a
    restored part writes again (it is re-exported at load).
    """

    attr: str
    key: str
    export: Callable[[Any], tuple[Any, dict[str, np.ndarray]]]
    restore: Callable[[Any, Mapping[str, np.ndarray], dict[str, Any], Any], Any]
    get: Callable[[Any], Any] | None = None

    @property
    def file_key(self) -> str:
        return self.key


Field = Union[Param, Value, Array, Estimator, Nested, State]


@dataclass(frozen=True)
class Schema:
    """What a model file of one class holds, and how the object is rebuilt.

    Parameters
    ----------
    cls : type
        The class.
    kind, version : str, int
        Model kind and the kind's layout version written; ``versions``: the versions read (default: ``version``).
    fields : sequence of Param, Value, Array, Estimator, Nested
    build : callable, optional
        ``build(values) -> obj`` from the checked values keyed by attribute / parameter name (the file keys of
        attribute-less :class:`Value` fields), and the file's kind version under :data:`KIND_VERSION` (for a
        layout whose older versions lack keys); default ``cls(**params)`` and ``setattr`` of each fitted field.
    finish : callable, optional
        ``finish(obj)``: the cross-field checks and derived state. Raises ``ValueError`` / ``InputError`` with
        the problem (the file's name is added), or a ModelFileError.
    label : str, optional
        The words before a problem in parentheses (default ``"malformed <kind> file"``): a class whose files'
        errors were worded otherwise before keeps its words.
    words : callable, optional
        ``words(key, value, problem) -> str``: the message (after ``"<file>: "``) of a JSON key whose value is
        refused (``value`` is :data:`REQUIRED` when the key is missing); default
        ``"<label> ('<key>' <problem>)"``.
    """

    cls: type
    kind: str
    version: int
    fields: tuple[Field, ...]
    versions: tuple[int, ...] = ()
    build: Callable[[dict[str, Any]], Any] | None = None
    finish: Callable[[Any], None] | None = None
    label: str | None = None
    words: Callable[[str, Any, str], str] | None = None

    @property
    def error_label(self) -> str:
        return self.label or f"malformed {self.kind} file"

    def __post_init__(self) -> None:   # JSON keys and array names are two namespaces (a parameter and an array
        keys = [(k, how == "array") for k, how in self.file_keys()]   # may share a name, as EMG's deadzone does)
        dup = sorted({k for k, a in keys if keys.count((k, a)) > 1})
        if dup:
            raise ValueError(f"schema {self.kind!r}: keys declared twice: {', '.join(dup)}")

    def file_keys(self, prefix: str = "") -> list[tuple[str, str]]:
        """(file key, ``"json"`` | ``"array"`` | ``"estimator"``) of every field (and alias), nested ones
        flattened."""
        out: list[tuple[str, str]] = []
        for f in self.fields:
            if isinstance(f, Nested):
                out += f.schema.file_keys(prefix + f.prefix)
            elif isinstance(f, Array):
                out.append((prefix + f.file_key, "array"))
            elif isinstance(f, Estimator):
                out.append((prefix + f.file_key, "estimator"))
            elif isinstance(f, State):
                out.append((prefix + f.file_key, "state"))
            else:
                out += [(prefix + k, "json") for k in (f.file_key, *f.aliases)]
        return out


# -- save -----------------------------------------------------------------------------------------------------
def _plain(v: Any) -> Any:
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, Mapping):
        return {str(k): _plain(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    return v


def _read(obj: Any, f: Field) -> Any:
    if f.get is not None:
        return f.get(obj)
    if isinstance(f, Param) and hasattr(obj, "get_params"):
        return obj.get_params(deep=False)[f.name]
    return getattr(obj, f.name if isinstance(f, Param) else f.attr)  # type: ignore[arg-type]


def _collect(obj: Any, schema: Schema, prefix: str, values: Mapping[str, Any], params: dict[str, Any],
             arrays: dict[str, np.ndarray]) -> None:
    for f in schema.fields:
        if isinstance(f, Nested):
            _collect(_read(obj, f), f.schema, prefix + f.prefix, values, params, arrays)
            continue
        key = prefix + f.file_key
        if key in values:
            v = values[key]
        elif f.get is not None:
            v = f.get(obj)
        elif getattr(f, "attr", "") is None:   # no attribute: given to save_declared, or its default
            if f.default is REQUIRED:  # type: ignore[union-attr]
                raise TypeError(f"{schema.kind}: give the value of {key!r} to save_declared")
            v = f.default  # type: ignore[union-attr]
        else:
            v = _read(obj, f)
        if isinstance(f, Array):
            arrays[key] = np.asarray(v).astype(_KINDS[f.kind][1])
        elif isinstance(f, State):
            spec, state_arrays = f.export(v)
            if spec is not None:
                params[key] = _plain(spec)
            arrays.update(state_arrays)
        elif isinstance(f, Estimator):
            params[key], est_arrays = export_estimator(v, key)
            arrays.update(est_arrays)
        else:
            params[key] = _plain(f.encode(v) if isinstance(f, Value) and f.encode is not None else v)


def save_declared(obj: Any, path: str | os.PathLike[str], schema: Schema, **values: Any) -> Path:
    """Write ``obj``'s model file as ``schema`` declares it (atomic, pickle-free).

    ``values``: file keys whose value is given here instead of read from the object (e.g. a training record).
    """
    unknown = set(values) - {k for k, _ in schema.file_keys()}
    if unknown:
        raise TypeError(f"{schema.kind}: no field with key {', '.join(sorted(unknown))}")
    params: dict[str, Any] = {}
    arrays: dict[str, np.ndarray] = {}
    _collect(obj, schema, "", values, params, arrays)
    return save_model(path, schema.kind, schema.version, params, arrays)


# -- load -----------------------------------------------------------------------------------------------------
def _bad(path: Any, schema: Schema, key: str, problem: str, value: Any = REQUIRED) -> ModelFileError:
    if schema.words is not None:
        return ModelFileError(f"{path}: {schema.words(key, value, problem)}")
    return ModelFileError(f"{path}: {schema.error_label} ({excerpt(key)} {shorten(problem, 300)})")


def _array(a: np.ndarray, f: Array, key: str, path: Any) -> np.ndarray:
    kinds, dtype, desc = _KINDS[f.kind]
    if a.dtype.kind not in kinds or a.ndim != f.ndim:
        raise ModelFileError(f"{path}: array {key!r} has dtype {a.dtype} and shape {a.shape}, expected a "
                             f"{f.ndim}-D array of {desc}")
    return a.astype(dtype) if f.kind != "U" else a


def _decode(schema: Schema, prefix: str, params: Mapping[str, Any], arrays: Mapping[str, np.ndarray],
            path: Any, version: int) -> Any:
    values: dict[str, Any] = {KIND_VERSION: version}
    for f in schema.fields:
        if isinstance(f, Nested):
            values[f.attr] = _decode(f.schema, prefix + f.prefix, params, arrays, path, version)
            continue
        key = prefix + f.file_key
        if isinstance(f, Array):
            if key in arrays:
                v: Any = _array(arrays[key], f, key, path)
            elif f.default is REQUIRED:
                raise ModelFileError(f"{path}: no array {key!r} (a {schema.kind} model holds it)")
            else:
                v = copy.deepcopy(f.default)
            name = f.attr or key
        elif isinstance(f, State):
            try:
                v = f.restore(params.get(key), arrays, values, path)
            except ModelFileError as exc:
                raise exc if str(path) in str(exc) else ModelFileError(f"{path}: {schema.error_label} ({exc})") \
                    from None
            except InputError as exc:
                raise ModelFileError(f"{path}: {shorten(str(exc), 300)}") from None
            except (ValueError, TypeError, KeyError, IndexError, OverflowError, AttributeError) as exc:
                raise ModelFileError(f"{path}: {schema.error_label} ({type(exc).__name__}: "
                                     f"{shorten(str(exc), 300)})") from None
            name = f.attr
        elif isinstance(f, Estimator):
            if key not in params:
                raise _bad(path, schema, key, "is missing (an estimator)")
            try:
                v = import_estimator(params[key], dict(arrays), key, classifier=f.classifier)
            except ModelFileError as exc:
                raise ModelFileError(f"{path}: {schema.error_label} ({exc})") from None
            name = f.attr
        else:
            found = [k for k in (f.file_key, *f.aliases) if prefix + k in params]
            if found:
                key = prefix + found[0]
                try:
                    v = f.check(params[key])
                except (ValueError, TypeError, OverflowError) as exc:
                    raise _bad(path, schema, key, str(exc), params[key]) from None
            elif f.default is REQUIRED:
                raise _bad(path, schema, key, "is missing")
            else:
                v = copy.deepcopy(f.default)
            name = f.name if isinstance(f, Param) else (f.attr or f.file_key)
        values[name] = v
    try:
        obj = schema.build(values) if schema.build is not None else _default_build(schema, values)
        if schema.finish is not None:
            schema.finish(obj)
    except ModelFileError as exc:
        raise exc if str(path) in str(exc) else ModelFileError(f"{path}: {exc}") from None
    except InputError as exc:   # the class's own parameter checks: their message names the parameter
        raise ModelFileError(f"{path}: {shorten(str(exc), 300)}") from None
    except (ValueError, TypeError, KeyError, IndexError) as exc:   # values that do not fit together
        msg = str(exc) if isinstance(exc, ValueError) else f"{type(exc).__name__}: {exc}"
        raise ModelFileError(f"{path}: {schema.error_label} ({shorten(msg, 300)})") from None
    return obj


def _default_build(schema: Schema, values: dict[str, Any]) -> Any:
    params = {f.name: values[f.name] for f in schema.fields if isinstance(f, Param)}
    params.update({f.attr: values[f.attr] for f in schema.fields if isinstance(f, Nested) and f.param})
    obj = schema.cls(**params)
    for f in schema.fields:
        if isinstance(f, Param) or (isinstance(f, Nested) and f.param) or f.attr is None:
            continue
        setattr(obj, f.attr, values[f.attr])
    return obj


def _check_keys(schema: Schema, params: Mapping[str, Any], arrays: Mapping[str, np.ndarray], path: Any) -> None:
    """Refuse keys and arrays the schema does not declare (an estimator's arrays are checked by name below)."""
    declared = schema.file_keys()
    json_keys = {k for k, how in declared if how in ("json", "estimator", "state")}
    array_keys = {k for k, how in declared if how == "array"}
    estimators = [k for k, how in declared if how == "estimator"]
    for k in params:
        if k not in json_keys:
            raise ModelFileError(f"{path}: {schema.error_label} ({excerpt(k)} is not a field of a {schema.kind} "
                                 f"model (fields: {shorten(', '.join(sorted(json_keys)), 200)}))")
    if any(how == "state" for _, how in declared):
        return   # a part with its own state names its arrays: checked once it is rebuilt (_check_state_arrays)
    for k in arrays:
        if k not in array_keys and not any(k.startswith(e + ".") for e in estimators):
            raise ModelFileError(f"{path}: array {excerpt(k)} is not part of a {schema.kind} model")


def _check_estimator_arrays(obj: Any, schema: Schema, arrays: Mapping[str, np.ndarray], path: Any,
                            prefix: str = "") -> None:
    """Every array under an estimator's prefix is one the rebuilt estimator would write again."""
    for f in schema.fields:
        if isinstance(f, Nested):
            _check_estimator_arrays(_read(obj, f), f.schema, arrays, path, prefix + f.prefix)
        elif isinstance(f, Estimator):
            key = prefix + f.file_key
            want = set(export_estimator(_read(obj, f), key)[1])
            extra = sorted(k for k in arrays if k.startswith(key + ".") and k not in want)
            if extra:
                raise ModelFileError(f"{path}: array {excerpt(extra[0])} is not part of estimator {key!r}")


def _state_arrays(obj: Any, schema: Schema, arrays: Mapping[str, np.ndarray], path: Any) -> None:
    """With :class:`State` fields: every array is declared, or an estimator's, or one a restored part writes."""
    declared = schema.file_keys()
    if not any(how == "state" for _, how in declared):
        return
    known = {k for k, how in declared if how == "array"}
    estimators = [k for k, how in declared if how == "estimator"]
    for f in schema.fields:
        if isinstance(f, State):
            part = _read(obj, f)
            if part is not None:
                known |= set(f.export(part)[1])
    for k in arrays:
        if k not in known and not any(k.startswith(e + ".") for e in estimators):
            raise ModelFileError(f"{path}: array {excerpt(k)} is not part of a {schema.kind} model")


def load_declared(path: str | os.PathLike[str], schema: Schema) -> Any:
    """Read a model file written by :func:`save_declared` (or by the hand-written savers it replaces).

    Raises
    ------
    InputError
        The file does not exist.
    ModelFileError
        Not a model of ``schema.kind``, an unsupported version, or a key that is missing, unknown or holds a value
        of the wrong type, dtype or shape, or values that do not fit together; the message names file and key.
    """
    m = load_model(path, kind=schema.kind, supported_versions=schema.versions or (schema.version,))
    _check_keys(schema, m.params, m.arrays, path)
    obj = _decode(schema, "", m.params, m.arrays, path, m.kind_version)
    _check_estimator_arrays(obj, schema, m.arrays, path)
    _state_arrays(obj, schema, m.arrays, path)
    return obj
