"""``handsyn synergies fit|encode|reconstruct|reproduce-olikkal|check-glove``: kinematic synergies on files."""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from handsyn.atomic import atomic_write_text
from handsyn.cli.synergies_adapt import add_adapt
from handsyn.cli.synergies_real import add_real, first_hand_landmarks
from handsyn.cli.synergies_evaluate import add_evaluate
from handsyn.errors import InputError

if TYPE_CHECKING:
    import numpy as np

__all__ = ["register"]


def _shifts(text: str) -> list[int]:
    try:
        return [int(s) for s in text.replace(" ", "").split(",") if s]
    except ValueError:
        raise argparse.ArgumentTypeError(f"shifts must be comma-separated integers, got {text!r}") from None


def register(sub: argparse._SubParsersAction, groups: dict[str, argparse._SubParsersAction]) -> None:
    """Add the ``synergies`` command group."""
    p = sub.add_parser("synergies", help="kinematic synergies: fit, encode, reconstruct, reproduce the paper",
                       description="Time-varying kinematic synergies and sparse reconstruction of gestures "
                                   "(Olikkal et al. 2024). See docs/synergies.md.")
    s = p.add_subparsers(dest="synergies_command", metavar="SUBCOMMAND")
    p.set_defaults(func=lambda args: (p.print_help(sys.stderr), 2)[1])

    f = s.add_parser("fit", help="learn synergies and write a synergy model file",
                     description="Fit time-varying synergies (PCA of the cascaded velocity matrix, Eq. 3 threshold) "
                                 "and the time-shift bank, and write a pickle-free model file. Default training "
                                 "set: the paper's 28 synthetic gestures.")
    f.add_argument("-o", "--output", required=True, metavar="MODEL", help="model file to write (.hsyn)")
    src = f.add_mutually_exclusive_group()
    src.add_argument("--gesture-table", metavar="TOML", help="gesture table (default: the packaged Olikkal table)")
    src.add_argument("--profiles", metavar="NPZ",
                     help=".npz with 'profiles' (n, 11, T) degrees/sample and optional 'names' (n,)")
    src.add_argument("--landmarks", metavar="TABLE",
                     help="landmark table with a 'label' column: one gesture per label (see --mode)")
    f.add_argument("--mode", choices=("posture", "movement"), default="posture",
                   help="with --landmarks: posture = each label's median end posture -> Eq. 1 profile (default); "
                        "movement = each label's rows as one recorded movement")
    f.add_argument("--sub-synergies", action="store_true",
                   help="learn thumb and finger synergies separately (Wu & Asada's sub-synergies; wrist left out)")
    f.add_argument("--exclude", metavar="GESTURE", help="leave this gesture out of training (online model)")
    f.add_argument("--n-samples", type=int, default=100, metavar="T", help="samples per profile (default 100)")
    f.add_argument("--n-synergies", type=int, default=None, metavar="N", help="keep N synergies (default: Eq. 3)")
    f.add_argument("--variance-threshold", type=float, default=0.98, metavar="F",
                   help="keep synergies up to this variance fraction, in (0, 1] (default 0.98)")
    f.add_argument("--shifts", type=_shifts, default=None, metavar="S,S,...",
                   help="bank time shifts in samples (default five: -20,-10,0,10,20 for T=100)")
    f.add_argument("--l1-penalty", type=float, default=0.01,
                   help="Eq. 4 l1 penalty (the paper's l; default 0.01, relative)")
    f.add_argument("--l1-penalty-scale", choices=("relative", "absolute"), default="relative",
                   help="relative: the penalty times the smallest one giving c = 0, per gesture (default)")
    f.set_defaults(func=run_fit)

    for name, helptext in (("encode", "sparse code of a demonstration (optionally add it to the library)"),
                           ("reconstruct", "reconstruct a demonstration from the synergy bank")):
        e = s.add_parser(name, help=helptext, description=helptext[0].upper() + helptext[1:] + ". INPUT is a "
                         "landmark table (.csv/.parquet), a photo (posture mode), a video, or a profile (.csv "
                         "with the 11 joint columns, .npz with 'profile').")
        e.add_argument("model", metavar="MODEL", help="synergy model file (from `handsyn synergies fit`)")
        e.add_argument("input", metavar="INPUT", help="the demonstration")
        e.add_argument("--mode", choices=("posture", "movement"), default="posture",
                       help="posture: held end posture (median of the last quarter of the frames) -> Gaussian "
                             "profile (default); movement: recorded velocities")
        e.add_argument("--hand", type=int, default=0, help="hand index in a multi-hand table (default 0)")
        e.add_argument("--smooth", type=int, default=None, metavar="FRAMES",
                       help="with --mode movement: Savitzky-Golay window (odd) on the joint angles")
        if name == "encode":
            e.add_argument("--name", metavar="GESTURE", help="gesture name (needed with --add)")
            e.add_argument("--add", action="store_true", help="add the gesture to the model's library")
            e.add_argument("--replace", action="store_true", help="with --add: overwrite a gesture of that name")
            e.add_argument("--output-model", metavar="MODEL", help="with --add: write here instead of MODEL")
            e.add_argument("-o", "--output", metavar="JSON", help="write the code and accuracy as JSON")
            e.set_defaults(func=run_encode)
        else:
            e.add_argument("-o", "--output", required=True, metavar="CSV",
                           help="reconstruction as CSV, one column per joint, one row per sample (see --write)")
            e.add_argument("--write", choices=("angles", "velocity"), default="angles",
                           help="angles (default): joint angles in degrees, columns <joint>_deg, T+1 rows from "
                                "the start posture (the demonstration's first frame with --mode movement, the "
                                "open palm otherwise) to the end posture; velocity: the reconstructed "
                                "angular-velocity profile the synergies work on, degrees per sample, columns "
                                "<joint>_deg_per_sample, T rows (readable again as an INPUT)")
            e.set_defaults(func=run_reconstruct)

    r = s.add_parser("reproduce-olikkal", help="reproduce the paper's 28-fold experiment (table, JSON, figures)",
                     description="Run the 28-fold cross-validation (20 train / 8 test, each gesture tested 8 times) "
                                 "and the online variant on the synthetic gestures; write olikkal_table.md, "
                                 "results.json and four figures into DIR.")
    r.add_argument("-o", "--output", required=True, metavar="DIR", help="output folder")
    r.add_argument("--n-samples", type=int, default=100, metavar="T")
    r.add_argument("--l1-penalty", type=float, default=0.01,
                   help="relative Eq. 4 l1 penalty (the paper's l; default 0.01)")
    r.add_argument("--shifts", type=_shifts, default=None, metavar="S,S,...")
    r.add_argument("--asl-letters", metavar="CSV", default=None,
                   help="also run it on real postures: asl_letters.csv (../shared/data/asl_letters)")
    r.add_argument("--movement", metavar="TABLE|VIDEO", default=None,
                   help="also measure what time shifts buy on a real movement (landmark table or video)")
    r.add_argument("--movement-window", type=int, default=20, metavar="FRAMES",
                   help="window length for --movement (default 20 frames)")
    r.add_argument("--movement-smooth", type=int, default=11, metavar="FRAMES",
                   help="Savitzky-Golay window for --movement, odd (default 11 frames)")
    r.set_defaults(func=run_reproduce)

    g = s.add_parser("check-glove", help="postural PCA of the CyberGlove data vs the authors' and Santello's",
                     description="Per-subject postural PCA of West & Hogan's CyberGlove reach-to-grasp angles, "
                                 "compared with their published VAF and synergies, and with Santello's.")
    g.add_argument("--cyberglove", required=True, metavar="DIR", help="folder with reach_to_grasp.npz")
    g.add_argument("--santello", metavar="DIR", help="folder with S_matrix.mat and qm.mat")
    g.add_argument("-o", "--output", metavar="JSON", help="write the results as JSON")
    g.set_defaults(func=run_check_glove)
    add_evaluate(s)
    add_adapt(s)
    add_real(s)


