"""The arm's palm-pose QP (handsyn.robots.arm_qp.ArmPoseIK): the compiled step against its DAQP reference.

Part 1, one control step (3 substeps: palm position + orientation task + posture term, the bounds of Eq. 20), for
one arm (``iiwa_mitra``) and two arms (``dual_iiwa_mitra``: both arms' steps make one control step), ``µs``:

* ``daqp (reference)``: MuJoCo ``mj_kinematics`` + ``mj_jac`` and DAQP per substep (main's solver before);
* ``mj_jac + numba QP``: MuJoCo's kinematics and Jacobians per substep, the compiled active-set QP
  (``ArmPoseIK(..., jacobians="mujoco")``: what compiling the Jacobian adds);
* ``active-set (numba)``: the default, the whole step one compiled call (robots/arm_qp_numba.py).

They run interleaved, step by step (the order alternating), on a tracking sequence (the palm targets the loop makes
from the 12 arm-moving MSRAction3D actions of subject 1, one after the other, each arm its own side, at 15
frames/s) and on random steps (random postures in the limits, a quarter of the targets 1.5-3 reaches away, the rest
within reach; palm-frame / finger-axis / position-only goals). All get the same command
each step (the reference's trajectory); ``max |diff|`` is the largest joint-velocity difference from the
reference, rad/s.

Part 2, the whole arm loop (``handsyn run --robot ROBOT --source SRC --json``), frames/s and the loop's control
ms per frame (the person's arm -> targets -> QP -> hand mapping -> safety filter), with the arm QP on DAQP
(before) and compiled (after), alternating runs: each run is a fresh ``python -m handsyn run`` process whose
``ArmPoseIK`` default solver is set by this script (``--_run-with SOLVER``: the same CLI, only the solver
argument of the loop's ArmPoseIK changed). Sources: the shared gesture video (MediaPipe Pose + Hands: the detector
dominates) and a UTKinect skeleton recording (s01 e01, 10 actions; no detector: the control is most of the frame).
Medians over the runs.

    HANDSYN_ROBOT_MODELS=../shared/data/robot_hands:../shared/data/robot_arms MUJOCO_GL=egl \\
        python benchmarks/bench_arm_qp.py [--random 300] [--loop-runs 1] [--skip-loop] [--json out.json]
"""
from __future__ import annotations

import argparse
import functools
import json
import os
import subprocess
import sys
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
import numpy as np  # noqa: E402

SHARED = Path(os.environ.get("HANDSYN_SHARED_DATA", Path(__file__).resolve().parents[2] / "shared" / "data"))
MSR_DIR = SHARED / "kinect_skeletons" / "MSRAction3D" / "real_world_coordinates"
MSR = MSR_DIR / "a01_s01_e01_skeleton3D.txt"
TRACK = [MSR_DIR / f"a{a:02d}_s01_e01_skeleton3D.txt" for a in (1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12)]
VIDEO = SHARED / "hand_media" / "samples_gesture_test_video.mp4"
UTK = SHARED / "kinect_skeletons" / "UTKinect" / "joints" / "joints_s01_e01.txt"
SOLVERS = ("daqp", "active-set")          # the loop's before / after
STEPS = ("daqp", "mj_jac + numba QP", "active-set")
LABEL = {"daqp": "daqp (reference)", "mj_jac + numba QP": "mj_jac + numba QP", "active-set": "active-set (numba)"}
KW = {"daqp": {"solver": "daqp"}, "mj_jac + numba QP": {"jacobians": "mujoco"}, "active-set": {}}


def tracking_targets(model, side: str) -> list[tuple[np.ndarray, dict]]:
    """The palm targets of the arm-moving MSRAction3D actions of subject 1 (one after the other), as the loop
    makes them (scaled, filtered; the finger-axis goal)."""
    from handsyn.body.recording import read_recording
    from handsyn.robots.arm_teleop import ArmTargets

    out = []
    for f in TRACK:
        if not f.is_file():
            continue
        rec = read_recording(f)
        at = ArmTargets(model, rec.joint_names, side=side)
        for j in rec.joints:
            t = at.update(j, 1 / 15)
            if t is not None:
                out.append((t.position, {"axis": t.axis} if t.axis is not None else {}))
    return out


def random_targets(model, n: int, seed: int) -> list[tuple[np.ndarray, np.ndarray, dict]]:
    rng = np.random.default_rng(seed)
    sp = model.spec
    lo, hi = sp.robot.lower[sp.arm_slice], sp.robot.upper[sp.arm_slice]
    out = []
    for k in range(n):
        q = rng.uniform(lo, hi)
        reach = model.reach * (rng.uniform(1.5, 3.0) if k % 4 == 0 else rng.uniform(0.2, 1.0))
        d = rng.normal(size=3)
        kw: dict = {}
        if k % 3 == 1:
            Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
            kw = {"frame": Q * np.sign(np.linalg.det(Q))}
        elif k % 3 == 2:
            kw = {"axis": rng.normal(size=3)}
        out.append((q, model.shoulder + reach * d / np.linalg.norm(d), kw))
    return out


