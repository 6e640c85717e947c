"""Dynamic gesture commands: ``train dynamic``, ``train startstop``, ``predict-seq``, ``calibrate-seq`` and
``evaluate-seq``
(``command-loop``, which needs the live loop, is in :mod:`handsyn.cli.command_loop`)."""
from __future__ import annotations

import argparse
import logging
import math
from pathlib import Path
from typing import Any

from handsyn.atomic import atomic_path, atomic_write_text
from handsyn.cli.body import add_skeleton_formats, predict_body
from handsyn.errors import InputError, excerpt, shorten
from handsyn.extras import require_for
from handsyn.cli.options import DEFAULT_TARGET, DYNAMIC_METHODS as METHODS, MAX_STATES, REJECTIONS

__all__ = ["register"]

log = logging.getLogger(__name__)

MAX_SVM_C = 1e6       # the RBF SVM's C: larger values only slow the solver down


def _int_option(text: str | None, flag: str, lo: int, hi: int) -> int | None:
    """An integer option in ``lo..hi`` (None when not given); else an :class:`InputError` naming the option.

    Options are parsed here, not by argparse, so that every bad value ends in one ``handsyn: error:`` line."""
    if text is None:
        return None
    try:
        value = int(str(text).strip())
    except ValueError:
        raise InputError(f"{flag} must be an integer in {lo}..{hi}, got {excerpt(text)}") from None
    if not lo <= value <= hi:
        raise InputError(f"{flag} must be an integer in {lo}..{hi}, got {excerpt(text)}")
    return value


def _float_option(text: str | None, flag: str) -> float | None:
    """A finite float option (None when not given); else an :class:`InputError` naming the option."""
    if text is None:
        return None
    try:
        value = float(str(text).strip())
    except ValueError:
        raise InputError(f"{flag} must be a number, got {excerpt(text)}") from None
    if not math.isfinite(value):
        raise InputError(f"{flag} must be a finite number, got {excerpt(text)}")
    return value


def _margin_option(text: str | None, flag: str = "--margin") -> float | None:
    """The garbage margin option: a number in [0, 1] (:func:`~handsyn.gestures.dynamic.decision.check_margin`)."""
    from handsyn.gestures.dynamic.decision import check_margin
    if text is None:
        return None
    try:
        value = float(str(text).strip())
    except ValueError:
        raise InputError(f"{flag} must be a number in [0, 1], got {excerpt(text)}") from None
    return check_margin(value, flag)


def _threshold_option(text: str | None, flag: str = "--threshold") -> float | None:
    """The novelty threshold option: a number, or ``inf`` (never reject by novelty)."""
    from handsyn.gestures.dynamic.openset import check_threshold
    if text is None:
        return None
    try:
        value = float(str(text).strip())
    except ValueError:
        raise InputError(f"{flag} must be a number (the novelty score above which a sequence is garbage; inf "
                         f"never rejects), got {excerpt(text)}") from None
    return check_threshold(value, flag)


def _fraction_option(text: str | None, flag: str, lo: float, hi: float) -> float | None:
    """A fraction option in [lo, hi) (None when not given)."""
    value = _float_option(text, flag)
    if value is not None and not lo <= value < hi:
        raise InputError(f"{flag} must be in [{lo:g}, {hi:g}), got {excerpt(text)}")
    return value


def _shrec_label_set(args: argparse.Namespace) -> str | None:
    return f"shrec{args.classes}" if args.format == "shrec17" else None


def _whole_number(text: str) -> bool:
    """``text`` is a plain whole number (ASCII digits, at most 18: ``int`` takes it, no Unicode digit)."""
    return text.isascii() and text.isdigit() and len(text) <= 18


