"""Hand features F1-F5 of the collaborative-assembly thesis (Ch. 3.2.2), per frame of a landmark sequence.

Features (MediaPipe 21-landmark layout; SHREC'17 skeletons are mapped by
:func:`handsyn.datasets.shrec17.shrec_to_mediapipe`):

F1 (5)  distance of each fingertip to the palm centre, in hand lengths (scale free);
F2 (4)  angle between the palm-to-tip vectors of neighbouring fingers (thumb-index, ..., ring-pinky), radians;
F3 (3)  unit palm normal, ``(index_mcp - wrist) x (pinky_mcp - wrist)``;
F4 (3)  unit "wrist normal": the thesis reads it from the Leap Motion arm basis; from landmarks alone the
        observable part of the wrist orientation is the hand direction wrist -> middle MCP, used here;
F5 (3)  palm velocity, hand lengths per frame.

The palm centre is the mean of the wrist and the four finger MCPs; the hand length is the median (over the
sequence) of the mean wrist-to-MCP distance. The *discretised* variant keeps F1, F2 and maps every vector component
of F3-F5 to -1, 0 or +1 (thesis Ch. 3.2.2): 0 inside a dead band ``|c| < dead_band`` of the unit vector, and F5 is
all zero while the palm moves slower than ``min_speed`` hand lengths per frame.

For 2-D fingertip trajectories (``point_history``) :func:`trajectory_features` gives position and velocity.
"""
from __future__ import annotations

import numpy as np

from handsyn.datasets.trajectory import MAX_COORDINATE  # largest |coordinate|, any unit
from handsyn.errors import InputError
from handsyn.hand_topology import N_LANDMARKS
from handsyn.landmark_checks import check_finite_frames, check_landmarks

__all__ = [
    "F_NAMES", "N_SEQUENCE_FEATURES", "N_STATIC_FEATURES", "N_JOINT_FEATURES", "palm_centre", "hand_length",
    "sequence_features", "static_features", "joint_features", "path_features", "trajectory_features",
    "check_sequence", "check_trajectory", "KEY_DISTANCE_PAIRS", "key_distances", "path_distance_features",
    "MAX_COORDINATE",
]

_TIPS = (4, 8, 12, 16, 20)
_MCPS = (5, 9, 13, 17)
F_NAMES: tuple[str, ...] = (
    tuple(f"f1_{f}" for f in ("thumb", "index", "middle", "ring", "pinky"))
    + tuple(f"f2_{a}" for a in ("thumb_index", "index_middle", "middle_ring", "ring_pinky"))
    + tuple(f"f3_{a}" for a in "xyz") + tuple(f"f4_{a}" for a in "xyz") + tuple(f"f5_{a}" for a in "xyz"))
N_SEQUENCE_FEATURES = 18
N_STATIC_FEATURES = 15  # F1-F4
N_JOINT_FEATURES = N_SEQUENCE_FEATURES + 3 * N_LANDMARKS + 3


def check_sequence(landmarks: np.ndarray, name: str = "sequence", min_frames: int = 1,
                   dims: tuple[int, ...] = (3,)) -> np.ndarray:
    """Validate a landmark sequence and return it as float array (T, 21, d).

    Raises
    ------
    InputError
        Wrong shape or joint count, fewer than ``min_frames`` frames, or NaN / infinite values (naming the frame).
    """
    shape = np.shape(landmarks)
    hint = " (SHREC'17 22-joint skeletons: map them with shrec_to_mediapipe)" if len(shape) == 3 and \
        shape[1] == 22 else ""
    arr = check_landmarks(landmarks, name=name, dims=dims, lead="frames", hint=hint)
    if arr.shape[0] < min_frames:
        raise InputError(f"{name}: has {arr.shape[0]} frame(s), the model needs at least {min_frames}")
    check_finite_frames(arr, name=name, advice="; drop or interpolate them first")
    huge = (np.abs(arr) > MAX_COORDINATE).any(axis=(1, 2))
    if huge.any():
        f = int(np.flatnonzero(huge)[0])
        raise InputError(f"{name}: landmark coordinate {float(arr[f].flat[np.abs(arr[f]).argmax()]):.3g} in frame {f} is beyond "
                         f"+-{MAX_COORDINATE:g} (any unit: a real position is far smaller)")
    return arr


