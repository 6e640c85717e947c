"""Human -> robot mappings: joint-to-joint (Olikkal et al.), synergy space (Eq. 8), fingertip vectors."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from conftest import shared_path
from scipy.optimize import minimize

from handsyn.errors import InputError
from handsyn.hand import HUMAN_ANGLES, HandState, angles_from_paper_posture
from handsyn.robots import MODELS_ENV, JointMapping, SynergyMapping, VectorRetargeting, load_robot

FIXTURE = Path(__file__).parent / "fixtures" / "robots" / "human_hand_video_every31.npz"


@pytest.fixture(scope="module")
def world():
    return np.load(FIXTURE)["world_landmarks"].astype(float)


def _angles(**deg):
    a = np.zeros(len(HUMAN_ANGLES))
    for k, v in deg.items():
        a[HUMAN_ANGLES.index(k)] = v
    return a


def test_joint_mapping_uses_the_50_percent_reference_and_scaling():
    spec = load_robot("mitra")
    m = JointMapping(spec, smoothing=1)
    half = _angles(**{f"{f}_{j}": 45.0 for f in ("index", "middle", "ring", "pinky") for j in ("mcp", "pip")},
                   thumb_mcp=45.0, thumb_ip=45.0)
    assert m.map_angles(half) == pytest.approx(spec.reference)              # 45 deg human = 50 % robot
    assert m.map_angles(2 * half) == pytest.approx(spec.upper)              # 90 deg = fully flexed
    assert m.map_angles(0 * half) == pytest.approx(spec.lower)              # open = extended
    only_index = _angles(index_mcp=90.0, index_pip=90.0)
    out = m.map_angles(only_index)
    assert out[1] == pytest.approx(spec.upper[1]) and out[2] < spec.reference[2]  # other digits extend


def test_moving_average_smooths_over_the_window():
    spec = load_robot("mitra")
    m = JointMapping(spec, smoothing=3)
    states = [HandState(np.zeros((21, 3)), _angles(index_mcp=v, index_pip=v)) for v in (0.0, 90.0, 30.0, 60.0)]
    outs = [m.map(s)[1] for s in states]
    raw = [JointMapping(spec, smoothing=1).map(s)[1] for s in states]
    assert outs[0] == pytest.approx(raw[0])
    assert outs[2] == pytest.approx(np.mean(raw[:3]))
    assert outs[3] == pytest.approx(np.mean(raw[1:4]))


def test_joint_mapping_on_real_landmarks_follows_the_fingers(world):
    spec = load_robot("mitra")
    m = JointMapping(spec, smoothing=1)
    st = [HandState.from_landmarks(w) for w in world]
    out = np.array([m.map(s) for s in st])
    human_ring = np.array([(s.angle("ring_mcp") + s.angle("ring_pip")) / 2 for s in st])
    assert np.corrcoef(out[:, 3], human_ring)[0, 1] > 0.999   # linear in the digit's mean flexion
    assert out[:, 3].max() - out[:, 3].min() > 0.5            # the ring finger really moves in this video (rad)


def test_synergy_mapping_eq8_is_exact_for_linear_pairs():
    """With paired postures related linearly and k = rank, B_r = Q C^+ reproduces every robot posture."""
    spec = load_robot("sr_fingers")
    rng = np.random.default_rng(0)
    H = rng.uniform(0, 90, size=(20, 11))
    M = rng.normal(size=(11, spec.n_joints)) * 0.01
    Q = H @ M + 0.1
    m = SynergyMapping(spec, n_synergies=11, smoothing=1).fit(H, Q)
    for h, q in zip(H, Q):
        assert m.map_posture(h) == pytest.approx(q, abs=1e-9)
    k2 = SynergyMapping(spec, n_synergies=2, smoothing=1).fit(H, Q)
    assert k2.robot_synergies_.shape == (spec.n_joints, 2)
    assert k2.explained_variance_ratio_.sum() < 1.0
    with pytest.raises(InputError, match=r"robot_postures must have shape \(20, 6\)"):
        SynergyMapping(spec).fit(H, Q[:, :3])
    with pytest.raises(InputError, match="n_synergies must be in 1..11"):
        SynergyMapping(spec, n_synergies=12).fit(H, Q)


def test_synergy_mapping_on_the_papers_gestures():
    from handsyn.synergies import synthetic_gesture_postures
    spec = load_robot("mitra")
    m = SynergyMapping.from_gestures(spec, n_synergies=6, smoothing=1)
    post = synthetic_gesture_postures()
    joint = JointMapping(spec, smoothing=1)
    err = [np.abs(m.map_posture(p) - np.clip(joint.map_angles(angles_from_paper_posture(p)), spec.lower,
                                              spec.upper)).max() for p in post.values()]
    assert np.mean(err) < 0.05           # rad: 6 synergies carry the 28 gestures' robot postures
    fist, open_ = m.map_posture(post["A"]), m.map_posture(post["5"])
    assert np.all(fist[1:] > open_[1:] + 0.8)   # fingers flex for A, extend for 5


@pytest.fixture(scope="module")
def allegro(request):
    import os
    old = os.environ.get(MODELS_ENV)
    os.environ[MODELS_ENV] = str(shared_path("robot_hands"))
    yield load_robot("allegro")
    if old is None:
        os.environ.pop(MODELS_ENV, None)
    else:
        os.environ[MODELS_ENV] = old


def test_vector_retargeting_reaches_the_optimum_on_real_frames(allegro, world):
    m = VectorRetargeting(allegro, regularization=0.0, iterations=30, tol=1e-6, ftol=1e-9)
    gaps, errs = [], []
    for w in world[::4]:
        target = m.human_vectors(w, "Right")
        q = m.solve(target, allegro.neutral)
        errs.append(m.last_error)
        # reference optimum: L-BFGS-B on the same objective, numeric gradients, from the same start
        res = minimize(lambda x: np.sum((m.robot_vectors(x) - target) ** 2), allegro.neutral, method="L-BFGS-B",
                       bounds=list(zip(allegro.lower, allegro.upper)))
        ours = np.sum((m.robot_vectors(q) - target) ** 2)
        gaps.append(ours - res.fun)
        assert allegro.within_limits(q)
    assert max(gaps) < 2e-4            # m^2: our Gauss-Newton matches (or beats) L-BFGS-B
    assert np.mean(errs) < 0.02        # mean fingertip-vector error below 2 cm


def test_vector_retargeting_mirrors_a_left_hand(allegro, world):
    m = VectorRetargeting(allegro)
    left = world[3] * np.array([-1.0, 1.0, 1.0])
    assert m.human_vectors(left, "Left") == pytest.approx(m.human_vectors(world[3], "Right"))


def test_vector_retargeting_warm_start_converges_on_a_held_pose(allegro, world):
    m = VectorRetargeting(allegro)
    st = HandState.from_landmarks(world[5], "Right")
    qs, errs = [], []
    for _ in range(8):
        qs.append(m.map(st))
        errs.append(m.last_error)
    assert all(b <= a + 1e-6 for a, b in zip(errs, errs[1:]))    # each frame starts where the last ended
    assert np.max(np.abs(qs[-1] - qs[-2])) < 0.02            # rad; what is left drifts along a flat valley


def test_hand_state_angles_agree_with_handsyn_hand_angles(world):
    """The loop's fused single-hand angles are the definitions of handsyn.hand.angles."""
    from handsyn.hand.angles import abduction_angles, flexion_angles, hand_pitch, paper_joint_angles
    for w in world:
        st = HandState.from_landmarks(w)
        ref = np.concatenate([flexion_angles(w), [hand_pitch(w)], abduction_angles(w)])
        assert st.angles_deg == pytest.approx(ref, abs=1e-9)
        assert st.paper_posture() == pytest.approx(paper_joint_angles(w), abs=1e-9)
    with pytest.raises(InputError, match="degenerate"):
        HandState.from_landmarks(np.zeros((21, 3)))
    with pytest.raises(InputError, match=r"shape \(21, 3\), got \(21, 2\)"):
        HandState.from_landmarks(np.zeros((21, 2)))


