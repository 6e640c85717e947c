"""``handsyn robots serve``: quiet shutdown on SIGTERM / SIGINT, and no robot on the network without a token."""
from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from handsyn.cli.main import main
from handsyn.link import CommandClient, encode

SRC = Path(__file__).resolve().parents[1] / "src"


def _wait_for(path: Path, proc: subprocess.Popen, timeout: float = 60.0) -> str:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        if path.exists() and path.read_text().strip():
            return path.read_text().strip()
        if proc.poll() is not None:
            raise AssertionError(f"server exited early: {proc.communicate()}")
        time.sleep(0.05)
    proc.kill()
    raise AssertionError("server did not start")


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_serve_stops_quietly_on_a_signal_with_clients_connected(tmp_path, sig):
    """Silent, commanding and half-sent connections open when the signal comes: exit 0, the recording is complete
    and stderr holds no traceback (it used to hold one CancelledError traceback per open connection)."""
    port_file, record = tmp_path / "port", tmp_path / "served.mcap"
    env = {**os.environ, "PYTHONPATH": str(SRC) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    env.pop("HANDSYN_LINK_TOKEN", None)
    proc = subprocess.Popen([sys.executable, "-m", "handsyn", "robots", "serve", "mitra", "--port", "0",
                             "--port-file", str(port_file), "--record", str(record)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    try:
        port = int(_wait_for(port_file, proc))
        silent = [socket.create_connection(("127.0.0.1", port), timeout=5) for _ in range(3)]
        half = socket.create_connection(("127.0.0.1", port), timeout=5)
        half.sendall(encode({"v": 1, "type": "hello", "seq": 0, "t": 0.0}) + b'{"v":1,"type":"sta')
        client = CommandClient(f"tcp://127.0.0.1:{port}")
        client.send_joint_command(np.full(5, 0.3))
        assert client.status()["clients_now"] == 5
        proc.send_signal(sig)
        out, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 0, err
    assert "Traceback" not in err and "CancelledError" not in err, err
    assert "served 5 clients" in out
    assert record.exists()
    for s in silent + [half]:
        s.close()
    client.close()


def test_serve_refuses_a_network_bind_without_a_token(capsys, monkeypatch, tmp_path):
    monkeypatch.delenv("HANDSYN_LINK_TOKEN", raising=False)
    record = tmp_path / "never.mcap"
    assert main(["robots", "serve", "mitra", "--host", "0.0.0.0", "--port", "0", "--record", str(record),
                 "--duration", "3"]) == 2       # (a regression serves for 3 s instead of hanging the suite)
    err = capsys.readouterr().err
    assert err.startswith("handsyn: error: refusing to serve robot mitra on 0.0.0.0 without a token")
    assert "--insecure" in err and not record.exists()


@pytest.mark.parametrize("extra", [["--token", "s3cret"], ["--insecure"]])
def test_serve_on_the_network_with_a_token_or_insecure(capsys, caplog, monkeypatch, extra):
    monkeypatch.delenv("HANDSYN_LINK_TOKEN", raising=False)
    assert main(["robots", "serve", "mitra", "--host", "0.0.0.0", "--port", "0", "--duration", "0.2", *extra]) == 0
    assert "listening on tcp://0.0.0.0:" in capsys.readouterr().out
    warned = any("without a token" in rec.getMessage() for rec in caplog.records)
    assert warned == ("--insecure" in extra)
