"""The arm loop on real recordings: palm tracking error against the scaled target, limits, violations, frames/s.

Every number comes from :func:`handsyn.runtime.arm_loop.run_arm_loop`, the loop ``handsyn run --robot iiwa_mitra``
runs: the shared videos (MediaPipe Pose + Hands) and the arm-moving actions of UTKinect-Action3D (labelled
segments, each replayed as its own skeleton-npz at 30 frames/s) and MSRAction3D (whole files, 15 frames/s).

    HANDSYN_ROBOT_MODELS=../shared/data/robot_hands:../shared/data/robot_arms MUJOCO_GL=egl \\
        python benchmarks/bench_arm_teleop.py [--robot iiwa_mitra] [--json out.json] [--quick]

Errors pool the frames of all recordings of a set (median / p95); ``settled`` leaves out the first second after the
person is (re)acquired, while the arm travels from its safe posture.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from handsyn.body.skeletons import SkeletonSet, read_utkinect, write_skeleton_npz
from handsyn.errors import InputError
from handsyn.runtime.arm_loop import ArmLoopConfig, run_arm_loop

SHARED = Path(os.environ.get("HANDSYN_SHARED_DATA", Path(__file__).resolve().parents[2] / "shared" / "data"))
UTK_ARM_ACTIONS = ("wave_hands", "clap_hands", "throw", "push", "pull")
MSR_ARM_ACTIONS = {1: "high arm wave", 2: "horizontal arm wave", 3: "hammer", 4: "hand catch", 5: "forward punch",
                   6: "high throw", 7: "draw X", 8: "draw tick", 9: "draw circle", 10: "hand clap",
                   11: "two hand wave", 12: "side boxing"}


class Pool:
    """Frames pooled over the recordings of one set."""

    def __init__(self, name: str) -> None:
        self.name = name
        self.runs = 0
        self.frames = self.person = self.hand = 0
        self.pos: list[float] = []
        self.ori: list[float] = []
        self.pos_s: list[float] = []
        self.ori_s: list[float] = []
        self.at_pos = self.at_vel = self.beyond = self.lifted = 0.0
        self.violations = 0
        self.seconds = 0.0
        self.no_person = 0
        self.control_ms: list[float] = []

    def add(self, r: dict, meter_lists: dict) -> None:
        self.runs += 1
        self.frames += r["frames"]
        self.person += r["frames_with_person"]
        self.hand += r["frames_with_hand"]
        for key, dst in (("pos", self.pos), ("ori", self.ori), ("pos_s", self.pos_s), ("ori_s", self.ori_s)):
            dst.extend(meter_lists[key])
        self.at_pos += r["at_position_limit"] * r["frames"]
        self.at_vel += r["at_velocity_limit"] * r["frames"]
        self.beyond += r["target_beyond_reach"] * r["frames_with_person"]
        self.lifted += r["target_lifted_to_min_height"] * r["frames_with_person"]
        self.violations += r["violations"]["position"] + r["violations"]["velocity"]
        self.seconds += r["seconds"]
        self.control_ms.append(r["control_ms"]["median"])

    def row(self) -> dict:
        def st(x: list[float], scale: float = 1.0) -> list[float] | None:
            return None if not x else [float(np.median(x)) * scale, float(np.percentile(x, 95)) * scale]

        n, p = max(self.frames, 1), max(self.person, 1)
        return {"set": self.name, "recordings": self.runs, "no_person": self.no_person, "frames": self.frames,
                "with_person": self.person, "with_hand": self.hand, "palm_mm": st(self.pos, 1000),
                "palm_mm_settled": st(self.pos_s, 1000), "orientation_deg": st(self.ori),
                "orientation_deg_settled": st(self.ori_s), "at_joint_limit": self.at_pos / n,
                "at_velocity_limit": self.at_vel / n, "beyond_reach": self.beyond / p, "lifted": self.lifted / p,
                "violations": self.violations, "fps": self.frames / self.seconds if self.seconds else None,
                "control_ms": float(np.median(self.control_ms)) if self.control_ms else None}


def _run(cfg: ArmLoopConfig) -> tuple[dict, dict] | None:
    cfg.keep_errors = True
    try:
        r = run_arm_loop(cfg)
    except InputError as exc:
        if "in any of the" in str(exc):     # no person / arm in the whole recording
            return None
        raise
    e = r["errors"]
    return r, {"pos": e["palm_m"], "ori": e["orientation_deg"], "pos_s": e["palm_m_settled"],
               "ori_s": e["orientation_deg_settled"]}


def bench_videos(robot: str, render_dir: Path | None) -> list[dict]:
    rows = []
    for name in ("samples_gesture_test_video", "human_hand_video"):
        src = SHARED / "hand_media" / f"{name}.mp4"
        if not src.is_file():
            continue
        pool = Pool(f"video {name}")
        kw = {}
        if render_dir is not None:
            kw = dict(render=render_dir / f"arm_{name}.mp4", snapshot=render_dir / f"arm_{name}.png",
                      record=render_dir / f"arm_{name}.mcap")
        got = _run(ArmLoopConfig(source=str(src), robot=robot, **kw))
        if got is None:
            pool.no_person += 1
            pool.frames = 0
        else:
            pool.add(*got)
        rows.append(pool.row())
    return rows


def bench_utkinect(robot: str, quick: bool, speed: float = 1.0) -> list[dict]:
    folder = SHARED / "kinect_skeletons" / "UTKinect" / "joints"
    if not folder.is_dir():
        return []
    data = read_utkinect(folder)
    tag = "" if speed == 1.0 else f" (played at {speed:g}x)"
    pools = {a: Pool(f"UTKinect {a}{tag}") for a in UTK_ARM_ACTIONS}
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(len(data.sequences)):
            label = str(data.labels[k])
            if label not in pools or (quick and data.subjects[k] > 3):
                continue
            p = write_skeleton_npz(Path(tmp) / f"{data.ids[k]}.npz",
                                   SkeletonSet([data.sequences[k]], data.joints, ids=np.array([data.ids[k]])))
            got = _run(ArmLoopConfig(source=str(p), robot=robot, skeleton_fps=30.0 * speed))
            if got is None:
                pools[label].no_person += 1
            else:
                pools[label].add(*got)
    return [p.row() for p in pools.values()]


def bench_msr(robot: str, quick: bool) -> list[dict]:
    folder = SHARED / "kinect_skeletons" / "MSRAction3D" / "real_world_coordinates"
    if not folder.is_dir():
        return []
    rows = []
    for a, name in MSR_ARM_ACTIONS.items():
        pool = Pool(f"MSRAction3D a{a:02d} {name}")
        for f in sorted(folder.glob(f"a{a:02d}_s*_e01_skeleton3D.txt")):
            if quick and int(f.name[5:7]) > 3:
                continue
            got = _run(ArmLoopConfig(source=str(f), robot=robot))
            if got is None:
                pool.no_person += 1
            else:
                pool.add(*got)
        rows.append(pool.row())
    return rows


def _fmt(v: list[float] | None) -> str:
    return "-" if v is None else f"{v[0]:.1f} / {v[1]:.1f}"


def table(rows: list[dict]) -> str:
    head = ("| set | recordings (no person) | frames with arm / hand | palm mm med / p95 | settled | orientation deg "
            "med / p95 | settled | at joint limit | at velocity limit | beyond reach | commands outside limits "
            "| fps | control ms |")
    out = [head, "|" + "---|" * (head.count("|") - 1)]
    for r in rows:
        fps = "-" if r["fps"] is None else f"{r['fps']:.0f}"
        out.append(f"| {r['set']} | {r['recordings']} ({r['no_person']}) | {r['with_person']} / {r['with_hand']} | "
                   f"{_fmt(r['palm_mm'])} | {_fmt(r['palm_mm_settled'])} | {_fmt(r['orientation_deg'])} | "
                   f"{_fmt(r['orientation_deg_settled'])} | {100 * r['at_joint_limit']:.1f} % | "
                   f"{100 * r['at_velocity_limit']:.1f} % | {100 * r['beyond_reach']:.1f} % | {r['violations']} | "
                   f"{fps} | {'-' if r['control_ms'] is None else format(r['control_ms'], '.2f')} |")
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--robot", default="iiwa_mitra")
    ap.add_argument("--json", type=Path)
    ap.add_argument("--render-dir", type=Path, help="also write the videos' side-by-side MP4, PNG and MCAP here")
    ap.add_argument("--quick", action="store_true", help="subjects 1-3 only")
    ap.add_argument("--sets", default="video,utk,msr")
    ap.add_argument("--utk-speed", type=float, default=1.0,
                    help="play the UTKinect segments this many times as fast (0.5: half speed; the robot's joint "
                         "speed limits are what the error measures at full speed)")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    rows: list[dict] = []
    sets = args.sets.split(",")
    if "video" in sets:
        rows += bench_videos(args.robot, args.render_dir)
    if "utk" in sets:
        rows += bench_utkinect(args.robot, args.quick, args.utk_speed)
    if "msr" in sets:
        rows += bench_msr(args.robot, args.quick)
    print(table(rows))
    print(f"({time.perf_counter() - t0:.0f} s)", file=sys.stderr)
    if args.json:
        args.json.write_text(json.dumps(rows, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
