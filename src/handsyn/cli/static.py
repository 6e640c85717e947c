"""``handsyn train static`` and ``handsyn predict``: the learned static-gesture classifier on landmark tables."""
from __future__ import annotations

import argparse
import sys
from typing import TYPE_CHECKING

from handsyn.atomic import atomic_path
from handsyn.errors import InputError
from handsyn.cli.options import (STATIC_DEFAULT_FEATURES as DEFAULT_FEATURES, STATIC_DEFAULT_MODEL as DEFAULT_MODEL,
                                 STATIC_FEATURE_SETS as FEATURE_SETS, STATIC_MODELS as MODELS,
                                 STATIC_REJECT_LABEL as REJECT_LABEL, UNKNOWN_ASPECT_MODES)

if TYPE_CHECKING:
    import numpy as np
    import pandas as pd

__all__ = ["register", "common_aspect_option", "holdout_split"]

HOLDOUT_EVERY = 5
"""Split by recording: every 5th source (sorted by name) is held out, when the table has at least 5."""
TRAIN_FRACTION, GAP_FRACTION = 0.75, 0.05
"""Split by time: each label's first 75 % of rows train, the last 20 % (after a 5 % gap) are held out."""


def register(sub: argparse._SubParsersAction, groups: dict[str, argparse._SubParsersAction]) -> None:
    """Add ``train static`` and ``predict``."""
    p = groups["train"].add_parser(
        "static", help="train a static-gesture classifier on a landmark table",
        description="Train a static-gesture classifier on a landmark table (CSV/Parquet, or a headerless Kazuhito "
                    "keypoint.csv) and save it as a pickle-free model file.")
    p.add_argument("--data", required=True, help="landmark table with a label column")
    p.add_argument("--label-col", default="label", help="column holding the gesture names (default: label)")
    p.add_argument("--format", default="auto", choices=("auto", "table", "kazuhito"))
    p.add_argument("--model", default=DEFAULT_MODEL, choices=MODELS,
                   help=f"classifier (default: {DEFAULT_MODEL}, LDA with a shrunk covariance, chosen by measurement "
                        "on splits by time; auto fits lda-shrinkage and mlp on each label's earlier rows and keeps "
                        "the one more accurate on the later rows)")
    p.add_argument("--features", default=DEFAULT_FEATURES, choices=FEATURE_SETS,
                   help=f"feature set (default: {DEFAULT_FEATURES}: normalised landmarks plus joint angles)")
    p.add_argument("--no-mirror", action="store_true", help="do not mirror left hands onto right hands")
    p.add_argument("--reject-data", metavar="PATH",
                   help="optional landmark table of hands that are no gesture (idle, transitions, other shapes): "
                        f"trained as the class '{REJECT_LABEL}'. Without it the model still refuses hands unlike "
                        "every taught class (a novelty threshold calibrated on held-out sources / later rows)")
    p.add_argument("--holdout", action=argparse.BooleanOptionalAction, default=True,
                   help="also train on part of the table and report the accuracy on the rest (default: yes; "
                        f"split by recording when the table has a 'source' column with >= {HOLDOUT_EVERY} "
                        "sources, else by time within each label; never random frames). The saved model is "
                        "trained on every row")
    p.add_argument("-o", "--output", required=True, help="model file to write")
    p.set_defaults(func=_train)

    q = sub.add_parser("predict", help="predict static gestures for every row of a landmark table",
                       description="Predict the gesture of every row; OUT keeps the input's rows and order and adds "
                                   "'predicted' and 'score' (the class probability) columns.")
    q.add_argument("model", help="model file from 'handsyn train static', or 'common' (the shipped everyday-gesture "
                                 "model)")
    q.add_argument("table", help="landmark table (CSV/Parquet or Kazuhito CSV)")
    q.add_argument("--format", default="auto", choices=("auto", "table", "kazuhito"))
    q.add_argument("--reject-threshold", type=float, metavar="NOVELTY",
                   help="novelty above which a row is predicted none (default: the model's stored open-set "
                        "operating point; inf never refuses)")
    q.add_argument("--reject-confidence", type=float, metavar="P",
                   help="a row whose largest class probability is below P (0-1) is predicted none (default: the "
                        "model's stored confidence threshold; a 'train static' model stores none); 0: no check")
    q.add_argument("--aspect", metavar="MODE|W:H",
                   help="common model, table without image_width/image_height: how the unknown image aspect is "
                        f"handled ({', '.join(UNKNOWN_ASPECT_MODES)}; default combined), or the camera's "
                        "width:height when you know it (e.g. 16:9)")
    q.add_argument("-o", "--output", required=True, help="output CSV or Parquet")
    q.set_defaults(func=_predict)


