"""``make test`` (and so ``.ci/run``) runs the tests with an empty HOME: a Ray token, a cache or a config file left
in a developer's home folder cannot make them pass (issue 18: a ``~/.ray/auth_token`` once hid a missing step)."""
from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def test_make_test_gives_the_tests_an_empty_home(tmp_path):
    if not (ROOT / ".venv" / ".handsyn-installed").is_file():
        pytest.skip("make setup has not run in this checkout (no .venv/.handsyn-installed)")
    if shutil.which("make") is None:
        pytest.skip("no make on this machine")
    canary = tmp_path / "home"
    (canary / ".ray").mkdir(parents=True)
    (canary / ".ray" / "auth_token").write_text("a-token-that-must-not-be-seen\n")
    env = dict(os.environ, HOME=str(canary), HANDSYN_CANARY_HOME=str(canary), RAY_AUTH_TOKEN="x",
               RAY_ADDRESS="127.0.0.1:1", HANDSYN_NO_JIT="1")
    for k in ("MAKEFLAGS", "MAKELEVEL", "MFLAGS", "PYTEST_XDIST_WORKER", "PYTEST_CURRENT_TEST"):
        env.pop(k, None)
    proc = subprocess.run(["make", "-s", "-C", str(ROOT), "test",
                           "PYTEST_ARGS=tests/_env_probe.py -q -p no:cacheprovider -p no:randomly"],
                          env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-2000:]
    assert "1 passed" in proc.stdout
    home = proc.stdout.split("HOME=", 1)[1].split()[0]
    assert not Path(home).exists()                # removed afterwards
