"""``handsyn say`` (speech + lip-sync) and ``handsyn arms handshake`` (the dual-arm QP in MuJoCo)."""
from __future__ import annotations

import argparse
import json

from handsyn.errors import InputError
from handsyn.social.say import say

__all__ = ["register"]


def register(sub: argparse._SubParsersAction, groups: dict[str, argparse._SubParsersAction]) -> None:
    p = sub.add_parser("say", help="speak a sentence offline (espeak-ng): WAV, phonemes, visemes, figure",
                       description="Synthesise TEXT with espeak-ng and schedule the robot's visemes (paper 004 "
                                   "section 5.1: phonemes < 0.1 s dropped, cosine interpolation, forbidden "
                                   "transitions closed first).")
    p.add_argument("text")
    p.add_argument("-o", "--out", default="say_out", help="output folder (default say_out/)")
    p.add_argument("--voice", default="en", help="espeak-ng voice (default en)")
    p.add_argument("--wpm", type=int, default=160, help="speaking rate, words per minute (80-450)")
    p.add_argument("--fps", type=float, default=100.0, help="viseme track samples per second")
    p.add_argument("--no-figure", action="store_true")
    p.set_defaults(func=_say)


def _say(args: argparse.Namespace) -> int:
    if args.fps <= 0:
        raise InputError(f"--fps must be > 0, got {args.fps}")
    paths = say(args.text, args.out, voice=args.voice, words_per_minute=args.wpm, fps=args.fps,
                figure=not args.no_figure)
    print(json.dumps(paths, indent=2))
    return 0
