"""``handsyn social run``: start the perception and behaviour processes on one machine and wait for both.

Behaviour starts first and binds a free port on 127.0.0.1 (written to a file); perception connects to it. Ctrl-C
or SIGTERM is passed to both, which stop cleanly (arms to the safe posture, outputs complete). The exit code is
the first non-zero code of the two (3: a peer went silent).
"""
from __future__ import annotations

import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from handsyn.errors import HandsynError, InputError

__all__ = ["run_social"]


def run_social(skeleton: str, labels: str, out_dir: str, reactions: str | None = None, speed: float = 1.0,
               render: bool = True, distance: float = 1.0, timeout: float = 600.0) -> int:
    for what, p in (("skeleton", skeleton), ("labels", labels)):
        if not Path(p).is_file():
            raise InputError(f"{what} file {p} does not exist")
    if reactions is not None and not Path(reactions).is_file():
        raise InputError(f"reaction table {reactions} does not exist")
    py = [sys.executable, "-m", "handsyn", "social"]
    with tempfile.TemporaryDirectory(prefix="handsyn-social-") as tmp:
        port_file = Path(tmp) / "port"
        behave = py + ["behave", "-o", out_dir, "--port-file", str(port_file)]
        if reactions:
            behave += ["--reactions", reactions]
        if not render:
            behave.append("--no-render")
        procs = [subprocess.Popen(behave)]
        try:
            t0 = time.monotonic()
            while not port_file.exists():
                if procs[0].poll() is not None:
                    return procs[0].returncode or 2
                if time.monotonic() - t0 > 30:
                    raise HandsynError("the behaviour process did not start within 30 s")
                time.sleep(0.05)
            port = int(port_file.read_text().strip())
            procs.append(subprocess.Popen(py + ["perceive", "--skeleton", skeleton, "--labels", labels,
                                                "--connect", f"tcp://127.0.0.1:{port}", "--speed", str(speed),
                                                "--distance", str(distance)]))
            codes = [p.wait(timeout=timeout) for p in procs]
        except (KeyboardInterrupt, subprocess.TimeoutExpired):
            for p in procs:
                if p.poll() is None:
                    p.send_signal(signal.SIGTERM)
            codes = [p.wait(timeout=60) for p in procs]
            print("handsyn social run: stopped; both processes shut down", file=sys.stderr)
        return next((c for c in codes if c), 0)

