"""Shared fixtures. Tests that need ``../shared/data`` skip, saying why, when it is absent."""
from __future__ import annotations

import os
from pathlib import Path

import pytest
from threadpoolctl import threadpool_limits

# One BLAS thread per test process: the suite runs two processes on two cores (pytest -n 2), and OpenBLAS
# threads spinning against each other made single tests 15x slower.
threadpool_limits(limits=1)

ROOT = Path(__file__).resolve().parents[1]
SHARED_DATA = Path(os.environ.get("HANDSYN_SHARED_DATA", ROOT.parent / "shared" / "data"))


def shared_path(*parts: str) -> Path:
    """Path under ``../shared/data``; skips the calling test when it does not exist."""
    p = SHARED_DATA.joinpath(*parts)
    if not p.exists():
        pytest.skip(f"real data not available: {p} does not exist (../shared/data is only beside a dev checkout)")
    return p


@pytest.fixture
def shared_data() -> Path:
    """The ``../shared/data`` folder (skips when absent)."""
    return shared_path()
