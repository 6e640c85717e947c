"""Fuzz targets of the social robot's arms (issue 18): ``arms handshake --to``, ``arms assembly --tasks`` and the
assembly cell's task listener (the command link in front of :class:`AssemblyBackend`).

* ``arms-to``: the mutated bytes are one ``--to`` value (decoded as the OS decodes ``argv``) through the handshake
  parser (argparse included: its own usage error, exit 2, counts as clean) and :func:`parse_xyz`;
* ``arms-tasks``: one ``--tasks`` value through the assembly parser and :func:`parse_tasks`;
* ``assembly-link``: a recorded session (hello, task commands, status) mutated and written raw to a served cell by a
  fake peer; the case passes when the server still answers a fresh client, then carries out what is queued and
  accounts for every task it received (the listener never dies on a bad line, nothing goes unreported).
"""
from __future__ import annotations

import json
import os
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

_SEEDS_TO = ("0.45,-0.2,1.05", "-1,0,1", "2.0,0.0,1.0", "-.5,-2e-1,1", "0.3, 0.4, 1.2")
_SEEDS_TASKS = ("next,next,previous,home", "hover,open,stop", "next, previous ,home,", "stop")


def _argv_text(data: bytes) -> str:
    return os.fsdecode(data.replace(b"\0", b""))   # argv cannot hold NUL; the rest as the OS decodes it


def _parse(argv: list[str]) -> Any:
    """The CLI's parser on ``argv``; argparse's usage error (exit 2) becomes a HandsynError (clean)."""
    import contextlib
    import io

    from handsyn.cli.main import build_parser
    from handsyn.errors import InputError

    err = io.StringIO()
    try:
        with contextlib.redirect_stderr(err):
            return build_parser(("social",)).parse_args(argv)
    except SystemExit as exc:
        if exc.code == 2:
            raise InputError(f"argparse: {err.getvalue().strip().splitlines()[-1][:200]}") from None
        raise


def _to(path: Path) -> Any:
    from handsyn.cli.social import parse_xyz

    args = _parse(["arms", "handshake", "--to", _argv_text(path.read_bytes())])
    return parse_xyz(args.to)


def _tasks(path: Path) -> Any:
    from handsyn.cli.social import parse_tasks

    args = _parse(["arms", "assembly", "--tasks", _argv_text(path.read_bytes())])
    return parse_tasks(args.tasks)


def _session_lines() -> bytes:
    t = time.time()
    msgs: list[dict[str, Any]] = [{"v": 1, "type": "hello", "seq": 0, "t": t, "client": "handsyn"}]
    for k, name in enumerate(("hover", "next", "next", "stop", "previous", "home", "open", "next"), start=1):
        msgs.append({"v": 1, "type": "task_command", "seq": k, "t": t, "name": name, "score": 0.9})
    msgs.append({"v": 1, "type": "status", "seq": 99, "t": t})
    return b"".join(json.dumps(m).encode() + b"\n" for m in msgs)


def _link(path: Path, send_as_peer: Callable[[int, bytes], None]) -> Any:
    from handsyn.link import CommandClient, CommandServer, ServerThread
    from handsyn.social.assembly import TASK_STATES, AssemblyBackend

    data = path.read_bytes()
    b = AssemblyBackend(realtime=50.0)
    with ServerThread(CommandServer(b.spec, b, stale_timeout=1e9)) as srv:
        send_as_peer(srv.port, data)
        with CommandClient(f"tcp://127.0.0.1:{srv.port}") as c:   # still serving
            status = c.status(timeout=3.0)
        if status.get("robot") != "assembly_arm":
            raise RuntimeError(f"the cell stopped answering: {status!r}")
        received = srv.call(lambda: list(b.tasks))
    b.finish(60.0)
    rep = b.report()
    if [r["task"] for r in rep] != received or any(r["status"] not in TASK_STATES[2:] for r in rep):
        raise RuntimeError(f"a task went unreported: {rep!r}")
    return rep


def targets(harness: Any, work: Path) -> list:
    seeds = work / "arms"
    seeds.mkdir(parents=True, exist_ok=True)
    to, tasks = [], []
    for i, text in enumerate(_SEEDS_TO):
        p = seeds / f"to{i}.txt"
        p.write_text(text)
        to.append(str(p))
    for i, text in enumerate(_SEEDS_TASKS):
        p = seeds / f"tasks{i}.txt"
        p.write_text(text)
        tasks.append(str(p))
    session = seeds / "session.jsonl"
    session.write_bytes(_session_lines())
    gen = lambda rng, data, path: harness.text_mutate(rng, data)  # noqa: E731
    return [
        harness.Target("arms-to", to, lambda p, s: [], gen, ".txt", call=_to),
        harness.Target("arms-tasks", tasks, lambda p, s: [], gen, ".txt", call=_tasks),
        harness.Target("assembly-link", [str(session)], lambda p, s: [], gen, ".jsonl",
                       call=lambda p: _link(p, harness.send_as_peer)),
    ]
