"""Benchmark of the real-time loop, in one run (python benchmarks/bench_loop.py [--json] [--no-whole-loop]).

1. Per-frame cost after landmarks (angles -> gesture -> sparse synergy reconstruction -> mapping + safety filter
   -> the safe command the link sends) on every frame of human_hand_video.mp4, compiled kernels against the NumPy reference path (the
   baseline, FramePipeline(jit=False)) in the same run; targets p99 <= 100 us (mitra joint / synergy) and
   <= 250 us (Allegro vector), CPU time.
2. Our fingertip-vector retargeting on Allegro against dex-retargeting's VectorOptimizer (the baseline) on the same
   landmark frames, if dex-retargeting is installed in a separate venv ($HANDSYN_DEX_PYTHON, default
   /tmp/dexvenv/bin/python; it needs `six` and `torch`, which it does not declare); target >= 10x faster at
   comparable fingertip-vector error.
3. Whole-loop frames per second on human_hand_video.mp4 (MediaPipe included); target >= 30 fps.

Needs ../shared/data (or $HANDSYN_SHARED_DATA) for the video and the Allegro MJCF/URDF.

``--json`` prints, last, one line: ``{"mitra_joint": {"median_us": ..., "p99_us": ...}, "mitra_synergy": {...},
"allegro_vector": {...}, "dex_vector_ms": ... or null}`` (CPU time per frame of the compiled path, after a warm-up).
"""
from __future__ import annotations

import argparse
import gc
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("HANDSYN_SHARED_DATA", ROOT.parent / "shared" / "data"))
VIDEO = SHARED / "hand_media" / "human_hand_video.mp4"
DEX_PYTHON = os.environ.get("HANDSYN_DEX_PYTHON", "/tmp/dexvenv/bin/python")

# Runs inside the dex-retargeting venv. The hand frame follows dex-retargeting's example SingleHandDetector
# (estimate_frame_from_hand_points + OPERATOR2MANO), so the baseline gets the input it was designed for.
DEX_SCRIPT = r'''
import json, sys, time
import numpy as np
from dex_retargeting.constants import OPERATOR2MANO_RIGHT
from dex_retargeting.retargeting_config import RetargetingConfig
import dex_retargeting, os
data = np.load(sys.argv[1]); urdf_dir = sys.argv[2]
RetargetingConfig.set_default_urdf_dir(urdf_dir)
cfg = os.path.join(os.path.dirname(dex_retargeting.__file__), "configs", "teleop", "allegro_hand_right.yml")
retargeting = RetargetingConfig.load_from_file(cfg).build()
opt = retargeting.optimizer
def frame(kp):
    points = kp[[0, 5, 9], :]
    x_vector = points[0] - points[2]
    points = points - np.mean(points, axis=0, keepdims=True)
    u, s, v = np.linalg.svd(points)
    normal = v[2, :]
    x = x_vector - np.sum(x_vector * normal) * normal
    x = x / np.linalg.norm(x)
    z = np.cross(x, normal)
    if np.sum(z * (points[1] - points[2])) < 0:
        normal *= -1; z *= -1
    return np.stack([x, normal, z], axis=1)
idx = opt.target_link_human_indices
times, errs, qs = [], [], []
robot = opt.robot
ids = [robot.get_link_index(n) for n in opt.origin_link_names], [robot.get_link_index(n) for n in opt.task_link_names]
for kp in data["world"]:
    kp = kp - kp[0:1]
    joint_pos = kp @ frame(kp) @ OPERATOR2MANO_RIGHT
    ref = joint_pos[idx[1], :] - joint_pos[idx[0], :]
    t0 = time.perf_counter()
    retargeting.retarget(ref)
    times.append(time.perf_counter() - t0)
    q = np.zeros(robot.dof); q[opt.idx_pin2target] = retargeting.last_qpos
    robot.compute_forward_kinematics(q)
    o = np.array([robot.get_link_pose(i)[:3, 3] for i in ids[0]])
    t = np.array([robot.get_link_pose(i)[:3, 3] for i in ids[1]])
    errs.append(float(np.mean(np.linalg.norm((t - o) - opt.scaling * ref, axis=1))))
    qs.append(q.tolist())
print(json.dumps({"times": times, "errs": errs, "qpos": qs, "joint_names": list(robot.dof_joint_names)}))
'''


def detect(video: Path) -> dict[str, np.ndarray]:
    from handsyn.capture import HandLandmarkDetector, iter_frames
    world, image, hand, size = [], [], [], None
    t0 = time.perf_counter()
    n = 0
    with HandLandmarkDetector(num_hands=1, mode="video") as det:
        for f in iter_frames(video):
            n += 1
            obs = det.detect(f.rgb, timestamp_ms=f.timestamp_ms, frame=f.index)
            if obs:
                world.append(obs[0].world_landmarks)
                image.append(obs[0].landmarks)
                hand.append(obs[0].handedness)
                size = (obs[0].image_width, obs[0].image_height)
    return {"world": np.array(world), "image": np.array(image), "hand": hand, "size": size,
            "detect_fps": n / (time.perf_counter() - t0), "frames": n}


