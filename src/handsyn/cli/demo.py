"""``handsyn demo [-o OUTDIR]``: capture -> kinematics -> gesture on bundled real media, then a robot hand mimics the video."""
from __future__ import annotations

import argparse
from handsyn.extras import require_for
from handsyn.cli.options import DEFAULT_GESTURES, GESTURES_HELP

__all__ = ["register", "run_demo_command"]


def register(sub: argparse._SubParsersAction, groups: dict[str, argparse._SubParsersAction]) -> None:
    """Add the ``demo`` command."""
    p = sub.add_parser(
        "demo", help="run the pipeline on bundled sample photos and video, write annotated results",
        description="Detect hand landmarks in the bundled photos (thumbs up, victory, pointing up) and video "
                    "(a right hand moving its fingers), compute finger states and the static gesture (the "
                    "shipped 'common' model, or another with --gestures), and write "
                    "annotated JPEGs, an annotated MP4, the video's "
                    "landmark table and a JSON summary to OUTDIR; then a simulated robot hand (MuJoCo) mimics the person in "
                    "the video, written as a side-by-side MP4. No camera or network needed.")
    p.add_argument("-o", "--outdir", default="demo_out", help="output folder (default: demo_out)")
    p.add_argument("--model", metavar="PATH", default=None, help="hand_landmarker.task (default: auto)")
    p.add_argument("--max-frames", type=int, default=None, metavar="N",
                   help="process only the first N video frames (default: all)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--gestures", default=DEFAULT_GESTURES, metavar="common|asl-rules|none|MODEL", help=GESTURES_HELP)
    p.add_argument("--rules", choices=("asl",), help=argparse.SUPPRESS)  # older spelling of --gestures asl-rules
    p.add_argument("--robot", default="mitra",
                   help="robot hand that mimics the person in the video, in MuJoCo (default: mitra)")
    p.add_argument("--mapping", default="default", choices=("default", "joint", "synergy", "vector", "direction"),
                   help="human-to-robot mapping for the robot video (default: the robot's own)")
    p.add_argument("--no-robot", action="store_true", help="skip the robot side-by-side video")
    p.set_defaults(func=run_demo_command)


def run_demo_command(args: argparse.Namespace) -> int:
    """Handler of ``handsyn demo``."""
    from handsyn.demo import format_summary, run_demo
    from handsyn.gestures.choice import DEFAULT_GESTURES
    require_for("handsyn demo", (None, "video"), *([] if args.no_robot else [(None, "sim")]))
    result = run_demo(args.outdir, model_path=args.model, max_video_frames=args.max_frames,
                      progress=not args.no_progress, rules=args.rules,
                      gestures=None if args.rules and args.gestures == DEFAULT_GESTURES else args.gestures,
                      robot=args.robot, mapping=args.mapping, robot_video=not args.no_robot)
    print(format_summary(result))
    report = result["video"].get("robot")
    if report is not None:      # the same pass of the live loop as the annotated video
        err = report["tracking_error_rad"]
        print(f"\nrobot: {report['robot']} ({report['mapping']} mapping) mimicked {report['frames_with_hand']}/"
              f"{report['frames']} frames in MuJoCo at {result['video']['fps']:.1f} frames/s; joint tracking error "
              f"median {err.get('median', float('nan')):.3f} rad, max {err.get('max', float('nan')):.3f} rad")
        print(f"side-by-side video: {report['output']} (still: {report['still']})")
    return 0
