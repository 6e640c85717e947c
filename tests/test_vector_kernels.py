"""The compiled vector retargeting (robots/_vector_kernels.py) against its references: MuJoCo's kinematics and the
NumPy + MuJoCo Levenberg-Marquardt solve, on every shipped vector robot and every frame of the bundled video."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest
from conftest import shared_path

from handsyn.errors import InputError
from handsyn.hand import HandState
from handsyn.jit import JIT_ENABLED
from handsyn.robots import MODELS_ENV, RobotKinematics, VectorRetargeting, load_robot
from handsyn.robots._vector_kernels import _HINGE, _unpack_tree, tree_fk, tree_points
from handsyn.robots.kinematic_tree import HINGE, KinematicTree, UnsupportedKinematics, tree_support

FIXTURE = Path(__file__).parent / "fixtures" / "human_hand_video_landmarks.npz"
VECTOR_ROBOTS = ("allegro", "shadow", "leap_right")      # the shipped robots with a `retarget` block


@pytest.fixture(scope="module")
def models_env():
    old = os.environ.get(MODELS_ENV)
    os.environ[MODELS_ENV] = str(shared_path("robot_hands"))
    yield
    if old is None:
        os.environ.pop(MODELS_ENV, None)
    else:
        os.environ[MODELS_ENV] = old


@pytest.fixture(scope="module")
def video():
    d = np.load(FIXTURE)
    return d["world"].astype(float), [str(h) for h in d["handedness"]]


def test_the_shipped_vector_robots_are_the_ones_tested():
    assert _HINGE == HINGE == int(mujoco.mjtJoint.mjJNT_HINGE)     # the kernels' joint code is MuJoCo's
    data = Path(__file__).resolve().parents[1] / "src" / "handsyn" / "robots" / "data"
    with_retarget = sorted(p.stem for p in data.glob("*.yaml") if load_robot(str(p)).retarget)
    assert with_retarget == sorted(VECTOR_ROBOTS)


@pytest.mark.parametrize("name", VECTOR_ROBOTS)
def test_compiled_kinematics_equal_mujoco_on_random_postures(name, models_env):
    """Every body's pose, every joint's anchor and axis (mj_kinematics), the fingertips and the model's sites with
    their Jacobians (mj_jac / mj_jacSite), at random commands inside and outside the limits."""
    spec = load_robot(name)
    kin = RobotKinematics(spec)
    m, d = kin.model, kin.data
    vr = VectorRetargeting(spec, kinematics=kin, jit=False)
    bodies = list(range(1, m.nbody)) + vr.tip_bodies + [int(m.site_bodyid[s]) for s in range(m.nsite)]
    offsets = np.vstack([np.zeros((m.nbody - 1, 3)), vr.tip_offsets, m.site_pos.reshape(-1, 3)])
    tree = KinematicTree.from_model(m, kin.transmission, kin.qpos0, bodies, offsets)
    assert tree.n_bodies == m.nbody - 1 and tree.n_joints == m.njnt
    for packed, plain in zip(_unpack_tree(*tree.packed()), tree.arrays()):   # the kernels' argument form
        np.testing.assert_array_equal(packed, plain)
    nb, nj, npt = tree.n_bodies, tree.n_joints, tree.n_points
    rng = np.random.default_rng(7)
    span = spec.upper - spec.lower
    for k in range(25):
        q = spec.lower + rng.uniform(-0.2, 1.2, spec.n_joints) * span if k else spec.neutral.copy()
        kin.set_command(q, jacobians=True)
        xpos, xquat, xmat = np.empty((nb, 3)), np.empty((nb, 4)), np.empty((nb, 3, 3))
        xanchor, xaxis = np.empty((nj, 3)), np.empty((nj, 3))
        tree_fk(*tree.arrays()[:8], q, xpos, xquat, xmat, xanchor, xaxis)
        np.testing.assert_allclose(xpos, d.xpos[tree.body_ids], rtol=0, atol=1e-12)
        np.testing.assert_allclose(xmat.reshape(nb, 9), d.xmat[tree.body_ids], rtol=0, atol=1e-12)
        np.testing.assert_allclose(xanchor, d.xanchor[tree.jnt_ids], rtol=0, atol=1e-12)
        np.testing.assert_allclose(xaxis, d.xaxis[tree.jnt_ids], rtol=0, atol=1e-12)
        pts, jac = np.empty((npt, 3)), np.empty((npt, 3, spec.n_joints))
        tree_points(*tree.arrays(), q, pts, jac)
        jacp = np.zeros((3, m.nv))
        for t, (b, o) in enumerate(zip(bodies, offsets)):
            p = kin.point(b, o)
            mujoco.mj_jac(m, d, jacp, None, p, b)
            np.testing.assert_allclose(pts[t], p, rtol=0, atol=1e-10)
            np.testing.assert_allclose(jac[t], jacp @ kin.transmission, rtol=0, atol=1e-10)
        for s in range(m.nsite):
            mujoco.mj_jacSite(m, d, jacp, None, s)
            t = m.nbody - 1 + len(vr.tip_bodies) + s
            np.testing.assert_allclose(pts[t], d.site_xpos[s], rtol=0, atol=1e-10)
            np.testing.assert_allclose(jac[t], jacp @ kin.transmission, rtol=0, atol=1e-10)


@pytest.mark.skipif(not JIT_ENABLED, reason="HANDSYN_NO_JIT is set: only the reference solve runs")
@pytest.mark.parametrize("name", VECTOR_ROBOTS)
def test_compiled_solve_equals_the_reference_on_every_video_frame(name, models_env, video):
    """621 frames warm-started from the previous one as in the loop: the same iteration count on every frame, the
    same commands to 1e-8 rad. Each frame's solve from the reference's own start agrees to 1e-12 rad; the chained gap
    is larger because a solve stopped by its tolerances keeps what differs in its start (flat valleys)."""
    spec = load_robot(name)
    fast, ref = VectorRetargeting(spec), VectorRetargeting(spec, jit=False)
    assert fast.jit and fast.fallback_reason is None and not ref.jit
    chained, same_start, iterations = [], [], []
    for w, h in zip(*video):
        st = HandState.from_landmarks(w, handedness=h)
        one = fast.solve(ref.human_vectors(w, h), ref.q)     # the solve alone, from the reference's start
        qf, qr = fast.map(st), ref.map(st)
        same_start.append(np.max(np.abs(one - qr)))
        chained.append(np.max(np.abs(qf - qr)))
        assert fast.last_iterations == ref.last_iterations and fast.last_evaluations == ref.last_evaluations
        assert fast.last_error == pytest.approx(ref.last_error, abs=1e-10)
        assert spec.within_limits(qf)
        iterations.append(ref.last_iterations)
    assert max(same_start) <= 1e-12
    assert max(chained) <= 1e-8
    assert max(iterations) > min(iterations)          # early stops and longer solves both exercised


@pytest.mark.skipif(not JIT_ENABLED, reason="HANDSYN_NO_JIT is set: only the reference solve runs")
def test_compiled_map_mirrors_and_rejects_like_the_reference(models_env, video):
    spec = load_robot("allegro")
    fast, ref = VectorRetargeting(spec), VectorRetargeting(spec, jit=False)
    w = video[0][40]
    left = HandState(w * np.array([-1.0, 1.0, 1.0]), np.zeros(1), handedness="Left")
    np.testing.assert_allclose(fast.map(left), ref.map(left), rtol=0, atol=1e-10)
    q = fast.q.copy()
    flat = HandState(np.zeros((21, 3)), np.zeros(1), handedness="Right")
    for m in (fast, ref):
        with pytest.raises(InputError, match="degenerate"), np.errstate(invalid="ignore"):
            m.map(flat)
    np.testing.assert_array_equal(fast.q, q)           # a rejected frame leaves the warm start alone
    with pytest.raises(InputError, match=r"shape \(21, 3\)"):
        fast.map(HandState(np.zeros((20, 3)), np.zeros(1)))
    with pytest.raises(InputError, match=r"target must have shape \(4, 3\)"):
        fast.solve(np.zeros((3, 3)), spec.neutral)


_TWO_FINGER_MJCF = """
<mujoco>
  <compiler angle="radian"/>
  <worldbody>
    <body name="base" pos="0 0 0.1" {base}>
      <geom size="0.01"/>
      {joint}
      <body name="index" pos="0.02 0 0.05">
        <joint name="i0" axis="1 0 0" range="-1 1"/>
        <geom size="0.01"/>
        <body name="index_tip" pos="0 0 0.04"><joint name="i1" axis="1 0 0" range="0 1.5"/><geom size="0.01"/></body>
      </body>
      <body name="middle" pos="0 0 0.05">
        <joint name="m0" axis="0 1 0" range="-1 1"/>
        <geom size="0.01"/>
        <body name="middle_tip" pos="0 0 0.04"><joint name="m1" axis="1 0 0" range="0 1.5"/><geom size="0.01"/></body>
      </body>
      <body name="side" pos="-0.02 0.01 0.05"><geom size="0.01"/></body>
    </body>
  </worldbody>
  <actuator>
    <position name="i0" joint="i0" ctrlrange="-1 1"/><position name="i1" joint="i1" ctrlrange="0 1.5"/>
    <position name="m0" joint="m0" ctrlrange="-1 1"/><position name="m1" joint="m1" ctrlrange="0 1.5"/>
  </actuator>
