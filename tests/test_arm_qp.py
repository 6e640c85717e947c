"""The arm's palm-pose QP compiled (robots/arm_qp_numba.py) against its reference (MuJoCo's Jacobians + DAQP).

The box QP alone against DAQP on random problems (cold and warm starts, collapsed bounds); the whole control step
of :class:`ArmPoseIK` on the test arm (tests/fixtures, no shared data) and on the shipped iiwa_mitra and
dual_iiwa_mitra arms driven by a real MSRAction3D skeleton, with targets beyond reach (bounds active): the same
joint velocities to 1e-9 rad/s, the same limit flags, the same errors.
"""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import FIXTURES, shared_path

from handsyn.errors import InputError
from handsyn.jit import jit_enabled
from handsyn.robots import MODELS_ENV
from handsyn.robots.arm_hand import ArmHandModel, side_models
from handsyn.robots.arm_hand_spec import load_arm_hand
from handsyn.robots.arm_qp import ArmPoseIK, rotation_error
from handsyn.robots.arm_qp_numba import QP_OK, box_qp_kernel, rotation_error_kernel

compiled_only = pytest.mark.skipif(not jit_enabled(), reason="HANDSYN_NO_JIT: no compiled kernel to compare")
TOL = 1e-9   # rad/s


def _daqp(H, f, lo, hi):
    daqp = pytest.importorskip("daqp")
    n = f.size
    x, _, flag, _ = daqp.solve(H, f, np.zeros((0, n)), hi, lo, np.zeros(n, dtype=np.int32))
    assert flag >= 1
    return np.clip(x, lo, hi)


def _assert_same(a, b, what: str = "") -> None:
    assert np.abs(a.velocity - b.velocity).max() < TOL, what
    np.testing.assert_allclose(a.posture, b.posture, rtol=0, atol=TOL)
    assert a.at_position_limit == b.at_position_limit and a.at_velocity_limit == b.at_velocity_limit, what
    assert a.position_error == pytest.approx(b.position_error, abs=1e-9)
    if np.isnan(b.orientation_error_deg):
        assert np.isnan(a.orientation_error_deg)
    else:
        assert a.orientation_error_deg == pytest.approx(b.orientation_error_deg, abs=1e-6)


def test_box_qp_equals_daqp_cold_and_warm_with_collapsed_bounds():
    rng = np.random.default_rng(7)
    worst, n_active, iters = 0.0, 0, []
    active = np.zeros(7, dtype=np.int64)
    for k in range(400):
        n = 7
        A = rng.normal(size=(6, n)) * rng.uniform(0.1, 2)
        H = A.T @ A + 1e-3 * np.eye(n)            # as the arm's: rank 6 + the small posture weight
        f = rng.normal(size=n) * rng.uniform(0.1, 30)
        lo = -rng.uniform(0, 2, n)
        hi = rng.uniform(0, 2, n)
        if k % 5 == 0:
            j = rng.integers(n)
            lo[j] = hi[j] = 0.0                  # a joint at a collapsed bound (at its limit)
        if k % 2 == 0:
            active[:] = rng.integers(-1, 2, n)   # a wrong warm start: the method still finds the minimiser
        x = np.empty(n)
        it, st = box_qp_kernel(H, f, lo, hi, active, x, 100)
        assert st == QP_OK
        ref = _daqp(H, f, lo, hi)
        worst = max(worst, float(np.abs(x - ref).max()))
        assert np.all(x >= lo) and np.all(x <= hi)
        n_active += int(np.any(active != 0))
        iters.append(it)
    assert worst < TOL, worst
    assert n_active > 300          # the bounds were active in most problems
    assert max(iters) <= 40     # a few changes of the active set per bound (n = 7), far from the cap of 100


def test_box_qp_refuses_a_matrix_that_is_not_positive_definite():
    H = np.diag([1.0, -1.0])
    x = np.empty(2)
    _, st = box_qp_kernel(H, np.array([1.0, 1.0]), -np.ones(2), np.ones(2), np.zeros(2, dtype=np.int64), x, 50)
    assert st != QP_OK


def test_rotation_error_kernel_is_mujocos():
    rng = np.random.default_rng(2)
    out = np.empty(3)
    for k in range(200):
        A, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        B, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        A *= np.sign(np.linalg.det(A))
        B *= np.sign(np.linalg.det(B))
        if k % 10 == 0:
            B = A.copy()                               # no rotation at all
        rotation_error_kernel(A, B, out)
        np.testing.assert_allclose(out, rotation_error(A, B), rtol=0, atol=1e-12)


