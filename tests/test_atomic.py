"""handsyn.atomic: a writer killed with SIGKILL mid-write leaves a hidden temp; the next write of the same output
removes it and the output is complete. Temps of live writers, other outputs and unrelated files are kept."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from handsyn.atomic import STALE_AFTER_S, atomic_path, atomic_write_text, remove_stale_temps

SRC = Path(__file__).resolve().parents[1] / "src"

# Writes a large CSV slowly through atomic_path, announcing when half of it is on disk, then keeps writing.
WRITER = r'''
import sys, time
from handsyn.atomic import atomic_path
with atomic_path(sys.argv[1]) as tmp:
    with open(tmp, "w") as f:
        for i in range(10_000_000):
            f.write(f"{i},{i * i}\n")
            if i == 50_000:
                f.flush()
                print(tmp, flush=True)
                time.sleep(0.05)
'''


def _kill_writer_mid_write(out: Path) -> Path:
    env = {**os.environ, "PYTHONPATH": str(SRC)}
    p = subprocess.Popen([sys.executable, "-c", WRITER, str(out)], stdout=subprocess.PIPE, text=True, env=env)
    try:
        tmp = Path(p.stdout.readline().strip())
        p.send_signal(signal.SIGKILL)
    finally:
        p.wait(timeout=30)   # reaped: its pid is free, as after a real crash
    assert p.returncode == -signal.SIGKILL
    return tmp


def _hidden(folder: Path) -> list[str]:
    return sorted(q.name for q in folder.iterdir() if q.name.startswith("."))


def test_next_run_removes_temp_of_killed_writer(tmp_path):
    out = tmp_path / "pred.csv"
    tmp = _kill_writer_mid_write(out)
    # the kill left a half-written hidden temp with the writer's pid in its name, and no output
    assert tmp.parent == tmp_path and tmp.stat().st_size > 100_000
    assert tmp.name.startswith(".pred.csv.handsyn-") and tmp.name.endswith(".csv")
    assert not out.exists()
    # the next run of the same output (a fresh process, as a user re-running the command)
    env = {**os.environ, "PYTHONPATH": str(SRC)}
    subprocess.run([sys.executable, "-c", "import sys; from handsyn.atomic import atomic_write_text;"
                    " atomic_write_text(sys.argv[1], ''.join(f'{i},{i * i}\\n' for i in range(1000)))", str(out)],
                   check=True, env=env, timeout=60)
    assert _hidden(tmp_path) == []
    lines = out.read_text().splitlines()
    assert len(lines) == 1000 and lines[-1] == "999,998001"


def test_temps_of_live_writers_and_other_outputs_are_kept(tmp_path):
    live = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        dead = subprocess.Popen([sys.executable, "-c", "pass"])
        dead.wait()
        keep = [tmp_path / f".out.csv.handsyn-{live.pid}-abc123_x.csv",   # a live writer of this output
                tmp_path / f".other.csv.handsyn-{dead.pid}-abc123_x.csv",  # another output
                tmp_path / f".out.csv.handsyn-{dead.pid}-abc123_x.txt",    # another suffix
                tmp_path / ".out.csv.notes.csv"]                           # not ours
        gone = tmp_path / f".out.csv.handsyn-{dead.pid}-zz99aa_q.csv"
        for q in keep + [gone]:
            q.write_text("x")
        removed = remove_stale_temps(tmp_path / "out.csv")
        assert removed == [gone] and not gone.exists()
        assert all(q.exists() for q in keep)
        # a live pid whose temp has not been touched for longer than STALE_AFTER_S is a reused pid: removed
        old = time.time() - STALE_AFTER_S - 60
        os.utime(keep[0], (old, old))
        assert remove_stale_temps(tmp_path / "out.csv") == [keep[0]]
    finally:
        live.kill()
        live.wait()


def test_error_inside_removes_the_temp_and_keeps_the_old_output(tmp_path):
    out = tmp_path / "model.json"
    atomic_write_text(out, "old")
    with pytest.raises(RuntimeError):
        with atomic_path(out) as tmp:
            tmp.write_text("half")
            raise RuntimeError("boom")
    assert out.read_text() == "old" and _hidden(tmp_path) == []