def _model_label_set(model: Any, name: str = "this model") -> str:
    """``shrec14`` or ``shrec28``: from the model's metadata, else from its class labels (``name``: the model
    file, for the messages)."""
    ls = getattr(model, "metadata", {}).get("label_set")
    nums = [int(c) for c in map(str, model.classes_) if _whole_number(c)]
    if len(nums) != len(model.classes_):
        raise InputError(f"{name}: was not trained on SHREC'17 gesture numbers; use the format it was trained on")
    if ls in ("shrec14", "shrec28"):
        top = 14 if ls == "shrec14" else 28
        bad = [n for n in nums if not 1 <= n <= top]
        if bad:
            raise InputError(f"{name}: says label set {ls}, but its class {bad[0]} is not a SHREC'17 class "
                             f"1-{top}")
        return ls
    return "shrec28" if max(nums) > 14 else "shrec14"  # a 28-class model with only labels <= 14 is not useful


def _train(args: argparse.Namespace) -> int:
    # options first: a bad value is reported before minutes of reading and training
    from handsyn.gestures.dynamic.dynamic_model import DynamicGestureModel
    from handsyn.gestures.dynamic.hmm_classifier import MAX_STATES
    from handsyn.gestures.dynamic.openset import DEFAULT_TARGET
    from handsyn.gestures.dynamic.sequences import load_sequences
    require_for("handsyn train dynamic", *([("--backend hmmlearn", "hmmlearn")] if args.backend == "hmmlearn" else []))
    states = _int_option(args.states, "--states", 1, MAX_STATES)
    margin = _margin_option(args.margin)
    target = _fraction_option(args.reject_target, "--reject-target", 0.5, 1.0)
    nested_splits = _int_option(args.nested_splits, "--nested-splits", 1, 3)
    if nested_splits is not None and not args.nested_target:
        raise InputError("--nested-splits sets the inner splits of --nested-target; add --nested-target")
    if states is not None and args.method is not None and not args.method.startswith("hmm"):
        raise InputError(f"--states sets the HMM states per gesture; method {args.method!r} has no HMM "
                         "(use --method hmm or hmm-global)")
    data = load_sequences(args.data, args.format, classes=args.classes, hand=args.hand)
    if data.labels is None:
        raise InputError(f"{args.data}: no labels to train on (a landmark table needs a 'label' column)")
    params: dict[str, Any] = {}
    if args.method is None:   # measured defaults: normalised paths for trajectories (docs/dynamic.md)
        args.method = "trajectory" if data.input_kind == "trajectory" else "net-ensemble"
        if states is not None:
            raise InputError(f"--states sets the HMM states per gesture; the default method here, "
                             f"{args.method!r}, has no HMM (add --method hmm or hmm-global)")
    if args.method.startswith("hmm"):
        params["backend"] = args.backend
        if states is not None:
            params["n_states"] = states
    reject = None
    if args.reject_data:   # every sequence of it is a non-gesture example, whatever its label
        reject = load_sequences(args.reject_data, args.format, classes=args.classes, hand=args.hand)
        if reject.input_kind != data.input_kind:
            raise InputError(f"--reject-data {args.reject_data}: holds {reject.input_kind} input, --data "
                             f"{args.data} holds {data.input_kind}")
    model = DynamicGestureModel(args.method, input_kind=data.input_kind, margin=margin,
                                classifier_params=params, rejection=args.rejection,
                                reject_target=DEFAULT_TARGET if target is None else target,
                                nested_target=args.nested_target, nested_splits=nested_splits or 1)
    rg = None
    if reject is not None and data.groups is not None:
        rg = reject.groups if reject.groups is not None else ["non-gesture"] * len(reject)
    model.fit(data.sequences, data.labels, ids=data.ids, groups=data.groups,
              reject_sequences=None if reject is None else reject.sequences, reject_groups=rg)
    meta = {"data": str(args.data), "format": args.format, "n_sequences": len(data), "hand": args.hand}
    if reject is not None:
        meta["reject_data"], meta["n_reject_sequences"] = str(args.reject_data), len(reject)
    if args.format == "shrec17":
        meta["label_set"] = _shrec_label_set(args)
    model.save(args.output, metadata=meta)
    print(f"trained {args.method} on {len(data)} sequences, {len(model.classes_)} classes -> {args.output}")
    r = model.rejection_
    if r:
        held = "held-out subjects" if r["calibration"] == "subjects" else \
            "held-out sequences (no subjects in the data)" if r["calibration"] == "sequences" else \
            "the training sequences (too few for held-out folds)"
        extra = f", {100 * r['reject_rejected']:.0f} % of non-gestures rejected" if r["reject_rejected"] is not None \
            else ""
        print(f"garbage threshold {r['threshold']:.4g} ({r['score']} score): {100 * r['known_passed']:.0f} % of "
              f"known gestures of {held} pass{extra}")
    return 0