</mujoco>
"""

_TWO_FINGER_YAML = """
name: two_finger
handedness: right
mjcf: {path: two.xml}
joints:
  - {name: i0, lower: -1, upper: 1, velocity: 2}
  - {name: i1, lower: 0, upper: 1.5, velocity: 2}
  - {name: m0, lower: -1, upper: 1, velocity: 2}
  - {name: m1, lower: 0, upper: 1.5, velocity: 2}
neutral: {"*": 0.0}
retarget:
  origin: {body: base}
  frame:
    index: {landmark: 5, body: index}
    middle: {landmark: 9, body: middle}
    side: {landmark: 13, body: side}
  tips:
    - {landmark: 8, body: index_tip, offset: [0, 0, 0.02]}
    - {landmark: 12, body: middle_tip, offset: [0, 0, 0.02]}
"""


def _two_finger_robot(folder: Path, mocap_base: bool):
    """A two-finger hand on a base body that is a mocap body (``mocap_base``) or a plain one."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "two.xml").write_text(_TWO_FINGER_MJCF.format(base='mocap="true"' if mocap_base else "", joint=""))
    (folder / "two.yaml").write_text(_TWO_FINGER_YAML)
    return load_robot(str(folder / "two.yaml"))


def test_tree_support_names_what_cannot_be_compiled():
    ball = mujoco.MjModel.from_xml_string(_TWO_FINGER_MJCF.format(base="", joint='<joint name="wrist" type="ball"/>'))
    tip = mujoco.mj_name2id(ball, mujoco.mjtObj.mjOBJ_BODY, "index_tip")
    assert tree_support(ball, [tip]) == "joint 'wrist' of body 'base' is a mjJNT_BALL joint (hinge/slide only)"
    with pytest.raises(UnsupportedKinematics, match="BALL"):
        KinematicTree.from_model(ball, np.zeros((ball.nq, 4)), np.zeros(ball.nq), [tip], np.zeros((1, 3)))
    mocap = mujoco.MjModel.from_xml_string(_TWO_FINGER_MJCF.format(base='mocap="true"', joint=""))
    assert tree_support(mocap, [tip]) == "body 'base' is a mocap body"
    plain = mujoco.MjModel.from_xml_string(_TWO_FINGER_MJCF.format(base="", joint=""))
    assert tree_support(plain, [tip]) is None