def stats(ms: np.ndarray) -> str:
    return f"{np.median(ms):8.1f} {np.percentile(ms, 99):8.1f} {np.max(ms):8.1f}"


def bench_pipeline(lm: dict, robot: str, mapping: str, jit: bool = True, gestures: str = "common"
                   ) -> tuple[np.ndarray, np.ndarray, dict]:
    from handsyn.runtime import FramePipeline
    pipe = FramePipeline(robot, mapping, jit=jit, gestures=gestures)
    for k in range(20):  # warm-up (first calls allocate)
        pipe.process(lm["world"][k], lm["image"][k], 1 / 30, "Right", lm["size"])
    pipe.timer.reset()
    pipe.commander.filter.reset()
    gc.collect()
    gc.freeze()  # as run_loop does
    ms, cpu = [], []
    for w, im, h in zip(lm["world"], lm["image"], lm["hand"]):
        c0, t0 = time.thread_time(), time.perf_counter()
        pipe.process(w, im, 1 / 30, h, lm["size"])
        ms.append((time.perf_counter() - t0) * 1e3)
        cpu.append((time.thread_time() - c0) * 1e3)
    gc.unfreeze()
    return np.array(ms), np.array(cpu), pipe.timer.summary()


def bench_vector(lm: dict) -> dict:
    from handsyn.hand import HandState
    from handsyn.robots import VectorRetargeting, load_robot
    spec = load_robot("allegro")
    m = VectorRetargeting(spec)
    ms, errs, qs = [], [], []
    for w, h in zip(lm["world"], lm["hand"]):
        st = HandState.from_landmarks(w, handedness=h)
        t0 = time.perf_counter()
        qs.append(m.map(st))
        ms.append((time.perf_counter() - t0) * 1e3)
        errs.append(m.last_error)
    return {"ms": np.array(ms), "err": np.array(errs), "q": np.array(qs), "mapping": m}


def our_metric(m, lm: dict, qs: np.ndarray) -> np.ndarray:
    """Mean fingertip-vector error (m) of joint vectors qs (n, 16) under our targets and MuJoCo Allegro FK."""
    out = []
    for w, h, q in zip(lm["world"], lm["hand"], qs):
        target = m.human_vectors(w, h)
        out.append(np.mean(np.linalg.norm(m.robot_vectors(q) - target, axis=1)))
    return np.array(out)


def bench_dex(lm: dict) -> dict | None:
    if not Path(DEX_PYTHON).exists():
        print(f"dex-retargeting baseline skipped: no interpreter at {DEX_PYTHON} (set HANDSYN_DEX_PYTHON)")
        return None
    with tempfile.TemporaryDirectory() as tmp:
        npz = Path(tmp) / "lm.npz"
        np.savez(npz, world=lm["world"])
        script = Path(tmp) / "dex_bench.py"
        script.write_text(DEX_SCRIPT)
        r = subprocess.run([DEX_PYTHON, str(script), str(npz), str(SHARED / "robot_hands_urdf")],
                           capture_output=True, text=True, timeout=900)
    if r.returncode != 0:
        print(f"dex-retargeting baseline failed: {r.stderr.strip().splitlines()[-1:]}")
        return None
    out = json.loads(r.stdout.strip().splitlines()[-1])
    return {"ms": np.array(out["times"]) * 1e3, "err": np.array(out["errs"]), "q": np.array(out["qpos"]),
            "names": out["joint_names"]}


def bench_whole_loop(robot: str, mapping: str, link: bool) -> dict:
    from handsyn.runtime import LoopConfig, run_loop
    if not link:
        return run_loop(LoopConfig(source=str(VIDEO), robot=robot, mapping=mapping))
    from handsyn.link import CommandServer, ServerThread
    from handsyn.robots import load_robot
    from handsyn.sim import RobotSim, SimBackend
    spec = load_robot(robot)
    with ServerThread(CommandServer(spec, backend=SimBackend(RobotSim(spec)), stale_timeout=2.0)) as srv:
        return run_loop(LoopConfig(source=str(VIDEO), robot=robot, mapping=mapping,
                                   link=f"tcp://127.0.0.1:{srv.port}", realtime=False))


