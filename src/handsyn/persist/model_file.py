"""Read and write the handsyn model container (ZIP of ``manifest.json`` + ``arrays.npz``)."""
from __future__ import annotations

import datetime as _dt
import io
import json
import os
import zipfile
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from handsyn import __version__
from handsyn.atomic import atomic_path
from handsyn.errors import InputError, ModelFileError, excerpt, shorten

__all__ = ["MODEL_FORMAT", "MODEL_FORMAT_VERSION", "LoadedModel", "save_model", "load_model",
           "MAX_MANIFEST_BYTES", "MAX_ARRAYS_BYTES", "MAX_JSON_DEPTH"]

MODEL_FORMAT = "handsyn-model"
MODEL_FORMAT_VERSION = 1
# Limits checked before anything is decompressed or allocated (a model file is KB to a few MB).
MAX_MANIFEST_BYTES = 4 * 1024 * 1024
MAX_ARRAYS_BYTES = 128 * 1024 * 1024   # all arrays together, uncompressed
MAX_JSON_DEPTH = 32
_MEMBERS = ("manifest.json", "arrays.npz")
_COMPRESSIONS = (zipfile.ZIP_STORED, zipfile.ZIP_DEFLATED)
_ARRAY_KINDS = "biufU"  # bool, int, uint, float, unicode: no object, void/structured, bytes, datetime, complex
# manifest field -> (types, description)
_MANIFEST_FIELDS: dict[str, tuple[tuple[type, ...], str]] = {
    "format": ((str,), "a string"), "format_version": ((int,), "an integer"), "kind": ((str,), "a string"),
    "kind_version": ((int,), "an integer"), "handsyn_version": ((str,), "a string"),
    "created": ((str,), "a string"), "arrays": ((list,), "a list of array names"),
    "params": ((dict,), "an object"),
}


@dataclass
class LoadedModel:
    """The content of a model file.

    Attributes
    ----------
    kind : str
        What the model is, e.g. ``"static-gesture-classifier"``.
    kind_version : int
        Version of that kind's layout; readers refuse versions they do not know.
    params : dict
        JSON parameters (hyper-parameters, class names, joint names, ...).
    arrays : dict of str to ndarray
        Learned numeric state.
    manifest : dict
        The whole manifest, including ``created`` and ``handsyn_version``.
    """

    kind: str
    kind_version: int
    params: dict[str, Any]
    arrays: dict[str, np.ndarray] = field(default_factory=dict)
    manifest: dict[str, Any] = field(default_factory=dict)


def _jsonable(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        raise TypeError("put arrays in `arrays`, not in `params`")
    return obj


def save_model(path: str | os.PathLike[str], kind: str, kind_version: int, params: dict[str, Any],
               arrays: dict[str, np.ndarray] | None = None) -> Path:
    """Write a model file atomically.

    Parameters
    ----------
    path : path-like
        Destination; written to a temporary file first, then renamed, so a failure never leaves half a model.
    kind : str
        Model kind, checked again by :func:`load_model`.
    kind_version : int
        Version of the kind's layout.
    params : dict
        JSON-serialisable parameters.
    arrays : dict of str to ndarray, optional
        Numeric arrays (object dtype is refused).

    Returns
    -------
    Path
        The written path.
    """
    arrays = dict(arrays or {})
    for name, arr in arrays.items():
        arr = np.asarray(arr)
        if arr.dtype == object:
            raise TypeError(f"array {name!r} has object dtype; model files hold numeric or string arrays only")
        arrays[name] = arr
    manifest = {
        "format": MODEL_FORMAT,
        "format_version": MODEL_FORMAT_VERSION,
        "kind": kind,
        "kind_version": int(kind_version),
        "handsyn_version": __version__,
        "created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "arrays": sorted(arrays),
        "params": _jsonable(params),
    }
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)
    dest = Path(path)
    with atomic_path(dest, suffix=".tmp") as tmp:
        with zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_DEFLATED) as zf:
            zf.writestr("manifest.json", json.dumps(manifest, indent=2, allow_nan=False))
            zf.writestr("arrays.npz", buf.getvalue())
    return dest


