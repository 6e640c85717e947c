"""Every handsyn module that imports MuJoCo chooses the off-screen GL backend first.

MuJoCo reads ``MUJOCO_GL`` once, when it is first imported; a module imported on its own (the lazy package exports
make that the normal case) must therefore call :func:`handsyn.mujoco_gl.configure_gl` before ``import mujoco``, or
rendering on a machine without a display fails later with a windowed-GL error."""
from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"
MODULES = sorted(".".join(p.relative_to(SRC).with_suffix("").parts) for p in (SRC / "handsyn").rglob("*.py")
                 if re.search(r"^\s*(import mujoco|from mujoco)\b", p.read_text(encoding="utf-8"), re.M))


def _fresh(code: str) -> str:
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "DISPLAY", "PYOPENGL_PLATFORM")}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr[-2000:]
    return out.stdout.strip()


def test_the_probe_finds_the_mujoco_modules():
    assert {"handsyn.robots.kinematics", "handsyn.robots.dual_arm", "handsyn.sim.robot_sim"} <= set(MODULES)


@pytest.mark.parametrize("module", MODULES)
def test_module_sets_the_backend_before_mujoco_loads(module: str):
    expected = _fresh("from handsyn.mujoco_gl import configure_gl; print(configure_gl())")
    if not expected:
        pytest.skip("no off-screen GL library (EGL or OSMesa) on this machine: nothing to choose")
    got = _fresh(f"import os, {module}; print(os.environ.get('MUJOCO_GL', ''))")
    assert got == expected, f"{module} imported mujoco before choosing MUJOCO_GL"
