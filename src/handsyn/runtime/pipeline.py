"""Everything after the landmarks, for one frame: angles -> gesture -> synergy reconstruction -> mapping -> command.

This is the part of the loop that must stay well under a frame period; ``benchmarks/bench_loop.py`` times it.
"""
from __future__ import annotations

import logging
import os
import time
from dataclasses import dataclass

import numpy as np

from handsyn.errors import HandsynError
from handsyn.gestures.choice import FrameGestureRecognizer, gesture_recognizer
from handsyn.hand import HandAngles
from handsyn.hand.depth import DEPTH_GAIN, scale_depth
from handsyn.jit import jit_enabled
from handsyn.robots import RobotCommander, RobotSpec, load_robot, make_mapping, resolve_mapping
from handsyn.runtime.latency import StageTimer
from handsyn.synergies import PostureCoder
from handsyn.synergies.online import LeaveOneOutCoders

__all__ = ["FramePipeline", "FrameResult"]

log = logging.getLogger(__name__)

_BAD_VALUES = (HandsynError, ArithmeticError, ValueError, np.linalg.LinAlgError)


@dataclass(slots=True)
class FrameResult:
    """What one frame produced."""

    command: np.ndarray          # (n_joints,) rad, safe
    gesture: str | None
    posture_deg: np.ndarray | None  # (11,) paper joints after synergy reconstruction
    ok: bool                     # False: no hand or a bad frame (robot held / returned to safety)
    gesture_score: float | None = None  # the recogniser's score of ``gesture``, 0..1 (the live view shows it)


