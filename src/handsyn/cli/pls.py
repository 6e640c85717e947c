"""``handsyn pls fit|pair|teach|report``: PLS control laws from paired human / robot postures (Wu & Asada, paper 001)."""
from __future__ import annotations

import argparse
import fnmatch
import json
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from handsyn.atomic import atomic_write_text
from handsyn.errors import InputError, excerpt, shorten
from handsyn.extras import require_for
from handsyn.cli.options import PLS_UNITS as UNITS
from handsyn.cli.pls_teach import register_teach

if TYPE_CHECKING:
    import numpy as np
    import pandas as pd
    from handsyn.pls.law import PLSControlLaw

__all__ = ["register", "read_posture_table"]


def register(sub: argparse._SubParsersAction, groups: dict[str, argparse._SubParsersAction]) -> None:
    p = sub.add_parser("pls", help="PLS control laws: robot joints from human joints (fit, pair, teach, report)",
                       description="Partial-least-squares control laws y = x A + b from paired postures, whole or "
                                   "per sub-synergy group. See docs/synergy-control.md.")
    s = p.add_subparsers(dest="pls_command", metavar="SUBCOMMAND")
    p.set_defaults(func=lambda args: (p.print_help(sys.stderr), 2)[1])
    f = s.add_parser("fit", help="fit a law from paired tables and write a law file",
                     description="Row i of --human pairs with row i of --robot. Columns are joints (numeric); "
                                 "--split-col names a column of --human (e.g. subject) for held-out errors.")
    f.add_argument("--human", required=True, metavar="TABLE", help="human postures (.csv or .parquet)")
    f.add_argument("--robot", required=True, metavar="TABLE", help="robot postures, same rows")
    f.add_argument("--human-cols", metavar="PAT,PAT", help="human columns to use (wildcards; default: numeric)")
    f.add_argument("--robot-cols", metavar="PAT,PAT", help="robot columns to use (wildcards; default: numeric)")
    f.add_argument("--human-unit", choices=UNITS, default="deg", help="unit of the human angles (default deg)")
    f.add_argument("--robot-unit", choices=UNITS, default="rad", help="unit of the robot angles (default rad)")
    f.add_argument("--groups", nargs="+", metavar="[NAME:]HUMAN=ROBOT",
                   help="sub-synergy groups, e.g. 'thumb:thumb_*=rt_*' 'fingers:index_*,middle_*=rf_*'")
    f.add_argument("-k", "--components", type=int, default=3, help="PLS components per group (default 3)")
    f.add_argument("--split-col", metavar="COL", help="column of --human: leave-one-value-out held-out errors")
    f.add_argument("--threshold", type=float, default=10.0, help="error threshold, deg (default 10)")
    f.add_argument("-o", "--output", required=True, metavar="LAW", help="law file to write")
    f.set_defaults(func=run_fit)
    pr = s.add_parser("pair", help="paired tables from a landmark table and an existing mapping (vector, joint, synergy, direction)",
                      description="For each hand of a landmark table (handsyn landmarks), the human angles the "
                                  "live loop sees (deg) and the robot posture an existing mapping gives for it "
                                  "(rad, clipped to the joint limits), row for row: the input of `pls fit`.")
    pr.add_argument("landmarks", metavar="TABLE", help="landmark table with world landmarks (.csv or .parquet)")
    pr.add_argument("--robot", required=True, help="robot name or YAML")
    pr.add_argument("--mapping", choices=("vector", "joint", "synergy", "direction"), default="vector",
                    help="the mapping whose postures the law will learn (default vector)")
    pr.add_argument("--mjcf", help="the robot's MJCF (vector mapping), else found via $HANDSYN_ROBOT_MODELS")
    pr.add_argument("--human-out", required=True, metavar="CSV", help="human angles, deg (+ source, frame)")
    pr.add_argument("--robot-out", required=True, metavar="CSV", help="robot postures, rad")
    pr.set_defaults(func=run_pair)
    register_teach(s)
    r = s.add_parser("report", help="print a law: variance per component (Table II form) and its errors")
    r.add_argument("law", metavar="LAW")
    r.add_argument("--json", action="store_true", help="print the report as JSON")
    r.set_defaults(func=run_report)


