"""Body gesture commands: ``train body``, ``evaluate-body`` and the body branch of ``predict-seq``."""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from handsyn.atomic import atomic_path
from handsyn.errors import InputError, shorten
from handsyn.cli.options import (AUTO_CANDIDATES, BODY_METHODS, BODY_METHOD_CHOICES, HAND_METHODS, IDLE_LABEL,
                                 MSR3D_ACTION_SETS, PROTOCOLS, SKELETON_FORMATS)

if TYPE_CHECKING:
    import numpy as np

    from handsyn.body.skeletons import SkeletonSet

__all__ = ["register", "predict_body", "read_body_data", "add_skeleton_formats", "reject_threshold_arg",
           "hands_of"]

ACTION_CHOICES = ("all", "upper", *MSR3D_ACTION_SETS)


def read_body_data(path: str, fmt: str, actions: str = "all") -> SkeletonSet:
    """Skeletons of ``path``; for msr3d, ``actions`` picks all 20, the 12 arm actions or AS1/AS2/AS3."""
    from handsyn.body.skeletons import MSR3D_ACTION_SETS, MSR3D_UPPER_BODY_ACTIONS, load_skeletons, read_msr3d
    if actions != "all" and fmt != "msr3d":
        raise InputError(f"--actions {actions} applies to --format msr3d only")
    if fmt == "msr3d":
        sel = None if actions == "all" else (MSR3D_UPPER_BODY_ACTIONS if actions == "upper"
                                             else MSR3D_ACTION_SETS[actions])
        return read_msr3d(path, actions=sel)
    return load_skeletons(path, fmt)


def hands_of(data: SkeletonSet, path: str, model: str = "") -> list[np.ndarray]:
    """The hand landmarks of ``data`` for a model that reads hands; one :class:`InputError` when there are none
    (a file without ``handsNNN`` arrays, or one where no hand is seen in any frame)."""
    from handsyn.body.sequences import hands_required_message
    import numpy as np
    if data.hands is None:
        raise InputError(f"{model + ': ' if model else ''}{hands_required_message(path)}")
    n = sum(len(h) for h in data.hands)
    if not any(np.isfinite(h).all(axis=(2, 3)).any() for h in data.hands):
        raise InputError(f"{model + ': ' if model else ''}{hands_required_message(path)} (no hand is seen in "
                         f"any of its {n} frames)")
    return list(data.hands)


def _hand_counts(hands: list[np.ndarray]) -> str:
    """Frames in which each hand was seen, for the user: absent hands are features (a presence flag), not errors."""
    import numpy as np
    n = sum(len(h) for h in hands)
    seen = [sum(int(np.isfinite(h[:, s]).all(axis=(1, 2)).sum()) for h in hands) for s in range(2)]
    return f"left hand seen in {seen[0]} of {n} frames, right hand in {seen[1]}"


def reject_threshold_arg(text: str) -> float:
    """``--reject-threshold``: a novelty >= 0, or ``off`` (never reject: inf)."""
    import numpy as np
    if text.strip().lower() in ("off", "none", "inf"):
        return float("inf")
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number >= 0 or 'off', got {text!r}") from None
    if not (np.isfinite(v) and v >= 0):
        raise argparse.ArgumentTypeError(f"expected a number >= 0 or 'off', got {text!r}")
    return v


