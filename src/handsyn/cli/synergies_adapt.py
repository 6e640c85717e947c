"""``handsyn synergies adapt`` (a new user's synergy file from their own recordings) and ``synergies robot-errors``
(Figs. 8–9 of Kim et al.: robot postures from each method's synergies for unseen users).

Both work in the live hand's 11 paper joints (degrees): glove recordings are converted by
:func:`handsyn.synergies.user_model.glove_to_paper`; camera recordings give them directly.
"""
from __future__ import annotations

from typing import TYPE_CHECKING

import argparse
import json
import sys
from pathlib import Path


from handsyn.cli.options import ADAPT_STEP, NEW_USER_METHODS as METHODS
from handsyn.errors import InputError

if TYPE_CHECKING:   # annotations only; the stages load in the handlers (a light --help)
    import numpy as np

__all__ = ["add_adapt", "run_adapt", "run_robot_errors"]


def _subjects(text: str) -> list[int]:
    try:
        return [int(s) for s in text.replace(" ", "").split(",") if s]
    except ValueError:
        raise argparse.ArgumentTypeError(f"subjects must be comma-separated integers, got {text!r}") from None


def add_adapt(s: argparse._SubParsersAction) -> None:
    """Add ``adapt`` and ``robot-errors`` to the ``synergies`` sub-commands."""
    a = s.add_parser(
        "adapt", help="a new user's synergy file from their own recordings (Tucker factor, PCA, ..., auto)",
        description="Align the user's own recordings of the gallery's motions to the gallery by DTW, adapt "
                    "synergies to them (every STEP-th aligned sample), and write a user synergy file for "
                    "`handsyn run --synergies USER_FILE --mapping synergy`. The gallery: an NPZ in the "
                    "reach_to_grasp.npz layout (X_by_subject, dof, objects: the motions, in block order).")
    a.add_argument("--gallery", required=True, metavar="NPZ", help="the gallery subjects' recordings")
    a.add_argument("--gallery-subjects", type=_subjects, metavar="N,N,...", help="use only these subjects")
    src = a.add_mutually_exclusive_group(required=True)
    src.add_argument("--glove", metavar="TABLE", help="the user's glove table (.csv/.parquet): one column per "
                     "glove DoF (the gallery's names, radians) and a 'motion' column naming the gallery motion")
    src.add_argument("--glove-raw", metavar="NPZ", help="raw glove recordings s<N>_<motion>_angles (n, DoF) "
                     "(reach_to_grasp_raw.npz layout); with --subject")
    src.add_argument("--landmarks", metavar="TABLE", help="the user's camera landmark table with a 'motion' "
                     "column naming the gallery motion of each row")
    a.add_argument("--subject", type=int, metavar="N", help="with --glove-raw: the user's subject number")
    a.add_argument("--method", choices=METHODS, default="auto", help="default auto")
    a.add_argument("--k", type=int, default=2, help="number of synergies (default 2)")
    a.add_argument("--tucker-rank", type=int, default=8, metavar="J2")
    a.add_argument("--step", type=int, default=ADAPT_STEP,
                   help=f"adapt from every STEP-th aligned sample (default {ADAPT_STEP})")
    a.add_argument("--band", type=float, default=0.25, help="DTW band, fraction of the template (default 0.25)")
    a.add_argument("-o", "--output", required=True, metavar="USER_FILE", help="user synergy file to write")
    a.set_defaults(func=run_adapt)

    r = s.add_parser(
        "robot-errors", help="Figs. 8-9: robot postures from each method's synergies for unseen users",
        description="Leave one gallery subject out at a time (subject-disjoint): DTW-align its recording to the "
                    "others, adapt each method from every STEP-th sample, drive ROBOT through Eq. 8 (robot "
                    "synergies by pseudo-inverse from the adaptation samples paired with the robot's joint "
                    "mapping of them) and score the robot joint error (deg) of all other samples against the "
                    "robot posture the user's true synergies (PCA of all their samples) give, and against the "
                    "robot posture of the unreduced human posture. Prints a table, then one JSON line.")
    r.add_argument("--gallery", required=True, metavar="NPZ")
    r.add_argument("--gallery-subjects", type=_subjects, metavar="N,N,...")
    r.add_argument("--robot", default="allegro", help="robot (default allegro, the paper's)")
    r.add_argument("--k", type=int, default=2)
    r.add_argument("--step", type=int, default=ADAPT_STEP)
    r.add_argument("--no-dtw", action="store_true", help="take the user's samples in the file's order")
    r.add_argument("--methods", default=",".join(METHODS), help="comma-separated (default all)")
    r.set_defaults(func=run_robot_errors)


