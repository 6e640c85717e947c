"""The paper's 28 synthetic gestures, read from ``data/olikkal_gestures.toml`` (end postures with reasons)."""
from __future__ import annotations

import functools
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from handsyn.errors import InputError
from handsyn.hand.angles import PAPER_JOINTS
from handsyn.synergies.profiles import DEFAULT_N_SAMPLES, posture_to_velocity_profile

__all__ = ["GestureSpec", "load_gesture_table", "synthetic_gesture_postures", "synthetic_gesture_profiles"]


@dataclass(frozen=True)
class GestureSpec:
    """One gesture of the table.

    Attributes
    ----------
    name : str
        ``"A"``..``"Y"`` or a number ``"1"``, ``"3"``, ...
    end_posture_deg : ndarray, shape (11,)
        Flexion of each of :data:`PAPER_JOINTS`, degrees.
    reason : str
        Why these joints flex by these amounts.
    """

    name: str
    end_posture_deg: np.ndarray
    reason: str


def load_gesture_table(path: str | Path | None = None) -> dict[str, GestureSpec]:
    """Read a gesture table (TOML); default the packaged Olikkal et al. table.

    Raises
    ------
    InputError
        Unreadable file, unknown joint name or a non-numeric angle (naming the gesture).
    """
    if path is None:
        raw = resources.files("handsyn.synergies").joinpath("data/olikkal_gestures.toml").read_bytes()
        where = "olikkal_gestures.toml"
    else:
        p = Path(path)
        if not p.is_file():
            raise InputError(f"{p}: gesture table not found")
        raw, where = p.read_bytes(), str(p)
    try:
        doc = tomllib.loads(raw.decode("utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise InputError(f"{where}: not a valid TOML gesture table ({exc})") from None
    gestures = doc.get("gestures")
    if not isinstance(gestures, dict) or not gestures:
        raise InputError(f"{where}: no [gestures.<name>] tables")
    index = {j: i for i, j in enumerate(PAPER_JOINTS)}
    table: dict[str, GestureSpec] = {}
    for name, entry in gestures.items():
        angles = entry.get("angles", {}) if isinstance(entry, dict) else None
        if not isinstance(angles, dict):
            raise InputError(f"{where}: gesture {name!r} has no `angles` table")
        posture = np.zeros(len(PAPER_JOINTS))
        for joint, value in angles.items():
            if joint not in index:
                raise InputError(f"{where}: gesture {name!r}: unknown joint {joint!r} "
                                 f"(known: {', '.join(PAPER_JOINTS)})")
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not np.isfinite(value):
                raise InputError(f"{where}: gesture {name!r}: angle of {joint} must be a number, got {value!r}")
            posture[index[joint]] = float(value)
        posture.setflags(write=False)
        table[str(name)] = GestureSpec(str(name), posture, str(entry.get("reason", "")))
    return table


@functools.lru_cache(maxsize=1)
def _default_table() -> dict[str, GestureSpec]:
    return load_gesture_table()


def synthetic_gesture_postures() -> dict[str, np.ndarray]:
    """End postures of the paper's 28 gestures.

    Returns
    -------
    dict of str to ndarray, shape (11,)
        Degrees, in :data:`PAPER_JOINTS` order, keyed by gesture name in the table's order (letters, then numbers).
    """
    return {name: spec.end_posture_deg.copy() for name, spec in _default_table().items()}


def synthetic_gesture_profiles(n_samples: int = DEFAULT_N_SAMPLES, exclude: str | None = None
                               ) -> tuple[list[str], np.ndarray]:
    """Gaussian profiles (Eq. 1) of the 28 gestures.

    Parameters
    ----------
    n_samples : int
        T.
    exclude : str, optional
        Leave this gesture out (the paper's online model).

    Returns
    -------
    names : list of str
    profiles : ndarray, shape (n_gestures, 11, T)
        Degrees per sample.
    """
    postures = synthetic_gesture_postures()
    if exclude is not None and exclude not in postures:
        raise InputError(f"exclude: unknown gesture {exclude!r} (known: {', '.join(postures)})")
    names = [n for n in postures if n != exclude]
    return names, np.stack([posture_to_velocity_profile(postures[n], n_samples) for n in names])