def _predictions(args: argparse.Namespace):
    import numpy as np
    from handsyn.datasets.shrec17 import shrec_gesture_of_label28
    from handsyn.gestures.dynamic.dynamic_model import DynamicGestureModel
    from handsyn.gestures.dynamic.sequences import load_sequences
    args.margin = _margin_option(args.margin)
    args.threshold = _threshold_option(args.threshold)
    model = DynamicGestureModel.load(args.model)
    trained_on = getattr(model, "metadata", {}).get("format")
    if trained_on and trained_on != args.format:
        raise InputError(f"{args.model}: was trained on --format {shorten(str(trained_on), 40)} data, not {args.format}")
    label_set = _model_label_set(model, args.model) if args.format == "shrec17" else None
    if args.format == "shrec17" and args.classes == 28 and label_set == "shrec14":
        raise InputError(f"{args.model}: was trained on the 14 SHREC'17 classes; --classes 28 needs a model "
                         "trained with --classes 28")
    data = load_sequences(args.path, args.format, classes=28 if label_set == "shrec28" else 14, hand=args.hand)
    if data.input_kind != model.input_kind:
        raise InputError(f"{args.model}: expects {model.input_kind} input, {args.path} ({args.format}) holds "
                         f"{data.input_kind}")
    labels, scores = model.predict(data.sequences, ids=data.ids, margin=args.margin, threshold=args.threshold)
    if label_set == "shrec28" and args.classes == 14:  # 28-class label -> gesture number
        labels = np.array([str(shrec_gesture_of_label28(v)) if v.isdigit() else v for v in labels])
        if data.labels is not None:
            data.labels = np.array([str(shrec_gesture_of_label28(v)) for v in data.labels])
    return model, data, labels, scores


def _predict(args: argparse.Namespace) -> int:
    import numpy as np
    import pandas as pd
    from handsyn.body.skeletons import SKELETON_FORMATS
    if args.format in SKELETON_FORMATS:  # body-gesture models: cli/body.py
        return predict_body(args)

    _, data, labels, scores = _predictions(args)
    out = pd.DataFrame({"id": data.ids, "predicted": labels, "score": np.round(scores, 6)})
    with atomic_path(args.output) as tmp:
        out.to_csv(tmp, index=False)
    n_g = int((labels == "garbage").sum())
    print(f"{len(out)} sequences -> {args.output} ({n_g} rejected as garbage)")
    return 0