@pytest.mark.skipif(not JIT_ENABLED, reason="HANDSYN_NO_JIT is set: only the reference solve runs")
def test_a_robot_the_kernels_cannot_represent_falls_back_to_the_reference(tmp_path, caplog, video):
    """Tips on a mocap body (its pose is MjData.mocap_pos, set at run time): the reference solve, a logged reason."""
    spec = _two_finger_robot(tmp_path / "mocap", mocap_base=True)
    with caplog.at_level("WARNING", logger="handsyn.robots.mapping.vector"):
        m = VectorRetargeting(spec)
    assert not m.jit and m.tree is None
    assert m.fallback_reason == "body 'base' is a mocap body"
    assert "runs the reference (uncompiled) solve: body 'base' is a mocap body" in caplog.text
    ref = VectorRetargeting(spec, jit=False)
    plain = VectorRetargeting(_two_finger_robot(tmp_path / "plain", mocap_base=False))
    assert plain.jit and plain.fallback_reason is None     # the same hand on a plain base compiles
    plain_ref = VectorRetargeting(plain.spec, jit=False)
    for w, h in zip(video[0][:60], video[1][:60]):
        st = HandState.from_landmarks(w, handedness=h)
        np.testing.assert_array_equal(m.map(st), ref.map(st))
        np.testing.assert_allclose(plain.map(st), plain_ref.map(st), rtol=0, atol=1e-10)
        assert plain.last_iterations == plain_ref.last_iterations


def test_no_jit_switch_runs_the_reference_solve_without_numba(models_env):
    shared_path("robot_hands", "wonik_allegro")
    code = ("import sys, numpy as np; from handsyn.robots import VectorRetargeting, load_robot; "
            "from handsyn.hand import HandState; "
            "d = np.load(sys.argv[1]); m = VectorRetargeting(load_robot('allegro')); assert not m.jit; "
            "q = m.map(HandState.from_landmarks(d['world'][0].astype(float), 'Right')); "
            "assert np.all(np.isfinite(q)) and m.last_iterations >= 1; "
            "assert 'numba' not in sys.modules, 'numba imported'")
    env = {"HANDSYN_NO_JIT": "1", "PYTHONPATH": str(Path(__file__).parents[1] / "src")}
    r = subprocess.run([sys.executable, "-c", code, str(FIXTURE)], env={**os.environ, **env}, capture_output=True,
                       text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