def check_trajectory(points: np.ndarray, name: str = "trajectory", unit: str = "sample") -> np.ndarray:
    """A raw trajectory (T, 2 | 3) as floats: at least 2 rows, finite and within +-:data:`MAX_COORDINATE`; else an
    :class:`InputError` naming it (``unit`` is the messages' word for a row)."""
    p = np.asarray(points, dtype=float)
    if p.ndim != 2 or p.shape[1] not in (2, 3):
        raise InputError(f"{name}: expected a trajectory of shape ({unit}s, 2) or ({unit}s, 3), got {p.shape}")
    if len(p) < 2:
        raise InputError(f"{name}: has {len(p)} {unit}(s), a trajectory needs at least 2")
    if not np.isfinite(p).all():
        raise InputError(f"{name}: NaN or infinite value in {unit} {int(np.flatnonzero(~np.isfinite(p).all(1))[0])}")
    huge = (np.abs(p) > MAX_COORDINATE).any(axis=1)
    if huge.any():
        i = int(np.flatnonzero(huge)[0])
        raise InputError(f"{name}: coordinate {float(p[i][np.abs(p[i]).argmax()]):.3g} in {unit} {i} is beyond "
                         f"+-{MAX_COORDINATE:g} (any unit: a real position is far smaller)")
    return p


def palm_centre(landmarks: np.ndarray) -> np.ndarray:
    """Palm centre (..., d): mean of the wrist and the index, middle, ring and pinky MCPs."""
    return landmarks[..., (0, *_MCPS), :].mean(axis=-2)


def hand_length(landmarks: np.ndarray) -> np.ndarray:
    """Mean wrist-to-MCP distance per frame (...,), in the landmarks' unit."""
    return np.linalg.norm(landmarks[..., _MCPS, :] - landmarks[..., :1, :], axis=-1).mean(axis=-1)