@pytest.fixture(scope="module")
def arm6():
    return ArmHandModel(load_arm_hand(FIXTURES / "robots" / "arm6" / "arm6_mitra.yaml"))


def _random_cases(model: ArmHandModel, n: int, seed: int):
    """Postures inside the limits (a third with joints 5 mrad from a limit), targets near and far beyond reach,
    position-only / palm-frame / finger-axis goals."""
    rng = np.random.default_rng(seed)
    sp = model.spec
    lo, hi = sp.robot.lower[sp.arm_slice], sp.robot.upper[sp.arm_slice]
    for k in range(n):
        cmd = sp.robot.neutral.copy()
        q = rng.uniform(lo, hi)
        if k % 3 == 0:
            q = np.where(rng.random(q.size) < 0.3, lo + 0.005, q)
        cmd[sp.arm_slice] = q
        reach = model.reach * (rng.uniform(1.5, 3.0) if k % 4 == 0 else rng.uniform(0.2, 1.0))
        d = rng.normal(size=3)
        tg = model.shoulder + reach * d / np.linalg.norm(d)
        kw = {}
        if k % 3 == 1:
            Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
            kw = {"frame": Q * np.sign(np.linalg.det(Q))}
        elif k % 3 == 2:
            kw = {"axis": rng.normal(size=3)}
        yield cmd, tg, kw


@compiled_only
def test_compiled_step_equals_daqp_on_the_test_arm(arm6):
    fast, ref = ArmPoseIK(arm6), ArmPoseIK(arm6, solver="daqp")
    mj = ArmPoseIK(arm6, jacobians="mujoco")         # MuJoCo's Jacobians, the compiled QP
    assert fast.compiled and not ref.compiled and not mj.compiled
    vel_bound = 0
    for cmd, tg, kw in _random_cases(arm6, 240, seed=3):
        a, b = fast.step(cmd, tg, 1 / 30, **kw), ref.step(cmd, tg, 1 / 30, **kw)
        _assert_same(a, b, str(kw))
        _assert_same(mj.step(cmd, tg, 1 / 30, **kw), b, str(kw))
        vel_bound += b.at_velocity_limit
    assert vel_bound > 40       # far targets: the velocity bounds were active


@compiled_only
def test_compiled_step_reaches_and_stretches_as_the_reference(arm6):
    """Whole trajectories, each on its own output: a reachable palm pose, then a target 3 m away."""
    frame = np.column_stack([[0, -1, 0], [1, 0, 0], [0, 0, 1.0]])
    for tg, kw in ((arm6.shoulder + np.array([0.45, 0.2, 0.1]), {"frame": frame}),
                   (arm6.shoulder + np.array([3.0, 0.0, 0.0]), {})):
        runs = []
        for ik in (ArmPoseIK(arm6), ArmPoseIK(arm6, solver="daqp")):
            cmd = arm6.spec.robot.neutral.copy()
            for _ in range(90):
                st = ik.step(cmd, tg, 1 / 30, **kw)
                cmd[arm6.spec.arm_slice] = st.posture
            runs.append((cmd, st))
        np.testing.assert_allclose(runs[0][0], runs[1][0], rtol=0, atol=1e-8)
        assert runs[0][1].position_error == pytest.approx(runs[1][1].position_error, abs=1e-8)


def test_settings_reach_the_compiled_step_and_are_checked(arm6):
    ik = ArmPoseIK(arm6, substeps=2)
    ik.nu = 3.0
    ik.max_speed = 1.0
    assert ik.substeps == 2 and ik.nu == 3.0 and ik.max_speed == 1.0 and ik._reals[6] == 3.0
    ik.posture = arm6.spec.arm.reference + 0.1
    np.testing.assert_allclose(ik.posture, arm6.spec.arm.reference + 0.1)
    ref = ArmPoseIK(arm6, substeps=2, nu=3.0, max_speed=1.0, solver="daqp")
    ref.posture = arm6.spec.arm.reference + 0.1
    cmd = arm6.spec.robot.neutral.copy()
    tg = arm6.shoulder + np.array([0.5, -0.3, 0.2])
    _assert_same(ik.step(cmd, tg, 1 / 30), ref.step(cmd, tg, 1 / 30))
    with pytest.raises(InputError, match="substeps"):
        ik.substeps = 0
    with pytest.raises(InputError, match="reference posture"):
        ik.posture = np.zeros(2)
    with pytest.raises(InputError, match="unknown arm QP solver"):
        ArmPoseIK(arm6, solver="osqp")
    with pytest.raises(InputError, match="jacobians"):
        ArmPoseIK(arm6, jacobians="numeric")
    with pytest.raises(InputError, match="control step"):
        ik.step(cmd, tg, 1.0)                            # nu * dt / substeps > 1