def _train(args: argparse.Namespace) -> int:
    import pandas as pd
    from handsyn.datasets import read_any_landmark_table
    from handsyn.gestures.static_classifier import StaticGestureClassifier
    from handsyn.gestures.static_openset import REJECT_LABEL
    df = read_any_landmark_table(args.data, args.format)
    if args.label_col not in df.columns:
        raise InputError(f"{args.data}: no label column {args.label_col!r}")
    if args.reject_data:
        rej = read_any_landmark_table(args.reject_data, args.format).assign(**{args.label_col: REJECT_LABEL})
        if "source" in df.columns and "source" not in rej.columns:
            rej["source"] = f"reject:{args.reject_data}"
        df = pd.concat([df, rej[[c for c in df.columns if c in rej.columns]]], ignore_index=True)
    clf = StaticGestureClassifier(model=args.model, feature_set=args.features, mirror_left=not args.no_mirror)
    clf.fit_table(df, label_col=args.label_col, name=str(args.data))
    labels = df[args.label_col].astype(str).to_numpy()
    train_acc = float((clf.predict_table(df, reject_threshold=float("inf"))[0] == labels).mean())
    held = _holdout_report(df, args) if args.holdout else "held-out accuracy not computed (--no-holdout)"
    clf.save(args.output)
    what = f"auto (chose {clf.model_})" if args.model == "auto" else args.model
    cal = clf.novelty_.calibration if clf.novelty_ is not None else {}
    refuse = (f"refuses hands with novelty > {clf.reject_threshold_:.3f} (keeps {100 * cal['accept']:.0f} % of "
              f"held-out hands, {cal['folds']})" if "accept" in cal else
              f"no open-set threshold ({cal.get('reason', 'not calibrated')})")
    print(f"trained {what} on {len(df)} rows, {len(clf.classes_)} classes, {clf.dims_}-D landmarks; "
          f"training accuracy {train_acc:.3f}; {held}; {refuse}; wrote {args.output}")
    return 0


def holdout_split(df: pd.DataFrame, label_col: str = "label") -> tuple[np.ndarray, np.ndarray, str]:
    """Training and held-out row positions of a landmark table, and how they were split.

    By recording when a ``source`` column names at least :data:`HOLDOUT_EVERY` sources (every 5th, sorted, is held
    out: no frame of a held-out recording is seen in training); otherwise by time within each label (each label's
    rows ordered by ``source`` then ``timestamp_ms`` or ``frame`` when present, else by row: the first 75 % train,
    the last 20 % are held out after a 5 % gap), as neighbouring frames are near copies of each other.
    """
    import numpy as np
    from handsyn.evaluation import recording_splits, time_block_splits
    from handsyn.gestures.static_classifier import table_time_order
    sources = df["source"].astype(str).to_numpy() if "source" in df.columns else None
    if sources is not None and len(np.unique(sources)) >= HOLDOUT_EVERY:
        [(tr, te)] = recording_splits(sources, HOLDOUT_EVERY)
        n_src = len(np.unique(sources))
        return tr, te, f"split by recording: {n_src // HOLDOUT_EVERY} of {n_src} sources held out"
    keys = [c for c in ("source", "timestamp_ms", "frame") if c in df.columns]
    rank = table_time_order(df)
    [(tr, te)] = time_block_splits(df[label_col].to_numpy(), rank, TRAIN_FRACTION, GAP_FRACTION)
    by = " then ".join(keys) if keys else "row order"
    return tr, te, (f"split by time within each label, ordered by {by}: first {100 * TRAIN_FRACTION:.0f} % of "
                    f"each label's rows train, last {100 * (1 - TRAIN_FRACTION - GAP_FRACTION):.0f} % held out "
                    f"after a {100 * GAP_FRACTION:.0f} % gap")