def _unit(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.where(n > 1e-12, n, 1.0)


def _discretise(v: np.ndarray, dead_band: float) -> np.ndarray:
    return np.where(np.abs(v) < dead_band, 0.0, np.sign(v))


def static_features(landmarks: np.ndarray, scale: np.ndarray | float | None = None) -> np.ndarray:
    """F1-F4 of each frame: shape (..., 15) for 3-D landmarks, (..., 9) (F1, F2 only) for 2-D ones.

    Parameters
    ----------
    landmarks : ndarray, shape (..., 21, 2|3)
    scale : float or ndarray (...,), optional
        Hand length to divide F1 by; default the per-frame :func:`hand_length`.
    """
    lm = check_landmarks(landmarks, lead="...")
    scale = hand_length(lm) if scale is None else np.asarray(scale, dtype=float)
    scale = np.where(scale > 1e-12, scale, 1.0)
    palm = palm_centre(lm)
    tips = lm[..., _TIPS, :] - palm[..., None, :]
    f1 = np.linalg.norm(tips, axis=-1) / scale[..., None]
    u = _unit(tips)
    f2 = np.arccos(np.clip((u[..., :-1, :] * u[..., 1:, :]).sum(-1), -1.0, 1.0))
    if lm.shape[-1] == 2:
        return np.concatenate([f1, f2], axis=-1)
    f3 = _unit(np.cross(lm[..., 5, :] - lm[..., 0, :], lm[..., 17, :] - lm[..., 0, :]))
    f4 = _unit(lm[..., 9, :] - lm[..., 0, :])
    return np.concatenate([f1, f2, f3, f4], axis=-1)


def sequence_features(landmarks: np.ndarray, discrete: bool = False, dead_band: float = 0.35,
                      min_speed: float = 0.01, name: str = "sequence") -> np.ndarray:
    """F1-F5 per frame of one sequence.

    Parameters
    ----------
    landmarks : ndarray, shape (T, 21, 3)
        Landmarks of one hand (world metres or image-normalised; the features are scale free).
    discrete : bool
        Map F3-F5 components to -1/0/+1 (the thesis's robust variant).
    dead_band : float
        Unit-vector component below which a discretised component is 0.
    min_speed : float
        Palm speed (hand lengths per frame) below which the discretised F5 is zero.

    Returns
    -------
    ndarray, shape (T, 18)
        Columns :data:`F_NAMES`; F5 of frame 0 is the velocity of frame 1 (forward difference there).
    """
    lm = check_sequence(landmarks, name)
    scale = float(np.median(hand_length(lm)))
    scale = scale if scale > 1e-12 else 1.0
    stat = static_features(lm, scale=np.full(len(lm), scale))
    palm = palm_centre(lm) / scale
    vel = np.gradient(palm, axis=0) if len(lm) > 1 else np.zeros_like(palm)
    if discrete:
        speed = np.linalg.norm(vel, axis=-1, keepdims=True)
        f5 = np.where(speed >= min_speed, _discretise(_unit(vel), dead_band), 0.0)
        stat = np.concatenate([stat[:, :9], _discretise(stat[:, 9:], dead_band)], axis=1)
        return np.concatenate([stat, f5], axis=1)
    return np.concatenate([stat, vel], axis=1)


def joint_features(landmarks: np.ndarray, name: str = "sequence") -> np.ndarray:
    """Continuous F1-F5 plus the hand shape and the palm path, per frame: shape (T, 84).

    Columns: F1-F5 (18), the 21 landmarks relative to the palm centre in hand lengths (63), the palm position
    relative to its first-frame position in hand lengths (3). Used by the temporal-feature classifier.
    """
    lm = check_sequence(landmarks, name)
    scale = float(np.median(hand_length(lm)))
    scale = scale if scale > 1e-12 else 1.0
    palm = palm_centre(lm)
    shape = (lm - palm[:, None, :]) / scale
    path = (palm - palm[:1]) / scale
    return np.concatenate([sequence_features(lm, name=name), shape.reshape(len(lm), -1), path], axis=1)


def path_features(landmarks: np.ndarray, name: str = "sequence") -> np.ndarray:
    """Continuous F1-F5 plus the path of every landmark, per frame: shape (T, 81).

    Columns: F1-F5 (18), then the 21 landmarks relative to the *first frame's* palm centre, in hand lengths (63):
    hand shape and hand motion in one. Measured best for the temporal-descriptor classifier on SHREC'17
    (docs/dynamic.md).
    """
    lm = check_sequence(landmarks, name)
    scale = float(np.median(hand_length(lm)))
    scale = scale if scale > 1e-12 else 1.0
    rel = (lm - palm_centre(lm)[:1, None, :]) / scale
    return np.concatenate([sequence_features(lm, name=name), rel.reshape(len(lm), -1)], axis=1)


# landmark pairs of :func:`key_distances`: fingertip-fingertip (10), wrist-fingertip (5), fingertip to the base
# of its own finger (5: thumb CMC, finger MCPs) -- the joint-collection distances of DD-Net (Yang et al. 2019)
# reduced to the pairs that carry grasp aperture and finger extension
KEY_DISTANCE_PAIRS: tuple[tuple[int, int], ...] = (
    tuple((a, b) for i, a in enumerate(_TIPS) for b in _TIPS[i + 1:])
    + tuple((0, t) for t in _TIPS) + tuple((t - 3, t) for t in _TIPS))


def key_distances(landmarks: np.ndarray, scale: float | None = None) -> np.ndarray:
    """Distances of the :data:`KEY_DISTANCE_PAIRS` per frame, in hand lengths: shape (T, 20).

    Parameters
    ----------
    landmarks : ndarray, shape (T, 21, d)
    scale : float, optional
        Hand length; default the median over the sequence of :func:`hand_length`.
    """
    lm = np.asarray(landmarks, dtype=float)
    if scale is None:
        scale = float(np.median(hand_length(lm)))
    scale = scale if scale > 1e-12 else 1.0
    a, b = np.array(KEY_DISTANCE_PAIRS).T
    return np.linalg.norm(lm[:, a] - lm[:, b], axis=-1) / scale


def path_distance_features(landmarks: np.ndarray, name: str = "sequence") -> np.ndarray:
    """:func:`path_features` followed by :func:`key_distances`, per frame: shape (T, 101).

    Used by the ``temporal-ensemble`` method (measured on SHREC'17, docs/dynamic.md).
    """
    lm = check_sequence(landmarks, name)
    return np.concatenate([path_features(lm, name=name), key_distances(lm)], axis=1)


def trajectory_features(points: np.ndarray, discrete: bool = False, dead_band: float = 0.35,
                        min_speed: float = 0.002, name: str = "sequence") -> np.ndarray:
    """Features of a fingertip or hand trajectory (``point_history``, trajectory tables): position and velocity,
    shape (T, 2 d).

    Parameters
    ----------
    points : ndarray, shape (T, d), d = 2 or 3
        Positions relative to the first one (image-normalised, or scaled by the trajectory's extent).
    discrete : bool
        Map the velocity to -1/0/+1 per axis (unit vector, dead band) like F5; positions stay continuous.
    """
    p = check_trajectory(points, name, unit="frame")
    vel = np.gradient(p, axis=0)
    if discrete:
        speed = np.linalg.norm(vel, axis=-1, keepdims=True)
        vel = np.where(speed >= min_speed, _discretise(_unit(vel), dead_band), 0.0)
    return np.concatenate([p, vel], axis=1)