def _positive_int(value: int, flag: str) -> int:
    if value < 1:
        raise InputError(f"{flag} must be a positive integer, got {value}")
    return value


def run_fit(args: argparse.Namespace) -> int:
    """Handler of ``handsyn synergies fit``."""
    import numpy as np
    from handsyn.datasets.public import read_npz
    from handsyn.synergies import GestureLibrary, SparseSynergyReconstructor, THUMB_FINGER_GROUPS, load_gesture_table
    from handsyn.synergies.profiles import posture_to_velocity_profile
    T = _positive_int(args.n_samples, "--n-samples")
    if args.profiles:
        path = Path(args.profiles)
        if not path.is_file():
            raise InputError(f"{path}: profiles file not found")
        z = read_npz(path)
        if "profiles" not in z:
            raise InputError(f"{path}: no 'profiles' array (has: {', '.join(z) or 'nothing'})")
        try:
            profiles = np.asarray(z["profiles"], dtype=float)
        except (TypeError, ValueError) as exc:
            raise InputError(f"{path}: the 'profiles' array is not numeric ({exc})") from None
        names = [str(n) for n in z["names"]] if "names" in z else [f"g{i}" for i in range(len(profiles))]
        if len(names) != len(profiles):
            raise InputError(f"{path}: {len(names)} names for {len(profiles)} profiles")
    elif args.landmarks:
        names, profiles = _label_profiles(Path(args.landmarks), T, args.mode)
    else:
        table = load_gesture_table(args.gesture_table)
        names = list(table)
        profiles = np.stack([posture_to_velocity_profile(table[n].end_posture_deg, T) for n in names]) \
            if names else np.zeros((0, 11, T))
    if args.exclude is not None:
        if args.exclude not in names:
            raise InputError(f"--exclude: unknown gesture {args.exclude!r} (known: {', '.join(names)})")
        keep = [i for i, n in enumerate(names) if n != args.exclude]
        names, profiles = [names[i] for i in keep], profiles[keep]

    model = SparseSynergyReconstructor(n_synergies=args.n_synergies, variance_threshold=args.variance_threshold,
                                       shifts=args.shifts, l1_penalty=args.l1_penalty,
                                       l1_penalty_scale=args.l1_penalty_scale,
                                       joint_groups=THUMB_FINGER_GROUPS if args.sub_synergies else None
                                       ).fit(profiles)
    GestureLibrary(model, trained_on=names).save(args.output)
    groups = np.asarray(model.component_group_)
    parts = [f"{g}: {int(np.sum(groups == g))} ({100 * float(np.sum(model.explained_variance_ratio_[groups == g])):.1f} %"
             " of its variance)" for g in dict.fromkeys(groups.tolist())]
    print(f"fitted {model.n_synergies_} synergies ({'; '.join(parts)}) on {len(names)} gestures, "
          f"bank of {model.bank_.shape[0]} (shifts {model.shifts_.tolist()}); wrote {args.output}", file=sys.stderr)
    return 0