def _train(args: argparse.Namespace) -> int:
    import numpy as np
    from handsyn.body.model_file import save_body_model
    from handsyn.body.rejection import REJECT_LABEL
    from handsyn.body.sequences import BodySequenceRecognizer
    from handsyn.body.skeletons import IDLE_LABEL, SkeletonSet, load_idle_skeletons, load_skeletons
    idle = load_idle_skeletons(args.data, args.format) if args.idle else None   # fails early for msr3d / npz
    reject = None
    if args.reject_data:
        reject = load_skeletons(args.reject_data, args.reject_format or args.format)
    data = read_body_data(args.data, args.format, args.actions)
    if data.labels is None:
        raise InputError(f"{args.data}: no labels to train on (a skeleton-npz file needs a 'label' array)")
    if idle is not None:
        if IDLE_LABEL in set(data.labels):
            raise InputError(f"{args.data}: already has sequences labelled {IDLE_LABEL!r}; drop --idle")
        data = SkeletonSet(list(data.sequences) + list(idle.sequences), data.joints,
                           np.concatenate([data.labels, idle.labels]),
                           None if data.subjects is None else np.concatenate([data.subjects, idle.subjects]),
                           np.concatenate([data.ids, idle.ids]), data.source)
    given = args.reject_threshold
    method, hands, reject_hands = args.method, None, None
    if args.with_hands:
        if method not in ("auto", *HAND_METHODS):
            raise InputError(f"--with-hands trains {', '.join(HAND_METHODS)} (the fused hand + body model); drop "
                             f"--method {method}")
        if idle is not None:
            raise InputError("--with-hands: --idle pieces have no hand landmarks; record non-gestures with "
                             "`handsyn pose --with-hands` and give them as --reject-data")
        method = HAND_METHODS[0]
        hands = hands_of(data, args.data)
        reject_hands = None if reject is None else hands_of(reject, args.reject_data)
        print(f"hands: {_hand_counts(hands)} (an unseen hand is read as absent, its presence flag 0)")
    elif args.method in HAND_METHODS:
        raise InputError(f"--method {args.method} reads hands: add --with-hands")
    model = BodySequenceRecognizer(method, reject=given is None).fit(
        data.sequences, data.labels, data.joints, ids=data.ids, subjects=data.subjects,
        reject_sequences=() if reject is None else reject.sequences,
        reject_joint_names=None if reject is None else reject.joints,
        reject_subjects=None if reject is None else reject.subjects, hands=hands, reject_hands=reject_hands)
    if given is not None:
        model.reject_threshold_ = float("nan") if np.isinf(given) else float(given)
        model.reject_how_ = "no rejection (--reject-threshold off)" if np.isinf(given) else \
            f"--reject-threshold {given:g}, given when training"
    save_body_model(model, args.output, metadata={"data": str(args.data), "format": args.format,
                                                  "actions": args.actions, "n_sequences": len(data),
                                                  "idle_pieces": 0 if idle is None else len(idle),
                                                  "with_hands": bool(args.with_hands)})
    if model.needs_hands_:
        print(f"hand weight {model.hand_weight_:g} ({model.hand_weight_selection_})")
    elif args.method == "auto":
        print(f"auto chose {model.chosen_method_}: {model.selection_}")
    thr = model.reject_threshold_
    print(f"rejection: {'none' if np.isnan(thr) else f'novelty above {thr:.4g} is unknown'} ({model.reject_how_})")
    n_rej = 0 if reject is None else len(reject)
    print(f"trained {model.chosen_method_} on {len(data)} sequences, {len(model.classes_)} classes"
          + (f" (with {n_rej} --reject-data non-gestures as the class '{REJECT_LABEL}')" if n_rej else "")
          + f" -> {args.output}")
    return 0


