"""``handsyn say``: speak a sentence offline (espeak-ng) and schedule the robot's visemes (lip-sync).

Its own module because it needs only the speech engine (the ``speech`` extra), not MuJoCo or the message bus that
the other social-robot commands (:mod:`handsyn.cli.social`) load.
"""
from __future__ import annotations

import argparse
import json

from handsyn.errors import InputError
from handsyn.extras import require
from handsyn.cli.options import EXPRESSIONS, MAX_FPS, MIN_FPS

__all__ = ["register"]


def register(sub: argparse._SubParsersAction, groups: dict[str, argparse._SubParsersAction]) -> None:
    """Add the ``say`` command to the ``handsyn`` parser."""
    p = sub.add_parser("say", help="speak a sentence offline (espeak-ng): WAV, phonemes, visemes, figure; --face: the robot face speaks",
                       description="Synthesise TEXT with espeak-ng and schedule the robot's visemes (paper 004 "
                                   "section 5.1: phonemes < 0.1 s dropped, cosine interpolation, forbidden "
                                   "transitions closed first).")
    p.add_argument("text", help="the sentence to speak (at most 2,000 characters; quote it)")
    p.add_argument("-o", "--out", default="say_out", help="output folder (default say_out/)")
    p.add_argument("--voice", default="en", help="espeak-ng voice (default en)")
    p.add_argument("--wpm", type=int, default=160, help="speaking rate, words per minute (80-450)")
    p.add_argument("--fps", type=float, default=100.0,
                   help=f"viseme track samples per second ({MIN_FPS:g}-{MAX_FPS:g}, default 100)")
    p.add_argument("--no-figure", action="store_true")
    p.add_argument("--face", action="store_true",
                   help="the robot's face speaks it (MuJoCo): face.mp4 with the sound, face_visemes.png, and its "
                        "viseme timing against the WAV's phonemes in say.json (needs the 'sim' extra)")
    p.add_argument("--expression", default="neutral", choices=EXPRESSIONS,
                   help="with --face: the face's expression (default neutral)")
    p.set_defaults(func=_say)


def _say(args: argparse.Namespace) -> int:
    from handsyn.social.lipsync import MAX_FPS, MIN_FPS
    from handsyn.social.say import say
    require("speech", what="handsyn say")
    if args.face:
        require("sim", what="handsyn say --face")
    if not MIN_FPS <= args.fps <= MAX_FPS:   # NaN fails too
        raise InputError(f"--fps must be a number of viseme samples per second in [{MIN_FPS:g}, {MAX_FPS:g}], "
                         f"got {args.fps:g}")
    paths = say(args.text, args.out, voice=args.voice, words_per_minute=args.wpm, fps=args.fps,
                figure=not args.no_figure, face=args.face, expression=args.expression)
    print(json.dumps(paths, indent=2))
    return 0
