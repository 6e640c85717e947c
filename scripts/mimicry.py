"""Does each robot follow the person? The mimicry table on both bundled videos, before and after the mapping fixes.

    python scripts/mimicry.py [-o docs/results/mimicry] [--before-rev REV] [--no-frames]

Per robot and mapping (``joint`` and ``direction`` for every robot, ``vector`` where the YAML has a ``retarget``
block), each video
is played through the same stages as ``handsyn run`` (world landmarks -> angles -> synergy reconstruction ->
mapping -> safety filter, the simulated robot stepped at the video's frame rate) and, per digit and frame, the
cosine between the person's and the robot's MCP->tip direction in the palm frame is taken
(:mod:`handsyn.robots.mimicry`) for the command (forward kinematics) and the simulated posture. "before" runs the
robot YAMLs of ``--before-rev`` (default ``main``) with this checkout's ``mimicry`` blocks and main's mappings
(joint, vector); "after" this checkout, with the ``direction`` mapping (each digit's fingertip direction near the
joint mapping's command, :class:`handsyn.robots.mapping.DirectionRetargeting`) added. The "after" table also gives
each digit's ceiling from ``docs/results/mimicry_ceiling/results.json`` (the best cosine any command within the
joint limits reaches, ``scripts/mimicry_bound.py``).

Videos: ``human_hand_video.mp4`` (bundled; used to calibrate) and ``samples_gesture_test_video.mp4`` (shared data:
another person and camera; held out). Writes ``results.json``, ``README.md`` (the tables) and
``frames/*.png`` (person | robot before | robot after, the same frames).
"""
from __future__ import annotations

import argparse
import dataclasses
import itertools
import json
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

import imageio.v3 as iio
import numpy as np
import pandas as pd
from threadpoolctl import threadpool_limits

from handsyn.atomic import atomic_path, atomic_write_text
from handsyn.capture import detect_landmarks, iter_frames, source_fps
from handsyn.datasets import landmarks_array, world_landmarks_array
from handsyn.errors import InputError
from handsyn.robots import RobotSpec, load_robot, resolve_mjcf
from handsyn.robots.spec import available_mappings
from handsyn.robots.mimicry import MimicryMeter, RobotFingerDirections, mimicry_table
from handsyn.runtime.pipeline import FramePipeline
from handsyn.sim import RobotSim
from handsyn.viz import compose_side_by_side, draw_caption, draw_hand

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "scripts"))
from provenance import provenance, relative_argument  # noqa: E402

ROBOTS = ("mitra", "sr_fingers", "allegro", "shadow", "leap_right")
SHARED = ROOT.parent / "shared" / "data"
BUNDLED = ROOT / "src" / "handsyn" / "data" / "media" / "human_hand_video.mp4"
CALIBRATION_VIDEO = "human_hand_video"


def videos_in(shared: Path) -> dict[str, Path]:
    """The two videos: the bundled one and the shared data's (another person and camera)."""
    return {"human_hand_video": BUNDLED,
            "gesture_test_video": shared / "hand_media" / "samples_gesture_test_video.mp4"}


VIDEOS = videos_in(SHARED)
MENAGERIE = SHARED / "robot_hands"


@dataclasses.dataclass
class Video:
    name: str
    path: Path
    frames: np.ndarray      # (n,) frame index of each row with a hand
    world: np.ndarray       # (n, 21, 3) m
    image: np.ndarray       # (n, 21, 3) normalised
    handedness: list[str]
    dt: np.ndarray          # (n,) s since the previous row (the first: one frame period)


def load_video(name: str, path: Path, cache: Path | None = None) -> Video:
    """MediaPipe landmarks of every frame (one hand), or the landmark table cached in ``cache`` by a previous run."""
    csv = cache / f"{name}.csv" if cache is not None else None
    if csv is not None and csv.is_file():
        table = pd.read_csv(csv)
    else:
        table, _ = detect_landmarks(path, num_hands=1)
        if csv is not None:
            cache.mkdir(parents=True, exist_ok=True)
            table.to_csv(csv, index=False)
    table = table.sort_values("frame")
    t = table["timestamp_ms"].to_numpy(dtype=float) / 1000.0
    period = 1.0 / (source_fps(str(path)) or 30.0)
    dt = np.diff(t, prepend=t[0] - period)
    return Video(name, path, table["frame"].to_numpy(), world_landmarks_array(table), landmarks_array(table),
                 list(table["handedness"]), dt)


def mjcf_for(spec: RobotSpec) -> Path | None:
    if "search" in spec.mjcf:
        try:
            return resolve_mjcf(spec)
        except InputError:
            p = MENAGERIE / spec.mjcf["search"]
            return p if p.is_file() else None
    return resolve_mjcf(spec)