def predict_body(args: argparse.Namespace) -> int:
    """``predict-seq MODEL PATH --format msr3d|utkinect|skeleton-npz -o OUT.csv`` for body models."""
    import numpy as np
    import pandas as pd
    from handsyn.body.model_file import load_body_model
    from handsyn.body.rejection import REJECT_LABEL
    from handsyn.body.skeletons import load_skeletons
    model, meta = load_body_model(args.model)
    data = load_skeletons(args.path, args.format)
    hands = hands_of(data, args.path, args.model) if model.needs_hands_ else None
    proba = model.predict_proba(data.sequences, data.joints, ids=data.ids, hands=hands)
    best = proba.argmax(1)
    novelty = model.novelty(data.sequences, data.joints, ids=data.ids, hands=hands)
    if getattr(args, "margin", None) is not None:
        raise InputError(f"{args.model}: a body model has no margin rule; --threshold X|off overrides its "
                         f"rejection threshold")
    given = getattr(args, "threshold", None)   # predict-seq's --threshold, read here as --reject-threshold is
    try:
        thr = model.reject_threshold_ if given is None else reject_threshold_arg(str(given))
    except argparse.ArgumentTypeError as exc:
        raise InputError(f"--threshold: {exc}") from None
    out = pd.DataFrame({"id": data.ids, "predicted": model.classes_[best],
                        "score": np.round(proba[np.arange(len(best)), best], 6),
                        "novelty": novelty,   # not rounded: a temporal-lda ratio can be 1e-200
                        # the open-set answer: the model's stored threshold refuses what it was never taught
                        "decision": np.where(~np.isnan(thr) & (novelty > thr), REJECT_LABEL,
                                             model.classes_[best])})
    unknown = [] if data.labels is None else sorted(set(data.labels) - set(model.classes_))
    with atomic_path(args.output) as tmp:
        out.to_csv(tmp, index=False)
    if unknown:
        print(f"handsyn: note: label(s) {_labels_text(unknown)} of {args.path} are not classes of "
              f"{args.model}; those sequences can only be misrecognised", file=sys.stderr)
    print(f"{len(out)} sequences -> {args.output}")
    return 0


def _labels_text(labels: list[str], most: int = 6) -> str:
    """Labels for a message: each cut to 40 characters, at most ``most`` of them."""
    more = f" and {len(labels) - most} more" if len(labels) > most else ""
    return ", ".join(shorten(str(v), 40) for v in labels[:most]) + more


def add_skeleton_formats(parser: argparse.ArgumentParser) -> None:
    """Let ``parser``'s ``--format`` (``predict-seq``'s) also accept the skeleton formats of body models."""
    for action in parser._actions:
        if "--format" in action.option_strings:
            action.choices = (*(action.choices or ()), *SKELETON_FORMATS)
            action.help = f"{action.help or ''}; body models: {', '.join(SKELETON_FORMATS)}"
            return
    raise RuntimeError("internal: the parser has no --format option")