def read_posture_table(path: str | Path, cols: str | None, exclude: tuple[str, ...] = ()
                       ) -> tuple[np.ndarray, tuple[str, ...], pd.DataFrame]:
    """Numeric joint columns of a CSV/Parquet table: values (n, p), names, and the whole frame.

    Without ``cols``: every numeric column except ``exclude``, ``subject`` and the landmark table's metadata
    (``frame``, ``timestamp_ms``, ``hand``, ...).

    Raises
    ------
    InputError
        Missing or unreadable file, a pattern matching no column, non-numeric or non-finite values (naming them).
    """
    import numpy as np
    import pandas as pd
    from handsyn.datasets.landmark_table import METADATA_COLUMNS, read_parquet_table
    from handsyn.pls.law import MAX_ANGLE
    p = Path(path)
    if not p.is_file():
        raise InputError(f"{p}: table not found")
    if p.suffix.lower() in (".parquet", ".pq"):
        df = read_parquet_table(p)
    else:
        try:
            df = pd.read_csv(p)
        except (OSError, ValueError, pd.errors.ParserError) as exc:
            raise InputError(f"{p}: cannot read the table ({shorten(str(exc)) or type(exc).__name__})") from None
    if cols:
        names: list[str] = []
        for pat in (c.strip() for c in cols.split(",") if c.strip()):
            hit = [c for c in map(str, df.columns) if fnmatch.fnmatchcase(c, pat)]
            if not hit:
                raise InputError(f"{p}: no column matches {pat!r}; columns: {', '.join(map(str, df.columns))}")
            names += [h for h in hit if h not in names]
        bad = [c for c in names if not pd.api.types.is_numeric_dtype(df[c])]
        if bad:
            raise InputError(f"{p}: columns {', '.join(bad)} are not numeric")
    else:
        skip = set(exclude) | set(METADATA_COLUMNS) | {"subject"}
        names = [str(c) for c in df.columns if pd.api.types.is_numeric_dtype(df[c]) and str(c) not in skip]
    if not names:
        raise InputError(f"{p}: no numeric joint columns")
    X = df[names].to_numpy(dtype=float)
    bad = ~np.isfinite(X)
    if bad.any():
        r, c = np.argwhere(bad)[0]
        raise InputError(f"{p}: {int(bad.sum())} missing or non-finite values (first at {_row(p, r)}, column "
                         f"{excerpt(names[c])})")
    big = np.abs(X) > MAX_ANGLE
    if big.any():
        r, c = np.argwhere(big)[0]
        raise InputError(f"{p}: value {X[r, c]:g} at {_row(p, r)}, column {excerpt(names[c])} is beyond "
                         f"±{MAX_ANGLE:g}; joint angles (deg or rad) are far smaller: a wrong column or unit?")
    return X, tuple(names), df


def _row(path: Path, r: int) -> str:
    """Data row ``r`` (0-based) as the user finds it: 1-based, and its line in a CSV (the header is line 1)."""
    return f"row {r + 1}" if path.suffix.lower() in (".parquet", ".pq") else f"row {r + 1} (line {r + 2})"


#: Most distinct --split-col values (leave-one-out folds): subjects or sessions, not a continuous column.
MAX_SPLIT_GROUPS = 200


