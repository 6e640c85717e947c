"""Entry point of the ``handsyn`` command.

Each command module defines ``register(sub, groups)``: ``sub`` is the top-level subparsers object and ``groups``
holds shared sub-command groups (``groups["train"]`` for ``handsyn train static|dynamic``). A command's handler
is stored with ``parser.set_defaults(func=handler)`` and returns an exit code. :data:`COMMANDS` names the module
of every command, so a run imports that one module only. Errors derived from
:class:`handsyn.errors.HandsynError` (and missing files) are printed as one line ``handsyn: error: ...`` and exit 2;
so is a missing optional extra (:mod:`handsyn.extras`), whether a handler's :func:`~handsyn.extras.require` finds
it missing or the command's import of it fails (``handsyn run`` without MuJoCo: ``handsyn run needs the 'sim'
extra (mujoco is not installed): pip install 'handsyn[sim]'``).
"""
from __future__ import annotations

import argparse
import errno
import importlib
import logging
import os
import sys
from collections.abc import Collection, Sequence

from handsyn import __version__
from handsyn.errors import HandsynError
from handsyn.extras import EXTRAS, extra_of, missing_message

__all__ = ["main", "build_parser", "COMMAND_MODULES", "COMMANDS", "command_module", "command_words",
           "MAX_ERROR_CHARS"]

MAX_ERROR_CHARS = 1000  # safety net: an error message is cut here, whatever value it quotes

# The command registry: module under handsyn.cli -> the commands its register() adds, with their one-line help
# ("train KIND" for a kind of `handsyn train`), in help order. `handsyn COMMAND ...` imports COMMAND's module
# only (the others' imports, sklearn, mujoco, ..., cost seconds); `handsyn --help` imports none.
# tests/test_cli_registry.py checks this table against what each module registers.
COMMANDS: dict[str, tuple[tuple[str, str], ...]] = {
    "landmarks": (("landmarks", "detect hand landmarks (MediaPipe) in an image, folder, video or camera"),),
    "recognize": (("recognize", "recognise static gestures per frame (the common model, a trained model, or "
                                "rules)"),),
    "static": (("train static", "train a static-gesture classifier on a landmark table"),
               ("predict", "predict static gestures for every row of a landmark table")),
    "demo": (("demo", "run the pipeline on bundled sample photos and video, write annotated results"),),
    "synergies": (("synergies", "kinematic synergies: fit, encode, reconstruct, reproduce the paper"),),
    "dynamic": (("train dynamic", "train a dynamic (moving) gesture model"),
                ("train startstop", "train the left-hand start/stop SVM"),
                ("predict-seq", "recognise dynamic gestures in sequences"),
                ("calibrate-seq", "re-set a dynamic model's garbage threshold from a new user's recordings"),
                ("evaluate-seq", "accuracy and confusion matrix of a dynamic model on labelled data")),
    "command_loop": (("command-loop", "start/stop-gated dynamic gestures -> robot task commands"),),
    "robots": (("robots", "list and inspect robot hands; serve one on the command link"),),
    "run": (("run", "steer a robot hand from a camera or video in real time"),),
    "view": (("view", "replay a run's MCAP or a landmark table in the live browser 3-D view"),),
    "pls": (("pls", "PLS control laws: robot joints from human joints (fit, pair, teach, report)"),),
    "emg": (("emg", "surface EMG: envelope, grasp/wrist-motion recogniser, grasp force"),),
    "body": (("train body", "train a body-gesture (skeleton sequence) model"),
             ("evaluate-body", "the paper's Table 2/3 analogues, or a body model's accuracy"),
             ("pose", "camera-only skeletons: MediaPipe Pose on videos -> skeleton-npz"),
             ("body-live", "recognise body gestures live from a camera or video (MediaPipe Pose)")),
    "say": (("say", "speak a sentence offline (espeak-ng): WAV, phonemes, visemes, figure; --face: the robot face speaks"),),
    "social": (("arms", "dual-arm motions of the social robot (paper 004 section 5.3)"),
               ("social", "the social robot end to end: perception and behaviour over a message bus")),
}
COMMAND_MODULES: tuple[str, ...] = tuple(COMMANDS)
"""The command modules under ``handsyn.cli``, in help order."""
_MODULE_OF = {cmd: mod for mod, rows in COMMANDS.items() for cmd, _ in rows}
_TRAIN_HELP = "train a gesture model (static or dynamic)"
# commands whose second word is a sub-command (`handsyn emg live`): named whole in a missing-extra message
_GROUPS = frozenset({"train", "emg", "robots", "synergies", "pls", "arms", "social"})


def command_module(argv: Sequence[str]) -> str | None:
    """The module of the command ``argv`` runs (``handsyn [-v] COMMAND ...`` or ``train KIND``), or None.

    The top-level options take no value, so the command is the first word that is not an option.
    """
    words = [a for a in argv if not a.startswith("-")]
    if not words:
        return None
    if words[0] == "train":
        return _MODULE_OF.get(f"train {words[1]}") if len(words) > 1 else None
    return _MODULE_OF.get(words[0])


def command_words(argv: Sequence[str]) -> str:
    """The command as typed, for messages: ``handsyn run``, ``handsyn emg live``, ``handsyn train dynamic``."""
    words = [a for a in argv if not a.startswith("-")]
    return " ".join(["handsyn", *words[:2 if words and words[0] in _GROUPS else 1]])


