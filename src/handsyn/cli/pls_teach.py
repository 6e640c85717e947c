"""``handsyn pls teach``: a person teaches the robot's postures, pair by pair (Wu & Asada, paper 001).

The person holds a posture of their own hand in front of the camera (or picks a moment of a recording with
``at T``), sets the robot posture they want for it (``set``, ``nudge``, ``pose``, or ``guess`` from a mapping, then
corrected), and ``capture``s the pair. The commands come from a terminal (one per line, a ``teach>`` prompt) or a
script (``--script``); the pairs are written as ``handsyn pls pair`` writes them, with a ``teacher`` column, so
``handsyn pls fit`` learns the taught law. See :mod:`handsyn.pls.teaching` for the commands.
"""
from __future__ import annotations

import argparse
import io
import sys
import threading
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, TextIO

from handsyn.errors import HandsynError, InputError, excerpt

if TYPE_CHECKING:   # the stages load in the handler: `handsyn pls --help` imports none of them
    import numpy as np

    from handsyn.hand import HandState
    from handsyn.pls.teaching import HandSample, TeachingSession
    from handsyn.robots import RobotSpec

__all__ = ["register_teach"]

_EPILOG = """\
commands (one per line; '#' starts a comment):
  at T                        (a recording) look at the person's hand at time T, seconds
  set JOINT DEG [JOINT DEG]   put robot joints at DEG degrees (clamped to their limits, said so)
  nudge JOINT DEG             move a robot joint by DEG degrees
  pose neutral|reference|safe the robot's named posture
  guess                       the posture --guess MAPPING gives for the hand now (then correct it)
  capture                     pair the steady hand now with the robot posture now
  undo | show | quit

A capture needs a steady hand: --min-frames frames with a hand in the last --window seconds, no joint varying by
more than --max-std degrees. From a script, the first bad command stops the session (exit 2, nothing written);
at the prompt it is said and the session goes on. The pairs are written at the end (also on Ctrl-C or end of input).
"""