def play(spec: RobotSpec, mapping: str, video: Video, mjcf: Path | None) -> tuple[dict[str, Any], np.ndarray]:
    """The video through ``handsyn run``'s stages; returns the mimicry summary and the commands (n, n_joints)."""
    pipe = FramePipeline(spec, mapping, gestures=False, synergies=True, mjcf=mjcf)
    meter = MimicryMeter(RobotFingerDirections(spec, mjcf=mjcf))
    cmds, track = [], []
    with RobotSim(spec, mjcf=mjcf) as sim:
        for w, im, h, dt in zip(video.world, video.image, video.handedness, video.dt):
            res = pipe.process(w, im, dt, handedness=h)
            sim.set_target(res.command)
            sim.step(dt)
            cmds.append(res.command)
            track.append(float(np.max(np.abs(sim.positions() - res.command))))   # as handsyn run reports it
            if res.ok:
                meter.add(w, h, res.command, sim.data.qpos)
    return {**meter.summary(), "tracking_error_rad": float(np.median(track))}, np.array(cmds)


def specs_at(rev: str, tmp: Path) -> dict[str, RobotSpec]:
    """The robots as ``rev`` describes them, with this checkout's ``mimicry`` blocks (the measure is new)."""
    out = {}
    for name in ROBOTS:
        now = load_robot(name)
        for ext in (".yaml", ".xml"):
            rel = f"src/handsyn/robots/data/{name}{ext}"
            r = subprocess.run(["git", "show", f"{rev}:{rel}"], cwd=ROOT, capture_output=True, text=True)
            if r.returncode == 0:
                (tmp / f"{name}{ext}").write_text(r.stdout, encoding="utf-8")
            elif ext == ".yaml":
                raise InputError(f"git cannot show {rev}:{rel} (pass --before-rev REV): {r.stderr.strip()}")
        out[name] = dataclasses.replace(load_robot(tmp / f"{name}.yaml"), mimicry=now.mimicry)
    return out


def frame_picture(video: Video, row: int, specs: list[RobotSpec], cmds: list[np.ndarray], labels: list[str],
                  mjcf: Path | None, height: int = 240) -> np.ndarray:
    """person | robot (one picture per spec), the robot at the command of that frame."""
    want = int(video.frames[row])
    rgb = next(f.rgb for f in iter_frames(str(video.path)) if f.index == want)
    person = draw_hand(rgb, video.image[row], label=video.handedness[row])
    pics = []
    for spec, cmd, lab in zip(specs, cmds, labels):
        with RobotSim(spec, mjcf=mjcf) as sim:
            sim.reset(cmd)
            pics.append(draw_caption(sim.render(height, height), [lab]))
    out = compose_side_by_side(person, pics[0], height)
    for p in pics[1:]:
        out = np.concatenate([out, p], axis=1)
    return out


CEILING = ROOT / "docs" / "results" / "mimicry_ceiling" / "results.json"


def ceilings() -> dict[tuple[str, str, str], float]:
    """(robot, video, digit) -> the median ceiling of ``scripts/mimicry_bound.py`` (empty when not computed)."""
    if not CEILING.is_file():
        return {}
    rows = json.loads(CEILING.read_text(encoding="utf-8"))["rows"]
    return {(r["robot"], r["video"], r["digit"]): float(r["ceiling"]["median"]) for r in rows}