def load_model(path: str | os.PathLike[str], kind: str | None = None,
               supported_versions: tuple[int, ...] | None = None) -> LoadedModel:
    """Read a model file written by :func:`save_model`.

    Parameters
    ----------
    path : path-like
        The model file.
    kind : str, optional
        Expected kind; a different one raises :class:`~handsyn.errors.ModelFileError`.
    supported_versions : tuple of int, optional
        Kind versions the caller can read.

    Raises
    ------
    InputError
        The file does not exist.
    ModelFileError
        The file is not a handsyn model, is corrupt, or is of another kind or an unsupported version.
    """
    p = Path(path)
    if not p.is_file():
        raise InputError(f"{p}: model file not found")
    try:
        with zipfile.ZipFile(p) as zf:
            infos = _check_members(zf, p, _MEMBERS, required=("manifest.json",))
            if infos["manifest.json"].file_size > MAX_MANIFEST_BYTES:
                raise ModelFileError(f"{p}: manifest.json is larger than {MAX_MANIFEST_BYTES // 2 ** 20} MB")
            manifest = _parse_json(zf.read("manifest.json"), p)
            arrays_info = infos.get("arrays.npz")
            if arrays_info is not None and arrays_info.file_size > MAX_ARRAYS_BYTES + 2 ** 20:
                raise ModelFileError(f"{p}: arrays.npz is larger than the {MAX_ARRAYS_BYTES // 2 ** 20} MB limit")
            raw_arrays = zf.read("arrays.npz") if arrays_info is not None else None
    except zipfile.BadZipFile as exc:
        what = "not a ZIP archive" if "not a zip file" in str(exc).lower() else "damaged ZIP archive"
        raise ModelFileError(f"{p}: not a handsyn model file, or a damaged one ({what}: {exc})") from None
    except (OSError, EOFError, zipfile.LargeZipFile, zlib.error, NotImplementedError, RuntimeError) as exc:
        # zlib.error: the deflated data itself is damaged (bit flips, bad copy), before any CRC check;
        # NotImplementedError / RuntimeError: compression or encryption zipfile cannot read (refused above too)
        raise ModelFileError(f"{p}: corrupt model file ({exc})") from None
    _check_manifest(manifest, p)
    if kind is not None and manifest["kind"] != kind:
        raise ModelFileError(f"{p}: holds a {excerpt(manifest['kind'])} model, expected {kind!r}")
    kv = manifest["kind_version"]
    if supported_versions is not None and kv not in supported_versions:
        raise ModelFileError(f"{p}: {excerpt(manifest['kind'])} version {excerpt(kv)} is not supported "
                             f"(supported: {', '.join(map(str, supported_versions))})")
    arrays = _read_arrays(raw_arrays, p) if raw_arrays is not None else {}
    missing = set(manifest.get("arrays", [])) - set(arrays)
    if missing:
        raise ModelFileError(f"{p}: arrays missing from arrays.npz: {excerpt(', '.join(sorted(missing)), 200)}")
    return LoadedModel(kind=manifest["kind"], kind_version=kv, params=manifest["params"], arrays=arrays,
                       manifest=manifest)


def _check_members(zf: zipfile.ZipFile, p: Path, allowed: tuple[str, ...] | None, required: tuple[str, ...] = (),
                   what: str = "model file") -> dict[str, zipfile.ZipInfo]:
    """Member whitelist, no duplicates, no encryption, stored or deflated only; returns name -> info."""
    infos: dict[str, zipfile.ZipInfo] = {}
    for info in zf.infolist():
        name = info.filename
        if allowed is not None and name not in allowed:
            raise ModelFileError(f"{p}: unexpected member {excerpt(name)} in the {what} "
                                 f"(a model file holds {' and '.join(allowed)})")
        if name in infos:
            raise ModelFileError(f"{p}: member {excerpt(name)} appears twice in the {what}")
        if info.flag_bits & 0x1:
            raise ModelFileError(f"{p}: member {excerpt(name)} of the {what} is encrypted; handsyn model files "
                                 "are never encrypted")
        if info.compress_type not in _COMPRESSIONS:
            raise ModelFileError(f"{p}: member {excerpt(name)} of the {what} uses compression method "
                                 f"{info.compress_type}; handsyn writes stored or deflated members only")
        infos[name] = info
    for name in required:
        if name not in infos:
            raise ModelFileError(f"{p}: not a handsyn model file (no {name})")
    return infos


def _reject_constant(name: str) -> Any:
    raise ValueError(f"{name} is not valid JSON")


