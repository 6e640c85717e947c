"""One joint vocabulary for every skeleton layout: aliases, and the reference joints derived from what is there.

Body models look joints up by name. A skeleton from any of the common trackers is first brought to the
vocabulary below (:func:`canonical_layout`, :func:`to_canonical`): each joint name is mapped through
:data:`JOINT_ALIASES` (names it does not know are kept as they are), then the reference joints the models need
and the tracker lacks are derived (:data:`DERIVED_JOINTS`). A joint the tracker gives is never replaced.

The vocabulary (Kinect v1 names, snake_case)
-------------------------------------------
``hip_center, spine, shoulder_center, neck, head, {left,right}_{shoulder, elbow, wrist, hand, hip, knee, ankle,
foot}``; extra joints of richer layouts keep their own names (``nose``, ``left_ear``, ``left_hand_tip``,
``left_thumb``, ``left_heel``, ...).

=================== ==========================================================================================
layout              names it uses (besides the vocabulary's own) -> vocabulary
=================== ==========================================================================================
Kinect v1 (20)      the vocabulary itself (:data:`~handsyn.body.skeletons.KINECT_V1_JOINTS`; MSRAction3D's order
                    :data:`~handsyn.body.skeletons.MSR3D_JOINTS`); ``hip_centre`` / ``shoulder_centre`` spellings too
Kinect v2 (25)      ``spine_base`` -> hip_center, ``spine_mid`` -> spine, ``spine_shoulder`` -> shoulder_center,
                    ``neck``; side-last names ``shoulder_left`` -> left_shoulder (every joint), ``hand_tip_left``
                    -> left_hand_tip, ``thumb_left`` -> left_thumb
OpenNI / NiTE (15)  ``head, neck, torso`` (-> spine), ``left_shoulder, left_elbow, left_hand, left_hip, left_knee,
                    left_foot`` and the right ones; the shoulder and hip centres are derived
MediaPipe Pose (33) ``nose, left_eye_inner, ..., left_ear, mouth_left, left_shoulder, left_elbow, left_wrist,
                    left_pinky, left_index, left_thumb, left_hip, left_knee, left_ankle, left_heel,
                    left_foot_index`` (-> left_foot); head, hands and the centres are derived
COCO-17             ``nose, left_eye, left_ear, left_shoulder, left_elbow, left_wrist, left_hip, left_knee,
                    left_ankle`` and the right ones; head and the centres are derived
other               ``pelvis`` / ``root`` -> hip_center, ``chest`` / ``spine_chest`` -> spine, ``l_`` / ``r_``
                    prefixes and ``_l`` / ``_r`` suffixes -> ``left_`` / ``right_``
=================== ==========================================================================================

Derived joints (first rule whose joints are all there wins; each is the mean of those joints):

- ``shoulder_center``: mean of ``left_shoulder`` and ``right_shoulder``
- ``hip_center``: mean of ``left_hip`` and ``right_hip``
- ``spine``: mean of ``shoulder_center`` and ``hip_center`` (after those are derived)
- ``head``: mean of the ears, else ``nose``
- ``left_hand`` / ``right_hand``: mean of that side's ``index`` and ``pinky`` (MediaPipe)

Where a joint a model needs is neither given nor derivable, :func:`canonical_layout` users raise
:class:`~handsyn.errors.InputError` naming what is missing, what it could have been derived from, and the joints
found (:func:`require_joints`).
"""
from __future__ import annotations

import functools
import math
import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from handsyn.errors import InputError

__all__ = ["VOCABULARY", "JOINT_ALIASES", "DERIVED_JOINTS", "canonical_name", "JointLayout", "canonical_layout",
           "to_canonical", "to_layout", "require_joints"]

_SIDED = ("shoulder", "elbow", "wrist", "hand", "hip", "knee", "ankle", "foot")
#: The core names every layout is brought to.
VOCABULARY: tuple[str, ...] = ("hip_center", "spine", "shoulder_center", "neck", "head",
                               *(f"{s}_{j}" for s in ("left", "right") for j in _SIDED))