def test_non_finite_goals_take_the_reference_path(arm6):
    ik = ArmPoseIK(arm6)
    cmd = arm6.spec.robot.neutral.copy()
    st = ik.step(cmd, arm6.shoulder + np.array([0.4, 0.0, 0.0]), 1 / 30, frame=np.full((3, 3), np.nan))
    assert arm6.spec.arm.within_limits(st.posture)
    with pytest.raises(InputError, match="palm target"):
        ik.step(cmd, np.array([np.nan, 0, 0]), 1 / 30)


def _msr_targets(model: ArmHandModel, side: str, far: float):
    """Palm targets of a real MSRAction3D recording (high arm wave, subject 1) for one arm, every other frame pushed
    ``far`` times as far from the robot's shoulder (beyond reach: the bounds become active)."""
    from handsyn.body.recording import read_recording
    from handsyn.robots.arm_teleop import ArmTargets

    f = shared_path("kinect_skeletons", "MSRAction3D", "real_world_coordinates", "a01_s01_e01_skeleton3D.txt")
    rec = read_recording(f)
    at = ArmTargets(model, rec.joint_names, side=side)
    out = []
    for k, j in enumerate(rec.joints):
        t = at.update(j, 1 / 15)
        if t is None:
            continue
        pos = t.position if k % 2 else model.shoulder + far * (t.position - model.shoulder)
        out.append((pos, {"axis": t.axis} if t.axis is not None else {}))
    assert len(out) > 20
    return out


@compiled_only
@pytest.mark.parametrize("robot", ["iiwa_mitra", "dual_iiwa_mitra"])
def test_compiled_step_equals_daqp_on_real_arm_postures(monkeypatch, robot):
    monkeypatch.setenv(MODELS_ENV, os.pathsep.join([str(shared_path("robot_hands")), str(shared_path("robot_arms"))]))
    spec = load_arm_hand(robot)
    models = side_models(spec)
    cmd = spec.robot.safe.copy()
    iks = [(ArmPoseIK(m), ArmPoseIK(m, solver="daqp")) for m in models]
    seqs = [_msr_targets(m, "right" if len(models) == 1 else ("left", "right")[i], far=2.5)
            for i, m in enumerate(models)]
    n_vel, n_steps, iters = 0, 0, []
    for k in range(min(len(s) for s in seqs)):
        for m, (fast, ref), seq in zip(models, iks, seqs):
            tg, kw = seq[k]
            assert fast.compiled
            a, b = fast.step(cmd, tg, 1 / 15, **kw), ref.step(cmd, tg, 1 / 15, **kw)
            _assert_same(a, b, f"{robot} frame {k}")
            n_vel += b.at_velocity_limit
            n_steps += 1
            iters.append(fast.qp_iterations)
            cmd[m.spec.arm_slice] = b.posture                 # the postures the reference drives the arm through
            assert spec.robot.within_limits(cmd)
    assert n_vel > n_steps // 4, (n_vel, n_steps)            # beyond reach: velocity bounds active
    assert np.median(iters) <= 5 * 3     # per step of 3 substeps, though the target jumps near / far every step


def test_no_jit_runs_the_reference():
    code = ("import sys, numpy as np\n"
            "from handsyn.robots.arm_hand import ArmHandModel\n"
            "from handsyn.robots.arm_hand_spec import load_arm_hand\n"
            "from handsyn.robots.arm_qp import ArmPoseIK\n"
            "m = ArmHandModel(load_arm_hand(sys.argv[1]))\n"
            "ik = ArmPoseIK(m); assert not ik.compiled\n"
            "st = ik.step(m.spec.robot.neutral.copy(), m.shoulder + np.array([0.4, 0.1, 0.0]), 1 / 30)\n"
            "assert np.all(np.isfinite(st.velocity)) and np.abs(st.velocity).max() > 0\n"
            "assert 'numba' not in sys.modules, 'numba imported'")
    env = {"HANDSYN_NO_JIT": "1", "PYTHONPATH": str(Path(__file__).parents[1] / "src")}
    r = subprocess.run([sys.executable, "-c", code, str(FIXTURES / "robots" / "arm6" / "arm6_mitra.yaml")],
                       env={**os.environ, **env}, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
