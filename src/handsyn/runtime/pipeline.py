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
from handsyn.hand._kernels import hand_state, joint_angles_checked, load_kernels
from handsyn.hand.depth import DEPTH_GAIN, scale_depth
from handsyn.jit import jit_enabled
from handsyn.robots import (DirectionRetargeting, RobotCommander, RobotSpec, load_robot, make_mapping,
                            resolve_mapping)
from handsyn.robots._kernels import (FastJointMapping, FastSafetyFilter, FastSynergyMapping, fast_command,
                                     fast_direction_command)
from handsyn.runtime.latency import StageTimer
from handsyn.synergies import default_reconstructor
from handsyn.synergies._kernels import PostureCoder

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
        Compiled, the joint and synergy mappings run every stage as one compiled call on arrays (no
        :class:`~handsyn.hand.HandState` is built); the other mappings take the reference stages with the compiled
        angles, gesture and synergy kernels.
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
        if self.jit and mapping == "joint":
            self.commander = RobotCommander(FastJointMapping(self.spec), hold_s=hold_s)
        elif self.jit and mapping == "synergy":
            self.commander = RobotCommander(FastSynergyMapping.from_gestures(self.spec), hold_s=hold_s)
        else:
            self.commander = RobotCommander(make_mapping(mapping, self.spec, mjcf=mjcf, jit=self.jit), hold_s=hold_s)
        if self.jit:
            self.commander.filter = FastSafetyFilter(self.spec)
            load_kernels()      # the other stages' kernels load in their constructors
        self._fast = self.jit and isinstance(self.commander.mapping, (FastJointMapping, FastSynergyMapping,
                                                                      DirectionRetargeting))
        self._direction = self._fast and isinstance(self.commander.mapping, DirectionRetargeting)
        self.timer = timer if timer is not None else StageTimer()
        self._recognizer: FrameGestureRecognizer | None = None
        if gestures is True or isinstance(gestures, (str, os.PathLike)):
            self._recognizer = gesture_recognizer("common" if gestures is True else gestures, jit=self.jit)
        elif gestures:
            self._recognizer = gestures
        self.gesture_name = "none" if self._recognizer is None else str(self._recognizer.name)
        self._coder: PostureCoder | None = None
        self._code: np.ndarray | None = None
        if synergies and mapping != "vector":
            self._coder = PostureCoder(default_reconstructor(), jit=self.jit)
        self.bad_frames = 0
        self._recorders_of: StageTimer | None = None

    def _recorders(self) -> tuple:
        """The timer's per-stage ``add`` (bound once per timer object; :meth:`StageTimer.reset` keeps them valid)."""
        if self._recorders_of is not self.timer:
            self._recorders_of = self.timer
            self._rec = tuple(self.timer.recorder(n) for n in ("angles", "gesture", "synergy", "mapping"))
        return self._rec

    def _synergy_posture(self, posture: np.ndarray) -> np.ndarray:
        """Olikkal et al.: end posture -> Eq. 1 velocity profile -> sparse synergy code -> integrated posture."""
        assert self._coder is not None
        out, self._code = self._coder.code(posture, warm_start=self._code)  # warm start: the last frame's code
        return out

    def process(self, world: np.ndarray | None, image: np.ndarray | None, dt: float,
                handedness: str | None = None, image_size: tuple[int, int] | None = None) -> FrameResult:
        """One frame with a hand (``world`` (21,3) m, ``image`` (21,3) normalised); never raises on bad values.

        A frame whose landmarks are missing, non-finite or degenerate is counted in :attr:`bad_frames` and treated
        as a frame without a hand. ``world`` is read with its depth scaled by :attr:`depth_gain`.
        """
        try:
            if world is not None:
                world = scale_depth(world, self.depth_gain)
            if self._fast:
                return self._process_compiled(world, image, dt, image_size, handedness)
            return self._process_stages(world, image, dt, handedness, image_size)
        except Exception as exc:  # bad values, or a stage failing on them: skip the frame, never the loop
            self.bad_frames += 1
            self._code = None     # the warm start may be what went wrong
            if not isinstance(exc, _BAD_VALUES):
                log.warning("frame skipped: %s: %s", type(exc).__name__, exc)
            return self.no_hand(dt)

    def _process_compiled(self, world: np.ndarray | None, image: np.ndarray | None, dt: float,
                          image_size: tuple[int, int] | None, handedness: str | None = None) -> FrameResult:
        """The joint / synergy / direction mapping, compiled: one kernel call per stage, on arrays (the direction
        mapping's compiled solve reads the landmarks and angles as they are)."""
        clock = time.perf_counter
        rec_angles, rec_gesture, rec_synergy, rec_mapping = self._recorders()
        t0 = clock()
        _, angles = joint_angles_checked(world if world is not None else image)
        t1 = clock()
        rec_angles(t1 - t0)
        gesture = None
        if self._recognizer is not None and image is not None:
            gesture = self._recognizer.predict_one(image, image_size, handedness)[0]
            t0, t1 = t1, clock()
            rec_gesture(t1 - t0)
        posture = None
        if self._coder is not None:
            angles, posture, self._code = self._coder.code_angles(angles, warm_start=self._code)
            t0, t1 = t1, clock()
            rec_synergy(t1 - t0)
        if self._direction:
            lm = world if world is not None else image
            cmd = fast_direction_command(self.commander, lm, angles, handedness, dt)
        else:
            cmd = fast_command(self.commander, angles, dt)
        rec_mapping(clock() - t1)
        return FrameResult(cmd, gesture, posture, True)

    def _process_stages(self, world: np.ndarray | None, image: np.ndarray | None, dt: float,
                        handedness: str | None, image_size: tuple[int, int] | None) -> FrameResult:
        """Every stage through its :class:`~handsyn.hand.HandState` interface (the NumPy reference when not jit)."""
        t = self.timer
        lm = np.asarray(world if world is not None else image, dtype=float)
        with t.stage("angles"):
            state = hand_state(lm, handedness=handedness, jit=self.jit)
        gesture = None
        if self._recognizer is not None and image is not None:
            with t.stage("gesture"):
                gesture = self._recognizer.predict_one(image, image_size, handedness)[0]
        posture = None
        if self._coder is not None:
            with t.stage("synergy"):
                posture = self._synergy_posture(state.paper_posture())
                state = state.with_posture(posture, gesture)
        with t.stage("mapping"):
            cmd = self.commander.command(state, dt)
        return FrameResult(cmd, gesture, posture, True)

    def no_hand(self, dt: float) -> FrameResult:
        """A frame without a usable hand: hold, then go to the safe posture (rate-limited)."""
        return FrameResult(self.commander.command(None, dt), None, None, False)