def _parse_counts(text: str) -> list[int]:
    try:
        counts = [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise InputError(f"--samples-per-class {text!r}: expected integers separated by commas, e.g. 4,6,8") from None
    if not counts or min(counts) < 2:
        raise InputError(f"--samples-per-class {text!r}: every count must be at least 2")
    return counts


def _evaluate(args: argparse.Namespace) -> int:
    import numpy as np
    import pandas as pd
    from handsyn.body.evaluation import paper_tables, plot_table2, sequence_accuracy
    from handsyn.body.model_file import load_body_model
    from handsyn.body.sequences import BODY_METHOD_CHOICES
    if args.actions is None:
        args.actions = "upper" if args.format == "msr3d" else "all"
    data = read_body_data(args.data, args.format, args.actions)
    if args.model:
        model, _ = load_body_model(args.model)
        if data.labels is None:
            raise InputError(f"{args.data}: has no labels to evaluate against")
        unknown = sorted(set(data.labels) - set(model.classes_))
        if unknown:
            raise InputError(f"{args.data}: label(s) {_labels_text(unknown)} are not classes of {args.model} "
                             f"({_labels_text(list(model.classes_))})")
        hands = hands_of(data, args.data, args.model) if model.needs_hands_ else None
        pred = model.predict(data.sequences, data.joints, ids=data.ids, hands=hands)
        print(f"accuracy {100 * np.mean(pred == data.labels):.1f} % on {len(data)} sequences")
        return 0
    out = Path(args.output)
    out.mkdir(parents=True, exist_ok=True)
    if args.protocol != "table2":
        methods = [m.strip() for m in args.methods.split(",") if m.strip()]
        bad = sorted(set(methods) - set(BODY_METHOD_CHOICES))
        if bad:
            raise InputError(f"--methods: unknown method(s) {', '.join(bad)}; use {', '.join(BODY_METHOD_CHOICES)}")
        rows = []
        for m in methods:
            r = sequence_accuracy(data, m, args.protocol)
            rows.append({"data": Path(args.data).name, "actions": args.actions, "protocol": args.protocol,
                         "method": m, **r})
            print(f"{m}: {r['accuracy']:.1f} % of {r['n_test']} sequences of unseen subjects "
                  f"({r['n_folds']} fold(s), fit {r['fit_s']:.2f} s, {r['predict_ms_per_sequence']:.2f} ms/sequence)")
        name = f"sequences_{Path(args.data).name.lower()}_{args.actions}_{args.protocol}.csv"
        with atomic_path(out / name) as tmp:
            pd.DataFrame(rows).round(4).to_csv(tmp, index=False)
        print(f"-> {out / name}")
        return 0
    acc, timing = paper_tables(data, _parse_counts(args.samples_per_class), args.splits, seed=args.seed)
    with atomic_path(out / "table2.csv") as tmp:
        acc.round(3).to_csv(tmp, index=False)
    with atomic_path(out / "table3.csv") as tmp:
        timing.round(5).to_csv(tmp, index=False)
    plot_table2(acc, str(out / "table2.png"),
                title=f"Table 2 analogue: {Path(args.data).name} ({args.actions}), {args.splits} subject-disjoint splits")
    wide = acc.pivot(index="classifier", columns="samples_per_class", values="mean").reindex(acc["classifier"].unique())
    print(wide.round(1).to_string())
    print(f"-> {out / 'table2.csv'}, {out / 'table3.csv'}, {out / 'table2.png'}")
    return 0


def _pose(args: argparse.Namespace) -> int:
    import numpy as np
    from handsyn.body.pose import POSE_JOINTS, pose_sequence
    from handsyn.body.skeletons import SkeletonSet, write_skeleton_npz
    labels = [v.strip() for v in args.labels.split(",")] if args.labels else None
    if labels is not None and len(labels) != len(args.inputs):
        raise InputError(f"--labels gives {len(labels)} label(s) for {len(args.inputs)} input(s)")
    seqs, hands = [], []
    for src in args.inputs:
        one = pose_sequence(int(src) if src.isdigit() else src, model_path=args.model, fps=args.fps,
                            with_hands=args.with_hands, hand_model=args.hand_model, max_frames=args.max_frames)
        seq = one.sequences[0]
        lost = int(np.isnan(seq).any(axis=(1, 2)).sum())
        extra = f"; {_hand_counts(one.hands)}" if one.hands is not None else ""
        print(f"{src}: {len(seq)} frames, {lost} without a person{extra}")
        seqs.append(seq)
        if one.hands is not None:
            hands.append(one.hands[0])
    data = SkeletonSet(seqs, POSE_JOINTS, None if labels is None else np.array(labels),
                       None if args.subject is None else np.full(len(seqs), args.subject), source="camera",
                       hands=hands if args.with_hands else None)
    write_skeleton_npz(args.output, data)
    print(f"{len(seqs)} sequence(s) -> {args.output}")
    return 0


def _live(args: argparse.Namespace) -> int:
    from handsyn.body.pose import PoseHandsTracker
    import numpy as np
    from handsyn.body.live import BodyStreamRecognizer
    from handsyn.body.model_file import load_body_model
    from handsyn.body.pose import POSE_JOINTS, PoseTracker
    from handsyn.capture.frames import iter_frames, source_name
    model, _ = load_body_model(args.model)
    source = int(args.source) if args.source.isdigit() else args.source
    live = BodyStreamRecognizer(model, POSE_JOINTS, window=args.window, hop=args.hop, source=source_name(source),
                                with_hands=model.needs_hands_)
    no_person = 0
    tracker: PoseTracker | PoseHandsTracker = (PoseHandsTracker(args.pose_model) if model.needs_hands_
                                               else PoseTracker(args.pose_model))
    with tracker:
        for i, frame in enumerate(iter_frames(source, fps=args.fps)):
            if args.max_frames and i >= args.max_frames:
                break
            t_ms = frame.timestamp_ms if np.isfinite(frame.timestamp_ms) else i * 1000.0 / args.fps
            if isinstance(tracker, PoseHandsTracker):
                joints, hands = tracker.detect(frame.rgb, int(t_ms))
            else:
                joints, hands = tracker.detect(frame.rgb, int(t_ms)), None
            if joints is None:
                no_person += 1
                joints = np.full((len(POSE_JOINTS), 3), np.nan)  # counted as a bad frame by the recogniser
            g = live.push(joints, t_ms / 1000.0, hands=hands)
            if g is not None and g.score >= args.min_score:
                print(json.dumps(g.to_dict()), flush=True)
    c = live.counters
    print(json.dumps({"frames": c.frames, "bad_frames": c.bad_frames, "no_person": no_person,
                      "decisions": c.decisions}), file=sys.stderr)
    return 0


def register(sub: argparse._SubParsersAction, groups: dict[str, argparse._SubParsersAction]) -> None:
    """Add the body gesture commands to the ``handsyn`` parser."""
    t = groups["train"].add_parser("body", help="train a body-gesture (skeleton sequence) model",
                                   description="Train a body-gesture recogniser from labelled skeleton sequences.")
    t.add_argument("--data", required=True, help="MSRAction3D / UTKinect folder or skeleton-npz file")
    t.add_argument("--format", required=True, choices=SKELETON_FORMATS)
    t.add_argument("--method", default="auto", choices=BODY_METHOD_CHOICES,
                   help=f"auto (default: the better of {', '.join(AUTO_CANDIDATES)} by leave-one-subject-out "
                        "cross-validation over the training subjects, grouped 5-fold above 10 subjects; "
                        "moving-pose-prototypes when there is one subject), moving-pose-prototypes (compact: "
                        "k-means prototypes of the moving-pose frame descriptors per class, best on MSRAction3D), "
                        "moving-pose (votes of the nearest stored training frames), temporal-lda, temporal-logreg, "
                        "keyframe-energy (the paper's energy-based LMNN classifier on one key frame), keyframe-knn")
    t.add_argument("--actions", default="all", choices=ACTION_CHOICES,
                   help="msr3d: all 20 actions, the 12 arm actions (upper) or a standard subset AS1/AS2/AS3")
    t.add_argument("--idle", action="store_true",
                   help=f"also train an '{IDLE_LABEL}' class on the unannotated frames between the annotated "
                        "segments (runs of >= 20 frames cut into pieces of <= 60; utkinect only): live, the model "
                        "can then say 'no gesture' (social run reacts to nothing on it)")
    t.add_argument("--reject-data", help="non-gesture sequences (same --format unless --reject-format) the open-set "
                                         "rejection threshold should refuse, beside the untaught classes it "
                                         "holds out of the training subjects")
    t.add_argument("--reject-format", choices=SKELETON_FORMATS, help="format of --reject-data (default: --format)")
    t.add_argument("--with-hands", action="store_true",
                   help=f"fuse the hands (paper 004): train {HAND_METHODS[0]} on the body joints and both hands' "
                        "presence and finger angles of skeleton-npz recordings made by `handsyn pose --with-hands` "
                        "(static upper-body + hand gestures); the model then needs hand landmarks to predict")
    t.add_argument("--reject-threshold", type=reject_threshold_arg, metavar="X|off",
                   help="store this novelty threshold (0-1; on the model's own best-over-second-best ratio) "
                        "instead of calibrating one (off: never reject); default: calibrated on held-out training "
                        "subjects and left-out classes (needs >= 2 subjects and >= 3 classes), for "
                        "moving-pose-prototypes and temporal-lda on the two-model novelty (the other of the two "
                        "trained beside it)")
    t.add_argument("-o", "--output", required=True, help="model file to write")
    t.set_defaults(func=_train)

    e = sub.add_parser("evaluate-body", help="the paper's Table 2/3 analogues, or a body model's accuracy",
                       description="Without --model: accuracy vs training samples per class (Table 2) and time per "
                                   "test sample (Table 3), subject-disjoint random splits, CSV + PNG into -o DIR. "
                                   "With --model: that model's accuracy on the labelled data.")
    e.add_argument("--data", required=True)
    e.add_argument("--format", required=True, choices=SKELETON_FORMATS)
    e.add_argument("--actions", choices=ACTION_CHOICES, help="msr3d action selection (default: upper)")
    e.add_argument("--samples-per-class", default="4,6,8,10,12,14")
    e.add_argument("--splits", type=int, default=5, help="random subject-disjoint splits per training size (5)")
    e.add_argument("--seed", type=int, default=0)
    e.add_argument("--protocol", default="table2", choices=("table2", *PROTOCOLS),
                   help="table2 (the paper's tables, default), or a whole-sequence comparison of --methods on "
                        "unseen subjects: odd-even (odd subjects train, even test), loso (leave one subject out) "
                        "or odd-loso (leave one odd subject out, odd subjects only: model selection)")
    e.add_argument("--methods", default=",".join(BODY_METHODS), help="methods compared by --protocol odd-even|loso "
                   "(auto too: its inner cross-validation runs inside each training fold)")
    e.add_argument("--model", help="evaluate this trained body model instead")
    e.add_argument("-o", "--output", default="body_tables", help="folder for table2.csv, table3.csv, table2.png")
    e.set_defaults(func=_evaluate)

    c = sub.add_parser("pose", help="camera-only skeletons: MediaPipe Pose on videos -> skeleton-npz",
                       description="One skeleton sequence per input (video, image folder or camera index), the "
                                   "Kinect-style joint names of handsyn.body.pose, written as skeleton-npz.")
    c.add_argument("inputs", nargs="+", help="videos, image folders or camera indices")
    c.add_argument("-o", "--output", required=True, help="skeleton-npz file to write")
    c.add_argument("--labels", help="comma-separated label per input (for training)")
    c.add_argument("--subject", type=int, help="subject number stored with every sequence")
    c.add_argument("--model",
                   help="pose_landmarker.task (default: $HANDSYN_POSE_MODEL or the copy shipped with handsyn)")
    c.add_argument("--fps", type=float, default=30.0, help="frame rate given to image folders (30)")
    c.add_argument("--with-hands", action="store_true",
                   help="also run MediaPipe Hands on the same frames and store both hands' world landmarks "
                        "(handsNNN: left, right; NaN where unseen), for `train body --with-hands`")
    c.add_argument("--hand-model", help="hand_landmarker.task (default: the copy shipped with handsyn)")
    c.add_argument("--max-frames", type=int, default=0, help="stop each input after this many frames (0: never)")
    c.set_defaults(func=_pose)

    v = sub.add_parser("body-live", help="recognise body gestures live from a camera or video (MediaPipe Pose)",
                       description="One JSON line per decision (label, score, time, source, scores, n_frames) on "
                                   "stdout; frames without a person are skipped and counted (summary on stderr).")
    v.add_argument("model", help="body model (train body), e.g. trained on `handsyn pose` recordings")
    v.add_argument("--source", default="0", help="camera index, video or image folder (default camera 0)")
    v.add_argument("--window", type=int, default=40, help="frames per decision (40)")
    v.add_argument("--hop", type=int, default=10, help="frames between decisions (10)")
    v.add_argument("--min-score", type=float, default=0.0, help="print only decisions scoring at least this")
    v.add_argument("--max-frames", type=int, default=0, help="stop after this many frames (0: never)")
    v.add_argument("--pose-model", help="pose_landmarker.task (default: $HANDSYN_POSE_MODEL or the shipped copy)")
    v.add_argument("--fps", type=float, default=30.0, help="frame rate given to image folders (30)")
    v.set_defaults(func=_live)