def control_steps(robot: str, n_random: int) -> dict:
    from handsyn.robots.arm_hand import side_models
    from handsyn.robots.arm_hand_spec import load_arm_hand
    from handsyn.robots.arm_qp import ArmPoseIK

    spec = load_arm_hand(robot)
    models = side_models(spec)
    iks = {s: [ArmPoseIK(m, **KW[s]) for m in models] for s in STEPS}
    assert all(ik.compiled for ik in iks["active-set"]), "numba is off (HANDSYN_NO_JIT?): nothing to compare"
    t0 = time.perf_counter()
    for m, ik in zip(models, iks["active-set"]):       # compile or load the kernel
        ik.step(spec.robot.safe.copy(), m.shoulder + np.array([0.3, 0.0, 0.0]), 1 / 30)
    first_s = time.perf_counter() - t0
    for m, ik in zip(models, iks["mj_jac + numba QP"]):
        ik.step(spec.robot.safe.copy(), m.shoulder + np.array([0.3, 0.0, 0.0]), 1 / 30)
    sides = ["right"] if len(models) == 1 else ["left", "right"]
    seqs = [tracking_targets(m, s) for m, s in zip(models, sides)]
    track: dict[str, list[float]] = {s: [] for s in STEPS}
    diff, iters = 0.0, []
    at_vel = {"tracking": 0, "random": 0}
    cmd = spec.robot.safe.copy()
    for k in range(min(len(s) for s in seqs)):
        order = STEPS[k % 3:] + STEPS[:k % 3]
        res = {}
        for s in order:
            t1 = time.perf_counter()
            res[s] = [ik.step(cmd, seq[k][0], 1 / 15, **seq[k][1]) for ik, seq in zip(iks[s], seqs)]
            track[s].append((time.perf_counter() - t1) * 1e6)
        for m, a, b, c, ik in zip(models, res["active-set"], res["daqp"], res["mj_jac + numba QP"],
                                  iks["active-set"]):
            diff = max(diff, float(np.abs(a.velocity - b.velocity).max()),
                       float(np.abs(c.velocity - b.velocity).max()))
            at_vel["tracking"] += b.at_velocity_limit
            iters.append(ik.qp_iterations)
            cmd[m.spec.arm_slice] = b.posture
    rand: dict[str, list[float]] = {s: [] for s in STEPS}
    cases = [random_targets(m, n_random, seed=i) for i, m in enumerate(models)]
    for k in range(n_random):
        cmd = spec.robot.neutral.copy()
        for m, c in zip(models, cases):
            cmd[m.spec.arm_slice] = c[k][0]
        order = STEPS[k % 3:] + STEPS[:k % 3]
        res = {}
        for s in order:
            t1 = time.perf_counter()
            res[s] = [ik.step(cmd, c[k][1], 1 / 30, **c[k][2]) for ik, c in zip(iks[s], cases)]
            rand[s].append((time.perf_counter() - t1) * 1e6)
        for a, b, c in zip(res["active-set"], res["daqp"], res["mj_jac + numba QP"]):
            diff = max(diff, float(np.abs(a.velocity - b.velocity).max()),
                       float(np.abs(c.velocity - b.velocity).max()))
            at_vel["random"] += b.at_velocity_limit
    return {"robot": robot, "arms": len(models), "tracking_us": track, "random_us": rand, "max_abs_diff": diff,
            "at_velocity_limit": {"tracking": at_vel["tracking"] / max(1, len(track["daqp"]) * len(models)),
                                  "random": at_vel["random"] / max(1, n_random * len(models))},
            "qp_iterations_median": float(np.median(iters)),
            "first_call_s": first_s, "n_tracking": len(track["daqp"]), "n_random": n_random}


def print_control(r: dict) -> None:
    arms = r["arms"]
    print(f"\n{r['robot']}: {arms} arm{'s' if arms > 1 else ''} ({7 * arms} joints), one control step (3 substeps), "
          "µs median / p90")
    print(f"{'':<26}{'tracking (real skeleton)':>26}{'random steps':>18}{'per arm, tracking':>20}")
    for s in STEPS:
        t, q = r["tracking_us"][s], r["random_us"][s]
        print(f"{LABEL[s]:<26}{np.median(t):>17.1f} / {np.percentile(t, 90):>6.1f}{np.median(q):>9.1f} / "
              f"{np.percentile(q, 90):>6.1f}{np.median(t) / arms:>20.1f}")
    sp = np.median(r["tracking_us"]["daqp"]) / np.median(r["tracking_us"]["active-set"])
    print(f"  {r['n_tracking']} tracking steps, {r['n_random']} random; speed-up {sp:.1f}x (tracking); max |diff| "
          f"{r['max_abs_diff']:.1e} rad/s; velocity bound active in {100 * r['at_velocity_limit']['tracking']:.0f} % "
          f"(tracking) / {100 * r['at_velocity_limit']['random']:.0f} % (random) of the arm steps; QP iterations per "
          f"step (3 substeps) median {r['qp_iterations_median']:.0f}; first call (compile or cache load) "
          f"{r['first_call_s']:.2f} s")