def _gallery(args: argparse.Namespace) -> tuple[np.ndarray, list[int], list[str], tuple[str, ...]]:
    from handsyn.datasets.public import read_npz
    from handsyn.synergies.new_user import load_subject_recordings
    from handsyn.synergies.user_model import glove_to_paper
    import numpy as np
    X, labels, dof = load_subject_recordings(args.gallery, args.gallery_subjects)
    z = read_npz(Path(args.gallery))
    if "objects" not in z:
        raise InputError(f"{args.gallery}: no 'objects' array naming the gallery's motions (block order)")
    motions = [str(o) for o in np.asarray(z["objects"]).ravel()]
    return glove_to_paper(X, dof), labels, motions, dof


def _glove_table(path: Path, dof: tuple[str, ...]) -> dict[str, np.ndarray]:
    from handsyn.synergies.user_model import glove_to_paper
    import numpy as np
    import pandas as pd

    if not path.is_file():
        raise InputError(f"{path}: glove table not found")
    try:
        df = pd.read_parquet(path) if path.suffix.lower() in (".parquet", ".pq") else pd.read_csv(path)
    except (OSError, ValueError) as exc:
        raise InputError(f"{path}: cannot read table ({exc})") from None
    if "motion" not in df.columns:
        raise InputError(f"{path}: needs a 'motion' column naming each row's gallery motion")
    missing = [d for d in dof if d not in df.columns]
    if missing:
        raise InputError(f"{path}: missing glove DoF column(s) {', '.join(missing)}")
    vals = df[list(dof)].apply(pd.to_numeric, errors="coerce").to_numpy(float)
    bad = ~np.isfinite(vals)
    if bad.any():
        r, c = np.argwhere(bad)[0]
        raise InputError(f"{path}: row {r + 2}, column {dof[c]!r}: not a finite number")
    labels = df["motion"].astype(str).to_numpy()
    return {m: glove_to_paper(vals[labels == m], dof) for m in dict.fromkeys(labels)}


def _glove_raw(path: Path, subject: int | None, motions: list[str], dof: tuple[str, ...]) -> dict[str, np.ndarray]:
    from handsyn.datasets.public import read_npz
    from handsyn.synergies.user_model import glove_to_paper
    import numpy as np
    if subject is None:
        raise InputError("--glove-raw needs --subject N (the user's subject number in the file)")
    z = read_npz(path)
    out = {m: glove_to_paper(np.asarray(z[f"s{subject}_{m}_angles"], dtype=float), dof)
           for m in motions if f"s{subject}_{m}_angles" in z}
    if not out:
        raise InputError(f"{path}: no recording s{subject}_<motion>_angles of the gallery motions "
                         f"({', '.join(motions)})")
    return out


def _landmark_table(path: Path) -> dict[str, np.ndarray]:

    from handsyn.datasets import read_landmark_table
    from handsyn.hand.angles import paper_joint_angles
    from handsyn.synergies.inputs import table_landmarks
    import numpy as np
    df = read_landmark_table(path, allow_nan=True)
    if "motion" not in df.columns:
        raise InputError(f"{path}: needs a 'motion' column naming each row's gallery motion")
    if "hand" in df.columns:
        df = df[df["hand"] == 0].reset_index(drop=True)
    out = {}
    for m, rows in df.groupby(df["motion"].astype(str), sort=False):
        lm, _ = table_landmarks(rows.reset_index(drop=True), f"{path} (motion {m!r})")
        ok = np.isfinite(lm).all(axis=(1, 2))
        if ok.sum() < 2:
            raise InputError(f"{path}: motion {m!r} has fewer than two frames with a complete hand")
        out[str(m)] = paper_joint_angles(lm[ok])
    return out