def _evaluate(args: argparse.Namespace) -> int:
    import numpy as np
    from handsyn.datasets.shrec17 import shrec_gesture_of_label28
    from handsyn.evaluation import confusion_table
    from handsyn.gestures.dynamic.decision import GARBAGE
    from handsyn.gestures.evaluation import plot_confusion
    model, data, labels, _ = _predictions(args)
    if data.labels is None:
        raise InputError(f"{args.path}: has no labels to evaluate against")
    known = {str(c) for c in model.classes_}
    if args.format == "shrec17" and _model_label_set(model, args.model) == "shrec28" and args.classes == 14:
        known = {str(shrec_gesture_of_label28(c)) for c in known}
    unknown = sorted(set(data.labels) - known)
    if unknown and not args.unknown_as_garbage:
        raise InputError(f"{args.path}: label(s) {', '.join(unknown[:10])} are not classes of {args.model} "
                         f"({', '.join(sorted(known))}); pass --unknown-as-garbage to score them as garbage")
    truth = np.array(["garbage" if t in unknown else t for t in data.labels])
    order = sorted(known, key=lambda s: (not _whole_number(s), int(s) if _whole_number(s) else 0, s))
    table = confusion_table(truth, labels, labels=order, garbage=GARBAGE, normalize=True)
    acc = float(np.mean(labels == truth))
    print(f"accuracy {100 * acc:.1f} % on {len(truth)} sequences; rejected {100 * np.mean(labels == 'garbage'):.1f} %")
    if args.output:
        atomic_write_text(args.output, table.round(1).to_csv())
        print(f"confusion table (row %) -> {args.output}")
    if args.png:
        plot_confusion(table, args.png, title=f"{Path(args.model).name} on {Path(args.path).name}")
        print(f"confusion matrix -> {args.png}")
    return 0


def _calibrate(args: argparse.Namespace) -> int:
    from handsyn.gestures.dynamic.dynamic_model import DynamicGestureModel
    from handsyn.gestures.dynamic.person_calibration import calibrate_to_person
    from handsyn.gestures.dynamic.sequences import load_sequences
    model = DynamicGestureModel.load(args.model)
    if not model.rejection_:
        raise InputError(f"{args.model}: has the margin rule alone (no novelty threshold to calibrate); train it "
                         f"with --rejection auto")
    trained_on = getattr(model, "metadata", {}).get("format")
    if trained_on and trained_on != args.format:
        raise InputError(f"{args.model}: was trained on --format {shorten(str(trained_on), 40)} data, "
                         f"not {args.format}")
    label_set = _model_label_set(model, args.model) if args.format == "shrec17" else None
    data = load_sequences(args.path, args.format, classes=28 if label_set == "shrec28" else 14, hand=args.hand)
    if data.input_kind != model.input_kind:
        raise InputError(f"{args.model}: expects {model.input_kind} input, {args.path} ({args.format}) holds "
                         f"{data.input_kind}")
    if data.labels is None:
        raise InputError(f"{args.path}: no labels (each calibration recording needs the taught gesture it shows; "
                         f"a landmark table needs a 'label' column)")
    try:
        out = calibrate_to_person(model, data.sequences, data.labels, ids=data.ids, person=args.person,
                                  adapt_means=not args.threshold_only)
    except InputError as exc:
        raise InputError(f"{args.path}: {exc}") from None
    out.metadata = {**getattr(model, "metadata", {}), "calibration_data": str(args.path)}
    out.save(args.output, metadata=out.metadata)
    p = out.rejection_["person"]
    means = ", the novelty's class means moved to them" if p.get("adapted") else ""
    print(f"garbage threshold {p['base_threshold']:.4g} -> {out.rejection_['threshold']:.4g} ({p['rule']}{means}, "
          f"from {p['n_sequences']} recordings of {args.path}) -> {args.output}")
    return 0