#: Layout-specific names -> vocabulary names (after side-last / short-side names are rewritten ``left_x``).
JOINT_ALIASES: dict[str, str] = {
    "hip_centre": "hip_center", "spine_base": "hip_center", "pelvis": "hip_center", "root": "hip_center",
    "mid_hip": "hip_center", "spine_mid": "spine", "torso": "spine", "chest": "spine", "spine_chest": "spine",
    "shoulder_centre": "shoulder_center", "spine_shoulder": "shoulder_center", "mid_shoulder": "shoulder_center",
    "left_foot_index": "left_foot", "right_foot_index": "right_foot",
    "left_hand_tip": "left_hand_tip", "right_hand_tip": "right_hand_tip",
}

#: Derivation rules: joint -> alternatives, each a tuple of joints whose mean gives it (tried in order).
DERIVED_JOINTS: dict[str, tuple[tuple[str, ...], ...]] = {
    "shoulder_center": (("left_shoulder", "right_shoulder"),),
    "hip_center": (("left_hip", "right_hip"),),
    "spine": (("shoulder_center", "hip_center"),),
    "head": (("left_ear", "right_ear"), ("nose",)),
    "left_hand": (("left_index", "left_pinky"),),
    "right_hand": (("right_index", "right_pinky"),),
}

_SUFFIX = re.compile(r"^(?P<base>[a-z0-9_]+?)_(?P<side>left|right|l|r)$")
_PREFIX = re.compile(r"^(?P<side>l|r)_(?P<base>[a-z0-9_]+)$")
_SIDE = {"l": "left", "r": "right", "left": "left", "right": "right"}


def canonical_name(name: str) -> str:
    """The vocabulary name of one tracker joint name (``shoulder_left`` -> ``left_shoulder``, ``torso`` ->
    ``spine``); a name it does not know comes back unchanged."""
    n = str(name).strip().lower()
    if n in JOINT_ALIASES:
        return JOINT_ALIASES[n]
    if not n.startswith(("left_", "right_")):
        m = _PREFIX.match(n) or _SUFFIX.match(n)
        if m:
            n = f"{_SIDE[m.group('side')]}_{m.group('base')}"
    return JOINT_ALIASES.get(n, n)


@dataclass(frozen=True)
class JointLayout:
    """How one tracker's joints become vocabulary joints.

    Attributes
    ----------
    source : tuple of str (J_in,)
        The tracker's joint names, in its order.
    names : tuple of str (J_out,)
        Vocabulary names of the output joints: the given ones (renamed), then the derived ones.
    sources : tuple of tuple of int
        For each output joint, the input joint indices whose mean it is (one index for a given joint; an index
        may repeat, weighting it more).
    derived : dict of str to tuple of str
        Each derived joint and the (vocabulary) joints it was derived from.
    """

    source: tuple[str, ...]
    names: tuple[str, ...]
    sources: tuple[tuple[int, ...], ...]
    derived: dict[str, tuple[str, ...]]

    @property
    def identity(self) -> bool:
        """True when the layout is already the vocabulary's and nothing is derived."""
        return self.names == self.source

    def weights(self) -> np.ndarray:
        """(J_out, J_in) matrix: output joint = weights @ input joints."""
        w = np.zeros((len(self.names), len(self.source)))
        for r, src in enumerate(self.sources):
            np.add.at(w[r], list(src), 1.0 / len(src))
        return w

    def apply(self, frames: np.ndarray) -> np.ndarray:
        """Frames (..., J_in, 3) -> (..., J_out, 3); a derived joint is NaN where any of its sources is."""
        f = np.asarray(frames, dtype=float)
        if f.shape[-2:] != (len(self.source), 3):
            raise InputError(f"skeleton frames of shape {f.shape}, expected (..., {len(self.source)} joints, 3)")
        if self.identity:
            return f
        given = [s[0] for s in self.sources if len(s) == 1]
        out = np.empty(f.shape[:-2] + (len(self.names), 3))
        out[..., :len(given), :] = f[..., given, :]
        for r in range(len(given), len(self.names)):
            out[..., r, :] = f[..., list(self.sources[r]), :].mean(axis=-2)
        return out

    def index(self, needed: Iterable[str], what: str = "this model") -> np.ndarray:
        """Indices of ``needed`` vocabulary joints among :attr:`names` (:func:`require_joints`)."""
        return require_joints(self, needed, what)