def run_adapt(args: argparse.Namespace) -> int:
    """Handler of ``handsyn synergies adapt``."""
    from handsyn.hand.angles import PAPER_JOINTS
    from handsyn.synergies.new_user import NewUserSynergies
    from handsyn.synergies.user_model import UserSynergyModel
    from handsyn.synergies.user_model import align_user_recordings
    import numpy as np
    if args.k < 1 or args.step < 1:
        raise InputError(f"--k and --step must be positive integers, got {args.k} and {args.step}")
    G, labels, motions, dof = _gallery(args)
    if args.glove:
        recs = _glove_table(Path(args.glove), dof)
        source = args.glove
    elif args.glove_raw:
        recs = _glove_raw(Path(args.glove_raw), args.subject, motions, dof)
        source = f"{args.glove_raw} subject {args.subject}"
    else:
        recs = _landmark_table(Path(args.landmarks))
        source = args.landmarks
    aligned, idx = align_user_recordings(recs, G, motions, band=args.band)
    ad = np.arange(0, aligned.shape[0], args.step)
    sc = np.setdiff1d(np.arange(aligned.shape[0]), ad)
    model = NewUserSynergies(args.method, args.k, tucker_rank=args.tucker_rank, step=args.step).fit(G)
    try:
        syn = model.adapt(aligned[ad], idx[ad])
    except InputError as exc:
        raise InputError(f"{source}: {exc}") from None
    info = {"gallery": str(args.gallery), "gallery_subjects": labels, "source": source,
            "motions": [m for m in motions if m in recs], "dtw_band": args.band, "step": args.step,
            "n_aligned": int(aligned.shape[0])}
    if args.method == "auto":
        info["auto_weight"], info["auto_gallery"] = model.auto_weight_, model.auto_gallery_
    user = UserSynergyModel.from_synergies(syn, args.method, PAPER_JOINTS, aligned[ad], info)
    user.save(args.output)
    mae = syn.mean_absolute_error(aligned[sc]) if sc.size else float("nan")
    print(f"{args.method} synergies (k = {args.k}) for {source}: {len(recs)} motion(s) DTW-aligned to the gallery "
          f"({aligned.shape[0]} samples), adapted from {ad.size}; MAE on the other {sc.size}: {mae:.2f} deg; "
          f"wrote {args.output}", file=sys.stderr)
    return 0


def run_robot_errors(args: argparse.Namespace) -> int:
    """Handler of ``handsyn synergies robot-errors``."""
    from handsyn.hand.state import angles_from_paper_posture
    from handsyn.robots import load_robot
    from handsyn.robots.mapping.joint import JointMapping
    from handsyn.synergies.new_user import METHODS
    from handsyn.synergies.user_model import align_user_recordings
    from handsyn.synergies.user_model import motion_blocks
    from handsyn.synergies.user_model import robot_posture_errors
    import numpy as np

    methods = [m for m in args.methods.split(",") if m]
    bad = [m for m in methods if m not in METHODS]
    if bad:
        raise InputError(f"--methods: unknown {', '.join(bad)} (known: {', '.join(METHODS)})")
    P, labels, motions, _ = _gallery(args)
    if P.shape[0] < 2:
        raise InputError(f"{args.gallery}: leave-one-subject-out needs two or more subjects")
    spec = load_robot(args.robot)
    jm = JointMapping(spec, smoothing=1, jit=False)

    def robot(H: np.ndarray) -> np.ndarray:
        return np.clip(jm.map_angles(angles_from_paper_posture(H)), spec.lower, spec.upper)

    rows: dict[str, dict[str, list[float]]] = {m: {"vs_true": [], "vs_direct": [], "human": []} for m in methods}
    for u in range(P.shape[0]):
        G, U = np.delete(P, u, axis=0), P[u]
        if not args.no_dtw:
            U, _ = align_user_recordings({m: U[sl] for m, sl in motion_blocks(P.shape[1], motions).items()}, G, motions)
        for m, d in robot_posture_errors(G, U[None], robot, methods, args.k, args.step).items():
            for key in rows[m]:
                rows[m][key].append(float(d[key][0]))
    print(f"robot {spec.name}, k = {args.k}, leave-one-subject-out over subjects {labels}, "
          f"{'DTW-aligned' if not args.no_dtw else 'file order'}; adapt from every {args.step}th sample")
    print("method     robot vs true synergies (deg)  robot vs unreduced posture (deg)  human MAE (deg)")
    for m in methods:
        r = rows[m]
        print(f"{m:9s}  {np.mean(r['vs_true']):10.2f}  ({', '.join(f'{v:.2f}' for v in r['vs_true'])})"
              f"  {np.mean(r['vs_direct']):10.2f}  {np.mean(r['human']):10.2f}")
    print(json.dumps({"robot": spec.name, "k": args.k, "subjects": labels, "dtw": not args.no_dtw,
                      "methods": {m: {key: float(np.mean(v)) for key, v in r.items()} | {"per_subject": r["vs_true"]}
                                  for m, r in rows.items()}}))
    return 0

