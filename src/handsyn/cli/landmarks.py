"""``handsyn landmarks INPUT -o TABLE``: MediaPipe hand landmarks of an image, folder, video or camera."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from handsyn.errors import InputError
from handsyn.extras import require
from handsyn.cli.options import default_workers

__all__ = ["register", "run_landmarks", "TABLE_SUFFIXES"]

TABLE_SUFFIXES = (".csv", ".parquet", ".pq")


def register(sub: argparse._SubParsersAction, groups: dict[str, argparse._SubParsersAction]) -> None:
    """Add the ``landmarks`` command."""
    p = sub.add_parser(
        "landmarks", help="detect hand landmarks (MediaPipe) in an image, folder, video or camera",
        description="Detect up to N hands per frame with MediaPipe's hand landmarker and write the landmark table "
                    "(one row per hand per frame: source, frame, timestamp_ms, handedness, 21 image landmarks "
                    "x,y,z and 21 world landmarks in metres). Images and folders run in IMAGE mode, videos and "
                    "cameras in VIDEO (tracking) mode. A camera runs until Ctrl-C or --max-frames.")
    p.add_argument("input", metavar="INPUT", nargs="+",
                   help="image file, folder of images (sorted by name), video file, or camera index (0, 1, ...); "
                        "with --ray, any number of videos, images, folders and glob patterns")
    p.add_argument("-o", "--output", required=True, metavar="TABLE", help="output table, .csv or .parquet")
    p.add_argument("--model", metavar="PATH", default=None,
                   help="hand_landmarker.task (default: $HANDSYN_HAND_MODEL, then the copy shipped with handsyn)")
    p.add_argument("--num-hands", type=int, default=2, metavar="N", help="maximum hands per frame (default 2)")
    p.add_argument("--min-confidence", type=float, default=0.5, metavar="P",
                   help="palm detection score threshold, 0..1 (default 0.5)")
    p.add_argument("--max-frames", type=int, default=None, metavar="N", help="stop after N frames")
    p.add_argument("--fps", type=float, default=None,
                   help="frame rate that gives a folder of images timestamps (default: none, timestamp_ms empty)")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="processes for a folder of images, one MediaPipe landmarker each (default: all cores, "
                        f"here {default_workers()}; the table is the one a single process writes). A video is "
                        "tracked frame by frame in one process")
    p.add_argument("--ray", metavar="ADDRESS", default=None,
                   help="run on a Ray cluster (pip install 'handsyn[ray]'): 'auto' (the running cluster, "
                        "$RAY_ADDRESS), HOST:PORT or ray://HOST:PORT, or 'local' (a new cluster on this machine); "
                        "-o is then a folder that receives a Parquet dataset partitioned by source_id")
    p.add_argument("--ray-token-file", metavar="FILE", default=None,
                   help="the cluster's authentication token (what 'ray get-auth-token' prints on the head node); "
                        "default: $RAY_AUTH_TOKEN, $RAY_AUTH_TOKEN_PATH, ~/.ray/auth_token; a new local cluster "
                        "(--ray local) gets a token made for the run")
    p.add_argument("--no-progress", action="store_true", help="no progress bar (none either when stderr is not a "
                                                               "terminal)")
    p.set_defaults(func=run_landmarks)


def run_landmarks(args: argparse.Namespace) -> int:
    """Handler of ``handsyn landmarks``."""
    from handsyn.capture.batch import detect_landmarks_parallel
    from handsyn.capture.ray_batch import ray_detect_landmarks
    from handsyn.datasets import write_landmark_table
    out = Path(args.output)
    if args.workers is not None and args.workers < 1:
        raise InputError(f"--workers must be at least 1, got {args.workers}")
    if args.num_hands < 1:
        raise InputError(f"--num-hands must be at least 1, got {args.num_hands}")
    if args.ray_token_file is not None and args.ray is None:
        raise InputError("--ray-token-file is for a Ray cluster: give --ray ADDRESS too")
    if args.ray is not None:
        require("ray", what="handsyn landmarks --ray")
        rows = ray_detect_landmarks(args.input, out, address=args.ray,
                                    workers=args.workers, model_path=args.model, num_hands=args.num_hands,
                                    min_detection_confidence=args.min_confidence, token_file=args.ray_token_file)
        print(f"wrote {rows} row(s) to the dataset {out} (partitioned by source_id)", file=sys.stderr)
        return 0
    if len(args.input) > 1:
        raise InputError(f"{len(args.input)} inputs given; without --ray, give one image, folder, video or camera")
    args.input = args.input[0]
    if out.suffix.lower() not in TABLE_SUFFIXES:  # fail before minutes of detection, not after
        raise InputError(f"{out}: unknown table format {out.suffix or '(no extension)'!r} (use .csv or .parquet)")
    if out.is_dir():
        raise InputError(f"{out}: is a folder; give a file name ending in .csv or .parquet")
    table, summary = detect_landmarks_parallel(
        args.input, workers=args.workers, model_path=args.model, num_hands=args.num_hands,
        progress=not args.no_progress, fps=args.fps, max_frames=args.max_frames, require_hand=True,
        min_detection_confidence=args.min_confidence)
    write_landmark_table(table, out)
    print(f"{summary.source}: {summary.describe()}", file=sys.stderr)
    print(f"wrote {len(table)} row(s) to {out}", file=sys.stderr)
    return 0
