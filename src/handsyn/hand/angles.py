r"""Joint angles of the hand from 21 landmarks, vectorised over frames.

Flexion of a joint :math:`j` between landmarks :math:`a` (proximal) and :math:`b` (distal) is the angle between
the segments :math:`j-a` and :math:`b-j`,

.. math:: \theta_j = \operatorname{atan2}(\lVert (j-a)\times(b-j) \rVert,\ (j-a)\cdot(b-j)),

so 0 deg is a straight joint and the value grows with flexion (hyper-extension reads as a small positive angle).
Finger MCP flexion uses the wrist→MCP line as the metacarpal. All flexion and abduction angles are invariant to
translation, rotation and uniform scale of the landmarks.

Image landmarks from MediaPipe are normalised by image width *and* height; multiply by ``(width, height, width)``
(:func:`to_pixels`) before measuring angles, or use the world landmarks (metres). A 2-D array (no z) gives
in-plane angles.
"""
from __future__ import annotations

import numpy as np

from handsyn.errors import InputError
from handsyn.landmark_checks import FLAT_WIDTHS
from handsyn.landmark_checks import check_landmarks as _check

__all__ = [
    "FLEXION_JOINTS", "PAPER_JOINTS", "ABDUCTION_PAIRS", "FLAT_WIDTHS", "check_landmarks", "check_landmark_batch",
    "to_pixels", "flexion_angles", "paper_joint_angles", "abduction_angles", "palm_normal", "wrist_frame", "hand_pitch",
    "HUMAN_ANGLES", "all_joint_angles",
]

# (name, proximal landmark, joint landmark, distal landmark)
_FLEXION_TRIPLES: tuple[tuple[str, int, int, int], ...] = (
    ("thumb_cmc", 0, 1, 2), ("thumb_mcp", 1, 2, 3), ("thumb_ip", 2, 3, 4),
    ("index_mcp", 0, 5, 6), ("index_pip", 5, 6, 7), ("index_dip", 6, 7, 8),
    ("middle_mcp", 0, 9, 10), ("middle_pip", 9, 10, 11), ("middle_dip", 10, 11, 12),
    ("ring_mcp", 0, 13, 14), ("ring_pip", 13, 14, 15), ("ring_dip", 14, 15, 16),
    ("pinky_mcp", 0, 17, 18), ("pinky_pip", 17, 18, 19), ("pinky_dip", 18, 19, 20),
)
FLEXION_JOINTS: tuple[str, ...] = tuple(t[0] for t in _FLEXION_TRIPLES)
"""The 15 flexion joints: thumb CMC, MCP, IP and MCP, PIP, DIP of the four fingers."""

PAPER_JOINTS: tuple[str, ...] = (
    "thumb_mcp", "thumb_ip", "index_mcp", "index_pip", "middle_mcp", "middle_pip",
    "ring_mcp", "ring_pip", "pinky_mcp", "pinky_pip", "wrist_cmc",
)
"""The 11 joints of Olikkal et al. (2024) §3.1, in the paper's order; ``wrist_cmc`` is :func:`hand_pitch`."""

ABDUCTION_PAIRS: tuple[tuple[str, str], ...] = (
    ("thumb", "index"), ("index", "middle"), ("middle", "ring"), ("ring", "pinky"))
# proximal phalanx (base, end) landmarks of each digit, used for abduction
_PROXIMAL = {"thumb": (2, 3), "index": (5, 6), "middle": (9, 10), "ring": (13, 14), "pinky": (17, 18)}
_PROX_BASE = [_PROXIMAL[f][0] for f in ("thumb", "index", "middle", "ring", "pinky")]
_PROX_END = [_PROXIMAL[f][1] for f in ("thumb", "index", "middle", "ring", "pinky")]
_IDX = {name: (a, j, b) for name, a, j, b in _FLEXION_TRIPLES}
_ALL_IDX = np.array([(a, j, b) for _, a, j, b in _FLEXION_TRIPLES])



def check_landmarks(landmarks: np.ndarray, name: str = "landmarks") -> np.ndarray:
    """Return ``landmarks`` as a float array of shape (..., 21, 2|3), or raise :class:`InputError`.

    :func:`handsyn.landmark_checks.check_landmarks` with any leading axes and flat rows.

    Parameters
    ----------
    landmarks : array-like
        Hands of shape (n, 21, 2|3) (or one hand (21, 2|3), or any leading axes), or flat rows as the landmark
        tables hold them (what a scikit-learn user passes): (n, 42) ``x0, y0, x1, y1, ..., x20, y20`` or (n, 63)
        ``x0, y0, z0, ..., x20, y20, z20``, or one such row (42,) / (63,). Flat rows are reshaped to
        (n, 21, 2) / (n, 21, 3) (one row to (21, 2|3)).
    name : str
        What the error message calls the array.

    Raises
    ------
    InputError
        Not numbers, or another shape (the message names the shape given).
    """
    return _check(landmarks, name=name, lead="...", flat=True)


