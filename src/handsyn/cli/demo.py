"""``handsyn demo [-o OUTDIR]``: the capture -> kinematics -> gesture pipeline on bundled real media."""
from __future__ import annotations

import argparse

__all__ = ["register", "run_demo_command"]


def register(sub: argparse._SubParsersAction, groups: dict[str, argparse._SubParsersAction]) -> None:
    """Add the ``demo`` command."""
    p = sub.add_parser(
        "demo", help="run the pipeline on bundled sample photos and video, write annotated results",
        description="Detect hand landmarks in the bundled photos (thumbs up, victory, pointing up) and video "
                    "(a right hand moving its fingers), compute finger states and the static gesture by the "
                    "paper's finger-state rules, and write annotated JPEGs, an annotated MP4, the video's "
                    "landmark table and a JSON summary to OUTDIR. No camera or network needed.")
    p.add_argument("-o", "--outdir", default="demo_out", help="output folder (default: demo_out)")
    p.add_argument("--model", metavar="PATH", default=None, help="hand_landmarker.task (default: auto)")
    p.add_argument("--max-frames", type=int, default=None, metavar="N",
                   help="process only the first N video frames (default: all)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run_demo_command)


def run_demo_command(args: argparse.Namespace) -> int:
    """Handler of ``handsyn demo``."""
    from handsyn.demo import format_summary, run_demo

    result = run_demo(args.outdir, model_path=args.model, max_video_frames=args.max_frames,
                      progress=not args.no_progress)
    print(format_summary(result))
    return 0