def _split_groups(args: argparse.Namespace, hdf: pd.DataFrame) -> tuple[np.ndarray, list]:
    """The --split-col values per row and the distinct ones, checked before any fit."""
    import numpy as np
    col = args.split_col
    if col not in hdf.columns:
        raise InputError(f"{args.human}: no column {excerpt(col)} for --split-col")
    missing = hdf[col].isna().to_numpy()
    if missing.any():
        r = int(np.flatnonzero(missing)[0])
        raise InputError(f"{args.human}: --split-col {excerpt(col)} has {int(missing.sum())} missing value(s) "
                         f"(first at {_row(Path(args.human), r)}); every row needs its group")
    split = hdf[col].to_numpy()
    values = list(dict.fromkeys(split.tolist()))
    if len(values) < 2:
        raise InputError(f"{args.human}: --split-col {excerpt(col)} has one value; held-out errors need two")
    if len(values) > MAX_SPLIT_GROUPS:
        raise InputError(f"{args.human}: --split-col {excerpt(col)} has {len(values)} distinct values; leave-one-"
                         f"out takes at most {MAX_SPLIT_GROUPS} groups (subjects or sessions, not a continuous "
                         f"column)")
    return split, values


def run_fit(args: argparse.Namespace) -> int:
    """Handler of ``handsyn pls fit``."""
    import numpy as np
    from handsyn.pls.law import PLSControlLaw, error_summary
    if not (np.isfinite(args.threshold) and args.threshold > 0):
        raise InputError(f"--threshold must be a positive number of degrees, got {args.threshold:g}")
    if args.components < 1:
        raise InputError(f"-k/--components must be at least 1, got {args.components}")
    exclude = (args.split_col,) if args.split_col else ()
    X, xn, hdf = read_posture_table(args.human, args.human_cols, exclude)
    Y, yn, _ = read_posture_table(args.robot, args.robot_cols)
    if X.shape[0] != Y.shape[0]:
        raise InputError(f"{args.human} has {X.shape[0]} rows and {args.robot} {Y.shape[0]}; row i of one must "
                         "pair with row i of the other")
    split, values = _split_groups(args, hdf) if args.split_col else (None, [])
    law = PLSControlLaw(args.components, args.groups, xn, yn, args.human_unit, args.robot_unit)
    law.fit(X, Y)
    to_deg = 180.0 / np.pi if args.robot_unit == "rad" else 1.0
    extra: dict = {"human_table": str(args.human), "robot_table": str(args.robot), "n_pairs": int(X.shape[0]),
                   "training_errors": error_summary(law.errors(X, Y) * to_deg, args.threshold)}
    if args.split_col:
        E = np.empty_like(Y)
        for v in values:
            te = split == v
            try:
                E[te] = PLSControlLaw(**law.get_params()).fit(X[~te], Y[~te]).errors(X[te], Y[te])
            except InputError as exc:
                raise InputError(f"held-out fit leaving out {args.split_col} = {excerpt(v)}: {exc}") from None
        extra["held_out_errors"] = error_summary(E * to_deg, args.threshold)
        extra["split"] = f"leave one {args.split_col} out ({len(values)} values)"
    law.save(args.output, extra=extra)
    print(_report_text(law, extra))
    print(f"wrote {args.output}")
    return 0


def _report_text(law: PLSControlLaw, extra: dict) -> str:
    import numpy as np
    lines = [f"PLS control law: {len(law.input_names_)} human inputs ({law.input_unit}) -> "
             f"{len(law.output_names_)} robot outputs ({law.output_unit})",
             "variance explained per component, % (Table II form: input / output / input+output)",
             f"{'group':<16} {'comp':>4} {'input':>7} {'output':>7} {'joint':>7}   cumulative in / out"]
    for v in law.variance_:
        cx, cy = np.cumsum(v.x) * 100, np.cumsum(v.y) * 100
        for a in range(v.x.size):
            lines.append(f"{v.name:<16} {'PC' + str(a + 1):>4} {100 * v.x[a]:7.1f} {100 * v.y[a]:7.1f} "
                         f"{100 * v.joint[a]:7.1f}   {cx[a]:5.1f} / {cy[a]:5.1f}")
    for key, label in (("training_errors", "training"), ("held_out_errors", extra.get("split", "held out"))):
        e = extra.get(key)
        if e:
            lines.append(f"prediction error ({label}): {100 * e['within']:.1f} % within ±{e['threshold']:g} deg, "
                         f"MAE {e['mae']:.2f} deg, RMSE {e['rmse']:.2f} deg, 95th pct {e['p95']:.2f} deg")
            h = e.get("histogram")
            if h:
                edges = h["edges"]
                lines.append("  distribution (deg): " + ", ".join(
                    f"[{a}, {b}) {100 * v:.1f} %" for a, b, v in zip(edges[:-1], edges[1:], h["share"])))
    return "\n".join(lines)