def _label_profiles(path: Path, n_samples: int, mode: str) -> tuple[list[str], np.ndarray]:
    """One profile per ``label`` of a landmark table."""
    import numpy as np
    from handsyn.synergies.inputs import table_landmarks
    from handsyn.synergies.profiles import (end_posture_from_landmarks, landmarks_to_velocity_profile,
                                            posture_to_velocity_profile)
    import pandas as pd

    if not path.is_file():
        raise InputError(f"{path}: landmark table not found")
    try:
        df = pd.read_parquet(path) if path.suffix.lower() in (".parquet", ".pq") else pd.read_csv(path)
    except (OSError, ValueError) as exc:
        raise InputError(f"{path}: cannot read table ({exc})") from None
    if len(df) == 0:
        raise InputError(f"{path}: table has no rows; nothing to train on")
    if "label" not in df.columns:
        raise InputError(f"{path}: needs a 'label' column naming each row's gesture")
    names, profiles = [], []
    for label, rows in df.groupby(df["label"].astype(str), sort=False):
        lm, ts = table_landmarks(rows.reset_index(drop=True), f"{path} (label {label!r})")
        ok = np.isfinite(lm).all(axis=(1, 2))
        if not ok.any():
            raise InputError(f"{path}: label {label!r} has no frame with a complete hand")
        if mode == "posture":
            profiles.append(posture_to_velocity_profile(end_posture_from_landmarks(lm[ok]), n_samples))
        else:
            profiles.append(landmarks_to_velocity_profile(lm[ok], n_samples, None if ts is None else ts[ok]))
        names.append(label)
    return names, np.stack(profiles) if profiles else np.zeros((0, 11, n_samples))


