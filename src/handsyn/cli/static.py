"""``handsyn train static`` and ``handsyn predict``: the learned static-gesture classifier on landmark tables."""
from __future__ import annotations

import argparse
import sys

from handsyn.atomic import atomic_path
from handsyn.datasets import read_any_landmark_table
from handsyn.errors import InputError
from handsyn.gestures.static_classifier import MODELS, StaticGestureClassifier

__all__ = ["register"]


def register(sub: argparse._SubParsersAction, groups: dict[str, argparse._SubParsersAction]) -> None:
    """Add ``train static`` and ``predict``."""
    p = groups["train"].add_parser(
        "static", help="train a static-gesture classifier on a landmark table",
        description="Train a static-gesture classifier on a landmark table (CSV/Parquet, or a headerless Kazuhito "
                    "keypoint.csv) and save it as a pickle-free model file.")
    p.add_argument("--data", required=True, help="landmark table with a label column")
    p.add_argument("--label-col", default="label", help="column holding the gesture names (default: label)")
    p.add_argument("--format", default="auto", choices=("auto", "table", "kazuhito"))
    p.add_argument("--model", default="mlp", choices=MODELS, help="classifier (default: mlp, chosen by measurement)")
    p.add_argument("--no-mirror", action="store_true", help="do not mirror left hands onto right hands")
    p.add_argument("-o", "--output", required=True, help="model file to write")
    p.set_defaults(func=_train)

    q = sub.add_parser("predict", help="predict static gestures for every row of a landmark table",
                       description="Predict the gesture of every row; OUT keeps the input's rows and order and adds "
                                   "'predicted' and 'score' (the class probability) columns.")
    q.add_argument("model", help="model file from 'handsyn train static'")
    q.add_argument("table", help="landmark table (CSV/Parquet or Kazuhito CSV)")
    q.add_argument("--format", default="auto", choices=("auto", "table", "kazuhito"))
    q.add_argument("-o", "--output", required=True, help="output CSV or Parquet")
    q.set_defaults(func=_predict)


def _train(args: argparse.Namespace) -> int:
    df = read_any_landmark_table(args.data, args.format)
    clf = StaticGestureClassifier(model=args.model, mirror_left=not args.no_mirror)
    clf.fit_table(df, label_col=args.label_col, name=str(args.data))
    train_acc = float((clf.predict_table(df)[0] == df[args.label_col].astype(str).to_numpy()).mean())
    clf.save(args.output)
    print(f"trained {args.model} on {len(df)} rows, {len(clf.classes_)} classes, {clf.dims_}-D landmarks; "
          f"training accuracy {train_acc:.3f}; wrote {args.output}")
    return 0


def _predict(args: argparse.Namespace) -> int:
    clf = StaticGestureClassifier.load(args.model)
    df = read_any_landmark_table(args.table, args.format)
    pred, score = clf.predict_table(df, name=str(args.table))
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
