"""Run by tests/test_ci_environment.py through ``make test PYTEST_ARGS=tests/_env_probe.py``: what the tests see."""
import os
from pathlib import Path


def test_home_is_empty_and_the_callers_ray_settings_are_gone():
    home = Path.home()
    assert str(home) != os.environ["HANDSYN_CANARY_HOME"]
    assert "handsyn-test-home" in home.name
    assert not (home / ".ray").exists()
    assert not [p for p in home.iterdir() if p.name not in (".cache", ".config")], list(home.iterdir())
    for k in ("RAY_AUTH_TOKEN", "RAY_AUTH_TOKEN_PATH", "RAY_ADDRESS", "HANDSYN_NO_JIT"):
        assert k not in os.environ, k
    assert os.environ["NUMBA_CACHE_DIR"].endswith("numba-cache")
