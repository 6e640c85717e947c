"""The one check of hand-landmark input, with one message style, for every stage that takes landmarks.

Shapes are written ``(lead, 21, 2|3)``; a failed check raises :class:`~handsyn.errors.InputError`::

    "<name>: expected landmarks of shape (n, 21, 2|3), got (5, 20, 3)"
    "<name>: 3 of 120 frames hold NaN or infinite values (first: frame 7)"
    "<name>: holds NaN or infinite values"                 (one hand)

``lead`` says what comes before the 21 landmarks: ``None`` one hand ``(21, d)``; ``"..."`` any leading axes;
a word (``"n"``, ``"frames"``) exactly one leading axis; an int exactly that many frames.
"""
from __future__ import annotations

from typing import Any

import numpy as np

from handsyn.errors import InputError
from handsyn.hand_topology import N_LANDMARKS

__all__ = ["FLAT_WIDTHS", "landmark_shape", "shape_error", "check_landmarks", "check_finite_frames"]

# width of a flat landmark-table row -> coordinates per landmark: (n, 42) x0, y0, ...; (n, 63) x0, y0, z0, ...
FLAT_WIDTHS: dict[int, int] = {2 * N_LANDMARKS: 2, 3 * N_LANDMARKS: 3}

Lead = str | int | None


def _dims_text(dims: tuple[int, ...]) -> str:
    return "|".join(map(str, dims))


def landmark_shape(dims: tuple[int, ...] = (2, 3), lead: Lead = "n", flat: bool = False) -> str:
    """The shape as the messages write it: ``"(n, 21, 2|3)"``, ``"(21, 3)"`` (``lead=None``), and with ``flat``
    ``"(n, 21, 2|3) or flat rows (n, 42|63)"``."""
    text = f"({N_LANDMARKS}, {_dims_text(dims)})" if lead is None else f"({lead}, {N_LANDMARKS}, {_dims_text(dims)})"
    if flat:
        widths = "|".join(str(d * N_LANDMARKS) for d in dims)
        text += f" or flat rows ({'n' if lead is None else lead}, {widths})"
    return text


def shape_error(given: tuple[int, ...], *, name: str = "landmarks", dims: tuple[int, ...] = (2, 3), lead: Lead = "n",
                flat: bool = False, hint: str = "") -> InputError:
    """The :class:`InputError` :func:`check_landmarks` raises for the shape ``given``: for a per-frame path that
    compares the shape itself (``lm.shape != (21, 3)``) and must not pay for the whole check."""
    return InputError(f"{name}: expected landmarks of shape {landmark_shape(dims, lead, flat)}, got {given}{hint}")


def _shape_ok(shape: tuple[int, ...], dims: tuple[int, ...], lead: Lead) -> bool:
    if len(shape) < 2 or shape[-2] != N_LANDMARKS or shape[-1] not in dims:
        return False
    if lead is None:
        return len(shape) == 2
    if lead == "...":
        return True
    if len(shape) != 3:
        return False
    return not isinstance(lead, int) or shape[0] == lead


def check_finite_frames(landmarks: np.ndarray, *, name: str = "landmarks", unit: str = "frame",
                        coords: int | None = None, advice: str = "") -> None:
    """Raise :class:`InputError` when a landmark of ``landmarks`` (..., 21, d) is NaN or infinite.

    Parameters
    ----------
    landmarks : ndarray, shape (21, d) or (n, 21, d) (more leading axes count as frames in C order)
    name : str
        What the message calls the array.
    unit : str
        The message's word for one hand (``"frame"``, ``"row"``).
    coords : int, optional
        Check only the first ``coords`` coordinates of each landmark (e.g. 2: x and y).
    advice : str
        Added to the message (e.g. ``"; drop or interpolate them first"``).
    """
    used = landmarks if coords is None else landmarks[..., :coords]
    if np.isfinite(used).all():     # the common case in one pass; the frames are counted only for the message
        return
    if used.ndim == 2:
        raise InputError(f"{name}: holds NaN or infinite values{advice}")
    bad = ~np.isfinite(used.reshape(-1, used.shape[-2] * used.shape[-1])).all(axis=1)
    if bad.any():
        raise InputError(f"{name}: {int(bad.sum())} of {bad.size} {unit}s hold NaN or infinite values "
                         f"(first: {unit} {int(np.flatnonzero(bad)[0])}){advice}")


def check_landmarks(landmarks: Any, *, name: str = "landmarks", dims: tuple[int, ...] = (2, 3), lead: Lead = "n",
                    flat: bool = False, promote: bool = False, allow_nan: bool = True, unit: str = "frame",
                    hint: str = "") -> np.ndarray:
    """``landmarks`` as a float array of shape (lead, 21, d), d in ``dims``, or an :class:`InputError`.

    Parameters
    ----------
    landmarks : array-like
        The hands (see the module docstring for ``lead``).
    name : str
        What the messages call the array.
    dims : tuple of int
        Coordinates per landmark allowed (2: x, y; 3: x, y, z).
    lead : None, "...", str or int
        What precedes the 21 landmarks (module docstring).
    flat : bool
        Also take flat landmark-table rows (lead, 42|63) ``x0, y0[, z0], ..., x20, y20[, z20]`` (one row (42|63,)
        when ``lead`` is ``"..."`` or ``promote``), reshaped to (lead, 21, d). A row is never ambiguous: 42 and 63
        are not 2 or 3.
    promote : bool
        One hand (21, d) (or one flat row) gains the leading axis (lead must be a word or an int).
    allow_nan : bool
        False: NaN or infinite coordinates raise (:func:`check_finite_frames`, naming the first bad ``unit``).
    hint : str
        Added to the shape message (e.g. how to convert another skeleton).

    Returns
    -------
    ndarray, float
        A view of the input where it already is a float array.
    """
    try:
        raw = np.asarray(landmarks)
        lm = None if np.iscomplexobj(raw) else raw.astype(float, copy=False)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name}: expected landmarks of shape {landmark_shape(dims, lead, flat)} as numbers: "
                         f"{exc}") from None
    if lm is None:
        raise InputError(f"{name}: expected landmarks as real numbers, got complex values")
    if flat and lm.ndim in (1, 2) and FLAT_WIDTHS.get(lm.shape[-1]) in dims:
        lm = lm.reshape(lm.shape[:-1] + (N_LANDMARKS, FLAT_WIDTHS[lm.shape[-1]]))
    if promote and lm.ndim == 2 and lead not in (None, "..."):
        lm = lm[None]
    if not _shape_ok(lm.shape, dims, lead):
        raise shape_error(np.shape(landmarks), name=name, dims=dims, lead=lead, flat=flat, hint=hint)
    if not allow_nan:
        check_finite_frames(lm, name=name, unit=unit)
    return lm