def canonical_layout(joint_names: Sequence[str]) -> JointLayout:
    """The :class:`JointLayout` of a tracker's joint names: aliases resolved, reference joints derived.

    Raises :class:`InputError` when two input joints map to one vocabulary name (e.g. ``spine_base`` and
    ``hip_center``), naming both.
    """
    return _canonical_layout(tuple(str(j) for j in joint_names))


@functools.lru_cache(maxsize=64)   # a live stream asks for the same layout at every decision
def _canonical_layout(src: tuple[str, ...]) -> JointLayout:
    canon = [canonical_name(j) for j in src]
    seen: dict[str, str] = {}
    for raw, c in zip(src, canon):
        if c in seen:
            raise InputError(f"joints {seen[c]!r} and {raw!r} both name the joint {c!r}; keep one of them")
        seen[c] = raw
    pos = {c: i for i, c in enumerate(canon)}
    names, sources = list(canon), [(i,) for i in range(len(canon))]
    derived: dict[str, tuple[str, ...]] = {}
    for joint, rules in DERIVED_JOINTS.items():
        if joint in pos:
            continue
        for rule in rules:
            if all(r in pos for r in rule):
                parts = [sources[pos[r]] for r in rule]
                L = math.lcm(*(len(q) for q in parts))   # repeat sources so each rule joint weighs the same
                idx = tuple(i for q in parts for i in q * (L // len(q)))
                pos[joint] = len(names)
                names.append(joint)
                sources.append(idx)
                derived[joint] = rule
                break
    return JointLayout(src, tuple(names), tuple(sources), derived)


def to_canonical(sequences: Sequence[np.ndarray], joint_names: Sequence[str]
                 ) -> tuple[list[np.ndarray], tuple[str, ...]]:
    """Sequences (T_i, J_in, 3) in vocabulary joints (T_i, J_out, 3) and their names (:func:`canonical_layout`)."""
    layout = canonical_layout(joint_names)
    return [layout.apply(s) for s in sequences], layout.names


def to_layout(sequences: Sequence[np.ndarray], joint_names: Sequence[str], target_names: Sequence[str]
              ) -> tuple[list[np.ndarray], list[str]]:
    """Sequences (T_i, J_in, 3) of one layout in another layout's joint order (T_i, J_target, 3).

    Each target joint is looked up by its vocabulary name (aliases resolved; a reference joint the input lacks is
    derived from it); NaN where the input has no such joint. Returns the sequences and the target joints that
    were missing (in target order)."""
    target = [str(j) for j in target_names]
    if tuple(str(j) for j in joint_names) == tuple(target):
        return [np.asarray(q, dtype=float) for q in sequences], []
    layout = canonical_layout(joint_names)
    pos = {n: i for i, n in enumerate(layout.names)}
    idx = [pos.get(canonical_name(j), -1) for j in target]
    have = [k for k, i in enumerate(idx) if i >= 0]
    out = []
    for q in sequences:
        a = layout.apply(q)
        r = np.full(a.shape[:-2] + (len(target), 3), np.nan)
        r[..., have, :] = a[..., [idx[k] for k in have], :]
        out.append(r)
    return out, [target[k] for k, i in enumerate(idx) if i < 0]


def require_joints(layout: JointLayout | Sequence[str], needed: Iterable[str], what: str = "this model"
                   ) -> np.ndarray:
    """Indices of ``needed`` vocabulary joints in a layout (or a list of vocabulary names).

    Raises :class:`InputError` naming every missing joint, what it could be derived from, and the joints found.
    """
    layout = layout if isinstance(layout, JointLayout) else canonical_layout(layout)
    pos = {n: i for i, n in enumerate(layout.names)}
    needed = list(needed)
    missing = [n for n in needed if n not in pos]
    if missing:
        hints = []
        for m in missing:
            rules = DERIVED_JOINTS.get(m)
            if rules:
                hints.append(f"{m} (or, to derive it, {' or '.join(' + '.join(r) for r in rules)})")
            else:
                hints.append(m)
        found = ", ".join(layout.source)
        raise InputError(f"{what} needs joint(s) {', '.join(hints)}, which the skeleton lacks (it has: {found}; "
                         f"joint names and aliases: handsyn.body.joint_names)")
    return np.array([pos[n] for n in needed], dtype=int)