def _holdout_report(df: pd.DataFrame, args: argparse.Namespace) -> str:
    import numpy as np
    from handsyn.gestures.static_classifier import StaticGestureClassifier
    tr, te, how = holdout_split(df, args.label_col)
    labels = df[args.label_col].astype(str).to_numpy()
    seen = np.isin(labels[te], labels[tr])
    if len(np.unique(labels[tr])) < 2 or not seen.any():
        return f"held-out accuracy not computed: too few rows to hold some out ({how})"
    unseen = sorted(set(labels[te[~seen]]))
    te = te[seen]  # a label with no training row cannot be predicted: left out of the score, named below
    clf = StaticGestureClassifier(model=args.model, feature_set=args.features, mirror_left=not args.no_mirror)
    try:
        clf.fit_table(df.iloc[tr], label_col=args.label_col, name=str(args.data))
    except InputError as exc:
        return f"held-out accuracy not computed: the training part alone is too small ({exc}; {how})"
    acc = float((clf.predict_table(df.iloc[te], name=str(args.data), reject_threshold=float("inf"))[0]
                 == labels[te]).mean())  # closed-set: the named classes
    note = f"; labels only in held-out recordings, not scored: {', '.join(unseen)}" if unseen else ""
    chose = f"; auto chose {clf.model_} on the training part" if args.model == "auto" else ""
    return f"held-out accuracy {acc:.3f} on {len(te)} rows ({how}{note}{chose})"


def common_aspect_option(clf: object, aspect: str | None) -> str | float:
    """The ``--aspect`` value for the common model (``combined`` when not given); an error for other models."""
    from handsyn.gestures.common_gesture_model import CommonGestureClassifier, parse_aspect
    if aspect is None:
        return "combined"
    if not isinstance(clf, CommonGestureClassifier):
        raise InputError(f"--aspect {aspect}: only the common model handles an unknown image aspect; this model "
                         "reads landmarks as they are")
    return parse_aspect(aspect)


def _predict(args: argparse.Namespace) -> int:
    from handsyn.datasets import read_any_landmark_table
    from handsyn.gestures.common_gesture_model import CommonGestureClassifier, load_static_model
    from handsyn.gestures.static_openset import check_reject_confidence
    conf = check_reject_confidence(args.reject_confidence, "--reject-confidence")
    clf = load_static_model(args.model)
    aspect = common_aspect_option(clf, args.aspect)
    df = read_any_landmark_table(args.table, args.format)
    if isinstance(clf, CommonGestureClassifier):
        pred, score = clf.predict_table(df, name=str(args.table), unknown_aspect=aspect,
                                        reject_threshold=args.reject_threshold, reject_confidence=conf)
    else:
        pred, score = clf.predict_table(df, name=str(args.table), reject_threshold=args.reject_threshold,
                                        reject_confidence=conf)
    out = df.copy()
    out["predicted"] = pred
    out["score"] = score
    suffix = args.output.lower().rsplit(".", 1)[-1]
    if suffix not in ("csv", "parquet", "pq"):
        raise InputError(f"{args.output}: output must end in .csv or .parquet")
    with atomic_path(args.output) as tmp:
        if suffix == "csv":
            out.to_csv(tmp, index=False)
        else:
            out.to_parquet(tmp, index=False)
    counts = out["predicted"].value_counts()
    print(f"predicted {len(out)} rows -> {args.output}; " +
          ", ".join(f"{k}: {v}" for k, v in counts.head(10).items()), file=sys.stdout)
    return 0
