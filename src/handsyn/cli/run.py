"""``handsyn run``: a person's hand steers a robot hand in real time (camera or video in, safe commands out)."""
from __future__ import annotations

import argparse
import json
import os
import signal
import sys
import tempfile
import threading
from pathlib import Path
from typing import Any, Callable

from handsyn import live     # lazy: --view, --foxglove, --ros2 load their libraries only when used
from handsyn import robots   # lazy: `run --urdf` loads the URDF reader (and MuJoCo) only when used
from handsyn.cli.run_arm import EXIT_COMMANDS_LOST, run_arm_robot
from handsyn.errors import InputError, NoHandError
from handsyn.extras import require_for
from handsyn.cli.options import DEFAULT_GESTURES, GESTURES_HELP

__all__ = ["register", "EXIT_COMMANDS_LOST"]

TOKEN_ENV = "HANDSYN_LINK_TOKEN"

_EPILOG = f"""\
While it runs, a progress line goes to stderr once a second (frames, fps, gesture, link state; one line updated in
place on a terminal, plain lines otherwise; --quiet turns it off). A lost link and each reconnect are printed at once.

exit status:
  0    every frame processed; with --link, every command sent
  2    bad input: a bad option, a missing file or robot model, the robot server unreachable at the start,
       or no hand in any frame
  {EXIT_COMMANDS_LOST}    with --link: commands were lost (the link went down during the run; the report says how many)
  130  interrupted by a second Ctrl-C
"""


