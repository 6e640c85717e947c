"""Provenance of a results file: the git commit that made it, whether the tree had local changes, the date.

    python scripts/provenance.py stamp FILE.json [--command "..."]   # add/replace its "provenance" entry
    python scripts/provenance.py record OUT.json --command "..." FILE ...   # provenance of files that hold none

Results files (docs/results/*) are written whole by the command that makes them; this records which code did.
Changes under docs/results and docs/images (outputs of ``make results`` itself) do not count as local changes.
The recorded command is one a user can run from the repository root: paths inside the checkout are written
relative to it, and ``make results-*`` puts its own target in ``$HANDSYN_RESULTS_TARGET`` (recorded as ``make``).
"""
from __future__ import annotations

import argparse
import datetime as dt
import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
OUTPUT_PATHS = ("docs/results", "docs/images")


def _git(*args: str) -> str | None:
    try:
        r = subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True, timeout=30)
    except (OSError, subprocess.TimeoutExpired):
        return None
    return r.stdout.strip() if r.returncode == 0 else None


def relative_argument(arg: str) -> str:
    """``arg`` with a path inside the checkout written relative to its root (``--out=/repo/x`` -> ``--out=x``)."""
    head, sep, value = arg.rpartition("=") if arg.startswith("-") and "=" in arg else ("", "", arg)
    if value.startswith("/"):
        try:
            value = str(Path(value).resolve().relative_to(ROOT))
        except ValueError:
            pass
    return head + sep + value


def script_command(argv: list[str] | None = None) -> str:
    """The command line of this process as run from the repository root: ``python scripts/x.py ARGS``."""
    argv = list(sys.argv if argv is None else argv)
    script = Path(argv[0]).resolve()
    try:
        name = str(script.relative_to(ROOT))
    except ValueError:
        name = script.name
    return " ".join(["python", name, *(relative_argument(a) for a in argv[1:])])


def provenance(command: str | None = None) -> dict[str, Any]:
    """``{"commit", "dirty", "date", "command"}`` (and ``make``, the ``make`` target, when one ran it); commit is
    None outside a git checkout."""
    commit = _git("rev-parse", "HEAD")
    status = _git("status", "--porcelain", "--untracked-files=no", "--", ".",
                  *(f":(exclude){p}" for p in OUTPUT_PATHS))
    out = {"commit": commit, "dirty": None if status is None else bool(status),
           "date": dt.datetime.now(dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
           "command": command if command is not None else script_command()}
    target = os.environ.get("HANDSYN_RESULTS_TARGET")
    if target:
        out["make"] = target
    return out


def stamp(path: Path, command: str | None = None) -> None:
    """Add (or replace) the ``provenance`` entry of a JSON object file, rewriting it whole and atomically."""
    from handsyn.atomic import atomic_write_text

    data = json.loads(path.read_text())
    if not isinstance(data, dict):
        raise SystemExit(f"{path}: expected a JSON object")
    data["provenance"] = provenance(command)
    atomic_write_text(path, json.dumps(data, indent=2) + "\n")


def record(out: Path, files: list[Path], command: str) -> None:
    """Write ``out``: the provenance of results files that cannot hold one (CSV, PNG, Markdown), named relative to
    ``out``'s folder; each must exist."""
    from handsyn.atomic import atomic_write_text

    missing = [str(f) for f in files if not f.is_file()]
    if missing:
        raise SystemExit(f"provenance record: not found: {', '.join(missing)}")
    names = sorted(str(f.resolve().relative_to(out.resolve().parent)) for f in files)
    atomic_write_text(out, json.dumps({"files": names, "provenance": provenance(command)}, indent=2) + "\n")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    s = sub.add_parser("stamp", help="record provenance in a JSON results file")
    s.add_argument("file", type=Path)
    s.add_argument("--command", help="the command that wrote the file")
    r = sub.add_parser("record", help="write a JSON file recording the provenance of other results files")
    r.add_argument("out", type=Path)
    r.add_argument("files", type=Path, nargs="+")
    r.add_argument("--command", required=True, help="the command that wrote the files")
    args = ap.parse_args(argv)
    if args.cmd == "stamp":
        stamp(args.file, args.command)
    else:
        record(args.out, args.files, args.command)
    return 0


if __name__ == "__main__":
    sys.exit(main())