def _load(args: argparse.Namespace):  # noqa: ANN202
    lib, profile, _ = _load_with_start(args)
    return lib, profile


def _load_with_start(args: argparse.Namespace):  # noqa: ANN202
    from handsyn.synergies import GestureLibrary
    from handsyn.synergies.inputs import demonstration_profile
    lib = GestureLibrary.load(args.model)
    profile, start = demonstration_profile(args.input, lib.reconstructor.n_samples_, mode=args.mode,
                                           hand=args.hand, smooth_frames=args.smooth, return_start=True)
    return lib, profile, start


def run_encode(args: argparse.Namespace) -> int:
    """Handler of ``handsyn synergies encode``."""
    import numpy as np
    from handsyn.synergies import reconstruction_accuracy
    if args.add and not args.name:
        raise InputError("--add needs --name GESTURE")
    if not args.add and (args.replace or args.output_model):
        raise InputError(f"{'--replace' if args.replace else '--output-model'} only applies with --add")
    lib, profile = _load(args)
    r = lib.reconstructor
    if args.add:
        entry = lib.add(args.name, profile, source=str(args.input), mode=args.mode, replace=args.replace)
        code, acc = entry.code, entry.accuracy
    else:
        code = r.encode(profile)
        acc = reconstruction_accuracy(profile, r.decode(code))
    nz = np.flatnonzero(code)
    result = {"name": args.name, "accuracy": acc, "n_nonzero": int(nz.size), "n_bank": int(code.size),
              "coefficients": [{"synergy": int(r.bank_index_[i, 0]) + 1, "shift": int(r.bank_index_[i, 1]),
                                "value": float(code[i])} for i in nz]}
    if args.output:
        atomic_write_text(args.output, json.dumps(result, indent=2) + "\n")
    if args.add:
        lib.save(args.output_model or args.model)
    print(f"{args.input}: accuracy {100 * acc:.1f} % with {nz.size} of {code.size} coefficients"
          + (f"; added {args.name!r} to {args.output_model or args.model}" if args.add else ""))
    return 0


def run_reconstruct(args: argparse.Namespace) -> int:
    """Handler of ``handsyn synergies reconstruct``."""
    import numpy as np
    from handsyn.synergies import reconstruction_accuracy
    from handsyn.synergies.inputs import write_angles_csv, write_profile_csv
    out = Path(args.output)
    if out.suffix.lower() != ".csv":
        raise InputError(f"{out}: the reconstruction is written as CSV; give a name ending in .csv")
    lib, profile, start = _load_with_start(args)
    rec = lib.reconstructor.reconstruct(profile)
    acc = reconstruction_accuracy(profile, rec)
    # integrate the velocities (deg per sample) from the start posture: T + 1 angles, start to end
    angles = start[:, None] + np.concatenate([np.zeros((rec.shape[0], 1)), np.cumsum(rec, axis=1)], axis=1)
    if args.write == "angles":
        write_angles_csv(angles, out)
        what = f"joint angles (deg, {angles.shape[1]} samples from the start posture)"
    else:
        write_profile_csv(rec, out)
        what = f"angular velocities (deg per sample, {rec.shape[1]} samples)"
    print(f"{args.input}: accuracy {100 * acc:.1f} %; end posture (deg) "
          + ", ".join(f"{j}={v:.0f}" for j, v in zip(lib.joints, angles[:, -1])) + f"; wrote {what} to {out}")
    return 0


