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
from handsyn.errors import InputError, ModelFileError

__all__ = ["MODEL_FORMAT", "MODEL_FORMAT_VERSION", "LoadedModel", "save_model", "load_model"]

MODEL_FORMAT = "handsyn-model"
MODEL_FORMAT_VERSION = 1
_MAX_MANIFEST_BYTES = 16 * 1024 * 1024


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
            names = set(zf.namelist())
            if "manifest.json" not in names:
                raise ModelFileError(f"{p}: not a handsyn model file (no manifest.json)")
            if zf.getinfo("manifest.json").file_size > _MAX_MANIFEST_BYTES:
                raise ModelFileError(f"{p}: manifest.json is too large")
            manifest = json.loads(zf.read("manifest.json").decode("utf-8"))
            raw_arrays = zf.read("arrays.npz") if "arrays.npz" in names else None
    except zipfile.BadZipFile as exc:
        what = "not a ZIP archive" if "not a zip file" in str(exc).lower() else "damaged ZIP archive"
        raise ModelFileError(f"{p}: not a handsyn model file, or a damaged one ({what}: {exc})") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ModelFileError(f"{p}: corrupt manifest.json ({exc})") from None
    except (OSError, EOFError, zipfile.LargeZipFile, zlib.error) as exc:
        # zlib.error: the deflated data itself is damaged (bit flips, bad copy), before any CRC check
        raise ModelFileError(f"{p}: corrupt model file ({exc})") from None
    if not isinstance(manifest, dict) or manifest.get("format") != MODEL_FORMAT:
        raise ModelFileError(f"{p}: not a handsyn model file (format is {manifest.get('format')!r})"
                             if isinstance(manifest, dict) else f"{p}: manifest.json is not an object")
    if manifest.get("format_version") != MODEL_FORMAT_VERSION:
        raise ModelFileError(f"{p}: model format version {manifest.get('format_version')!r} is not supported "
                             f"(this handsyn reads version {MODEL_FORMAT_VERSION})")
    if kind is not None and manifest.get("kind") != kind:
        raise ModelFileError(f"{p}: holds a {manifest.get('kind')!r} model, expected {kind!r}")
    kv = manifest.get("kind_version")
    if supported_versions is not None and kv not in supported_versions:
        raise ModelFileError(f"{p}: {manifest.get('kind')!r} version {kv!r} is not supported "
                             f"(supported: {', '.join(map(str, supported_versions))})")
    arrays: dict[str, np.ndarray] = {}
    if raw_arrays is not None:
        try:
            with np.load(io.BytesIO(raw_arrays), allow_pickle=False) as npz:
                arrays = {k: npz[k] for k in npz.files}
        except (ValueError, OSError, zipfile.BadZipFile, EOFError, zlib.error) as exc:
            raise ModelFileError(f"{p}: corrupt arrays.npz ({exc})") from None
    missing = set(manifest.get("arrays", [])) - set(arrays)
    if missing:
        raise ModelFileError(f"{p}: arrays missing from arrays.npz: {', '.join(sorted(missing))}")
    return LoadedModel(kind=str(manifest.get("kind")), kind_version=int(kv) if isinstance(kv, int) else -1,
                       params=dict(manifest.get("params") or {}), arrays=arrays, manifest=manifest)