@pytest.mark.parametrize("name", ["allegro", "shadow"])
def test_analytic_tip_jacobian_matches_mujoco(name, allegro):
    """The vectorised hinge Jacobian (tendon-coupled Shadow distal joints included) equals MuJoCo's mj_jac."""
    spec = load_robot(name)
    m = VectorRetargeting(spec)
    rng = np.random.default_rng(1)
    for _ in range(3):
        q = rng.uniform(spec.lower, spec.upper)
        _, jac = m.kin.tips(q, m._tm, jacobian=True)
        m.kin.set_command(q, jacobians=True)
        ref = np.array([m.kin.point_jacobian(b, m.kin.point(b, o)) for b, o in zip(m.tip_bodies, m.tip_offsets)])
        assert jac == pytest.approx(ref, abs=1e-12)


@pytest.fixture()
def menagerie_models(monkeypatch):
    monkeypatch.setenv(MODELS_ENV, str(shared_path("robot_hands")))


@pytest.mark.parametrize("robot", ["allegro", "shadow", "leap_right"])
def test_the_robot_spreads_its_fingers_when_the_person_does(robot, menagerie_models):
    """Each spread joint's sign, from the robot's own kinematics: a person spreading bent fingers (5 -> 25 deg
    between neighbours) moves every pair of the robot's neighbouring fingertips apart (the shipped Allegro and
    Shadow maps once moved the index and ring towards the middle finger)."""
    from handsyn.robots.mimicry import RobotFingerDirections

    spec = load_robot(robot)
    directions, mapping = RobotFingerDirections(spec), JointMapping(spec, smoothing=1, jit=False)
    names = list(directions.digits)
    pairs = [(a, b) for a, b in (("index", "middle"), ("middle", "ring"), ("ring", "pinky")) if b in names]

    def gaps(spread_deg: float) -> np.ndarray:
        a = np.zeros(len(HUMAN_ANGLES))
        for f in ("index", "middle", "ring", "pinky"):
            for joint, deg in (("mcp", 45.0), ("pip", 45.0), ("dip", 30.0)):
                a[HUMAN_ANGLES.index(f"{f}_{joint}")] = deg
        for k in ("abd_index_middle", "abd_middle_ring", "abd_ring_pinky"):
            a[HUMAN_ANGLES.index(k)] = spread_deg
        tips = directions.points_at(np.clip(mapping.map_angles(a), spec.lower, spec.upper))[5::2]  # base, tip pairs
        return np.array([np.linalg.norm(tips[names.index(x)] - tips[names.index(y)]) for x, y in pairs])

    closed, spread = gaps(5.0), gaps(25.0)
    assert np.all(spread > closed + 0.004), f"{robot}: fingertip gaps {pairs} {closed} -> {spread} m"
