"""Exceptions raised by handsyn.

Every error a user can cause (a missing file, a bad column, a wrong shape, a NaN) is raised as a subclass of
:class:`HandsynError` with a message that names the problem; the CLI prints that one line and exits non-zero.
"""
from __future__ import annotations

import math
import reprlib

__all__ = ["HandsynError", "InputError", "ModelFileError", "ModelNotFoundError", "NoHandError", "excerpt",
           "EXCERPT_CHARS", "decode_utf8", "finite_float", "shorten"]

EXCERPT_CHARS = 80  # longest quote of a user value in an error message

_repr = reprlib.Repr()
_repr.maxstring = _repr.maxother = EXCERPT_CHARS
_repr.maxlist = _repr.maxtuple = _repr.maxset = _repr.maxdict = 6
_repr.maxlevel = 3


def shorten(text: str, limit: int = 200) -> str:
    """Message text (e.g. a library's error) on one line, cut to ``limit`` characters with "…"."""
    text = " ".join(text[:4 * limit].split())
    return text if len(text) <= limit else text[:limit - 1] + "…"


def finite_float(value: object) -> float | None:
    """``value`` as a finite float when it is a real number read from a file (not a bool, not NaN or infinite,
    not an integer beyond float range), else None."""
    if not isinstance(value, (int, float)) or isinstance(value, bool):
        return None
    try:
        f = float(value)
    except OverflowError:
        return None
    return f if math.isfinite(f) else None


def excerpt(value: object, limit: int = EXCERPT_CHARS) -> str:
    """A short quote of a user value for an error message: its ``repr``, cut to ``limit`` characters with "…".

    Works for any value a file can hold (a 1 MB string, a deeply nested list, an integer of 5,000 digits) without
    building its full ``repr``.
    """
    if isinstance(value, int) and not isinstance(value, bool) and value.bit_length() > 200:
        return f"<an integer of about {int(value.bit_length() * 0.30103) + 1} digits>"
    if isinstance(value, (str, bytes)) and len(value) > 4 * limit:
        value = value[:4 * limit]  # reprlib cuts strings too, but only after repr() of the whole of them
        text = repr(value)
        cut = True
    else:
        try:
            text = _repr.repr(value)
        except Exception:  # noqa: BLE001 - a value whose repr fails is still named
            text = f"<{type(value).__name__}>"
        cut = False
    if len(text) > limit or cut:
        return text[:limit - 1] + "…"
    return text


class HandsynError(Exception):
    """Base class of every error handsyn raises on purpose."""


class InputError(HandsynError, ValueError):
    """Bad user input: a missing or unreadable file, a missing column, a wrong shape, a NaN."""


class ModelFileError(HandsynError, ValueError):
    """A saved handsyn model file is corrupt, of the wrong kind or of an unsupported version."""


class ModelNotFoundError(HandsynError, FileNotFoundError):
    """The MediaPipe hand landmarker model could not be found or failed its checksum."""


class NoHandError(HandsynError):
    """No hand was detected where one was required."""


def decode_utf8(raw: bytes, path: object, what: str = "file") -> str:
    """``raw`` (the bytes of the text file ``path``) as text, a UTF-8 byte-order mark dropped.

    Raises
    ------
    InputError
        ``raw`` is not UTF-8: the message names the file, the line, what the file is, the byte and its offset.
    """
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = raw[:exc.start].count(b"\n") + 1
        raise InputError(f"{path}: line {line}: {what} is not UTF-8 text (byte {raw[exc.start]:#04x} at offset "
                         f"{exc.start})") from None
