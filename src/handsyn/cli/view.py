"""``handsyn view RECORDING``: replay a run's MCAP (``run --record``) or a landmark table in the live 3-D view."""
from __future__ import annotations

import argparse
import json
import os
import signal
import sys
import threading
from pathlib import Path
from typing import Any

from handsyn import live     # lazy: the view, MuJoCo and viser load when a recording is viewed
from handsyn.errors import InputError
from handsyn.extras import require_for

__all__ = ["register"]

_EPILOG = """\
An MCAP holds the commands only: the robot moves, no hand is drawn. A landmark table (with world landmarks, as
`handsyn landmarks` or `handsyn demo` write it) goes through the same per-frame pipeline as `handsyn run`: the view
shows the hand, the robot, the gesture and the per-finger mimicry. Ctrl-C ends the replay.

exit status:
  0    replayed (or, with --check, read and checked)
  2    bad input: a missing or damaged recording, joints that do not match the robot, a port in use, ...
"""


def register(sub: argparse._SubParsersAction, groups: dict[str, argparse._SubParsersAction]) -> None:
    p = sub.add_parser("view", help="replay a run's MCAP or a landmark table in the live browser 3-D view",
                       description="Serve the live 3-D view (as `handsyn run --view`) and replay a recording in it "
                                   "at its recorded pace.",
                       epilog=_EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("recording", type=Path, metavar="RECORDING",
                   help="an .mcap written by handsyn run --record, or a landmark table (.csv / .parquet)")
    p.add_argument("--port", "--view", dest="view", default="8080", metavar="[HOST:]PORT",
                   help="where browsers open the view (default 127.0.0.1:8080); a host that is not loopback needs "
                        "--view-token")
    p.add_argument("--view-token", metavar="TOKEN", help="the token browsers off this machine give once as "
                                                         "?token=TOKEN (default $HANDSYN_VIEW_TOKEN)")
    p.add_argument("--hz", type=float, default=15.0, help="most view updates a second (default 15)")
    p.add_argument("--robot", help="the robot (default: the MCAP's frame_id, else mitra)")
    p.add_argument("--mjcf", help="the robot's MJCF file or folder")
    p.add_argument("--speed", type=float, default=1.0, help="replay speed, times the recorded pace (default 1)")
    p.add_argument("--loop", action="store_true", help="replay again and again until Ctrl-C")
    p.add_argument("--exit", action="store_true", help="exit when the replay ends (default: keep showing the last "
                                                       "frame until Ctrl-C)")
    p.add_argument("--check", action="store_true", help="read and check the recording, print what it holds, serve "
                                                        "nothing")
    p.add_argument("--json", action="store_true", help="print the report as JSON")
    p.set_defaults(func=_view)


def _view(args: argparse.Namespace) -> int:
    require_for("handsyn view", (None, "sim"), *([] if args.check else [(None, "view")]))
    if not (args.speed > 0 and args.speed < 1e6):
        raise InputError(f"--speed must be a positive number below 1e6, got {args.speed}")
    address = live.parse_view_address(args.view, what="--port")
    token = args.view_token if args.view_token is not None else os.environ.get(live.VIEW_TOKEN_ENV) or None
    live.check_view_bind(address, token, what="--port")
    rec = live.read_recording(args.recording, robot=args.robot, mjcf=args.mjcf)
    summary: dict[str, Any] = {"recording": str(rec.path), "kind": rec.kind, "robot": rec.robot.name,
                               "frames": len(rec.events), "frames_with_hand": rec.frames_with_hand,
                               "seconds": round(rec.duration_s, 3)}
    if args.check:
        print(json.dumps(summary) if args.json else
              f"{rec.path}: {rec.kind}, robot {rec.robot.name}, {len(rec.events)} frames "
              f"({rec.frames_with_hand} with a hand), {rec.duration_s:.2f} s")
        return 0
    live.check_port_free(address, what="--port")
    sink = live.ViewSink(address, token=token, max_hz=args.hz, title=f"handsyn view {rec.path.name}")
    stop = threading.Event()
    previous = {}
    if threading.current_thread() is threading.main_thread():
        previous = {sig: signal.signal(sig, lambda *_: stop.set()) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        print(f"handsyn: live view at {address.url(token)} (Ctrl-C ends it)", file=sys.stderr)
        report = live.replay(rec, sink, speed=args.speed, repeat=args.loop, stop=stop, mjcf=args.mjcf,
                        hold=not args.exit)
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    summary["view"] = report
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(f"replayed {report['frames']} of {len(rec.events)} frames of {rec.path} ({rec.kind}, robot "
              f"{rec.robot.name}) in {report['seconds']:.1f} s; {report.get('max_clients', 0)} browser(s) at most")
    return 0