def register_teach(s: argparse._SubParsersAction) -> None:
    """Add ``teach`` to the ``handsyn pls`` subcommands."""
    t = s.add_parser("teach", help="a person teaches the robot's postures, pair by pair (paired tables for pls fit)",
                     description="Record paired postures the way paper 001's were chosen: the person's hand (a "
                                 "camera, a video or a landmark table) beside a robot posture the person sets.",
                     epilog=_EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    src = t.add_mutually_exclusive_group(required=True)
    src.add_argument("--landmarks", metavar="TABLE", help="a landmark table with world landmarks (handsyn landmarks)")
    src.add_argument("--source", metavar="VIDEO|CAMERA", help="a video file (detected first) or a camera index (live)")
    t.add_argument("--robot", required=True, help="robot name or YAML")
    t.add_argument("--teacher", required=True, metavar="NAME",
                   help="who taught the pairs (written in the 'teacher' column: say who chose them)")
    t.add_argument("--script", metavar="FILE", help="commands from a file (else the terminal)")
    t.add_argument("--guess", choices=("joint", "synergy", "vector", "direction"),
                   help="the mapping the 'guess' command starts from")
    t.add_argument("--mjcf", help="the robot's MJCF (--guess vector/direction), else found via $HANDSYN_ROBOT_MODELS")
    t.add_argument("--model", help="MediaPipe hand_landmarker.task (with --source)")
    t.add_argument("--window", type=float, default=0.3, metavar="S", help="steady-hand window, s (default 0.3)")
    t.add_argument("--min-frames", type=int, default=3, help="frames with a hand in the window (default 3)")
    t.add_argument("--max-std", type=float, default=6.0, metavar="DEG",
                   help="largest joint standard deviation over the window, deg (default 6)")
    t.add_argument("--human-out", required=True, metavar="CSV", help="human angles, deg (+ source, timestamp_ms, teacher)")
    t.add_argument("--robot-out", required=True, metavar="CSV", help="robot postures, rad")
    t.set_defaults(func=run_teach)


def run_teach(args: argparse.Namespace) -> int:
    """Handler of ``handsyn pls teach``."""
    from handsyn.pls.teaching import TeachingSession
    from handsyn.robots import load_robot

    spec = load_robot(args.robot)
    session = TeachingSession(spec, guess=_guess_fn(args, spec), window_s=args.window, min_frames=args.min_frames,
                              max_std_deg=args.max_std)
    lock = threading.Lock()
    live: _LiveHand | None = None
    source_name = args.landmarks or args.source
    if args.landmarks is not None:
        session.load_recording(_table_samples(Path(args.landmarks)))
    elif str(args.source).isdigit():
        live = _LiveHand(int(args.source), session, lock, args.model)
        live.start()
    else:
        if not Path(args.source).exists():
            raise InputError(f"--source {args.source}: no such file or folder")
        session.load_recording(_video_samples(args.source, args.model))
    try:
        script = _read_script(Path(args.script)) if args.script is not None else None
        _command_loop(session, lock, io.StringIO(script) if script is not None else sys.stdin,
                      scripted=script is not None, name=args.script or "<stdin>")
    finally:
        if live is not None:
            live.stop()
    return _write_pairs(session, args, str(source_name))


#: Largest teaching script, bytes, and longest command line, characters: a command is a few words.
MAX_SCRIPT_BYTES = 1 << 16
MAX_LINE_CHARS = 500


def _read_script(path: Path) -> str:
    """The text of a teaching script (UTF-8, at most :data:`MAX_SCRIPT_BYTES`)."""
    if not path.is_file():
        raise InputError(f"--script {path}: no such file")
    if path.stat().st_size > MAX_SCRIPT_BYTES:
        raise InputError(f"--script {path}: {path.stat().st_size} bytes; a teaching script is a few commands "
                         f"(at most {MAX_SCRIPT_BYTES} bytes)")
    try:
        return path.read_bytes().decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(f"--script {path}: not UTF-8 text (byte {exc.start})") from None


def _command_loop(session: TeachingSession, lock: threading.Lock, lines: TextIO, scripted: bool, name: str) -> None:

    prompt = not scripted and lines.isatty()
    n = 0
    while True:
        if prompt:
            print("teach> ", end="", file=sys.stderr, flush=True)
        try:
            line = lines.readline()
        except KeyboardInterrupt:
            print(file=sys.stderr)
            return
        if not line:
            return
        n += 1
        if line.strip().lower() in ("quit", "exit"):
            return
        try:
            if len(line) > MAX_LINE_CHARS:
                raise InputError(f"teaching: the command is {len(line)} characters long (at most {MAX_LINE_CHARS})")
            with lock:
                said = session.execute(line)
        except InputError as exc:
            if scripted:
                raise InputError(f"{name}, line {n}: {exc}") from None
            print(f"handsyn: {exc}", file=sys.stderr)
            continue
        if said:
            print(said, file=sys.stderr)


def _write_pairs(session: TeachingSession, args: argparse.Namespace, source: str) -> int:
    import numpy as np
    import pandas as pd

    from handsyn.atomic import atomic_write_text
    from handsyn.hand import HUMAN_ANGLES


    human, robot, t = session.arrays()
    # timestamp_ms is landmark-table metadata, which `pls fit` skips as a joint (and may --split-col by)
    H = pd.DataFrame({"source": source, "timestamp_ms": np.round(t * 1000.0, 1), "teacher": args.teacher})
    H = pd.concat([H, pd.DataFrame(human, columns=list(HUMAN_ANGLES))], axis=1)
    R = pd.DataFrame(robot, columns=list(session.spec.joints))
    atomic_write_text(args.robot_out, R.to_csv(index=False))
    atomic_write_text(args.human_out, H.to_csv(index=False))
    print(f"{len(H)} taught pair(s) ({session.spec.name}, teacher {args.teacher}); wrote {args.human_out}, "
          f"{args.robot_out}")
    return 0


def _state(world: np.ndarray | None, handedness: Any) -> HandState | None:
    """The hand state of one frame's world landmarks, or None for a missing / degenerate hand."""
    import numpy as np

    from handsyn.hand import HandState


    if world is None or not np.all(np.isfinite(world)):
        return None
    try:
        return HandState.from_landmarks(world, handedness=handedness if isinstance(handedness, str) else None)
    except InputError:
        return None


def _table_samples(path: Path) -> list[HandSample]:
    import numpy as np
    import pandas as pd

    from handsyn.datasets import read_landmark_table
    from handsyn.datasets.landmark_table import check_world_columns, world_landmarks_array
    from handsyn.pls.teaching import HandSample

    df = read_landmark_table(path, allow_nan=True)
    check_world_columns(df, path)
    if "timestamp_ms" not in df.columns:
        raise InputError(f"{path}: no timestamp_ms column: 'at T' needs the time of each row")
    world = world_landmarks_array(df, str(path))
    hands = df["handedness"].tolist() if "handedness" in df.columns else [None] * len(df)
    times = pd.to_numeric(df["timestamp_ms"], errors="coerce").to_numpy(dtype=float)
    bad = np.isnan(times) & df["timestamp_ms"].notna().to_numpy()
    if bad.any():
        r = int(np.flatnonzero(bad)[0])
        raise InputError(f"{path}: timestamp_ms is not a number at row {r + 1}: {excerpt(df['timestamp_ms'].iloc[r])}")
    out = []
    for w, h, t in zip(world, hands, times):
        st = _state(w, h)
        if st is not None and t == t:
            out.append(HandSample(t / 1000.0, st.angles_deg, st))
    return out


def _video_samples(source: str, model: str | None) -> list[HandSample]:
    from handsyn.capture import HandLandmarkDetector, iter_frames
    from handsyn.pls.teaching import HandSample

    out = []
    with HandLandmarkDetector(model_path=model, num_hands=1, mode="video") as det:
        for frame in iter_frames(source):
            obs = det.detect(frame.rgb, timestamp_ms=frame.timestamp_ms, frame=frame.index, source=frame.source)
            if obs:
                st = _state(obs[0].world_landmarks, obs[0].handedness)
                if st is not None:
                    out.append(HandSample(frame.timestamp_ms / 1000.0, st.angles_deg, st))
    return out


def _guess_fn(args: argparse.Namespace, spec: RobotSpec) -> Callable[[HandSample], np.ndarray] | None:
    """``guess(sample) -> q``: the --guess mapping on the sample's hand state, or None."""
    if args.guess is None:
        return None
    from handsyn.robots import JointMapping, SynergyMapping, make_mapping

    mapping = make_mapping(args.guess, spec, mjcf=args.mjcf)

    def guess(sample: HandSample) -> np.ndarray:
        st = sample.hand
        if isinstance(mapping, JointMapping):
            return mapping.map_angles(st.angles_deg)
        if isinstance(mapping, SynergyMapping):
            return mapping.map_posture(st.paper_posture())
        return mapping.map(st)
    return guess


class _LiveHand:
    """A camera's hands fed to the session in a thread (newest frames; a frame MediaPipe fails on is skipped)."""

    def __init__(self, camera: int, session: TeachingSession, lock: threading.Lock, model: str | None) -> None:
        self.camera, self.session, self.lock, self.model = camera, session, lock, model
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="handsyn-teach-camera", daemon=True)
        self.frames = self.skipped = 0

    def start(self) -> None:
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5.0)

    def _run(self) -> None:
        from handsyn.capture import HandLandmarkDetector, iter_frames
        from handsyn.pls.teaching import HandSample

        t0 = time.monotonic()
        with HandLandmarkDetector(model_path=self.model, num_hands=1, mode="video") as det:
            for frame in iter_frames(self.camera):
                if self._stop.is_set():
                    return
                self.frames += 1
                try:
                    obs = det.detect(frame.rgb, timestamp_ms=frame.timestamp_ms, frame=frame.index,
                                     source=frame.source)
                except (HandsynError, RuntimeError, ValueError):   # a frame MediaPipe fails on is skipped
                    obs = []
                st = _state(obs[0].world_landmarks, obs[0].handedness) if obs else None
                if st is None:
                    self.skipped += 1
                    continue
                with self.lock:
                    self.session.observe(HandSample(time.monotonic() - t0, st.angles_deg, st))