def register(sub: argparse._SubParsersAction, groups: dict[str, argparse._SubParsersAction]) -> None:
    p = sub.add_parser(
        "run", help="steer a robot hand from a camera or video in real time",
        description="Landmarks -> gesture -> synergy reconstruction -> mapping -> safe joint commands. Frames "
                    "with no hand are skipped and counted; the robot holds, then returns to its safe posture; a source "
                    "with no hand in any frame is an error (exit 2). "
                    "Prints per-stage latency (median, p99) at the end.",
        epilog=_EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--source", required=True, help="video file, image folder, or camera index (0, 1, ...)")
    p.add_argument("--robot", help="robot name (handsyn robots list) or a robot YAML file (default mitra)")
    p.add_argument("--urdf", type=Path, metavar="HAND.urdf",
                   help="drive a robot hand read straight from a URDF (as `handsyn robots add` writes it, into a "
                        "temporary folder: its joint-map guess, unedited); not with --robot / --mjcf")
    p.add_argument("--mapping", choices=("default", "joint", "synergy", "vector", "direction", "pls"),
                   default="default",
                   help="default: the robot's own (handsyn robots show ROBOT); joint: joint-to-joint (50%% "
                        "reference, moving average, scaling); synergy: Eq. 8 robot synergies; vector: fingertip-vector "
                        "retargeting; direction: each fingertip's direction in the palm frame, near the joint "
                        "mapping; pls: a PLS control law (--law)")
    p.add_argument("--law", metavar="LAW", help="with --mapping pls: the control-law file (handsyn pls fit)")
    p.add_argument("--synergies", metavar="USER_FILE", help="with --mapping synergy: a user's own synergies "
                   "(handsyn synergies adapt) instead of those of the synthetic gestures")
    p.add_argument("--link", metavar="tcp://HOST:PORT", help="send the commands to a robot server")
    p.add_argument("--token", help=f"link shared token (default ${TOKEN_ENV})")
    p.add_argument("--record", type=Path, metavar="OUT.mcap", help="record the commands (ROS 2 JointState)")
    p.add_argument("--render", type=Path, metavar="OUT.mp4", help="write the side-by-side video (person | robot)")
    p.add_argument("--snapshot", type=Path, metavar="OUT.png", help="with --render: save the middle frame")
    p.add_argument("--mjcf", help="the --robot's MJCF file or folder (else found via its YAML / "
                                  "$HANDSYN_ROBOT_MODELS)")
    p.add_argument("--max-frames", type=int, help="stop after this many frames")
    p.add_argument("--drop-stale", action="store_true", help="drop stale frames for files too (always for cameras)")
    p.add_argument("--realtime", action=argparse.BooleanOptionalAction, default=None,
                   help="play a file at its frame rate (default: yes with --link, no otherwise)")
    p.add_argument("--no-synergies", action="store_true", help="map the measured posture, not its reconstruction")
    p.add_argument("--gestures", default=DEFAULT_GESTURES, metavar="common|asl-rules|none|MODEL",
                   help=GESTURES_HELP + "; names the person's hand in the video and the progress line")
    p.add_argument("--reject-threshold", type=float, metavar="NOVELTY",
                   help="--gestures model: novelty above which a hand is named none (default: the model's stored "
                        "open-set operating point; inf never refuses)")
    p.add_argument("--reject-confidence", type=float, metavar="P",
                   help="--gestures model: a hand whose largest class probability is below P (0-1) is named none "
                        "(default: the model's stored confidence threshold; 0 turns the check off)")
    p.add_argument("--model", help="MediaPipe hand_landmarker.task (else resolved as for handsyn landmarks)")
    p.add_argument("--foxglove", nargs="?", const="", metavar="[HOST:]PORT",
                   help="serve the run live to Foxglove (ws://127.0.0.1:8765 by default; a loopback address only): "
                        "/joint_states, /tf, the robot, the hand landmarks and the gesture (docs/foxglove-ros2.md)")
    p.add_argument("--ros2", action="store_true",
                   help="publish /joint_states, /handsyn/joint_command, /tf, /hand/gesture on ROS 2 (needs rclpy: "
                        "source /opt/ros/jazzy/setup.bash)")
    p.add_argument("--view", metavar="[HOST:]PORT", nargs="?", const="8080",
                   help="live 3-D view in a browser at http://HOST:PORT/ (default 127.0.0.1:8080; any number of "
                        "browsers; the view drops its own updates, never frames); a host that is not loopback needs "
                        "--view-token")
    p.add_argument("--view-token", metavar="TOKEN",
                   help="with --view: the token browsers off this machine give once as ?token=TOKEN "
                        "(default $HANDSYN_VIEW_TOKEN)")
    p.add_argument("--view-hz", type=float, default=15.0, metavar="HZ",
                   help="with --view: most view updates a second (default 15); the frames between are left out of "
                        "the view, never out of the run")
    p.add_argument("--json", action="store_true", help="print the report as JSON")
    p.add_argument("-q", "--quiet", action="store_true",
                   help="no progress line on stderr (a lost link and reconnects are still printed)")
    p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    from handsyn.robots.arm_hand_spec import is_arm_robot
    require_for("handsyn run", (None, "sim"), *([("--render", "video")] if args.render else []),
                *([("--record", "mcap")] if args.record else []), *([("--view", "view")] if args.view else []))
    if args.max_frames is not None and args.max_frames < 1:
        raise InputError(f"--max-frames must be at least 1, got {args.max_frames}")
    source: str | int = int(args.source) if str(args.source).isdigit() else args.source
    if isinstance(source, str) and not Path(source).exists():
        raise InputError(f"--source {source}: no such file or folder")
    if (args.law is not None) != (args.mapping == "pls"):
        raise InputError("--law LAW goes with --mapping pls (and --mapping pls needs --law)")
    mapping = f"pls:{args.law}" if args.mapping == "pls" else args.mapping
    if args.synergies is not None:
        if args.mapping != "synergy":
            raise InputError("--synergies USER_FILE goes with --mapping synergy")
        mapping = f"synergy:{args.synergies}"
    if args.urdf is not None:
        if args.robot is not None or args.mjcf is not None:
            raise InputError("--urdf HAND.urdf is the robot: give it without --robot and --mjcf")
        with tempfile.TemporaryDirectory(prefix="handsyn-urdf-") as tmp:
            args.robot = str(_robot_from_urdf(args.urdf, Path(tmp)))
            return _run_robot(args, source, mapping)
    if args.robot is None:
        args.robot = "mitra"
    if is_arm_robot(args.robot):     # an arm with a hand (robots/data/arm_hands): the arm loop
        return run_arm_robot(args, source, _run_until_signal, _live_sinks)
    return _run_robot(args, source, mapping)


def _live_sinks(args: argparse.Namespace) -> list[Any]:
    """The live outputs asked for (``--view``, ``--foxglove``, ``--ros2``), checked before anything starts."""
    sinks: list[Any] = []
    if args.view is not None:
        require_for("handsyn run", ("--view", "view"))
        sinks.append(_view_sink(args))
    if args.foxglove is not None:
        require_for("handsyn run", ("--foxglove", "foxglove"))
        host, port = live.parse_address(args.foxglove)
        sinks.append(live.FoxgloveSink(host, port))
        if not args.quiet:
            print(f"handsyn: Foxglove server on ws://{host}:{port or '<free port>'} (Foxglove: Open connection -> "
                  f"Foxglove WebSocket)", file=sys.stderr)
    if args.ros2:
        live.Ros2Sink.check()
        sinks.append(live.Ros2Sink())
    return sinks


def _robot_from_urdf(urdf: Path, folder: Path) -> Path:
    """The robot YAML ``robots add`` writes for ``urdf``, in ``folder`` (a shipped robot's name gets ``_urdf``)."""
    name = robots.urdf_robot_name(urdf, avoid_shipped=True)
    return robots.add_urdf_robot(urdf, out_dir=folder, name=name).yaml


def _run_robot(args: argparse.Namespace, source: str | int, mapping: str) -> int:
    from handsyn.gestures.choice import gesture_recognizer
    from handsyn.gestures.static_openset import check_reject_confidence
    from handsyn.runtime import LoopConfig, run_loop
    from handsyn.runtime.stream import ProgressLine
    mapping = _check_robot_model(args, mapping)
    # errors before start; NumPy here: the loop compiles its kernels in the background (handsyn.runtime.warmup)
    check_reject_confidence(args.reject_confidence, "--reject-confidence")
    if args.reject_confidence is not None and args.gestures == "asl-rules":
        raise InputError("--reject-confidence: the asl-rules recogniser has no confidence check")
    gestures = gesture_recognizer(args.gestures, reject_threshold=args.reject_threshold,
                                  reject_confidence=args.reject_confidence, jit=False)
    sinks = _live_sinks(args)
    cfg = LoopConfig(source=source, robot=args.robot, mapping=mapping, link=args.link,
                     token=args.token or os.environ.get(TOKEN_ENV), record=args.record, render=args.render,
                     snapshot=args.snapshot, mjcf=args.mjcf, max_frames=args.max_frames,
                     drop_frames=True if args.drop_stale else None, synergies=not args.no_synergies,
                     gestures=gestures,
                     model_path=args.model, realtime=args.realtime,
                     progress=ProgressLine(sys.stderr, updates=not args.quiet), sinks=sinks)
    cfg.stop = threading.Event()
    report = _run_until_signal(cfg, run_loop)
    if args.json:
        report = {k: v for k, v in report.items() if k not in ("latency_table", "mimicry_table", "tracking_table")}
        print(json.dumps(report, indent=2))
        return _exit_code(report, source)
    out = sys.stdout
    if report["interrupted"]:
        print("stopped by a signal: the recording and the video hold every frame processed", file=out)
    print(f"robot {report['robot']} ({report['mapping']} mapping): {report['frames']} frames, "
          f"{report['frames_with_hand']} with a hand, {report['no_hand']} without, {report['bad_frames']} bad, "
          f"{report['dropped']} dropped; {report['fps']:.1f} fps", file=out)
    if report.get("gesture_recognizer", "none") != "none":
        top = ", ".join(f"{g} x{n}" for g, n in list(report["gestures"].items())[:6]) or "-"
        print(f"gestures ({report['gesture_recognizer']}): {top}", file=out)
    if cfg.link:
        print(f"link {cfg.link}: {report['commands_sent']} commands sent, {report['link_errors']} send errors, "
              f"lost {report['link_losses']} time(s), {report['reconnects']} reconnects, "
              f"replies {report.get('link_replies')}", file=out)
    if "tracking_error_rad" in report:
        te = report["tracking_error_rad"]
        print(f"simulated tracking |q - command|: median {te['median']:.4f} rad, max {te['max']:.4f} rad", file=out)
        print(report["tracking_table"], file=out)
    if report.get("mimicry_table"):
        print(report["mimicry_table"], file=out)
    for key, rep in report.get("sinks", {}).items():
        if key.startswith(("foxglove", "ros2")):
            where = rep.get("url") or f"node {rep.get('node')}"
            print(f"{key} {where}: {rep.get('messages', 0)} messages, {rep['handled']} of {rep['published']} frames "
                  f"published ({rep['dropped']} dropped), {rep['errors']} errors"
                  + "".join(f"; {rep[k]}" for k in ("robot_channels", "tf", "first_error") if k in rep), file=out)
    for what in ("record", "render", "snapshot"):
        path = getattr(cfg, what)
        if path:
            print(f"wrote {path}", file=out)
    print(report["latency_table"], file=out)
    print(_latency_line(report), file=out)
    return _exit_code(report, source)


def _view_sink(args: argparse.Namespace) -> Any:
    """The ``--view`` sink, its address and token checked (and the port tried) before the run starts."""
    address = live.parse_view_address(args.view)
    token = args.view_token if args.view_token is not None else os.environ.get(live.VIEW_TOKEN_ENV) or None
    live.check_view_bind(address, token)
    live.check_port_free(address)
    sink = live.ViewSink(address, token=token, max_hz=args.view_hz)
    print(f"handsyn: live view at {address.url(token)}", file=sys.stderr)
    return sink


def _latency_line(report: dict[str, Any]) -> str:
    """Capture -> command (median, p99) and the first command's time since the start, in one line."""
    e2e, start = report.get("capture_to_command_ms"), report.get("startup", {})
    kernels = report.get("compiled_kernels", {})
    parts = [f"capture -> command: median {e2e['median_ms']:.1f} ms, p99 {e2e['p99_ms']:.1f} ms over {e2e['n']} "
             "frames" if e2e else "capture -> command: no command sent"]
    if start.get("first_command_s") is not None:
        parts.append(f"first command {start['first_command_s']:.2f} s after the {start['from']}")
    at = kernels.get("switched_at_frame")
    parts.append("compiled kernels from the first frame" if at == 0 else f"compiled kernels from frame {at}"
                 if at is not None else "compiled kernels throughout" if kernels.get("compiled")
                 else "NumPy kernels throughout")
    return "; ".join(parts)


def _exit_code(report: dict[str, Any], source: str | int) -> int:
    """0; :class:`NoHandError` when no frame had a hand (as ``handsyn landmarks``; some frames without are fine);
    :data:`EXIT_COMMANDS_LOST`, said on stderr, when the link lost commands."""
    if report["frames"] and not report["frames_with_hand"]:
        name = f"camera {source}" if isinstance(source, int) else source
        where = name if report["frames"] == 1 else f"any of the {report['frames']} frame(s) of {name}"
        raise NoHandError(f"no hand found in {where}; the robot held its safe posture")
    lost = report.get("link_errors", 0)
    if lost:
        total = lost + report["commands_sent"]
        print(f"handsyn: {lost} of {total} commands were not sent: the link went down "
              f"{report.get('link_losses', 0)} time(s), {report['reconnects']} reconnect(s) "
              f"(exit {EXIT_COMMANDS_LOST})", file=sys.stderr)
        return EXIT_COMMANDS_LOST
    return 0


def _check_robot_model(args: argparse.Namespace, mapping: str) -> str:
    """The mapping to run, checked before anything starts: a robot MJCF model this run needs (``--render``,
    ``--mapping vector`` / ``direction``) but cannot find is one error saying how to point handsyn at the models;
    a default mapping that needs it falls back to the joint mapping with one warning saying the same."""
    from handsyn.robots import load_robot
    from handsyn.robots.spec import MODELS_ENV, resolve_mjcf
    if args.mjcf is not None:        # an explicit --mjcf is checked, naming the file, where it is read
        return mapping
    spec = load_robot(args.robot)
    if "search" not in spec.mjcf:    # packaged (or absolute) models are the package's own
        return mapping
    try:
        resolve_mjcf(spec)
        return mapping
    except InputError:
        pass
    rel = spec.mjcf["search"]
    dirs = [d for d in os.environ.get(MODELS_ENV, "").split(os.pathsep) if d]
    where = f"not in {', '.join(dirs)}" if dirs else f"${MODELS_ENV} is not set"
    todo = (f"Set {MODELS_ENV} to the folder of the robot hand models, e.g. {MODELS_ENV}=../shared/data/robot_hands "
            f"(a copy of github.com/google-deepmind/mujoco_menagerie), or pass --mjcf PATH/{rel}")
    needs = [what for what, yes in (("--render", args.render is not None),
                                    (f"--mapping {mapping}", mapping in ("vector", "direction"))) if yes]
    if needs:
        raise InputError(f"robot {spec.name!r}: {' and '.join(needs)} {'need' if len(needs) > 1 else 'needs'} "
                         f"its MJCF model {rel} ({where}). {todo}")
    if mapping == "default" and spec.default_mapping in ("vector", "direction"):
        print(f"handsyn: warning: robot {spec.name!r}: its {spec.default_mapping} mapping needs its MJCF model "
              f"{rel} ({where}); using the joint mapping. {todo}", file=sys.stderr)
        return "joint"
    return mapping


def _run_until_signal(cfg: Any, run_loop: Callable[[Any], dict[str, Any]]) -> dict[str, Any]:
    """Run the loop; the first SIGINT (Ctrl-C) or SIGTERM ends it cleanly (a camera has no end: this is how a
    live run stops, and its MCAP / MP4 must be complete), a second one interrupts at once."""
    if threading.current_thread() is not threading.main_thread():
        return run_loop(cfg)

    def on_signal(signum: int, frame: Any) -> None:
        if cfg.stop.is_set():
            raise KeyboardInterrupt
        cfg.stop.set()

    previous = {sig: signal.signal(sig, on_signal) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        return run_loop(cfg)
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