def main() -> int:
    ap = argparse.ArgumentParser(description="benchmark of the real-time loop")
    ap.add_argument("--json", action="store_true", help="print one JSON line of the per-frame figures, last")
    ap.add_argument("--no-whole-loop", action="store_true", help="skip part 3 (MediaPipe + pipeline fps)")
    ap.add_argument("--gestures", default="common", help="the gesture recogniser of part 1 (as handsyn run "
                                                         "--gestures; default common)")
    args = ap.parse_args()
    if not VIDEO.exists():
        print(f"needs {VIDEO} (../shared/data)")
        return 1
    os.environ.setdefault("HANDSYN_ROBOT_MODELS", str(SHARED / "robot_hands"))
    print(f"cpus: {os.cpu_count()}  python {sys.version.split()[0]}")
    lm = detect(VIDEO)
    print(f"landmarks: {len(lm['world'])} of {lm['frames']} frames with a hand "
          f"(MediaPipe alone {lm['detect_fps']:.1f} fps)\n")

    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores (wall-clock p99 includes time the OS gave "
          "other processes; CPU time does not)")
    print(f"1. per-frame cost after landmarks (us), --gestures {args.gestures:<9} median      p99      max   "
          "target p99 (CPU)")
    summary: dict = {}
    for robot, mapping in (("mitra", "joint"), ("mitra", "synergy"), ("allegro", "vector")):
        target = 250.0 if mapping == "vector" else 100.0
        for jit in (False, True):
            ms, cpu, stages = bench_pipeline(lm, robot, mapping, jit=jit, gestures=args.gestures)
            us, cpu_us = 1e3 * ms, 1e3 * cpu
            kind = "compiled" if jit else "NumPy reference"
            print(f"   {robot + ' / ' + mapping + ', ' + kind + ', wall':<44} {stats(us)}")
            flag = "ok" if np.percentile(cpu_us, 99) <= target else "MISSED"
            print(f"   {robot + ' / ' + mapping + ', ' + kind + ', CPU time':<44} {stats(cpu_us)}   "
                  f"<= {target:.0f} {flag}")
            for name, st in stages.items():
                print(f"      {name + ' (wall)':<41} {1e3 * st['median_ms']:8.1f} {1e3 * st['p99_ms']:8.1f} "
                      f"{1e3 * st['max_ms']:8.1f}")
            if jit:
                summary[f"{robot}_{mapping}"] = {"median_us": round(float(np.median(cpu_us)), 1),
                                                 "p99_us": round(float(np.percentile(cpu_us, 99)), 1)}
    summary["dex_vector_ms"] = None

    print("\n2. vector retargeting on Allegro, same landmark frames")
    ours = bench_vector(lm)
    dex = bench_dex(lm)
    if dex is not None:
        summary["dex_vector_ms"] = round(float(np.median(dex["ms"])), 3)
    print(f"   {'solver':<34} {'median ms':>9} {'p99 ms':>8} {'own err mm':>10} {'our-metric err mm':>17}")
    our_err = our_metric(ours["mapping"], lm, ours["q"])
    print(f"   {'handsyn VectorRetargeting (LM)':<34} {np.median(ours['ms']):9.3f} "
          f"{np.percentile(ours['ms'], 99):8.3f} {1e3 * ours['err'].mean():10.1f} {1e3 * our_err.mean():17.1f}")
    if dex is not None:
        mj_order = [f"joint_{i}.0" for i in range(16)]          # URDF joint_i.0 <-> MJCF ff0..3 mf rf th
        q = dex["q"][:, [dex["names"].index(n) for n in mj_order]]
        dex_err = our_metric(ours["mapping"], lm, q)
        print(f"   {'dex-retargeting VectorOptimizer':<34} {np.median(dex['ms']):9.3f} "
              f"{np.percentile(dex['ms'], 99):8.3f} {1e3 * dex['err'].mean():10.1f} {1e3 * dex_err.mean():17.1f}")
        speed = np.median(dex["ms"]) / np.median(ours["ms"])
        print(f"   speed-up (median) {speed:.1f}x   target >= 10x: {'ok' if speed >= 10 else 'MISSED'}")
        print("   (own err: each solver's mean |robot vector - scaled human vector| with its own model, frame and "
              "scaling; our-metric: both solutions through our MuJoCo Allegro and targets)")

    if args.no_whole_loop:
        return _finish(args, summary)
    print("\n3. whole loop on human_hand_video.mp4 (MediaPipe + pipeline), frames per second, target >= 30")
    for robot, mapping, link in (("mitra", "joint", False), ("allegro", "vector", False), ("mitra", "joint", True)):
        rep = bench_whole_loop(robot, mapping, link)
        lat = rep["latency"]
        print(f"   {robot + ' / ' + mapping + (' + TCP link + MuJoCo server' if link else ''):<48} "
              f"{rep['fps']:6.1f} fps  ({rep['frames']} frames, landmarks median "
              f"{lat['landmarks']['median_ms']:.1f} ms, p99 {lat['landmarks']['p99_ms']:.1f} ms)"
              f"  {'ok' if rep['fps'] >= 30 else 'MISSED'}")
    return _finish(args, summary)


def _finish(args: argparse.Namespace, summary: dict) -> int:
    if args.json:
        print(json.dumps(summary))
    return 0


if __name__ == "__main__":
    sys.exit(main())