def _train_startstop(args: argparse.Namespace) -> int:
    import numpy as np
    from handsyn.datasets.autodetect import read_any_landmark_table
    from handsyn.datasets.landmark_table import landmarks_array
    from handsyn.gestures.dynamic.startstop import StartStopSVM
    C = _float_option(args.C, "-C")
    if C is not None and not 0 < C <= MAX_SVM_C:
        raise InputError(f"-C must be in (0, {MAX_SVM_C:g}] (the SVM's misclassification cost), got {excerpt(args.C)}")
    df = read_any_landmark_table(args.data, args.format)  # our tables, or Kazuhito's keypoint.csv as shipped
    if "label" not in df.columns:
        raise InputError(f"{args.data}: needs a 'label' column ({args.start_label!r} for the start pose)")
    if args.hand and "handedness" in df.columns:
        df = df[df["handedness"].astype(str) == args.hand]
        if df.empty:
            raise InputError(f"{args.data}: no row with handedness {args.hand!r}")
    y = np.where(df["label"].astype(str) == args.start_label, "start", "stop")
    if not (y == "start").any():
        raise InputError(f"{args.data}: no row labelled {args.start_label!r} (the start pose)")
    m = StartStopSVM(C=10.0 if C is None else C).fit(StartStopSVM.features(landmarks_array(df, name=str(args.data))), y)
    m.save(args.output, metadata={"data": str(args.data), "start_label": args.start_label})
    print(f"start/stop SVM: {len(m.support_vectors_)} support vectors from {len(df)} samples -> {args.output}")
    return 0


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--format", required=True, choices=("shrec17", "history", "table", "trajectory"),
                   help="shrec17 folder, point_history.csv, landmark table, or trajectory table (CSV/Parquet: "
                        "sequence, label, [subject], [t], x, y, [z]; docs/dynamic.md)")
    p.add_argument("--classes", type=int, default=14, choices=(14, 28), help="SHREC'17 label set (default 14)")
    p.add_argument("--hand", choices=("Left", "Right"), help="landmark tables: use only this hand")