def run_reproduce(args: argparse.Namespace) -> int:
    """Handler of ``handsyn synergies reproduce-olikkal``."""
    from handsyn.synergies.paper_reproduction import real_data_summary, reproduce_olikkal, write_reproduction
    T = _positive_int(args.n_samples, "--n-samples")
    out = Path(args.output)
    if out.exists() and not out.is_dir():
        raise InputError(f"{out}: exists and is not a folder; -o names the folder the results are written to")
    res = reproduce_olikkal(n_samples=T, shifts=args.shifts, l1_penalty=args.l1_penalty)
    if args.asl_letters:
        res["real_asl_letters"] = real_data_summary(args.asl_letters, T, args.l1_penalty, args.shifts)
    if args.movement:
        res["real_movement"] = _movement(args, T)
    paths = write_reproduction(res, args.output)
    print(f"mean accuracy {100 * res['mean_accuracy']:.1f} % (paper 95.7 %), {res['n_synergies_98']} synergies for "
          f"98 %, worst {', '.join(res['worst_gestures'])}; wrote {len(paths)} files to {args.output}")
    return 0


def _movement(args: argparse.Namespace, n_samples: int) -> dict:
    import numpy as np
    from handsyn.hand.angles import paper_joint_angles
    from handsyn.synergies.paper_reproduction import movement_summary
    path = Path(args.movement)
    if not path.exists():
        raise InputError(f"{path}: movement recording not found")
    lm, _ = first_hand_landmarks(path)
    ok = np.isfinite(lm).all(axis=(1, 2))
    return movement_summary(paper_joint_angles(lm[ok]), path.name, args.movement_window, args.movement_smooth,
                            n_samples, args.l1_penalty)


def run_check_glove(args: argparse.Namespace) -> int:
    """Handler of ``handsyn synergies check-glove``."""
    from handsyn.datasets.cyberglove import load_cyberglove_grasps
    from handsyn.datasets.santello import load_santello_synergies
    from handsyn.synergies.glove import MATCHED_JOINTS, check_cyberglove_subjects, compare_with_santello
    data = load_cyberglove_grasps(args.cyberglove)
    santello = None
    if args.santello:
        santello = load_santello_synergies(args.santello)
    rows = []
    print("subject  max|VAF diff|  |cos| syn1-3          n(80%)  n(98%)" + ("  Santello |cos| 1,2" if santello else ""))
    for c in check_cyberglove_subjects(data):
        row = {"subject": c.subject, "vaf_max_abs_diff": c.vaf_max_abs_diff,
               "direction_abs_cos": c.direction_abs_cos.tolist(), "n_for_80": c.n_for_80, "n_for_98": c.n_for_98,
               "vaf_1_2_3": c.vaf[:3].tolist()}
        extra = ""
        if santello is not None:
            m = compare_with_santello(c.components, data.dof, santello)
            row["santello_abs_cos"] = m.tolist()
            extra = f"  {m[0, 0]:.3f}, {m[1, 1]:.3f}"
        rows.append(row)
        print(f"{c.subject:>7}  {c.vaf_max_abs_diff:12.1e}  " + ", ".join(f"{v:.6f}" for v in c.direction_abs_cos)
              + f"  {c.n_for_80:>6}  {c.n_for_98:>6}" + extra)
    if args.output:
        atomic_write_text(args.output, json.dumps({"subjects": rows, "santello_matched_joints":
                                                   [a for a, _ in MATCHED_JOINTS]}, indent=2) + "\n")
    return 0
