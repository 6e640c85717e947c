"""Sim-vs-command tracking per robot and video, without and with the robots' ``sim:`` blocks (issue 19 item 3).

Plays recorded MediaPipe landmarks (an ``.npz`` with ``world`` (n,21,3) m, ``image`` (n,21,3), ``hand`` (n,),
``t`` (n,) ms, ``size`` (k,2)) through :class:`handsyn.runtime.FramePipeline` (the robot's default mapping) and
steps a :class:`handsyn.sim.RobotSim` at the frame times, as ``handsyn run --render`` does; prints a Markdown table
of the per-joint |sim - command| (median and p95 over frames and joints, the median of each frame's largest, the
worst joint by p95, the share of (frame, joint) values held off by the robot's own body and the median of the
others).

    PYTHONPATH=src MUJOCO_GL=egl HANDSYN_ROBOT_MODELS=/path/to/robot_hands \
        python scripts/sim_tracking.py CACHE/human_hand_video.npz CACHE/samples_gesture_test_video.npz
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path

import numpy as np

from handsyn.robots import load_robot
from handsyn.runtime.pipeline import FramePipeline
from handsyn.sim import RobotSim
from handsyn.sim.tracking import TrackingMeter

MAPPING = __import__("os").environ.get("HANDSYN_SIM_TRACKING_MAPPING", "default")
ROBOTS = ("mitra", "sr_fingers", "allegro", "shadow", "leap_right")


def commands(robot: str, rec: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """The default mapping's command per frame (n, n_joints) rad and the frame steps (n,) s, as the live loop."""
    pipe = FramePipeline(robot, MAPPING)
    size = tuple(int(v) for v in rec["size"][0])
    t = rec["t"] / 1000.0
    out, steps, last = [], [], None
    for i in range(len(t)):
        dt = 1 / 30 if last is None else max(t[i] - last, 0.0)
        last = t[i]
        world = rec["world"][i]
        if rec["hand"][i] == "" or not np.isfinite(world).all():
            res = pipe.no_hand(dt)
        else:
            res = pipe.process(world, rec["image"][i], dt, handedness=str(rec["hand"][i]), image_size=size)
        out.append(res.command)
        steps.append(dt)
    return np.array(out), np.array(steps)


def track(spec, cmds: np.ndarray, steps: np.ndarray) -> dict:
    """Step the simulated robot to each command for its frame's time; the meter's summary."""
    meter = TrackingMeter(spec.joints)
    with RobotSim(spec) as sim:
        for c, dt in zip(cmds, steps):
            sim.set_target(c)
            sim.step(dt if dt > 0 else 1 / 30)
            meter.add(c, sim.positions(), sim.self_contacts())
    return meter.summary()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("recordings", nargs="+", type=Path)
    ap.add_argument("--robots", default=",".join(ROBOTS))
    ap.add_argument("--json", type=Path, help="also write the summaries here")
    args = ap.parse_args(argv)
    rows, dump = [], {}
    print("| robot | video | sim block | median | p95 | frame max (median) | worst joint (p95) | into own body "
          "| median of the rest |")
    print("|---|---|---|---|---|---|---|---|---|")
    for robot in args.robots.split(","):
        spec = load_robot(robot)
        for path in args.recordings:
            with np.load(path) as z:
                rec = {k: z[k] for k in z.files}
            cmds, steps = commands(robot, rec)
            for label, s in (("before", dataclasses.replace(spec, sim={})), ("after", spec)):
                sm = track(s, cmds, steps)
                w = sm["worst"][0]
                row = (f"| {robot} | {path.stem} | {label} | {sm['median']:.3f} | {sm['p95']:.3f} | "
                       f"{sm['frame_max_median']:.3f} | {w} {sm['joints'][w]['p95']:.3f} | "
                       f"{100 * sm['self_contact']:.1f} % | {'-' if sm['free_median'] is None else format(sm['free_median'], '.3f')} |")
                print(row, flush=True)
                rows.append(row)
                dump[f"{robot}/{path.stem}/{label}"] = sm
    if args.json:
        args.json.write_text(json.dumps(dump, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
