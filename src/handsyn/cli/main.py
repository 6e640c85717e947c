"""Entry point of the ``handsyn`` command.

Each command module defines ``register(sub, groups)``: ``sub`` is the top-level subparsers object and ``groups``
holds shared sub-command groups (``groups["train"]`` for ``handsyn train static|dynamic``). A command's handler
is stored with ``parser.set_defaults(func=handler)`` and returns an exit code. Errors derived from
:class:`handsyn.errors.HandsynError` (and missing files) are printed as one line ``handsyn: error: ...`` and exit 2.
"""
from __future__ import annotations

import argparse
import errno
import importlib
import logging
import os
import sys
from collections.abc import Sequence

from handsyn import __version__
from handsyn.errors import HandsynError

__all__ = ["main", "build_parser", "COMMAND_MODULES", "MAX_ERROR_CHARS"]

MAX_ERROR_CHARS = 1000  # safety net: an error message is cut here, whatever value it quotes

# command modules, in help order; a module that does not exist yet is skipped
COMMAND_MODULES: tuple[str, ...] = (
    "landmarks", "recognize", "static", "demo", "synergies", "dynamic", "robots", "run",
    "pls", "emg", "body", "social",
)


def build_parser() -> argparse.ArgumentParser:
    """Build the full argument parser from the command modules."""
    parser = argparse.ArgumentParser(
        prog="handsyn",
        description="Teach and steer robot hands with natural gestures.")
    parser.add_argument("--version", action="version", version=f"handsyn {__version__}")
    parser.add_argument("-v", "--verbose", action="store_true", help="log progress details to stderr")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    train = sub.add_parser("train", help="train a gesture model (static or dynamic)")
    groups = {"train": train.add_subparsers(dest="train_kind", metavar="KIND")}
    train.set_defaults(func=lambda args: _missing(train))
    for name in COMMAND_MODULES:
        try:
            mod = importlib.import_module(f"handsyn.cli.{name}")
        except ModuleNotFoundError as exc:
            if exc.name == f"handsyn.cli.{name}":
                continue
            raise
        mod.register(sub, groups)
    return parser


def _missing(parser: argparse.ArgumentParser) -> int:
    parser.print_help(sys.stderr)
    return 2


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit code (0 on success)."""
    os.environ.setdefault("GLOG_minloglevel", "2")  # quieten MediaPipe's C++ logging
    os.environ.setdefault("TF_CPP_MIN_LOG_LEVEL", "2")
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    if not getattr(args, "func", None):
        parser.print_help(sys.stderr)
        return 2
    try:
        return int(args.func(args) or 0)
    except HandsynError as exc:
        return _error(str(exc))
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


def _error(message: str) -> int:
    """Print ``handsyn: error: MESSAGE`` (cut to :data:`MAX_ERROR_CHARS`) and return exit code 2."""
    if len(message) > MAX_ERROR_CHARS:
        message = message[:MAX_ERROR_CHARS - 1] + "…"
    print(f"handsyn: error: {message}", file=sys.stderr)
    return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