def register(sub: argparse._SubParsersAction, groups: dict[str, argparse._SubParsersAction]) -> None:
    """Add the dynamic gesture commands to the ``handsyn`` parser."""
    t = groups["train"].add_parser("dynamic", help="train a dynamic (moving) gesture model",
                                   description="Train a dynamic gesture model from labelled sequences.")
    t.add_argument("--data", required=True, help="SHREC'17 folder, point_history.csv or landmark table")
    _common(t)
    t.add_argument("-o", "--output", required=True, help="model file to write (.zip)")
    t.add_argument("--method", choices=tuple(METHODS),
                   help="default: trajectory for --format trajectory/history (normalised paths: robust to size, "
                        "speed, sampling rate, idle ends), net-ensemble otherwise (the compact temporal network "
                        "averaged with temporal-ensemble, trained and run with NumPy: most accurate on SHREC'17 "
                        "landmarks, ~5x slower to train); temporal-ensemble, temporal (faster to train), net, "
                        "hmm (the thesis pipeline), hmm-global, temporal-logreg")
    t.add_argument("--backend", default="own", choices=("own", "hmmlearn"), help="HMM implementation")
    t.add_argument("--states", metavar="N", help=f"HMM states per gesture, 1..{MAX_STATES} (hmm methods only; "
                                                 "default: the method's)")
    t.add_argument("--margin", default="0.10", metavar="M",
                   help="garbage margin in [0, 1] between the two best certainties (default 0.10; 0: the margin "
                        "rule never rejects, the novelty threshold still does)")
    t.add_argument("--rejection", default="auto", choices=REJECTIONS,
                   help="open-set rejection of untaught motions (default auto: distance to the taught gestures in "
                        "the model's feature space plus the network's energy for net-ensemble, the distance for "
                        "the temporal methods, the margin rule alone for hmm, 1 - best certainty otherwise; "
                        "threshold calibrated on held-out training subjects)")
    t.add_argument("--reject-target", metavar="F",
                   help=f"fraction of known gestures of held-out subjects the garbage threshold lets pass, "
                        f"[0.5, 1) (default {DEFAULT_TARGET})")
    t.add_argument("--nested-target", action="store_true",
                   help="choose the calibration quantile on the training subjects (a model trained on 2/3 of them "
                        "scores the other third; the quantile at which --reject-target of their known gestures "
                        "pass): a stricter, truer stored point, one more training on 2/3 of the data")
    t.add_argument("--nested-splits", metavar="N",
                   help="inner splits of --nested-target, 1..3 (default 1; each one more training, the quantile "
                        "their mean)")
    t.add_argument("--reject-data", metavar="PATH",
                   help="non-gesture examples (idle motion, other gestures) in the same --format: trained as a "
                        "garbage class and used to place the threshold; their labels are ignored")
    t.set_defaults(func=_train)

    s = groups["train"].add_parser("startstop", help="train the left-hand start/stop SVM",
                                   description="Train the RBF SVM telling the start pose from any other.")
    s.add_argument("--data", required=True,
                   help="landmark table with a 'label' column, or a Kazuhito keypoint.csv (headerless; labels "
                        "from keypoint_classifier_label.csv beside it; a 2-D model: the command loop gives it the "
                        "left hand's x, y)")
    s.add_argument("--format", default="auto", choices=("auto", "table", "kazuhito"),
                   help="table format (default auto: a headerless 43-column CSV is Kazuhito's)")
    s.add_argument("--start-label", required=True, help="label of the start pose rows")
    s.add_argument("--hand", choices=("Left", "Right"), help="use only this hand's rows")
    s.add_argument("-C", metavar="C", help=f"SVM C, in (0, {MAX_SVM_C:g}] (default 10)")
    s.add_argument("-o", "--output", required=True)
    s.set_defaults(func=_train_startstop)

    p = sub.add_parser("predict-seq", help="recognise dynamic gestures in sequences",
                       description="One CSV row per sequence: id, predicted (or 'garbage'), score.")
    p.add_argument("model", help="dynamic gesture model file (train dynamic), or a body-gesture model (train body)")
    p.add_argument("path", help="the sequences: SHREC'17 folder, point_history.csv, landmark table, trajectory "
                                "table or skeleton file, as --format says")
    _common(p)
    add_skeleton_formats(p)  # body-gesture models (cli/body.py)
    p.add_argument("-o", "--output", required=True, help="CSV to write")
    p.add_argument("--margin", metavar="M", help="garbage margin in [0, 1] (default: the model's; 0: the margin rule never "
                                                 "rejects; --threshold inf turns off the novelty check)")
    p.add_argument("--threshold", metavar="T", help="novelty threshold (default: the model's calibrated one; inf "
                                                    "never rejects an untaught motion)")
    p.set_defaults(func=_predict)

    c = sub.add_parser("calibrate-seq", help="re-set a dynamic model's garbage threshold from a new user's recordings",
                       description="A new user records a few taught gestures (1-2 of each, labelled); the novelty "
                                   "threshold is re-set from their own scores, the novelty score's class means (of a "
                                   "distance score) are moved towards their recordings, and a new model file "
                                   "written.")
    c.add_argument("model", help="dynamic gesture model file (train dynamic) with an open-set rejection")
    c.add_argument("path", help="the user's labelled recordings of taught gestures: SHREC'17 folder, "
                                "point_history.csv, landmark table or trajectory table, as --format says")
    _common(c)
    c.add_argument("-o", "--output", required=True, help="calibrated model file to write (.zip)")
    c.add_argument("--person", metavar="NAME", help="who recorded them (stored in the model)")
    c.add_argument("--threshold-only", action="store_true",
                   help="re-set the threshold alone; keep the training class means of the novelty score")
    c.set_defaults(func=_calibrate)

    e = sub.add_parser("evaluate-seq", help="accuracy and confusion matrix of a dynamic model on labelled data")
    e.add_argument("model", help="dynamic gesture model file (train dynamic)")
    e.add_argument("path", help="labelled sequences: SHREC'17 folder, point_history.csv, landmark table or "
                                "trajectory table, as --format says")
    _common(e)
    e.add_argument("--margin", metavar="M", help="garbage margin in [0, 1] (default: the model's)")
    e.add_argument("--threshold", metavar="T", help="novelty threshold (default: the model's; inf never rejects)")
    e.add_argument("-o", "--output", help="confusion table CSV (row %%, with garbage row and column)")
    e.add_argument("--png", help="confusion matrix picture")
    e.add_argument("--unknown-as-garbage", action="store_true",
                   help="score sequences whose label the model does not know as garbage instead of failing")
    e.set_defaults(func=_evaluate)
