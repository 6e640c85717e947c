"""Exceptions raised by handsyn.

Every error a user can cause (a missing file, a bad column, a wrong shape, a NaN) is raised as a subclass of
:class:`HandsynError` with a message that names the problem; the CLI prints that one line and exits non-zero.
"""
from __future__ import annotations

__all__ = ["HandsynError", "InputError", "ModelFileError", "ModelNotFoundError", "NoHandError"]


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
