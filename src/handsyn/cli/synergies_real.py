"""``handsyn synergies real-movements`` (a library learned from real recordings, scored on held-out ones, beside the
synthetic library) and ``handsyn synergies play`` (a library gesture or one synergy on a robot: the paper's Fig. 8)."""
from __future__ import annotations

from typing import TYPE_CHECKING

import argparse
import contextlib
import json
import sys
from pathlib import Path


from handsyn import sim   # lazy: MuJoCo loads only for --render
from handsyn.errors import InputError
from handsyn.extras import require_for
from handsyn.atomic import atomic_path

if TYPE_CHECKING:   # annotations only; the stages load in the handlers (a light --help)
    from handsyn.synergies import GestureLibrary
    import numpy as np

__all__ = ["add_real", "run_real_movements", "run_play", "recording_angles"]

GLOVE_OBJECTS_KEY = "objects"


def add_real(s: argparse._SubParsersAction) -> None:
    """Add ``real-movements`` and ``play`` to the ``synergies`` sub-commands."""
    r = s.add_parser(
        "real-movements", help="synergies learned from real recordings vs the synthetic library, on held-out ones",
        description="Cut each recording into 20-frame windows at 30 fps (Savitzky-Golay smoothed, holds dropped), "
                    "learn a library from all the other recordings (6 synergies, the paper's five shifts) and "
                    "score each recording's windows (1 - Eq. 5), beside the synthetic 28-gesture library. "
                    "Recordings: camera landmarks (.npz with 'world' (n, 21, 3) and optional 't' ms, a landmark "
                    "table, or a video: the MediaPipe detector) and the CyberGlove raw grasps (one recording per "
                    "subject). Prints a table, then one JSON line; -o writes the library of all recordings.")
    r.add_argument("--landmarks", nargs="*", default=[], metavar="FILE", help="camera recordings")
    r.add_argument("--glove", metavar="DIR", help="folder with reach_to_grasp.npz and reach_to_grasp_raw.npz")
    r.add_argument("--window-frames", type=int, default=20)
    r.add_argument("--smooth-frames", type=int, default=11)
    r.add_argument("--time-blocks", type=int, default=0, metavar="N",
                   help="hold out consecutive time blocks (N per recording) instead of whole recordings")
    r.add_argument("-o", "--output", metavar="LIBRARY", help="write the library learned from every recording")
    r.set_defaults(func=run_real_movements)

    p = s.add_parser(
        "play", help="play a library gesture, or one synergy, on a robot (Fig. 8)",
        description="Decode a gesture's sparse code (or one synergy, scaled to a full excursion) into a joint "
                    "trajectory from the open hand, map it to the robot (joint mapping), and render it with "
                    "MuJoCo (the sim extra) into a video; prints the end posture.")
    p.add_argument("library", metavar="LIBRARY", help="synergy library (handsyn synergies fit), or 'synthetic': "
                   "the 28 table gestures' library, fitted now")
    p.add_argument("--leave-out", action="store_true", help="with the synthetic library: code each table gesture "
                   "with synergies fitted without it (the paper's online model)")
    what = p.add_mutually_exclusive_group(required=True)
    what.add_argument("--gesture", metavar="NAME", help="a gesture of the library (or of the synthetic table); "
                      "'all': the end posture of every table gesture in one picture (--snapshot), the paper's Fig. 8")
    what.add_argument("--synergy", type=int, metavar="K", help="synergy K alone (1-based, zero shift)")
    p.add_argument("--robot", default="mitra")
    p.add_argument("--render", type=Path, metavar="OUT.mp4", help="write the video")
    p.add_argument("--snapshot", type=Path, metavar="OUT.png", help="write the last frame (with --gesture all: "
                   "the grid of end postures)")
    p.add_argument("--amplitude", type=float, default=60.0,
                   help="--synergy: the largest joint excursion, deg (default 60)")
    p.add_argument("--fps", type=float, default=30.0)
    p.add_argument("--seconds", type=float, default=2.0, help="duration of the motion (default 2 s)")
    p.set_defaults(func=run_play)


