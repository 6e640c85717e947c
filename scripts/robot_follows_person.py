"""Does the robot do what the person does? The checks no mapping optimises, before and after issue 19.

    python scripts/robot_follows_person.py [-o docs/results/robot_follows_person] [--before-rev d81b569]
                                           [--shared ../shared/data] [--cache DIR]

For each shipped hand (its default mapping, as ``handsyn run`` uses it):

1. **Labelled hands** (``tests/fixtures/robots/labelled_hands.csv``, 82 hands labelled by eye per digit: straight /
   half / curled): the share of (hand, digit) cases whose commanded closure (:class:`RobotDigitFlexion`, forward
   kinematics) agrees with the label, per kind of posture; ``held``: each hand's landmarks held for 30 frames
   (what the mapping commands for that posture), ``in sequence``: the command at that frame of its video, played
   from the start (adds the safety filter's rate limits and smoothing lag after fast changes; photos are held).
   ``calibration`` rows are the bundled video's (where the depth gain, the closure constants and the
   sr_fingers / LEAP default mappings were chosen), ``held-out`` the other video's and the photos'.
2. **Both videos, every frame with a hand**: per digit, how often the robot's closure is in the person's class
   (straight / half / curled) and the median |difference|, for the command and for the simulated posture (MuJoCo,
   stepped at the frame times as ``handsyn run --render``), the fingertip position error in palm lengths, the
   direction cosine (what the direction mapping maximises), and the sim-vs-command error.
3. **The measure itself**: the person's closures against the labels, on MediaPipe's raw depth and scaled.

"before" runs ``--before-rev``'s code (a temporary git worktree; its commands are measured with this checkout's
measure); "after" this checkout. Writes ``results.json`` and ``README.md``.
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from threadpoolctl import threadpool_limits

from handsyn.atomic import atomic_write_text
from handsyn.hand import FINGERS
from handsyn.hand.depth import DEPTH_GAIN, scale_depth
from handsyn.hand.flexion import digit_flexion, label_agrees
from handsyn.robots import load_robot
from handsyn.robots.mimicry import MimicryMeter, RobotDigitFlexion, RobotFingerDirections
from handsyn.sim import RobotSim

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "scripts"))
from mimicry import ROBOTS, load_video, mjcf_for, videos_in  # noqa: E402
from provenance import provenance  # noqa: E402

FIXTURES = ROOT / "tests" / "fixtures" / "robots"
CALIBRATION = "human_hand_video.mp4"
VIDEO_FILES = {"human_hand_video": "human_hand_video.mp4", "gesture_test_video": "samples_gesture_test_video.mp4"}
HELD_FRAMES = 30

# Runs in either revision's code (only FramePipeline(robot, "default", gestures=False).process / no_hand): the
# commands of every frame of both videos and of every labelled hand held.
_COMMANDS = r'''
import json, sys
import numpy as np
from handsyn.runtime.pipeline import FramePipeline
src, out, robots, held = sys.argv[1], sys.argv[2], sys.argv[3].split(","), int(sys.argv[4])
d = np.load(src, allow_pickle=False)
res = {}
for robot in robots:
    for v in json.loads(str(d["videos"])):
        pipe = FramePipeline(robot, "default", gestures=False)
        W, I, H, dt = d[v + "_world"], d[v + "_image"], d[v + "_hand"], d[v + "_dt"]
        res[robot + "/" + v] = np.array([pipe.process(W[k], I[k], dt[k], handedness=str(H[k])).command
                                         for k in range(len(W))])
    cmds = []
    for k in range(len(d["lab_world"])):
        pipe = FramePipeline(robot, "default", gestures=False)
        for _ in range(held):
            r = pipe.process(d["lab_world"][k], d["lab_image"][k], 1 / 30, handedness=str(d["lab_hand"][k]))
        cmds.append(r.command)
    res[robot + "/held"] = np.array(cmds)
np.savez(out, **{k.replace("/", "__"): v for k, v in res.items()})
'''


def _commands(src: Path, robots: list[str], rev: str | None, work: Path, models: Path) -> dict[str, np.ndarray]:
    """Run :data:`_COMMANDS` in this checkout (``rev`` None) or in a worktree of ``rev``."""
    code_root = ROOT
    if rev is not None:
        code_root = work / f"rev-{rev}"
        if not code_root.exists():
            subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(code_root), rev], check=True,
                           capture_output=True)
    out = work / f"commands-{rev or 'now'}.npz"
    env = {"PYTHONPATH": str(code_root / "src"), "HANDSYN_ROBOT_MODELS": str(models), "OMP_NUM_THREADS": "1",
           "MUJOCO_GL": "egl", "PATH": "/usr/bin:/bin", "HOME": str(work)}
    subprocess.run([sys.executable, "-c", _COMMANDS, str(src), str(out), ",".join(robots), str(HELD_FRAMES)],
                   check=True, env=env, cwd=str(work))
    with np.load(out) as z:
        return {k.replace("__", "/"): z[k] for k in z.files}


def _agreement(ok: np.ndarray, judged: np.ndarray, lab: pd.DataFrame) -> dict[str, float]:
    cal = (lab["source"] == CALIBRATION).to_numpy()[:, None]
    out = {"all": float(ok[judged].mean()), "calibration": float(ok[judged & cal].mean()),
           "held-out": float(ok[judged & ~cal].mean())}
    for kind in sorted(lab["kind"].unique()):
        m = (lab["kind"] == kind).to_numpy()[:, None] & judged
        out[kind] = float(ok[m].mean()) if m.any() else float("nan")
    return out


def _sequence_rows(lab: pd.DataFrame, videos: dict[str, Any]) -> list[tuple[str, int] | None]:
    """Each labelled row's (video, row of that video's table), or None for a photo."""
    out = []
    for src, frame in zip(lab["source"], lab["frame"]):
        name = next((v for v, f in VIDEO_FILES.items() if f == src), None)
        if name is None:
            out.append(None)
            continue
        rows = np.where(videos[name].frames == frame)[0]
        out.append((name, int(rows[0])) if rows.size else None)
    return out


def _play_sim(spec, mjcf, video, cmds: np.ndarray) -> dict[str, Any]:
    """Every frame's command through the simulated robot; the meter's per-digit summary and the tracking error."""
    meter = MimicryMeter(RobotFingerDirections(spec, mjcf=mjcf))
    err = []
    with RobotSim(spec, mjcf=mjcf) as sim:
        for w, h, dt, c in zip(video.world, video.handedness, video.dt, cmds):
            sim.set_target(c)
            sim.step(dt if dt > 0 else 1 / 30)
            err.append(np.abs(sim.positions() - c))
            meter.add(w, h, c, sim.data.qpos)
    e = np.array(err)
    return {**meter.summary(), "sim_vs_command_rad": {"median": float(np.median(e)), "p95": float(np.percentile(e, 95))}}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-o", "--out", type=Path, default=ROOT / "docs" / "results" / "robot_follows_person")
    ap.add_argument("--before-rev", default="d81b569")
    ap.add_argument("--shared", type=Path, default=ROOT.parent / "shared" / "data")
    ap.add_argument("--cache", type=Path, help="landmark tables of the videos (scripts/mimicry.py --cache)")
    ap.add_argument("--robots", default=",".join(ROBOTS))
    args = ap.parse_args(argv)
    robots = args.robots.split(",")
    models = (args.shared / "robot_hands").resolve()
    lab = pd.read_csv(FIXTURES / "labelled_hands.csv", comment="#", keep_default_na=False)
    labels = lab[list(FINGERS)].to_numpy()
    with np.load(FIXTURES / "labelled_hands.npz") as z:
        fix = {k: z[k] for k in z.files}
    videos = {n: load_video(n, p, args.cache) for n, p in videos_in(args.shared).items()}
    results: dict[str, Any] = {"depth_gain": DEPTH_GAIN, "held_frames": HELD_FRAMES, "robots": {}}
    judged_person = labels != "-"
    results["measure"] = {
        name: _agreement(label_agrees(labels, digit_flexion(scale_depth(fix["world"].astype(float), g))),
                         judged_person, lab) for name, g in (("raw depth", 1.0), (f"depth x {DEPTH_GAIN}", DEPTH_GAIN))}
    with tempfile.TemporaryDirectory() as tmp, threadpool_limits(1):
        work = Path(tmp)
        src = work / "inputs.npz"
        arrays = {"videos": json.dumps(list(videos)), "lab_world": fix["world"].astype(float),
                  "lab_image": fix["image"].astype(float), "lab_hand": fix["handedness"]}
        for n, v in videos.items():
            arrays.update({n + "_world": v.world, n + "_image": v.image, n + "_hand": np.array(v.handedness),
                           n + "_dt": v.dt})
        np.savez(src, **arrays)
        runs = {"before": _commands(src, robots, args.before_rev, work, models),
                "after": _commands(src, robots, None, work, models)}
        if args.before_rev:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force",
                            str(work / f"rev-{args.before_rev}")], check=False, capture_output=True)
    seq_rows = _sequence_rows(lab, videos)
    for robot in robots:
        spec = load_robot(robot)
        mjcf = mjcf_for(spec)
        directions = RobotFingerDirections(spec, mjcf=mjcf)
        flex = RobotDigitFlexion(directions)
        rl = directions.person_labels(labels)
        judged = rl != "-"
        entry: dict[str, Any] = {"digits": list(directions.digits)}
        for when, cmds in runs.items():
            held = np.array([flex.from_command(c) for c in cmds[robot + "/held"]])
            seq = held.copy()
            for i, where in enumerate(seq_rows):
                if where is not None:
                    seq[i] = flex.from_command(cmds[f"{robot}/{where[0]}"][where[1]])
            entry[when] = {"labelled_held": _agreement(label_agrees(rl, held), judged, lab),
                           "labelled_in_sequence": _agreement(label_agrees(rl, seq), judged, lab),
                           "videos": {n: _play_sim(spec, mjcf, v, cmds[f"{robot}/{n}"]) for n, v in videos.items()}}
            print(f"{robot} {when}: labelled held {entry[when]['labelled_held']['all']:.3f}, in sequence "
                  f"{entry[when]['labelled_in_sequence']['all']:.3f}", flush=True)
        results["robots"][robot] = entry
    args.out.mkdir(parents=True, exist_ok=True)
    results["provenance"] = provenance()
    atomic_write_text(args.out / "results.json", json.dumps(results, indent=1, allow_nan=True) + "\n")
    atomic_write_text(args.out / "README.md", readme(results))
    print(f"wrote {args.out}", file=sys.stderr)
    return 0


def _pct(x: float) -> str:
    return "-" if x != x else f"{100 * x:.0f}"


def readme(r: dict[str, Any]) -> str:
    kinds = ["open_palm", "open_edge_on", "fist", "pinch", "thumbs_up", "point"]
    lines = ["# Does the robot do what the person does? (issue 19)", "",
             "Made by `python scripts/robot_follows_person.py` (see its docstring; "
             f"commit {str(r['provenance'].get('commit'))[:10]}). The closure of a digit (0 straight .. 1 curled) "
             "reads distances only (`handsyn.hand.flexion`, `handsyn.robots.mimicry.RobotDigitFlexion`): no mapping "
             "optimises it. before = the code of `--before-rev` (MediaPipe's raw depth, the old defaults), after = "
             f"this checkout (depth x {r['depth_gain']}, sr_fingers and LEAP on the synergy mapping, the direction "
             "solve's prior restart, the `sim:` blocks).", "",
             "## The measure itself: the person's closures against the by-eye labels (% of (hand, digit))", "",
             "| landmarks | all | calibration | held-out | " + " | ".join(kinds) + " |",
             "|---|---|---|---|" + "---|" * len(kinds)]
    for name, a in r["measure"].items():
        lines.append(f"| {name} | {_pct(a['all'])} | {_pct(a['calibration'])} | {_pct(a['held-out'])} | "
                     + " | ".join(_pct(a[k]) for k in kinds) + " |")
    for mode, title in (("labelled_held", "held (each posture held 30 frames)"),
                        ("labelled_in_sequence", "in sequence (the frame's command in its video)")):
        lines += ["", f"## Default command vs the labels, {title}: % of (hand, digit) right", "",
                  "| robot | | all | calibration | held-out | " + " | ".join(kinds) + " |",
                  "|---|---|---|---|---|" + "---|" * len(kinds)]
        for robot, e in r["robots"].items():
            for when in ("before", "after"):
                a = e[when][mode]
                lines.append(f"| {robot} | {when} | {_pct(a['all'])} | {_pct(a['calibration'])} | "
                             f"{_pct(a['held-out'])} | " + " | ".join(_pct(a.get(k, float('nan'))) for k in kinds) + " |")
    for video in VIDEO_FILES:
        lines += ["", f"## {video}: every frame with a hand, per digit", "",
                  "closure class agreement % (robot straight / half / curled as the person) and median |closure "
                  "difference|, for the command and the simulated posture; fingertip error (palm lengths, command); "
                  "direction cosine (median, command; the direction mapping's own objective); sim vs command (rad).",
                  "", "| robot | | digit | closure cmd | closure sim | tip err | cosine | sim-cmd median / p95 |",
                  "|---|---|---|---|---|---|---|---|"]
        for robot, e in r["robots"].items():
            for when in ("before", "after"):
                v = e[when]["videos"][video]
                sc = v["sim_vs_command_rad"]
                for j, d in enumerate(e["digits"]):
                    cc, cs = v["closure"]["command"][d], v["closure"]["sim"][d]
                    lines.append(f"| {robot if j == 0 else ''} | {when if j == 0 else ''} | {d} | "
                                 f"{_pct(cc['agree'])} % / {cc['error']:.2f} | {_pct(cs['agree'])} % / {cs['error']:.2f} | "
                                 f"{v['tips']['command'][d]['median']:.2f} | {v['command'][d]['median']:.2f} | "
                                 + (f"{sc['median']:.3f} / {sc['p95']:.3f} |" if j == 0 else "|"))
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    raise SystemExit(main())