def run_pair(args: argparse.Namespace) -> int:
    """Handler of ``handsyn pls pair``."""
    import numpy as np
    import pandas as pd
    from handsyn.datasets import read_landmark_table
    from handsyn.datasets.landmark_table import check_world_columns, world_landmarks_array
    from handsyn.hand import HUMAN_ANGLES, HandState
    from handsyn.robots import JointMapping, SynergyMapping, load_robot, make_mapping
    # the vector and direction mappings need the robot's kinematics (MuJoCo); fit, report and the other mappings not
    require_for("handsyn pls pair", *([(f"--mapping {args.mapping}", "sim")] if args.mapping in ("vector", "direction")
                                      else []))
    df = read_landmark_table(args.landmarks, allow_nan=True)
    check_world_columns(df, Path(args.landmarks))
    world = world_landmarks_array(df, str(args.landmarks))
    spec = load_robot(args.robot)
    mapping = make_mapping(args.mapping, spec, mjcf=args.mjcf)
    hands = df["handedness"].tolist() if "handedness" in df.columns else [None] * len(df)
    human, robot, keep = [], [], []
    for i, (w, h) in enumerate(zip(world, hands)):
        try:
            st = HandState.from_landmarks(w, handedness=h if isinstance(h, str) else None)
            # the pairs are unsmoothed targets (the joint and synergy mappings average over frames in the loop)
            if isinstance(mapping, JointMapping):
                q = mapping.map_angles(st.angles_deg)
            elif isinstance(mapping, SynergyMapping):
                q = mapping.map_posture(st.paper_posture())
            else:
                q = mapping.map(st)
        except InputError:
            continue  # a missing or degenerate hand: no pair
        if np.all(np.isfinite(q)):
            human.append(st.angles_deg)
            robot.append(np.clip(q, spec.lower, spec.upper))
            keep.append(i)
    if not human:
        raise InputError(f"{args.landmarks}: no row gave a usable hand")
    meta = df.iloc[keep][[c for c in ("source", "frame") if c in df.columns]].reset_index(drop=True)
    H = pd.concat([meta, pd.DataFrame(np.array(human), columns=list(HUMAN_ANGLES))], axis=1)
    R = pd.DataFrame(np.array(robot), columns=list(spec.joints))
    atomic_write_text(args.human_out, H.to_csv(index=False))
    atomic_write_text(args.robot_out, R.to_csv(index=False))
    print(f"{len(keep)} pairs of {len(df)} rows ({args.mapping} mapping on {spec.name}); wrote {args.human_out}, "
          f"{args.robot_out}")
    return 0


def run_report(args: argparse.Namespace) -> int:
    """Handler of ``handsyn pls report``."""
    from handsyn.pls.law import PLSControlLaw
    law = PLSControlLaw.load(args.law)
    extra = getattr(law, "extra_", {})
    if args.json:
        print(json.dumps({"inputs": list(law.input_names_), "outputs": list(law.output_names_),
                          "input_unit": law.input_unit, "output_unit": law.output_unit,
                          "groups": [{"name": v.name, "inputs": list(v.inputs), "outputs": list(v.outputs),
                                      "x": v.x.tolist(), "y": v.y.tolist(), "joint": v.joint.tolist()}
                                     for v in law.variance_], **extra}, indent=2))
        return 0
    print(_report_text(law, extra))
    return 0