def recording_angles(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """The 11 paper joint angles (n, 11) deg and times (n,) s of a camera recording (frames with a hand)."""
    from handsyn.datasets.public import read_npz
    from handsyn.hand.angles import paper_joint_angles
    import numpy as np
    if not path.exists():
        raise InputError(f"{path}: recording not found")
    if path.suffix.lower() == ".npz":
        z = read_npz(path)
        if "world" not in z:
            raise InputError(f"{path}: no 'world' landmark array (n, 21, 3)")
        lm, t = z["world"], z.get("t")
        if lm.dtype.kind not in "fiu" or lm.ndim != 3 or lm.shape[1:] != (21, 3):
            raise InputError(f"{path}: 'world' must be numeric (frames, 21, 3) landmarks, got {lm.dtype} {lm.shape}")
        lm = lm.astype(float)
        if t is None:
            t = np.arange(lm.shape[0]) / 30.0
        elif t.dtype.kind not in "fiu" or t.shape != (lm.shape[0],) or not np.all(np.isfinite(t)):
            raise InputError(f"{path}: 't' must be {lm.shape[0]} finite times (ms), one per frame, got "
                             f"{t.dtype} {t.shape}")
        else:
            t = t.astype(float) / 1000.0
    else:
        lm, ts = first_hand_landmarks(path)
        t = ts / 1000.0 if ts is not None else np.arange(lm.shape[0]) / 30.0
    ok = np.isfinite(lm).all(axis=(1, 2))
    if ok.sum() < 2:
        raise InputError(f"{path}: fewer than two frames with a hand")
    return paper_joint_angles(lm[ok]), t[ok]


def first_hand_landmarks(path: Path) -> tuple[np.ndarray, np.ndarray | None]:
    """The first hand's landmarks (n, 21, 3) of a video (detected) or a landmark table, and their times (n,) ms or
    None."""
    from handsyn.capture import VIDEO_EXTENSIONS, detect_landmarks
    from handsyn.datasets import read_landmark_table
    from handsyn.synergies.inputs import table_landmarks
    if path.suffix.lower() in VIDEO_EXTENSIONS:
        df, _ = detect_landmarks(path, num_hands=1, require_hand=True)
    else:
        df = read_landmark_table(path, allow_nan=True)
    if "hand" in df.columns:
        df = df[df["hand"] == 0].reset_index(drop=True)
    return table_landmarks(df, str(path))


def _glove_recordings(folder: Path) -> dict[str, list[np.ndarray]]:
    from handsyn.datasets.public import read_npz
    from handsyn.synergies.real_movements import resample_angles
    from handsyn.synergies.user_model import glove_to_paper
    import numpy as np
    z, raw = read_npz(folder / "reach_to_grasp.npz"), read_npz(folder / "reach_to_grasp_raw.npz")
    dof = [str(d) for d in z["dof"]]
    out: dict[str, list[np.ndarray]] = {}
    for s in np.asarray(z["subjects"]).ravel():
        for o in np.asarray(z[GLOVE_OBJECTS_KEY]).ravel():
            key = f"s{int(s)}_{o}"
            if f"{key}_angles" not in raw:
                continue
            a, t = glove_to_paper(raw[f"{key}_angles"], dof), np.asarray(raw[f"{key}_time"], dtype=float).ravel()
            cuts = np.flatnonzero(np.diff(t) < 0) + 1          # the clock restarts with each trial
            for seg_a, seg_t in zip(np.split(a, cuts), np.split(t, cuts)):
                if seg_a.shape[0] > 30:
                    out.setdefault(f"glove s{int(s)}", []).append(resample_angles(seg_a, seg_t))
    return out


def run_real_movements(args: argparse.Namespace) -> int:
    """Handler of ``handsyn synergies real-movements``."""
    from handsyn.synergies import GestureLibrary
    from handsyn.synergies import SparseSynergyReconstructor
    from handsyn.synergies import paper_shifts
    from handsyn.synergies.real_movements import compare_libraries
    from handsyn.synergies.real_movements import recording_profiles
    from handsyn.synergies.real_movements import resample_angles
    from handsyn.synergies.real_movements import time_blocks
    import numpy as np
    recs: dict[str, np.ndarray] = {}
    kinds: dict[str, str] = {}
    prof = dict(window_frames=args.window_frames, smooth_frames=args.smooth_frames or None)
    for f in args.landmarks:
        ang, t = recording_angles(Path(f))
        recs[Path(f).stem] = recording_profiles(resample_angles(ang, t), **prof)
        kinds[Path(f).stem] = "camera"
    if args.glove:
        for name, parts in _glove_recordings(Path(args.glove)).items():
            recs[name] = np.concatenate([recording_profiles(a, **prof) for a in parts])
            kinds[name] = "glove"
    held = recs
    if args.time_blocks:
        held = time_blocks(recs, args.time_blocks)
        kinds = {b: kinds[b.rsplit(" [", 1)[0]] for b in held}
    res = compare_libraries(held, kinds)
    print("held-out recording           windows  learned (all others)  learned (same kind)  synthetic 28")
    for name, r in res.items():
        same = f"{100 * r['learned_same_kind']:.1f} %" if "learned_same_kind" in r else "-"
        print(f"{name:28s} {int(r['n_windows']):7d}  {100 * r['learned']:19.1f} %  {same:>19s}  "
              f"{100 * r['synthetic']:10.1f} %")
    w = np.array([r["n_windows"] for r in res.values()])
    mean = {k: float(np.average([r[k] for r in res.values()], weights=w)) for k in ("learned", "synthetic")}
    print(f"{'all windows':28s} {int(w.sum()):7d}  {100 * mean['learned']:19.1f} %  {'':19s}  "
          f"{100 * mean['synthetic']:10.1f} %")
    if args.output:
        P = np.concatenate(list(recs.values()))
        model = SparseSynergyReconstructor(n_synergies=6, shifts=list(paper_shifts(P.shape[2]))).fit(P)
        GestureLibrary(model, trained_on=list(recs)).save(args.output)
        print(f"wrote the library of {len(recs)} recordings ({P.shape[0]} windows) to {args.output}",
              file=sys.stderr)
    print(json.dumps({"recordings": res, "mean_over_windows": mean}))
    return 0


def _trajectory(args: argparse.Namespace, lib: GestureLibrary) -> tuple[np.ndarray, str]:
    """Joint angles (T + 1, 11) deg from the open hand, and a caption."""
    from handsyn.synergies import default_reconstructor
    from handsyn.synergies import load_gesture_table
    from handsyn.synergies import posture_to_velocity_profile
    import numpy as np
    r = lib.reconstructor
    T = r.n_samples_
    if args.gesture is not None:
        if getattr(args, "leave_out", False):
            r = default_reconstructor(exclude=args.gesture, n_samples=T)
        if args.gesture in lib.entries:
            code = lib.entries[args.gesture].code
        else:
            table = load_gesture_table()
            if args.gesture not in table:
                known = sorted(set(lib.entries) | set(table))
                raise InputError(f"--gesture {args.gesture!r}: not in {args.library} nor the gesture table "
                                 f"(known: {', '.join(known)})")
            code = r.encode(posture_to_velocity_profile(table[args.gesture].end_posture_deg, T))
        vel = r.decode(code)
        caption = f"gesture {args.gesture} ({np.count_nonzero(code)} of {code.size} coefficients)"
    else:
        k = args.synergy
        if not 1 <= k <= r.n_synergies_:
            raise InputError(f"--synergy must be in 1..{r.n_synergies_} for {args.library}, got {k}")
        syn = r.synergies_[k - 1]                                        # (11, T)
        end = syn.sum(axis=1)
        sign = 1.0 if end[np.argmax(np.abs(end))] >= 0 else -1.0      # flex the largest joint, not extend it
        vel = sign * syn * (args.amplitude / max(float(np.abs(end).max()), 1e-9))
        caption = f"synergy {k} alone"
    angles = np.concatenate([np.zeros((vel.shape[0], 1)), np.cumsum(vel, axis=1)], axis=1).T
    return angles, caption


def _write_png(path: Path, rgb: np.ndarray) -> None:
    import cv2
    ok, encoded = cv2.imencode(path.suffix or ".png", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
    if not ok:
        raise InputError(f"{path}: cannot write the picture (use .png or .jpg)")
    with atomic_path(path) as tmp:
        Path(tmp).write_bytes(encoded.tobytes())


def _robot_targets(spec, angles: np.ndarray) -> np.ndarray:  # noqa: ANN001
    from handsyn.hand.state import angles_from_paper_posture
    from handsyn.robots.mapping.joint import JointMapping
    import numpy as np
    jm = JointMapping(spec, smoothing=1, jit=False)
    return np.clip(jm.map_angles(angles_from_paper_posture(angles)), spec.lower, spec.upper)


def _grid(args: argparse.Namespace, lib: GestureLibrary, spec) -> int:  # noqa: ANN001
    """Fig. 8: every table gesture's reconstructed end posture on the robot, one tile each."""
    from handsyn.synergies import load_gesture_table
    from handsyn.viz import draw_caption
    import numpy as np
    if args.snapshot is None:
        raise InputError("--gesture all draws one picture: give --snapshot OUT.png")
    require_for("handsyn synergies play --gesture all", (None, "sim"))
    names = list(load_gesture_table())
    tiles, errs = [], []
    with sim.RobotSim(spec) as robot_sim:
        for name in names:
            args.gesture = name
            angles, _ = _trajectory(args, lib)
            want = load_gesture_table()[name].end_posture_deg
            errs.append(float(np.mean(np.abs(angles[-1] - want))))
            q = _robot_targets(spec, angles[-1:])[0]
            robot_sim.reset(q)
            tiles.append(draw_caption(robot_sim.render(240, 240), f"{name}  {errs[-1]:.1f} deg"))
    cols = 7
    rows = -(-len(tiles) // cols)
    blank = np.full_like(tiles[0], 255)
    tiles += [blank] * (rows * cols - len(tiles))
    grid = np.concatenate([np.concatenate(tiles[r * cols:(r + 1) * cols], axis=1) for r in range(rows)], axis=0)
    _write_png(args.snapshot, grid)
    print(f"{len(names)} gestures on {spec.name}: reconstructed end posture vs the table, mean |error| "
          f"{np.mean(errs):.1f} deg (worst {names[int(np.argmax(errs))]} {max(errs):.1f} deg); wrote {args.snapshot}")
    return 0


def run_play(args: argparse.Namespace) -> int:
    """Handler of ``handsyn synergies play``."""
    from handsyn.hand.angles import PAPER_JOINTS
    from handsyn.robots import load_robot
    from handsyn.synergies import GestureLibrary
    from handsyn.synergies import default_reconstructor
    from handsyn.synergies import load_gesture_table
    from handsyn.viz import VideoWriter
    from handsyn.viz import draw_caption
    import numpy as np
    if args.library == "synthetic":
        lib = GestureLibrary(default_reconstructor(), trained_on=list(load_gesture_table()))
    else:
        if args.leave_out:
            raise InputError("--leave-out refits the synthetic library: give LIBRARY 'synthetic'")
        lib = GestureLibrary.load(args.library)
    spec = load_robot(args.robot)
    if args.gesture == "all":
        return _grid(args, lib, spec)
    angles, caption = _trajectory(args, lib)
    q = _robot_targets(spec, angles)
    n = max(int(round(args.seconds * args.fps)), 2)
    s = np.linspace(0, angles.shape[0] - 1, n)
    traj = np.stack([np.interp(s, np.arange(q.shape[0]), q[:, j]) for j in range(q.shape[1])], axis=1)
    frame = None
    if args.render or args.snapshot:
        require_for("handsyn synergies play", (None, "sim"), *([("--render", "video")] if args.render else []))
        with contextlib.ExitStack() as stack:
            vw = stack.enter_context(VideoWriter(args.render, fps=args.fps)) if args.render else None
            robot_sim = stack.enter_context(sim.RobotSim(spec))
            robot_sim.reset(traj[0])
            hold = np.repeat(traj[-1:], int(args.fps // 2), axis=0)
            cmds = np.concatenate([traj, hold])
            for i, cmd in enumerate(cmds):
                robot_sim.set_target(cmd)
                robot_sim.step(1.0 / args.fps)
                if vw is not None or i == len(cmds) - 1:
                    frame = draw_caption(robot_sim.render(480, 480), f"{caption}  t={i / args.fps:.2f}s")
                if vw is not None:
                    vw.write(frame)
        if args.snapshot:
            _write_png(args.snapshot, frame)
    end = dict(zip(PAPER_JOINTS, angles[-1]))
    wrote = [str(p) for p in (args.render, args.snapshot) if p]
    print(f"{caption} on {spec.name}: end posture (deg) " + ", ".join(f"{k}={v:.0f}" for k, v in end.items())
          + (f"; wrote {', '.join(wrote)}" if wrote else ""))
    return 0