class _ExtraMissingAtImport(Exception):
    """A command module could not be imported because an optional extra is missing (see :func:`build_parser`)."""

    def __init__(self, module: str, extra: str, missing: str) -> None:
        super().__init__(module, extra, missing)
        self.module, self.extra, self.missing = module, extra, missing


def _import_command(name: str, strict: bool) -> object | None:
    """``handsyn.cli.NAME``, or None (``strict`` False) / :class:`_ExtraMissingAtImport` (``strict`` True) when an
    optional extra it imports is missing; any other import error propagates."""
    try:
        return importlib.import_module(f"handsyn.cli.{name}")
    except ModuleNotFoundError as exc:
        extra = extra_of(exc.name)
        if extra is None:
            raise
        if strict:
            raise _ExtraMissingAtImport(name, extra, exc.name or extra) from None
        return None


def build_parser(modules: Collection[str] | None = None) -> argparse.ArgumentParser:
    """The argument parser with the commands of ``modules`` (default: all of :data:`COMMANDS`) in full.

    Every other command is listed in the help by its registry entry only; choosing one re-parses with the full
    parser (see :func:`main`), so the command line is the same whichever modules are loaded. With ``modules``
    None, a module whose optional extra is missing is listed only too (``handsyn --help`` works in a core
    install); a module named in ``modules`` must import.
    """
    parser = argparse.ArgumentParser(
        prog="handsyn",
        description="Teach and steer robot hands with natural gestures.")
    parser.add_argument("--version", action="version", version=f"handsyn {__version__}")
    parser.add_argument("-v", "--verbose", action="store_true", help="log progress details to stderr")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    train = sub.add_parser("train", help=_TRAIN_HELP)
    groups = {"train": train.add_subparsers(dest="train_kind", metavar="KIND")}
    train.set_defaults(func=lambda args: _missing(train))
    for name, rows in COMMANDS.items():
        if modules is None or name in modules:
            module = _import_command(name, strict=modules is not None)
            if module is not None:
                module.register(sub, groups)  # type: ignore[attr-defined]
                continue
        for cmd, help_ in rows:                    # listed, not loaded
            kind = cmd.split(" ", 1)[1] if cmd.startswith("train ") else None
            stub = (groups["train"] if kind else sub).add_parser(kind or cmd, help=help_, add_help=False)
            stub.add_argument("rest", nargs=argparse.REMAINDER, help=argparse.SUPPRESS)
            stub.set_defaults(_unloaded=name)
    return parser


def _missing(parser: argparse.ArgumentParser) -> int:
    parser.print_help(sys.stderr)
    return 2


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit code (0 on success)."""
    os.environ.setdefault("GLOG_minloglevel", "2")  # quieten MediaPipe's C++ logging
    os.environ.setdefault("TF_CPP_MIN_LOG_LEVEL", "2")
    argv = sys.argv[1:] if argv is None else list(argv)
    module = command_module(argv)
    try:
        parser = build_parser(() if module is None else (module,))
    except _ExtraMissingAtImport as exc:           # `handsyn run ...` without MuJoCo: name the extra, not a traceback
        return _missing_extra(command_words(argv), exc.extra, exc.missing)
    args = parser.parse_args(argv)
    if getattr(args, "_unloaded", None):           # a command the registry did not find in argv: load them all
        parser = build_parser()
        args = parser.parse_args(argv)
        if getattr(args, "_unloaded", None):       # still unloaded: its module needs a missing extra
            try:
                _import_command(args._unloaded, strict=True)
            except _ExtraMissingAtImport as exc:
                return _missing_extra(command_words(argv), exc.extra, exc.missing)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    if not getattr(args, "func", None):
        parser.print_help(sys.stderr)
        return 2
    try:
        return int(args.func(args) or 0)
    except HandsynError as exc:
        return _error(str(exc))
    except ModuleNotFoundError as exc:             # an optional extra imported deep in a library call
        extra = extra_of(exc.name)
        if extra is None:
            raise
        return _missing_extra(command_words(argv), extra, exc.name or extra)
    except FileNotFoundError as exc:
        return _error(f"{exc.filename or exc}: file not found")
    except (PermissionError, IsADirectoryError, NotADirectoryError) as exc:
        return _error(f"{exc.filename or ''}: {exc.strerror or exc}")
    except OSError as exc:
        if exc.errno != errno.ENAMETOOLONG:
            raise
        name = str(exc.filename)
        return _error(f"{name if len(name) <= 80 else name[:79] + '…'}: file name too long")
    except KeyboardInterrupt:
        print("handsyn: interrupted", file=sys.stderr)
        return 130


def _missing_extra(what: str, extra: str, module: str) -> int:
    """The one line for a command that needs ``extra``, whose ``module`` could not be imported."""
    top = module.split(".", 1)[0]
    dists = [dist for dist, mod in EXTRAS[extra].packages if mod == top] or [top]
    return _error(missing_message(what, {extra: dists}))


def _error(message: str) -> int:
    """Print ``handsyn: error: MESSAGE`` (cut to :data:`MAX_ERROR_CHARS`) and return exit code 2."""
    if len(message) > MAX_ERROR_CHARS:
        message = message[:MAX_ERROR_CHARS - 1] + "…"
    print(f"handsyn: error: {message}", file=sys.stderr)
    return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
