"""Provenance of a results file: the git commit that made it, whether the tree had local changes, the date.

    python scripts/provenance.py stamp FILE.json [--command "..."]   # add/replace its "provenance" entry

Results files (docs/results/*) are written whole by the command that makes them; this records which code did.
Changes under docs/results and docs/images (outputs of ``make results`` itself) do not count as local changes.
"""
from __future__ import annotations

import argparse
import datetime as dt
import json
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


def provenance(command: str | None = None) -> dict[str, Any]:
    """``{"commit", "dirty", "date", "command"}``; commit is None outside a git checkout."""
    commit = _git("rev-parse", "HEAD")
    status = _git("status", "--porcelain", "--untracked-files=no", "--", ".",
                  *(f":(exclude){p}" for p in OUTPUT_PATHS))
    return {"commit": commit, "dirty": None if status is None else bool(status),
            "date": dt.datetime.now(dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
            "command": command if command is not None else " ".join([Path(sys.argv[0]).name, *sys.argv[1:]])}


def stamp(path: Path, command: str | None = None) -> None:
    """Add (or replace) the ``provenance`` entry of a JSON object file, rewriting it whole and atomically."""
    from handsyn.atomic import atomic_write_text

    data = json.loads(path.read_text())
    if not isinstance(data, dict):
        raise SystemExit(f"{path}: expected a JSON object")
    data["provenance"] = provenance(command)
    atomic_write_text(path, json.dumps(data, indent=2) + "\n")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    s = sub.add_parser("stamp", help="record provenance in a JSON results file")
    s.add_argument("file", type=Path)
    s.add_argument("--command", help="the command that wrote the file")
    args = ap.parse_args(argv)
    stamp(args.file, args.command)
    return 0


if __name__ == "__main__":
    sys.exit(main())
