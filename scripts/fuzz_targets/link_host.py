"""Fuzz target of the robot link's bind rule: ``bind-host``, a ``robots serve --host`` value (the file's text)
through :func:`handsyn.link.auth.check_bind` (with and without a token) and ``is_loopback_host``.

A value that is no host name (an IDNA label over 63 characters, an empty label, a NUL, an unpaired surrogate) must
be one ``InputError``; ``is_loopback_host`` must answer True/False for anything, never raise.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

_HOSTS = ("127.0.0.1", "localhost", "::1", "0.0.0.0", "robot.lab.example", "192.168.1.20", "fe80::1%eth0")


def _bind(p: Path) -> Any:
    from handsyn.link.auth import check_bind, is_loopback_host

    host = p.read_bytes().decode("utf-8", "surrogateescape")
    if not isinstance(is_loopback_host(host), bool):
        raise RuntimeError("is_loopback_host answered something other than a bool")
    check_bind(host, token="s3cret")
    return check_bind(host, token=None, insecure=True)


def targets(harness: Any, work: Path) -> list:
    seeds = work / "link_host"
    seeds.mkdir(parents=True, exist_ok=True)
    hosts = []
    for i, text in enumerate(_HOSTS):
        f = seeds / f"host{i}.txt"
        f.write_text(text)
        hosts.append(str(f))
    gen = lambda rng, data, path: harness.text_mutate(rng, data)  # noqa: E731
    return [harness.Target("bind-host", hosts, lambda p, s: [], gen, ".txt", call=_bind)]