def markdown(results: dict[str, Any]) -> str:
    lines = ["# Mimicry: does the robot follow the person?", "",
             "Per digit: cosine between the person's MCP->tip direction (MediaPipe world landmarks) and the robot's "
             "(forward kinematics of the command / of the simulated posture), both in the palm frame; median and "
             "10th percentile over the frames with a hand. `human_hand_video` (bundled) was used to calibrate; "
             "`gesture_test_video` (another person and camera) is held out.", "",
             f"Command: `{results['provenance']['command']}` (commit {results['provenance']['commit']}).", ""]
    ceil = ceilings()
    for key in ("before", "after"):
        lines += [f"## {key} ({results['revisions'][key]})", "",
                  "| robot | mapping | video | " + " | ".join(f"digit {i + 1}" for i in range(5))
                  + " | sim tracking error, rad |", "|---|---|---|" + "---|" * 6]
        for row in results[key]:
            cells = []
            for d, s in row["command"].items():
                sim = row["sim"].get(d, {})
                cells.append(f"{d} {s['median']:.2f} / {s['p10']:.2f} (sim {sim.get('median', float('nan')):.2f})")
                if key == "after" and (row["robot"], row["video"], d) in ceil:
                    cells[-1] += f" [ceiling {ceil[(row['robot'], row['video'], d)]:.2f}]"
            cells += [""] * (5 - len(cells))
            track = row.get("tracking_error_rad", float("nan"))
            default = row["mapping"] == (load_robot(row["robot"]).default_mapping if key == "after" else "joint")
            mapping = f"**{row['mapping']}** (default)" if default else row["mapping"]
            lines.append(f"| {row['robot']} | {mapping} | {row['video']} | " + " | ".join(cells)
                         + f" | {track:.3f} |")
        lines.append("")
    lines += ["Cells: digit, command median / 10th percentile (simulated posture median) [after: the digit's ceiling, "
              "the median over frames of the best cosine any command within the joint limits reaches, "
              "docs/results/mimicry_ceiling]. `direction`: the fingertip-direction mapping (new). "
              "Sim tracking error: median "
              "over frames of max |simulated joint - command| (as `handsyn run --render` reports it).", ""]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-o", "--out", type=Path, default=ROOT / "docs" / "results" / "mimicry")
    ap.add_argument("--before-rev", default="main", help="git revision whose robot YAMLs are 'before'")
    ap.add_argument("--robots", nargs="*", default=list(ROBOTS))
    ap.add_argument("--no-frames", action="store_true", help="skip the before/after pictures")
    ap.add_argument("--cache", type=Path, help="keep the videos' landmark tables here and reuse them")
    ap.add_argument("--shared", type=Path, default=SHARED, help="the shared data folder (../shared/data)")
    args = ap.parse_args(argv)
    threadpool_limits(1)
    videos = [load_video(n, p, args.cache) for n, p in videos_in(args.shared).items() if p.is_file()]
    results: dict[str, Any] = {"revisions": {"before": args.before_rev, "after": "this checkout"},
                               "calibration_video": CALIBRATION_VIDEO,
                               "videos": {v.name: {"path": relative_argument(str(v.path)),
                                                   "frames_with_hand": len(v.frames)}
                                          for v in videos}}
    picks: list[tuple[str, str, int, Any]] = []
    with tempfile.TemporaryDirectory() as tmp:
        before = specs_at(args.before_rev, Path(tmp))
        after = {n: load_robot(n) for n in ROBOTS}
        for key, specs in (("before", before), ("after", after)):
            rows = []
            for name in args.robots:
                spec = specs[name]
                mjcf = mjcf_for(spec)
                if mjcf is None:
                    print(f"skip {name}: its MJCF is not available", file=sys.stderr)
                    continue
                kinds = [k for k in ("joint", "vector", "direction") if k in available_mappings(spec)]
                if spec.default_mapping == "synergy":   # sr_fingers and LEAP since issue 19
                    kinds.append("synergy")
                if key == "before":     # the mappings main had (the direction mapping is new)
                    kinds = [k for k in kinds if k != "direction"]
                for mapping in kinds:
                    for v in videos:
                        summ, cmds = play(spec, mapping, v, mjcf)
                        rows.append({"robot": name, "mapping": mapping, "video": v.name, **summ})
                        results.setdefault("_cmds", {})[(key, name, mapping, v.name)] = cmds
                        track = summ["tracking_error_rad"]
                        print(f"{key} {name} {mapping} {v.name} (sim tracking error {track:.3f} rad)\n"
                              f"{mimicry_table({k: summ[k] for k in ('command', 'sim')})}", flush=True)
            results[key] = rows
        if not args.no_frames:
            frames_dir = args.out / "frames"
            frames_dir.mkdir(parents=True, exist_ok=True)
            for v in videos:
                rows_ = np.linspace(0, len(v.frames) - 1, 4)[1:-1].round().astype(int)
                # before (main's mapping) | after: each mapping against itself, and the direction mapping
                # against main's joint mapping
                pairs = (("joint", "joint"), ("vector", "vector"), ("joint", "direction"))
                for name, (m_before, mapping) in itertools.product(args.robots, pairs):
                    spec_a, spec_b = after[name], before[name]
                    mjcf = mjcf_for(spec_a)
                    cmds = results.get("_cmds", {})
                    if mjcf is None or ("after", name, mapping, v.name) not in cmds:
                        continue
                    for r in rows_:
                        cb = cmds[("before", name, m_before, v.name)][r]
                        ca = cmds[("after", name, mapping, v.name)][r]
                        pic = frame_picture(v, int(r), [spec_b, spec_a], [cb, ca],
                                            [f"{name} {m_before}: before", f"{name} {mapping}: after"], mjcf)
                        out = frames_dir / f"{v.name}_f{int(v.frames[r]):04d}_{name}_{mapping}.png"
                        with atomic_path(out) as t:
                            iio.imwrite(t, pic, extension=".png")
                        picks.append((v.name, name, int(v.frames[r]), out.name))
    results.pop("_cmds", None)
    results["frames"] = [{"video": a, "robot": b, "frame": c, "file": d} for a, b, c, d in picks]
    results["provenance"] = provenance()
    args.out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(args.out / "results.json", json.dumps(results, indent=1))
    atomic_write_text(args.out / "README.md", markdown(results))
    print(f"wrote {args.out}/results.json, README.md")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
