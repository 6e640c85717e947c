"""``handsyn run --robot ARM_HAND_ROBOT``: a person's arm and hand drive an arm + hand robot (the arm loop)."""
from __future__ import annotations

import argparse
import json
import os
import sys
import threading
from typing import Any, Callable

from handsyn.errors import InputError
from handsyn.extras import require_for

__all__ = ["run_arm_robot", "arm_report_lines", "EXIT_COMMANDS_LOST"]

TOKEN_ENV = "HANDSYN_LINK_TOKEN"
EXIT_COMMANDS_LOST = 3
"""Exit code of a run whose link lost commands (the robot server went away or restarted mid-run)."""


def _fmt(stats: dict[str, float] | None, unit: str) -> str:
    return "-" if not stats else f"median {stats['median']:.1f} {unit}, p95 {stats['p95']:.1f} {unit} (n {stats['n']})"


def arm_report_lines(r: dict[str, Any]) -> list[str]:
    """The printed report of an arm run."""
    who = "both of the person's arms" if r["side"] == "both" else f"the person's {r['side']} arm"
    lines = [
        f"robot {r['robot']} (arm {r['arm']}, hand {r['hand']}, {r['mapping']} mapping, {who}): "
        f"{r['frames']} frames, {r['frames_with_person']} with the arm seen, {r['frames_with_hand']} with its hand; "
        f"{r['fps']:.1f} fps (control {r['control_ms']['median']:.2f} ms median per frame)",
        f"palm vs the scaled target: {_fmt(r['palm_error_mm'], 'mm')}; after {r.get('settle_s', 1.0):g} s of "
        f"tracking: {_fmt(r['palm_error_mm_settled'], 'mm')}",
        f"palm orientation: {_fmt(r['orientation_error_deg'], 'deg')}; settled: "
        f"{_fmt(r['orientation_error_deg_settled'], 'deg')}",
        f"frames at a joint limit {100 * r['at_position_limit']:.1f} %, at a velocity limit "
        f"{100 * r['at_velocity_limit']:.1f} %; targets beyond reach {100 * r['target_beyond_reach']:.1f} %, lifted "
        f"to the minimum height {100 * r['target_lifted_to_min_height']:.1f} % (best effort within the limits)",
        f"commands outside the joint limits {r['violations']['position']}, over a velocity limit "
        f"{r['violations']['velocity']}; safety filter: {r['safety']}",
    ]
    if r.get("link"):
        lines.append(f"link {r['link']}: {r['commands_sent']} commands sent (arm and hand joints), "
                     f"{r['link_errors']} not sent, lost {r['link_losses']} time(s), {r['reconnects']} reconnects, "
                     f"replies {r.get('link_replies')}")
    for key, rep in r.get("sinks", {}).items():
        where = rep.get("url") or (f"node {rep['node']}" if rep.get("node") else "")
        lines.append(f"{key} {where}: {rep['handled']} of {rep['published']} frames published ({rep['dropped']} "
                     f"dropped), {rep['errors']} errors"
                     + "".join(f"; {rep[k]}" for k in ("robot_channels", "tf", "first_error") if k in rep))
    for what in ("record", "render", "snapshot"):
        if r.get(what):
            lines.append(f"wrote {r[what]}")
    return lines


def run_arm_robot(args: argparse.Namespace, source: str | int,
                  run_until_signal: Callable[[Any, Callable[[Any], dict[str, Any]]], dict[str, Any]] | None = None,
                  live_sinks: Callable[[argparse.Namespace], list[Any]] | None = None) -> int:
    """Run the arm loop for ``handsyn run`` (``args`` as :mod:`handsyn.cli.run` parses them); ``run_until_signal``
    runs it so that the first Ctrl-C / SIGTERM ends it cleanly (``handsyn run``'s), else it runs as is;
    ``live_sinks`` builds the ``--view`` / ``--foxglove`` / ``--ros2`` outputs from ``args`` (``handsyn run``'s, as
    for a robot hand: here they show the whole robot, arm and hand). ``--link`` sends every arm and hand joint."""
    from handsyn.runtime.arm_loop import ArmLoopConfig
    from handsyn.runtime.arm_loop import is_skeleton_file
    from handsyn.runtime.arm_loop import run_arm_loop
    require_for("handsyn run", (f"--robot {args.robot}", "qp"))   # the arm's QP solver (DAQP)
    if args.urdf is not None:
        raise InputError(f"--urdf is not available with an arm + hand robot ({args.robot})")
    if is_skeleton_file(source) and args.model:
        raise InputError("--model (the hand landmarker) does not apply to a skeleton recording")
    mapping = f"pls:{args.law}" if args.mapping == "pls" else args.mapping
    cfg = ArmLoopConfig(source=source, robot=args.robot, mapping=mapping, record=args.record, render=args.render,
                        snapshot=args.snapshot, max_frames=args.max_frames, synergies=not args.no_synergies,
                        arm_mjcf=args.mjcf, model_path=args.model, link=args.link,
                        token=args.token or os.environ.get(TOKEN_ENV), realtime=args.realtime,
                        notify=lambda line: print(f"handsyn: {line}", file=sys.stderr))
    cfg.sinks = live_sinks(args) if live_sinks is not None else []
    cfg.stop = threading.Event()
    report = run_until_signal(cfg, run_arm_loop) if run_until_signal is not None else run_arm_loop(cfg)
    if report.get("interrupted"):
        print("stopped by a signal: the recording and the video hold every frame processed", file=sys.stderr)
    if args.json:
        print(json.dumps(report, indent=2))
    else:
        print("\n".join(arm_report_lines(report)), file=sys.stdout)
    lost = report.get("link_errors", 0)
    if lost:
        print(f"handsyn: {lost} of {lost + report['commands_sent']} commands were not sent: the link went down "
              f"{report.get('link_losses', 0)} time(s), {report['reconnects']} reconnect(s) "
              f"(exit {EXIT_COMMANDS_LOST})", file=sys.stderr)
        return EXIT_COMMANDS_LOST
    return 0
