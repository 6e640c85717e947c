"""Everything after the landmarks, for one frame: angles -> gesture -> synergy reconstruction -> mapping -> command.

This is the part of the loop that must stay well under a frame period; ``benchmarks/bench_loop.py`` times it.
"""
from __future__ import annotations

import json
import logging
import math
import os
import time
from dataclasses import dataclass

import numpy as np

from handsyn.errors import HandsynError
from handsyn.gestures._kernels import FrameRuleRecognizer
from handsyn.hand._kernels import hand_state
from handsyn.jit import jit_enabled
from handsyn.link.protocol import PROTOCOL_VERSION, encode, joint_command
from handsyn.robots import RobotCommander, RobotSpec, load_robot, make_mapping
from handsyn.robots._kernels import FastJointMapping, FastSafetyFilter
from handsyn.runtime.latency import StageTimer
from handsyn.synergies import default_reconstructor
from handsyn.synergies._kernels import PostureCoder

__all__ = ["FramePipeline", "FrameResult", "encode_joint_command"]

log = logging.getLogger(__name__)


def encode_joint_command(seq: int, robot: str, positions: np.ndarray, t: float) -> bytes:
    """``encode(joint_command(seq, robot, positions, t=t))`` byte for byte, without building the dict.

    Floats are written with ``repr``, as :mod:`json` does; NaN and inf are refused as :func:`encode` refuses them.
    """
    pos = [float(v) for v in np.asarray(positions, dtype=float).ravel()]
    t = float(t)
    if not (math.isfinite(t) and all(map(math.isfinite, pos))):
        raise ValueError("Out of range float values are not JSON compliant")
    return ('{"v":%d,"type":"joint_command","seq":%d,"t":%r,"robot":%s,"positions":[%s]}\n'
            % (PROTOCOL_VERSION, int(seq), t, json.dumps(robot), ",".join(map(repr, pos)))).encode("utf-8")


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
    jit : bool, optional
        Compiled per-frame kernels (default: yes unless ``HANDSYN_NO_JIT`` is set); False runs the NumPy
        reference code of every stage, which gives the same commands and gestures (``tests/test_kernels.py``).
    """

    def __init__(self, robot: RobotSpec | str, mapping: str = "joint", gestures: bool = True,
                 synergies: bool = True, mjcf: str | os.PathLike[str] | None = None,
                 timer: StageTimer | None = None, hold_s: float = 0.5, jit: bool | None = None) -> None:
        self.spec = load_robot(robot) if isinstance(robot, str) else robot
        self.mapping_kind = mapping
        self.jit = jit_enabled(jit)
        if self.jit and mapping == "joint":
            self.commander = RobotCommander(FastJointMapping(self.spec), hold_s=hold_s)
        else:
            self.commander = RobotCommander(make_mapping(mapping, self.spec, mjcf=mjcf), hold_s=hold_s)
        if self.jit:
            self.commander.filter = FastSafetyFilter(self.spec)
        self.timer = timer if timer is not None else StageTimer()
        self.seq = 0
        self._recognizer: FrameRuleRecognizer | None = None
        if gestures:
            self._recognizer = FrameRuleRecognizer(jit=self.jit)
        self._coder: PostureCoder | None = None
        self._code: np.ndarray | None = None
        if synergies and mapping != "vector":
            self._coder = PostureCoder(default_reconstructor(), jit=self.jit)
        self.bad_frames = 0

    def _synergy_posture(self, posture: np.ndarray) -> np.ndarray:
        """Olikkal et al.: end posture -> Eq. 1 velocity profile -> sparse synergy code -> integrated posture."""
        assert self._coder is not None
        out, self._code = self._coder.code(posture, warm_start=self._code)  # warm start: the last frame's code
        return out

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
                state = hand_state(lm, handedness=handedness, jit=self.jit)
            gesture = None
            if self._recognizer is not None and image is not None:
                with t.stage("gesture"):
                    gesture = self._recognizer.predict_one(image, image_size)
            posture = None
            if self._coder is not None:
                with t.stage("synergy"):
                    posture = self._synergy_posture(state.paper_posture())
                    state = state.with_posture(posture, gesture)
            with t.stage("mapping"):
                cmd = self.commander.command(state, dt)
            with t.stage("serialise"):
                self.seq += 1
                if self.jit:
                    msg = encode_joint_command(self.seq, self.spec.name, cmd, time.time())
                else:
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
