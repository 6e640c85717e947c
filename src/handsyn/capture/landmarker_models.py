"""Find the MediaPipe hand landmarker model (``hand_landmarker.task``) without any network access.

Search order
------------
1. an explicit path (``--model PATH`` on the command line, ``model_path=`` in Python);
2. the environment variable ``HANDSYN_HAND_MODEL``;
3. the copy shipped inside handsyn (``handsyn/capture/models/hand_landmarker.task``, Apache-2.0, see the
   ``NOTICE.md`` and licence beside it), so ``pip install handsyn`` works offline with no extra step.

The first candidate that is set is the one used: a wrong explicit path or a wrong ``HANDSYN_HAND_MODEL`` is an
error, never silently skipped. The file's SHA-256 must equal :data:`MODEL_SHA256` (Google's official float16
bundle, version 1), so a truncated download or a different model cannot be loaded by mistake.
"""
from __future__ import annotations

import hashlib
import os
from pathlib import Path

from handsyn.errors import ModelNotFoundError

__all__ = ["MODEL_SHA256", "MODEL_ENV_VAR", "MODEL_FILENAME", "INSTALL_HINT", "SHIPPED_MODEL_PATH",
           "resolve_model_path", "file_sha256", "installed_model_path"]

MODEL_SHA256 = "fbc2a30080c3c557093b5ddfc334698132eb341044ccee322ccf8bcf3607cde1"
MODEL_ENV_VAR = "HANDSYN_HAND_MODEL"
MODEL_FILENAME = "hand_landmarker.task"
SHIPPED_MODEL_PATH = Path(__file__).resolve().parent / "models" / MODEL_FILENAME
INSTALL_HINT = (f"reinstall handsyn (`pip install --force-reinstall handsyn`; its package ships {MODEL_FILENAME}),"
                f" or set {MODEL_ENV_VAR}=/path/to/{MODEL_FILENAME}, or pass --model PATH")

# (path, size, mtime_ns) -> sha256, so a long session hashes the 7.8 MB file once
_HASH_CACHE: dict[tuple[str, int, int], str] = {}


def file_sha256(path: str | os.PathLike[str]) -> str:
    """Hex SHA-256 of a file, read in 1 MiB blocks (cached by path, size and modification time)."""
    p = Path(path)
    st = p.stat()
    key = (str(p.resolve()), st.st_size, st.st_mtime_ns)
    if key not in _HASH_CACHE:
        h = hashlib.sha256()
        with open(p, "rb") as f:
            for block in iter(lambda: f.read(1 << 20), b""):
                h.update(block)
        _HASH_CACHE[key] = h.hexdigest()
    return _HASH_CACHE[key]


def installed_model_path() -> Path | None:
    """Path of the model shipped inside handsyn, or None when it is missing from this installation."""
    return SHIPPED_MODEL_PATH if SHIPPED_MODEL_PATH.is_file() else None


def _check(path: Path, origin: str, expected_sha256: str | None) -> Path:
    if not path.exists():
        raise ModelNotFoundError(f"hand landmarker model not found: {path} (from {origin}) does not exist;"
                                 f" {INSTALL_HINT}")
    if path.is_dir():
        cand = path / MODEL_FILENAME
        if not cand.is_file():
            raise ModelNotFoundError(f"hand landmarker model not found: {path} (from {origin}) is a folder without"
                                     f" {MODEL_FILENAME}; {INSTALL_HINT}")
        path = cand
    if expected_sha256 is not None:
        digest = file_sha256(path)
        if digest != expected_sha256.lower():
            raise ModelNotFoundError(
                f"hand landmarker model {path} (from {origin}) failed its checksum: sha256 {digest}, expected"
                f" {expected_sha256} (the official {MODEL_FILENAME}); the file is corrupt, truncated or a different"
                f" model; {INSTALL_HINT}")
    return path


def resolve_model_path(path: str | os.PathLike[str] | None = None,
                       expected_sha256: str | None = MODEL_SHA256) -> Path:
    """Locate and verify the hand landmarker model.

    Parameters
    ----------
    path : path-like, optional
        Explicit model file (or a folder holding ``hand_landmarker.task``). Takes precedence over everything.
    expected_sha256 : str or None
        Required SHA-256 of the file; ``None`` skips the check (for a deliberately different model).

    Returns
    -------
    pathlib.Path
        The verified model file.

    Raises
    ------
    ModelNotFoundError
        The chosen candidate does not exist or fails the checksum, or no candidate exists at all; the message
        says which source was used and how to install the model.
    """
    if path is not None and str(path) != "":
        return _check(Path(path).expanduser(), "explicit path", expected_sha256)
    env = os.environ.get(MODEL_ENV_VAR, "").strip()
    if env:
        return _check(Path(env).expanduser(), f"environment variable {MODEL_ENV_VAR}", expected_sha256)
    installed = installed_model_path()
    if installed is not None:
        return _check(installed, "the copy shipped with handsyn", expected_sha256)
    raise ModelNotFoundError(f"hand landmarker model {MODEL_FILENAME} not found: no explicit path,"
                             f" {MODEL_ENV_VAR} is not set and the copy shipped with handsyn ({SHIPPED_MODEL_PATH})"
                             f" is missing; {INSTALL_HINT}")
