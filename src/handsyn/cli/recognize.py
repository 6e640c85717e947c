"""``handsyn recognize``: static gestures per frame of an image, folder, video, camera or landmark table."""
from __future__ import annotations

import argparse
from pathlib import Path

from handsyn.atomic import atomic_path
from handsyn.errors import InputError, ModelNotFoundError
from handsyn.cli.options import GESTURES_HELP, RULE_SETS, UNKNOWN_ASPECT_MODES

__all__ = ["register"]

_TABLE_SUFFIXES = (".csv", ".parquet", ".pq")


def register(sub: argparse._SubParsersAction, groups: dict[str, argparse._SubParsersAction]) -> None:
    """Add ``recognize``."""
    p = sub.add_parser(
        "recognize", help="recognise static gestures per frame (the common model, a trained model, or rules)",
        description="Detect hands (or read a landmark table) and name the static gesture of every hand in every "
                    "frame: by default with the shipped 'common' model (none, closed_fist, open_palm, pointing_up, "
                    "thumb_down, thumb_up, victory, i_love_you), or a model from 'handsyn train static', or the "
                    "paper's finger-state rules (--gestures asl-rules).")
    p.add_argument("input", help="image, folder of images, video, camera index, or a landmark table (.csv/.parquet)")
    p.add_argument("--gestures", metavar="common|asl-rules|MODEL", help=GESTURES_HELP.replace(", none,", ","))
    # the options before --gestures, kept working: --model common|FILE, --rules asl
    p.add_argument("--model", help=argparse.SUPPRESS)
    p.add_argument("--rules", choices=RULE_SETS, help=argparse.SUPPRESS)
    p.add_argument("--aspect", metavar="MODE|W:H",
                   help="common model, landmark table without image_width/image_height: how the unknown image "
                        f"aspect is handled ({', '.join(UNKNOWN_ASPECT_MODES)}; default combined), or the camera's "
                        "width:height (e.g. 16:9)")
    p.add_argument("--reject-threshold", type=float, metavar="NOVELTY",
                   help="open-set operating point: a hand whose novelty (distance to every taught class, about 1 for a "
                        "typical taught hand) is above this is named none; default: the one stored in the model "
                        "(calibrated on held-out training people); inf never refuses")
    p.add_argument("--reject-confidence", type=float, metavar="P",
                   help="confidence check: a hand whose largest class probability is below P (0-1) is named none; "
                        "default: the threshold stored in the model (common: calibrated on held-out training people; "
                        "a 'train static' model stores none); 0 turns the check off")
    p.add_argument("--hand-model", help="MediaPipe hand_landmarker.task (default: resolved automatically)")
    p.add_argument("--num-hands", type=int, default=2)
    p.add_argument("--max-frames", type=int, help="stop after this many frames (cameras)")
    p.add_argument("-o", "--output",
                   help="write the per-frame gestures to this table (.csv or .parquet) instead of printing them")
    p.set_defaults(func=_recognize)


def _choice(args: argparse.Namespace) -> str:
    """The ``--gestures`` value, from it or from the older ``--model`` / ``--rules asl`` (one of them only)."""
    from handsyn.gestures.choice import DEFAULT_GESTURES
    given = [(o, v) for o, v in (("--gestures", args.gestures), ("--model", args.model),
                                 ("--rules", args.rules)) if v is not None]
    if len(given) > 1:
        raise InputError(f"{' and '.join(o for o, _ in given)}: give one (--gestures common|asl-rules|MODEL)")
    if not given:
        return DEFAULT_GESTURES
    option, value = given[0]
    if option == "--rules":
        return "asl-rules"
    if value == "none":
        raise InputError(f"{option} none: recognize needs a recogniser (common, asl-rules or a model file)")
    return value


def _recognize(args: argparse.Namespace) -> int:
    from handsyn.capture import detect_landmarks
    from handsyn.datasets import read_any_landmark_table
    from handsyn.gestures.choice import CommonFrameRecognizer, gesture_recognizer
    from handsyn.gestures.common_gesture_model import parse_aspect
    from handsyn.gestures.recognize import recognize_table
    from handsyn.gestures.static_openset import check_reject_confidence
    src = args.input
    aspect = parse_aspect(args.aspect) if args.aspect is not None else "combined"
    check_reject_confidence(args.reject_confidence, "--reject-confidence")
    if args.reject_confidence is not None and _choice(args) == "asl-rules":
        raise InputError("--reject-confidence: the asl-rules recogniser has no confidence check")
    recognizer = gesture_recognizer(_choice(args), unknown_aspect=aspect, reject_threshold=args.reject_threshold,
                                    reject_confidence=args.reject_confidence)
    if args.reject_threshold is not None and not hasattr(recognizer, "reject_threshold"):
        raise InputError("--reject-threshold: the asl-rules recogniser has no open-set threshold")
    if args.aspect is not None and not isinstance(recognizer, CommonFrameRecognizer):
        raise InputError(f"--aspect {args.aspect}: only the common model handles an unknown image aspect")
    # check the output name before minutes of detection
    if args.output and Path(args.output).suffix.lower() not in _TABLE_SUFFIXES:
        raise InputError(f"{args.output}: output must end in .csv or .parquet")
    if Path(str(src)).suffix.lower() in _TABLE_SUFFIXES:
        df = read_any_landmark_table(src)
        summary = None
    else:
        hand_model = _hand_model(args.hand_model)
        df, summary = detect_landmarks(src, model_path=hand_model, num_hands=args.num_hands,
                                       progress=True, max_frames=args.max_frames, require_hand=True)
    out = recognize_table(df, recognizer, name=str(src), aspect=aspect, reject_threshold=args.reject_threshold,
                          reject_confidence=args.reject_confidence)
    if args.output:
        with atomic_path(args.output) as tmp:
            if Path(args.output).suffix.lower() == ".csv":
                out.to_csv(tmp, index=False)
            else:
                out.to_parquet(tmp, index=False)
        print(f"wrote {len(out)} rows to {args.output}")
    else:
        print(out.to_string(index=False))
    if summary is not None:
        print(summary.describe())
    counts = out["gesture"].value_counts()
    print("gestures: " + ", ".join(f"{k} x{v}" for k, v in counts.items()))
    return 0


def _hand_model(path: str | None) -> Path:
    """The MediaPipe model, found before detection starts; its errors name this command's option, --hand-model
    (``--model`` is the gesture model here)."""
    from handsyn.capture import resolve_model_path
    try:
        return resolve_model_path(path)
    except ModelNotFoundError as exc:
        text = str(exc).replace("(from explicit path)", "(from --hand-model)")
        raise ModelNotFoundError(text.replace("pass --model PATH", "pass --hand-model PATH")) from None