class FramePipeline:
    """Per-frame processing after landmark detection: angles -> gesture -> synergy -> mapping + safety filter.

    The command goes to the robot as :meth:`handsyn.link.CommandClient.send_joint_command` serialises it (the link
    numbers its own messages), so the pipeline does not build a message of its own.

    Parameters
    ----------
    robot : RobotSpec or str
    mapping : {"joint", "synergy", "vector", "direction", "default"} or "pls:LAW_FILE"
        ``default``: the robot's own (YAML ``mapping``, :func:`handsyn.robots.commander.resolve_mapping`).
    gestures : str, recogniser, bool or None
        The static gesture recogniser of each frame: a ``--gestures`` value (``common``, the shipped model, the
        default; ``asl-rules``; ``none``; a model file; :func:`handsyn.gestures.choice.gesture_recognizer`), a
        recogniser object, True (``common``) or False / None (none).
    synergies : bool
        Replace the measured 11-joint posture by its sparse synergy reconstruction (Olikkal et al.) before the
        joint/synergy mapping (the vector mapping reads fingertips and ignores it).
    mjcf : path, optional
    timer : StageTimer, optional
        Where stage durations go (``angles``, ``gesture``, ``synergy``, ``mapping``).
    depth_gain : float
        Factor on the world landmarks' z before any stage (:func:`handsyn.hand.depth.scale_depth`; 1 reads them
        as MediaPipe gives them).
    jit : bool, optional
        Compiled per-frame kernels (default: yes unless ``HANDSYN_NO_JIT`` is set); False runs the NumPy
        reference code of every stage, which gives the same commands and gestures (``tests/test_kernels.py``).
        Each stage's public object picks its own code from it: :class:`~handsyn.hand.HandAngles`, the recogniser
        (:func:`~handsyn.gestures.choice.gesture_recognizer`), :class:`~handsyn.synergies.PostureCoder`, the
        mapping (:func:`~handsyn.robots.make_mapping`) and the :class:`~handsyn.robots.RobotCommander`'s safety
        filter. A frame passes between them as arrays (no :class:`~handsyn.hand.HandState` is built).
    """

    def __init__(self, robot: RobotSpec | str, mapping: str = "joint",
                 gestures: str | FrameGestureRecognizer | bool | None = "common",
                 synergies: bool = True, mjcf: str | os.PathLike[str] | None = None,
                 timer: StageTimer | None = None, hold_s: float = 0.5, jit: bool | None = None,
                 depth_gain: float = DEPTH_GAIN) -> None:
        if not (np.isfinite(depth_gain) and depth_gain > 0):
            raise HandsynError(f"depth_gain must be a positive number, got {depth_gain!r}")
        self.depth_gain = float(depth_gain)
        self.spec = load_robot(robot) if isinstance(robot, str) else robot
        mapping = resolve_mapping(mapping, self.spec, mjcf)
        self.mapping_kind = mapping
        self.jit = jit_enabled(jit)
        self.commander = RobotCommander(make_mapping(mapping, self.spec, mjcf=mjcf, jit=self.jit), hold_s=hold_s,
                                        jit=self.jit)
        self.hand_angles = HandAngles(jit=self.jit)
        self.timer = timer if timer is not None else StageTimer()
        self._recognizer: FrameGestureRecognizer | None = None
        if gestures is True or isinstance(gestures, (str, os.PathLike)):
            self._recognizer = gesture_recognizer("common" if gestures is True else gestures, jit=self.jit)
        elif gestures:
            self._recognizer = gestures
        self.gesture_name = "none" if self._recognizer is None else str(self._recognizer.name)
        self._coder: PostureCoder | None = None
        self._code: np.ndarray | None = None
        if synergies and mapping != "vector":   # the paper's online model: the recognised gesture left out
            self._coders = LeaveOneOutCoders(getattr(self._recognizer, "classes", ()), jit=self.jit)
            self._coder = self._coders.full
        self.bad_frames = 0
        self._recorders_of: StageTimer | None = None

    def _recorders(self) -> tuple:
        """The timer's per-stage ``add`` (bound once per timer object; :meth:`StageTimer.reset` keeps them valid)."""
        if self._recorders_of is not self.timer:
            self._recorders_of = self.timer
            self._rec = tuple(self.timer.recorder(n) for n in ("angles", "gesture", "synergy", "mapping"))
        return self._rec

    def process(self, world: np.ndarray | None, image: np.ndarray | None, dt: float,
                handedness: str | None = None, image_size: tuple[int, int] | None = None) -> FrameResult:
        """One frame with a hand (``world`` (21,3) m, ``image`` (21,3) normalised); never raises on bad values.

        A frame whose landmarks are missing, non-finite or degenerate is counted in :attr:`bad_frames` and treated
        as a frame without a hand. ``world`` is read with its depth scaled by :attr:`depth_gain`.
        """
        try:
            if world is not None:
                world = scale_depth(world, self.depth_gain)
            return self._process(world, image, dt, handedness, image_size)
        except Exception as exc:  # bad values, or a stage failing on them: skip the frame, never the loop
            self.bad_frames += 1
            self._code = None     # the warm start may be what went wrong
            if not isinstance(exc, _BAD_VALUES):
                log.warning("frame skipped: %s: %s", type(exc).__name__, exc)
            return self.no_hand(dt)

    def _process(self, world: np.ndarray | None, image: np.ndarray | None, dt: float, handedness: str | None,
                 image_size: tuple[int, int] | None) -> FrameResult:
        """The stages of one frame, each a public object's call on arrays."""
        clock = time.perf_counter
        rec_angles, rec_gesture, rec_synergy, rec_mapping = self._recorders()
        t0 = clock()
        lm, angles = self.hand_angles.angles(world if world is not None else image)
        t1 = clock()
        rec_angles(t1 - t0)
        gesture, score = None, None
        if self._recognizer is not None and image is not None:
            gesture, score = self._recognizer.predict_one(image, image_size, handedness)
            t0, t1 = t1, clock()
            rec_gesture(t1 - t0)
        posture = None
        if self._coder is not None:   # Olikkal et al.; warm start: the last frame's code (of the same synergies)
            coder = self._coders.coder(gesture)
            if coder is not self._coder:
                self._coder, self._code = coder, None
            angles, posture, self._code = self._coder.code_angles(angles, warm_start=self._code)
            t0, t1 = t1, clock()
            rec_synergy(t1 - t0)
        cmd = self.commander.command_arrays(lm, angles, handedness, dt)
        rec_mapping(clock() - t1)
        return FrameResult(cmd, gesture, posture, True, score)

    def no_hand(self, dt: float) -> FrameResult:
        """A frame without a usable hand: hold, then go to the safe posture (rate-limited)."""
        return FrameResult(self.commander.no_hand(dt), None, None, False)