def _run_with(solver: str, argv: list[str]) -> int:
    """``handsyn run`` with the arm loop's ArmPoseIK built with ``solver`` (the only change)."""
    import handsyn.runtime.arm_loop as loop
    from handsyn.cli.main import main as cli_main

    loop.ArmPoseIK = functools.partial(loop.ArmPoseIK, solver=solver)
    return cli_main(argv)


def loop_run(solver: str, robot: str, source: Path, max_frames: int | None) -> dict:
    argv = ["run", "--robot", robot, "--source", str(source), "--json"]
    if max_frames:
        argv += ["--max-frames", str(max_frames)]
    r = subprocess.run([sys.executable, __file__, "--_run-with", solver, "--", *argv], capture_output=True,
                       text=True, timeout=1800, env={**os.environ, "OMP_NUM_THREADS": "1"})
    if r.returncode != 0:
        raise RuntimeError(f"handsyn {' '.join(argv)} failed: {r.stderr[-1500:]}")
    out = r.stdout
    return json.loads(out[out.index("{"):])


def whole_loop(robot: str, video_runs: int, skeleton_runs: int, max_frames: int | None) -> list[dict]:
    rows = []
    for name, src, runs in (("gesture video (Pose + Hands)", VIDEO, video_runs),
                            ("UTKinect s01 e01 skeleton (10 actions)", UTK, skeleton_runs)):
        if not src.is_file():
            print(f"{src} is missing: its loop row is skipped")
            continue
        got: dict[str, list[dict]] = {s: [] for s in SOLVERS}
        for k in range(runs):
            for s in (SOLVERS if k % 2 == 0 else SOLVERS[::-1]):
                got[s].append(loop_run(s, robot, src, max_frames))
        rows.append({"source": name, "robot": robot, "frames": got["daqp"][0]["frames"],
                     **{s: {"fps": float(np.median([g["fps"] for g in got[s]])),
                            "control_ms": float(np.median([g["control_ms"]["median"] for g in got[s]])),
                            "violations": sum(g["violations"]["position"] + g["violations"]["velocity"]
                                              for g in got[s])} for s in SOLVERS}})
    return rows


def print_loop(rows: list[dict]) -> None:
    if not rows:
        return
    print("\nthe whole arm loop (handsyn run --json), before (daqp) / after (compiled)")
    print("| source | robot | frames | fps before | fps after | control ms before | control ms after "
          "| commands outside limits |")
    print("|---|---|---|---|---|---|---|---|")
    for r in rows:
        b, a = r["daqp"], r["active-set"]
        print(f"| {r['source']} | {r['robot']} | {r['frames']} | {b['fps']:.1f} | {a['fps']:.1f} | "
              f"{b['control_ms']:.2f} | {a['control_ms']:.2f} | {b['violations']} / {a['violations']} |")


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["--_run-with"]:
        rest = argv[2:]
        return _run_with(argv[1], rest[1:] if rest[:1] == ["--"] else rest)
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--random", type=int, default=300, help="random control steps per robot")
    ap.add_argument("--loop-runs", type=int, default=1, help="whole-loop runs per solver on the video")
    ap.add_argument("--skeleton-runs", type=int, default=3, help="whole-loop runs per solver on the skeleton")
    ap.add_argument("--max-frames", type=int, help="frames per whole-loop run (default: the whole source)")
    ap.add_argument("--loop-robot", default="iiwa_mitra")
    ap.add_argument("--skip-loop", action="store_true")
    ap.add_argument("--json", type=Path)
    args = ap.parse_args(argv)
    if not MSR.is_file():
        print(f"{MSR} is missing (../shared/data): nothing to measure")
        return 1
    load0 = os.getloadavg()[0]
    ctl = [control_steps(r, args.random) for r in ("iiwa_mitra", "dual_iiwa_mitra")]
    for c in ctl:
        print_control(c)
    load1 = os.getloadavg()[0]
    rows = [] if args.skip_loop else whole_loop(args.loop_robot, args.loop_runs, args.skeleton_runs, args.max_frames)
    print_loop(rows)
    print(f"\nload average (1 min) {load0:.2f} at the start, {load1:.2f} after part 1, {os.getloadavg()[0]:.2f} at "
          f"the end ({os.cpu_count()} CPUs)")
    if args.json:
        slim = [{k: v for k, v in c.items() if not k.endswith("_us")} |
                {f"{k}_median": {s: float(np.median(v[s])) for s in STEPS} for k, v in c.items()
                 if k.endswith("_us")} for c in ctl]
        args.json.write_text(json.dumps({"control": slim, "loop": rows}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
