"""``handsyn command-loop``: start/stop-gated dynamic gestures -> robot task commands (printed or sent on the link).

Its own module because it runs the live loop (:mod:`handsyn.runtime`, which needs the ``sim`` extra), while the
other dynamic gesture commands (:mod:`handsyn.cli.dynamic`) run in the core install.
"""
from __future__ import annotations

import argparse
import json
import math
import sys

from handsyn.cli.dynamic import _margin_option, _threshold_option
from handsyn.errors import InputError

__all__ = ["register"]


def register(sub: argparse._SubParsersAction, groups: dict[str, argparse._SubParsersAction]) -> None:
    """Add the ``command-loop`` command to the ``handsyn`` parser."""
    c = sub.add_parser("command-loop", help="start/stop-gated dynamic gestures -> robot task commands",
                       description="Left hand start pose opens a window; the right-hand gesture in it becomes a "
                                   "task command (printed, or sent over the command link with --link).")
    c.add_argument("--startstop", required=True, help="start/stop SVM model")
    c.add_argument("--model", required=True, help="dynamic gesture model (landmark input)")
    c.add_argument("--table", help="replay this landmark table (needs handedness and frame columns)")
    c.add_argument("--source", help="camera index, video or image folder (live, needs MediaPipe)")
    c.add_argument("--command", action="append", metavar="GESTURE=TASK",
                   help="map a gesture label to a robot task (home, hover, next, open, previous, stop)")
    c.add_argument("--link", help="send task commands to this command link, e.g. tcp://127.0.0.1:8765")
    c.add_argument("--token", help="command link token")
    c.add_argument("--margin", metavar="M", help="garbage margin in [0, 1] (default: the model's)")
    c.add_argument("--threshold", metavar="T",
                   help="novelty threshold above which a motion is garbage and issues no command (default: the "
                        "model's calibrated one; inf never rejects an untaught motion)")
    c.add_argument("--realtime", action="store_true", help="pace a replayed table by its timestamps")
    c.set_defaults(func=_command_loop)


def _command_loop(args: argparse.Namespace) -> int:
    from handsyn.datasets.landmark_table import read_landmark_table
    from handsyn.gestures.dynamic.dynamic_model import DynamicGestureModel
    from handsyn.gestures.dynamic.startstop import StartStopSVM
    from handsyn.gestures.dynamic.state_machine import GestureStateMachine
    from handsyn.runtime.command_loop import CommandLoop, LinkSink, PrintSink, frames_from_capture, frames_from_table
    args.margin = _margin_option(args.margin)
    threshold = _threshold_option(args.threshold)
    ss = StartStopSVM.load(args.startstop)
    dyn = DynamicGestureModel.load(args.model)
    if threshold is not None:   # the machine calls dyn.predict: the override travels as the model's point
        dyn.set_threshold(threshold)
    # which refusal point is live (a person's calibrated model, the training one, an override) is said up front
    print(f"command-loop: garbage threshold {dyn.threshold:.4g} ({dyn.threshold_origin})", file=sys.stderr)
    commands = None
    if args.command:
        commands = {}
        for item in args.command:
            if "=" not in item:
                raise InputError(f"--command {item!r}: expected GESTURE=TASK, e.g. 5=next")
            k, v = item.split("=", 1)
            commands[k] = v
    machine = GestureStateMachine(ss, dyn, commands=commands, margin=args.margin)
    sink = LinkSink(args.link, token=args.token, echo=sys.stdout) if args.link else PrintSink()
    if args.table:
        frames = frames_from_table(read_landmark_table(args.table, allow_nan=True), name=str(args.table))
    elif args.source is not None:
        frames = frames_from_capture(args.source)
    else:
        raise InputError("give --table LANDMARKS.csv (replay) or --source CAMERA|VIDEO (live)")
    loop = CommandLoop(machine, sink, realtime=args.realtime)
    try:
        stats = loop.run(frames)
    finally:
        if hasattr(sink, "close"):
            sink.close()
    print(json.dumps({"frames": stats.frames, "skipped_frames": stats.skipped_frames,
                      "dropped_frames": stats.dropped_frames, "events": stats.events,
                      "sink_errors": stats.sink_errors, "garbage_threshold": (  # null, not Infinity: strict JSON
                          dyn.threshold if math.isfinite(dyn.threshold) else None),
                      "threshold_from": dyn.threshold_origin}), file=sys.stderr)
    if loop.source_error is not None:  # no video, no camera, a camera lost, a table that cannot be replayed
        after = f" (the loop stopped after {stats.frames} frame(s))" if stats.frames else ""
        raise InputError(f"{loop.source_error}{after}")
    return 0