def check_landmark_batch(landmarks: np.ndarray, name: str = "landmarks") -> np.ndarray:
    """:func:`check_landmarks` as a batch (n, 21, 2|3): one hand (21, 2|3) or one flat row (42|63,) gains the
    batch axis; more leading axes are an :class:`InputError` naming the shape."""
    return _check(landmarks, name=name, lead="n", flat=True, promote=True)


def to_pixels(landmarks: np.ndarray, width: float | np.ndarray, height: float | np.ndarray) -> np.ndarray:
    """Scale MediaPipe's normalised image landmarks to pixels: x·width, y·height, z·width (z shares x's scale).

    Normalised x and y are fractions of the image width and height, so angles measured on them are distorted
    unless the image is square; in pixels all three axes share one unit.

    Parameters
    ----------
    landmarks : ndarray, shape (..., 21, 2|3)
        Image landmarks, x and y in [0, 1].
    width, height : float or ndarray of shape (...)
        Image size in pixels, one value or one per frame.

    Returns
    -------
    ndarray, shape (..., 21, 2|3)
        Landmarks in pixels.
    """
    lm = check_landmarks(landmarks)
    w = np.asarray(width, dtype=float)
    h = np.asarray(height, dtype=float)
    scale = np.stack(np.broadcast_arrays(w, h, w), axis=-1)[..., : lm.shape[-1]]
    return lm * scale[..., None, :]


def _cross(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """3-D cross product along the last axis (np.cross is several times slower on small arrays)."""
    return np.stack([u[..., 1] * v[..., 2] - u[..., 2] * v[..., 1],
                     u[..., 2] * v[..., 0] - u[..., 0] * v[..., 2],
                     u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]], axis=-1)


