"""Shared fixtures. Tests that need ``../shared/data`` skip, saying why, when it is absent; the run ends by saying
how many skipped for that reason."""
from __future__ import annotations

import io
import json
import os
import zipfile
from pathlib import Path

import numpy as np
import pytest
from threadpoolctl import threadpool_limits

from handsyn.mujoco_gl import configure_gl

# a test module may import mujoco itself before any handsyn module that chooses the off-screen GL backend
configure_gl()

# One BLAS thread per test process: the suite runs two processes on two cores (pytest -n 2), and OpenBLAS
# threads spinning against each other made single tests 15x slower.
threadpool_limits(limits=1)

ROOT = Path(__file__).resolve().parents[1]
SHARED_DATA = Path(os.environ.get("HANDSYN_SHARED_DATA", ROOT.parent / "shared" / "data"))
FIXTURES = ROOT / "tests" / "fixtures"
SHREC17_FIXTURE = FIXTURES / "shrec17"   # 39 real SHREC'17 sequences in the original layout (see its SOURCE.md)
MISSING_DATA_REASON = "real data not available"


def shared_path(*parts: str) -> Path:
    """Path under ``../shared/data``; skips the calling test when it does not exist."""
    p = SHARED_DATA.joinpath(*parts)
    if not p.exists():
        pytest.skip(f"{MISSING_DATA_REASON}: {p} does not exist (../shared/data is only beside a dev checkout)")
    return p


def one_error_line(capsys) -> str:
    """The one ``handsyn: error:`` line a failed command printed on stderr (asserts there is exactly one)."""
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.startswith("handsyn: error: ")]
    assert len(lines) == 1, err
    return lines[0]



def rewrite_model_file(src: Path, dst: Path, edit_manifest=None, edit_arrays=None) -> Path:
    """A copy of a handsyn model file (manifest.json + arrays.npz) at ``dst`` with its manifest and / or arrays
    edited in place by the given functions (an array dropped by ``edit_arrays`` leaves the manifest's list too)."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        manifest = json.loads(zin.read("manifest.json"))
        if edit_manifest:
            edit_manifest(manifest)
        raw = zin.read("arrays.npz")
        if edit_arrays:
            arrays = dict(np.load(io.BytesIO(raw)))
            edit_arrays(arrays)
            manifest["arrays"] = [k for k in manifest["arrays"] if k in arrays]
            buf = io.BytesIO()
            np.savez(buf, **arrays)
            raw = buf.getvalue()
        zout.writestr("manifest.json", json.dumps(manifest))
        zout.writestr("arrays.npz", raw)
    return dst


@pytest.fixture
def shared_data() -> Path:
    """The ``../shared/data`` folder (skips when absent)."""
    return shared_path()


@pytest.fixture(scope="session")
def shrec17_root() -> Path:
    """The bundled SHREC'17 fixture folder (always present)."""
    return SHREC17_FIXTURE


def _skip_reason(report: pytest.TestReport) -> str:
    lr = report.longrepr
    return lr[2] if isinstance(lr, tuple) and len(lr) == 3 else str(lr)


def pytest_terminal_summary(terminalreporter, exitstatus, config) -> None:
    """Say how many tests skipped because ``../shared/data`` (or ``$HANDSYN_SHARED_DATA``) is missing."""
    skipped = {r.nodeid for r in terminalreporter.stats.get("skipped", [])
               if MISSING_DATA_REASON in _skip_reason(r)}
    terminalreporter.write_line(f"{len(skipped)} tests skipped for missing ../shared/data ({SHARED_DATA})")