def _parse_json(raw: bytes, p: Path) -> Any:
    """The manifest: UTF-8 JSON, no NaN/Infinity, nested at most :data:`MAX_JSON_DEPTH` deep."""
    try:
        obj = json.loads(raw.decode("utf-8"), parse_constant=_reject_constant)
    except RecursionError:
        raise ModelFileError(f"{p}: manifest.json nests deeper than {MAX_JSON_DEPTH} levels") from None
    except (json.JSONDecodeError, UnicodeDecodeError, ValueError) as exc:
        raise ModelFileError(f"{p}: corrupt manifest.json ({shorten(str(exc))})") from None
    stack = [(obj, 1)]
    while stack:
        node, depth = stack.pop()
        if depth > MAX_JSON_DEPTH:
            raise ModelFileError(f"{p}: manifest.json nests deeper than {MAX_JSON_DEPTH} levels")
        if isinstance(node, dict):
            stack.extend((v, depth + 1) for v in node.values())
        elif isinstance(node, list):
            stack.extend((v, depth + 1) for v in node)
    return obj


def _check_manifest(manifest: Any, p: Path) -> None:
    """Types of every manifest field, the format and its version."""
    if not isinstance(manifest, dict):
        raise ModelFileError(f"{p}: manifest.json is not an object")
    if manifest.get("format") != MODEL_FORMAT:
        raise ModelFileError(f"{p}: not a handsyn model file (format is {excerpt(manifest.get('format'))})")
    if manifest.get("format_version") != MODEL_FORMAT_VERSION or isinstance(manifest.get("format_version"), bool):
        raise ModelFileError(f"{p}: model format version {excerpt(manifest.get('format_version'))} is not "
                             f"supported (this handsyn reads version {MODEL_FORMAT_VERSION})")
    for key, (types, desc) in _MANIFEST_FIELDS.items():
        if key in ("handsyn_version", "created", "arrays") and key not in manifest:
            continue  # informational / optional
        v = manifest.get(key)
        if not isinstance(v, types) or isinstance(v, bool):
            raise ModelFileError(f"{p}: manifest field {key!r} must be {desc}, got {excerpt(v)}")
    if not all(isinstance(a, str) for a in manifest.get("arrays", [])):
        raise ModelFileError(f"{p}: manifest field 'arrays' must be a list of array names")


def _read_arrays(raw: bytes, p: Path) -> dict[str, np.ndarray]:
    """Read ``arrays.npz`` checking every ``.npy`` header (dtype, shape, size) before allocating anything."""
    out: dict[str, np.ndarray] = {}
    total = 0
    try:
        with zipfile.ZipFile(io.BytesIO(raw)) as zf:
            infos = _check_members(zf, p, None, what="arrays.npz")
            for name, info in infos.items():
                if not name.endswith(".npy") or name.startswith("/") or ".." in name:
                    raise ModelFileError(f"{p}: arrays.npz holds {excerpt(name)}, not a .npy array")
                with zf.open(info) as fh:
                    version = np.lib.format.read_magic(fh)
                    if version == (1, 0):
                        shape, _, dtype = np.lib.format.read_array_header_1_0(fh)
                    elif version == (2, 0):
                        shape, _, dtype = np.lib.format.read_array_header_2_0(fh)
                    else:
                        raise ValueError(f".npy format version {version} (handsyn writes 1.0)")
                    key = name[:-4]
                    if dtype.kind not in _ARRAY_KINDS or dtype.hasobject or dtype.fields is not None:
                        raise ModelFileError(f"{p}: array {excerpt(key)} has dtype {excerpt(str(dtype))}; model "
                                             "arrays are numbers or strings")
                    nbytes = int(np.prod(shape, dtype=object)) * dtype.itemsize
                    total += nbytes
                    if total > MAX_ARRAYS_BYTES:
                        raise ModelFileError(f"{p}: arrays need more than {MAX_ARRAYS_BYTES // 2 ** 20} MB")
                    if nbytes > info.file_size:
                        raise ModelFileError(f"{p}: array {excerpt(key)} is truncated")
                with zf.open(info) as fh:
                    out[key] = np.lib.format.read_array(fh, allow_pickle=False)
    except ModelFileError:
        raise
    except (ValueError, OSError, zipfile.BadZipFile, EOFError, zlib.error, NotImplementedError, RuntimeError,
            zipfile.LargeZipFile, SyntaxError, TypeError) as exc:
        # SyntaxError / TypeError / ValueError: a damaged .npy header (it is a Python literal, parsed safely)
        raise ModelFileError(f"{p}: corrupt arrays.npz ({shorten(str(exc))})") from None
    for key, a in out.items():
        if a.dtype.kind == "f" and not np.isfinite(a).all():
            raise ModelFileError(f"{p}: array {excerpt(key)} holds NaN or infinite values")
    return out