def _angle(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Unsigned angle (deg) between vectors u and v along the last axis (2-D or 3-D)."""
    dot = (u * v).sum(axis=-1)
    if u.shape[-1] == 2:
        cross = np.abs(u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0])
    else:
        c = _cross(u, v)
        cross = np.sqrt((c * c).sum(axis=-1))
    return np.degrees(np.arctan2(cross, dot))


def flexion_angles(landmarks: np.ndarray, joints: tuple[str, ...] = FLEXION_JOINTS) -> np.ndarray:
    """Flexion angles of the requested joints.

    Parameters
    ----------
    landmarks : ndarray, shape (..., 21, 2|3)
        Landmarks in an isotropic frame (world metres, or image landmarks through :func:`to_pixels`).
    joints : tuple of str
        Names from :data:`FLEXION_JOINTS`.

    Returns
    -------
    ndarray, shape (..., len(joints))
        Degrees, 0 = straight.
    """
    lm = check_landmarks(landmarks)
    try:
        idx = _ALL_IDX if joints is FLEXION_JOINTS else np.array([_IDX[j] for j in joints])
    except KeyError as exc:
        raise InputError(f"unknown joint {exc.args[0]!r}; known: {', '.join(FLEXION_JOINTS)}") from None
    a, j, b = lm[..., idx[:, 0], :], lm[..., idx[:, 1], :], lm[..., idx[:, 2], :]
    return _angle(j - a, b - j)


def _unit(v: np.ndarray) -> np.ndarray:
    n = np.sqrt((v * v).sum(axis=-1, keepdims=True))
    return v / np.where(n > 0, n, np.nan)  # a zero vector has no direction: NaN, without a warning


def _as3d(lm: np.ndarray) -> np.ndarray:
    if lm.shape[-1] == 3:
        return lm
    return np.concatenate([lm, np.zeros(lm.shape[:-1] + (1,))], axis=-1)


def palm_normal(landmarks: np.ndarray) -> np.ndarray:
    """Unit normal of the palm, ``normalize((index_mcp - wrist) × (pinky_mcp - wrist))``.

    Returns
    -------
    ndarray, shape (..., 3)
        In the landmarks' frame. For a right hand it points out of the palm (for a left hand, out of the back:
        mirror left hands first, see :func:`handsyn.hand.normalize.mirror`). 2-D input gives ±z.
    """
    lm = _as3d(check_landmarks(landmarks))
    return _unit(_cross(lm[..., 5, :] - lm[..., 0, :], lm[..., 17, :] - lm[..., 0, :]))


def wrist_frame(landmarks: np.ndarray) -> np.ndarray:
    """Orientation of the palm as a rotation matrix.

    Returns
    -------
    ndarray, shape (..., 3, 3)
        Columns are the palm axes in the landmarks' frame: y from the wrist to the middle MCP, z the palm normal
        (:func:`palm_normal`) made orthogonal to y, x = y × z, which points across the palm from the little-finger
        MCP towards the index MCP (for either hand: z flips with handedness). A proper rotation (det = +1).
    """
    lm = _as3d(check_landmarks(landmarks))
    y = _unit(lm[..., 9, :] - lm[..., 0, :])
    n = palm_normal(lm)
    z = _unit(n - np.sum(n * y, axis=-1, keepdims=True) * y)
    x = _cross(y, z)
    return np.stack([x, y, z], axis=-1)


def hand_pitch(landmarks: np.ndarray) -> np.ndarray:
    """Angle (deg) between the wrist→middle-MCP direction and the camera's up axis (image −y).

    0 deg: fingers point up; 90: sideways; 180: down. This is the ``wrist_cmc`` joint of the paper's 11-joint
    set, which marks gestures told apart by hand orientation (G/Q, K/P, U/H). Unlike the flexion angles it
    depends on the hand's orientation in the camera frame, by design.
    """
    lm = check_landmarks(landmarks)
    d = lm[..., 9, :2] - lm[..., 0, :2]
    up = np.array([0.0, -1.0])
    return _angle(d, np.broadcast_to(up, d.shape))


def paper_joint_angles(landmarks: np.ndarray) -> np.ndarray:
    """The 11 joint angles of Olikkal et al. (2024), in the order of :data:`PAPER_JOINTS`.

    Returns
    -------
    ndarray, shape (..., 11)
        Degrees: thumb MCP, IP; index, middle, ring, pinky MCP and PIP; wrist (:func:`hand_pitch`).
    """
    lm = check_landmarks(landmarks)
    flex = flexion_angles(lm, PAPER_JOINTS[:-1])
    return np.concatenate([flex, hand_pitch(lm)[..., None]], axis=-1)


def abduction_angles(landmarks: np.ndarray) -> np.ndarray:
    """Spread (deg) between the proximal phalanges of neighbouring digits, projected onto the palm plane.

    Returns
    -------
    ndarray, shape (..., 4)
        For the pairs of :data:`ABDUCTION_PAIRS`: thumb-index, index-middle, middle-ring, ring-pinky.
    """
    lm = check_landmarks(landmarks)
    v = lm[..., _PROX_END, :] - lm[..., _PROX_BASE, :]  # (..., 5, d), thumb..pinky
    if lm.shape[-1] == 3:
        n = _unit(_cross(lm[..., 5, :] - lm[..., 0, :], lm[..., 17, :] - lm[..., 0, :]))[..., None, :]
        v = v - (v * n).sum(axis=-1, keepdims=True) * n
    return _angle(v[..., :-1, :], v[..., 1:, :])


HUMAN_ANGLES: tuple[str, ...] = (*FLEXION_JOINTS, "wrist_cmc", "abd_thumb_index", "abd_index_middle",
                               "abd_middle_ring", "abd_ring_pinky")
"""Names of :func:`all_joint_angles`: the 15 flexion joints, ``wrist_cmc`` (hand pitch) and the 4 abductions."""


def all_joint_angles(landmarks: np.ndarray) -> np.ndarray:
    """Every angle of :data:`HUMAN_ANGLES` in one pass (the real-time loop's per-frame call).

    Same definitions as :func:`flexion_angles`, :func:`hand_pitch` and :func:`abduction_angles`, fused so that a
    single 3-D hand costs a few small array operations.

    Parameters
    ----------
    landmarks : ndarray, shape (..., 21, 3)
        Isotropic 3-D landmarks.

    Returns
    -------
    ndarray, shape (..., 20)
        Degrees.
    """
    lm = _check(landmarks, name="all_joint_angles (3-D landmarks)", dims=(3,), lead="...", flat=True)
    p = lm[..., _ALL_IDX, :]                                   # (..., 15, 3 landmarks, 3)
    flex = _angle(p[..., 1, :] - p[..., 0, :], p[..., 2, :] - p[..., 1, :])
    d = lm[..., 9, :2] - lm[..., 0, :2]
    pitch = np.degrees(np.arctan2(np.abs(d[..., 0]), -d[..., 1]))   # angle to image up (0, -1)
    n = _cross(lm[..., 5, :] - lm[..., 0, :], lm[..., 17, :] - lm[..., 0, :])
    n = n / np.sqrt((n * n).sum(axis=-1, keepdims=True))
    v = lm[..., _PROX_END, :] - lm[..., _PROX_BASE, :]
    v = v - (v * n[..., None, :]).sum(axis=-1, keepdims=True) * n[..., None, :]
    abd = _angle(v[..., :-1, :], v[..., 1:, :])
    return np.concatenate([flex, pitch[..., None], abd], axis=-1)
