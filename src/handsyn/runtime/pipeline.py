"""Everything after the landmarks, for one frame: angles -> gesture -> synergy reconstruction -> mapping -> command.

This is the part of the loop that must stay well under a frame period; ``benchmarks/bench_loop.py`` times it.
"""
from __future__ import annotations

import logging
import os
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from handsyn.errors import HandsynError
from handsyn.gestures import StaticRuleRecognizer
from handsyn.hand import HandState
from handsyn.link.protocol import encode, joint_command
from handsyn.robots import RobotCommander, RobotSpec, load_robot, make_mapping
from handsyn.runtime.latency import StageTimer
from handsyn.synergies import default_reconstructor, posture_to_velocity_profile, velocity_profile_to_posture

__all__ = ["FramePipeline", "FrameResult"]

log = logging.getLogger(__name__)


@dataclass
class FrameResult:
    """What one frame produced."""

    command: np.ndarray          # (n_joints,) rad, safe
    gesture: str | None
    posture_deg: np.ndarray | None  # (11,) paper joints after synergy reconstruction
    message: bytes | None        # the serialised joint_command line
    ok: bool                     # False: no hand or a bad frame (robot held / returned to safety)


class FramePipeline:
    """Per-frame processing after landmark detection.

    Parameters
    ----------
    robot : RobotSpec or str
    mapping : {"joint", "synergy", "vector"}
    gestures : bool
        Recognise the static gesture (rule recogniser) each frame.
    synergies : bool
        Replace the measured 11-joint posture by its sparse synergy reconstruction (Olikkal et al.) before the
        joint/synergy mapping (the vector mapping reads fingertips and ignores it).
    mjcf : path, optional
    timer : StageTimer, optional
        Where stage durations go.
    """

    def __init__(self, robot: RobotSpec | str, mapping: str = "joint", gestures: bool = True,
                 synergies: bool = True, mjcf: str | os.PathLike[str] | None = None,
                 timer: StageTimer | None = None, hold_s: float = 0.5) -> None:
        self.spec = load_robot(robot) if isinstance(robot, str) else robot
        self.mapping_kind = mapping
        self.commander = RobotCommander(make_mapping(mapping, self.spec, mjcf=mjcf), hold_s=hold_s)
        self.timer = timer if timer is not None else StageTimer()
        self.seq = 0
        self._recognizer: Any = None
        if gestures:
            self._recognizer = StaticRuleRecognizer()
        self._reconstructor: Any = None
        self._code: np.ndarray | None = None
        if synergies and mapping != "vector":
            self._reconstructor = default_reconstructor()
        self.bad_frames = 0

    def _synergy_posture(self, posture: np.ndarray) -> np.ndarray:
        """Olikkal et al.: end posture -> Eq. 1 velocity profile -> sparse synergy code -> integrated posture."""
        prof = posture_to_velocity_profile(posture)
        self._code = self._reconstructor.encode(prof, warm_start=self._code)  # warm start: the last frame's code
        return velocity_profile_to_posture(self._reconstructor.decode(self._code))

    def process(self, world: np.ndarray | None, image: np.ndarray | None, dt: float,
                handedness: str | None = None, image_size: tuple[int, int] | None = None) -> FrameResult:
        """One frame with a hand (``world`` (21,3) m, ``image`` (21,3) normalised); never raises on bad values.

        A frame whose landmarks are missing, non-finite or degenerate is counted in :attr:`bad_frames` and treated
        as a frame without a hand.
        """
        t = self.timer
        try:
            lm = np.asarray(world if world is not None else image, dtype=float)
            with t.stage("angles"):
                state = HandState.from_landmarks(lm, handedness=handedness)
            gesture = None
            if self._recognizer is not None and image is not None:
                with t.stage("gesture"):
                    gesture = self._recognizer.predict(np.asarray(image, dtype=float)[None], image_size)[0]
            posture = None
            if self._reconstructor is not None:
                with t.stage("synergy"):
                    posture = self._synergy_posture(state.paper_posture())
                    state = state.with_posture(posture, gesture)
            with t.stage("mapping"):
                cmd = self.commander.command(state, dt)
            with t.stage("serialise"):
                self.seq += 1
                msg = encode(joint_command(self.seq, self.spec.name, cmd, t=time.time()))
            return FrameResult(cmd, gesture, posture, msg, True)
        except Exception as exc:  # bad values, or a stage failing on them: skip the frame, never the loop
            self.bad_frames += 1
            self._code = None     # the warm start may be what went wrong
            if not isinstance(exc, (HandsynError, ArithmeticError, ValueError, np.linalg.LinAlgError)):
                log.warning("frame skipped: %s: %s", type(exc).__name__, exc)
            return self.no_hand(dt)

    def no_hand(self, dt: float) -> FrameResult:
        """A frame without a usable hand: hold, then go to the safe posture (rate-limited)."""
        return FrameResult(self.commander.command(None, dt), None, None, None, False)
