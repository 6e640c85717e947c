"""Compiled per-frame kernels against their NumPy references, on every frame of the bundled video's landmarks.

The references are the library's own NumPy functions (``all_joint_angles``, ``StaticRuleRecognizer.predict``,
``SparseSynergyReconstructor.encode`` on the full Eq. 1 profile); the kernels share no code with them.
"""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from handsyn.errors import InputError
from handsyn.gestures import StaticRuleRecognizer
from handsyn.gestures._kernels import FrameRuleRecognizer
from handsyn.gestures.dynamic.hmm import DiscreteHMM, HMMBank
from handsyn.hand import HUMAN_ANGLES, HandAngles, HandState
from handsyn.jit import JIT_ENABLED
from handsyn.robots import RobotCommander, SafetyFilter, load_robot
from handsyn.robots.mapping import JointMapping, SynergyMapping
from handsyn.robots.qp_ik import RecurrentNetworkSolver
from handsyn.robots.qp_ik_numba import network_solve_numba
from handsyn.runtime import FramePipeline
from handsyn.synergies import PostureCoder, default_reconstructor
from handsyn.synergies._feature_sign import RANK_TOL, _certified_solve, feature_sign_kernel
from handsyn.synergies.sparse import solve_l1_gram

FIXTURE = Path(__file__).parent / "fixtures" / "human_hand_video_landmarks.npz"

pytestmark = pytest.mark.skipif(not JIT_ENABLED, reason="HANDSYN_NO_JIT is set: only the NumPy path runs")


@pytest.fixture(scope="module")
def video():
    d = np.load(FIXTURE)
    return {"world": d["world"].astype(float), "image": d["image"].astype(float),
            "hand": [str(h) for h in d["handedness"]], "size": tuple(int(v) for v in d["image_size"])}


def test_angles_equal_the_numpy_reference(video):
    angles = HandAngles()
    assert angles.jit and not HandAngles(jit=False).jit
    for w, h in zip(video["world"], video["hand"]):
        fast, ref = angles.state(w, h), HandState.from_landmarks(w, handedness=h)
        np.testing.assert_allclose(fast.angles_deg, ref.angles_deg, rtol=0, atol=1e-10)
        assert fast.handedness == h


def test_angles_raise_the_same_errors():
    lm = np.random.default_rng(0).normal(size=(21, 3))
    for bad, msg in ((lm[:20], "shape"), (np.where(np.arange(63).reshape(21, 3) == 4, np.nan, lm), "NaN"),
                     (np.zeros((21, 3)), "degenerate")):
        with pytest.raises(InputError, match=msg):
            HandAngles().state(bad)
        with pytest.raises(InputError, match=msg):
            HandAngles().angles(bad)
        with pytest.raises(InputError, match=msg):
            HandState.from_landmarks(bad)


def test_gestures_equal_on_every_frame(video):
    fast, ref = FrameRuleRecognizer(), StaticRuleRecognizer()
    want = ref.predict(video["image"], video["size"])
    got = [fast.predict_one(im, video["size"]) for im in video["image"]]
    assert list(want) == got
    assert len(set(got)) >= 3                       # the video moves through several gestures
    # isotropic landmarks (no image size), and a frame with NaN: the reference's answer, "unknown"
    px = video["image"][::50] * np.array([1280.0, 720.0, 1280.0])
    assert [fast.predict_one(p) for p in px] == list(ref.predict(px))
    assert fast.predict_one(np.full((21, 3), np.nan), video["size"]) == "unknown"


def test_gesture_table_covers_every_rule_cue():
    """Every table entry is the reference's answer for those cues (not only the cues the video reaches)."""
    fast, ref = FrameRuleRecognizer(), StaticRuleRecognizer()
    for rule in ref.rules:
        cues = np.array([c if c >= 0 else 1 for c in rule.cues])
        cues[0] = 2 if rule.cues[0] == 2 else 0
        mm = ref.mismatch(cues[None])[0]
        code = 0
        for k, radix in enumerate((3, 3, 3, 3, 3, 3, 2)):
            code = code * radix + (cues[k] // 2 if k == 0 else cues[k])
        assert fast._table[code] == ref.rules[int(np.argmin(mm))].gesture


def test_synergy_posture_equals_the_full_profile_path(video):
    coder = PostureCoder(default_reconstructor())
    fast_code = ref_code = None
    for w in video["world"]:
        p = HandState.from_landmarks(w).paper_posture()
        fast, fast_code = coder.code(p, fast_code)
        ref, ref_code = coder.reference(p, ref_code)
        np.testing.assert_allclose(fast, ref, rtol=0, atol=1e-8)
        np.testing.assert_allclose(fast_code, ref_code, rtol=0, atol=1e-9)
        assert coder.last_kkt_violation <= 1e-10


def test_feature_sign_kernel_on_a_random_bank_matches_the_reference():
    """Beyond the live bank: random banks, including a rank-deficient one (the null-step branch)."""
    rng = np.random.default_rng(3)
    for n_bank, d, rank in ((20, 60, 20), (25, 40, 10)):
        B = rng.normal(size=(rank, d))
        B = np.vstack([B, rng.normal(size=(n_bank - rank, rank)) @ B]) if n_bank > rank else B
        g = rng.normal(size=d)
        G, b = B @ B.T, B @ g
        gamma = 0.05 * 2 * np.abs(b).max()
        ref = solve_l1_gram(G, b, g @ g, gamma, jit=False)
        via_api = solve_l1_gram(G, b, g @ g, gamma)             # the compiled path behind the public API
        assert via_api.objective == pytest.approx(ref.objective, rel=1e-9) and via_api.converged
        x = np.zeros(n_bank)
        _, viol = feature_sign_kernel(np.ascontiguousarray(G), b, gamma, x, 1e-10, 50 * n_bank + 100)
        obj = lambda c: np.abs(c).sum() + np.sum((c @ B - g) ** 2) / gamma   # noqa: E731
        assert obj(x) == pytest.approx(ref.objective, rel=1e-9)
        if rank == n_bank:                                # unique optimum
            np.testing.assert_allclose(x, ref.coef, atol=1e-9)
        assert viol <= 1e-9


@pytest.mark.parametrize("robot,mapping", [("mitra", "joint"), ("mitra", "synergy")])
def test_pipeline_commands_and_gestures_equal_the_numpy_path(video, robot, mapping):
    fast, ref = FramePipeline(robot, mapping, jit=True), FramePipeline(robot, mapping, jit=False)
    assert fast.jit and not ref.jit
    for w, im, h in zip(video["world"], video["image"], video["hand"]):
        a = fast.process(w, im, 1 / 30, h, video["size"])
        b = ref.process(w, im, 1 / 30, h, video["size"])
        assert a.ok and b.ok and a.gesture == b.gesture
        np.testing.assert_allclose(a.command, b.command, rtol=0, atol=1e-12)
    assert fast.bad_frames == ref.bad_frames == 0


@pytest.mark.parametrize("mapping", ["joint", "synergy"])
def test_pipeline_without_gestures_or_synergies_equals_the_numpy_path(video, mapping):
    """The compiled pipeline's optional stages: without the recogniser and the synergy reconstruction the
    commands still equal the NumPy path's (the mapping then reads the measured paper joints)."""
    kw = {"gestures": False, "synergies": False}
    fast, ref = FramePipeline("mitra", mapping, jit=True, **kw), FramePipeline("mitra", mapping, jit=False, **kw)
    for w, im, h in list(zip(video["world"], video["image"], video["hand"]))[:150]:
        a = fast.process(w, im, 1 / 30, h, video["size"])
        b = ref.process(w, im, 1 / 30, h, video["size"])
        assert a.ok and b.ok and a.gesture is b.gesture is None and a.posture_deg is b.posture_deg is None
        np.testing.assert_allclose(a.command, b.command, rtol=0, atol=1e-12)
    assert set(fast.timer.summary()) == set(ref.timer.summary()) == {"angles", "mapping"}


def test_no_jit_switch_never_imports_numba():
    code = ("import sys; import numpy as np; from handsyn.runtime import FramePipeline\n"
            "for m in ('joint', 'synergy'):\n"
            "    p = FramePipeline('mitra', m); assert not p.jit\n"
            "    w = np.load(sys.argv[1])['world'][0].astype(float)\n"
            "    assert p.process(w, None, 1 / 30).ok\n"
            "assert 'numba' not in sys.modules, 'numba imported'")
    env = {"HANDSYN_NO_JIT": "1", "PYTHONPATH": str(Path(__file__).parents[1] / "src")}
    r = subprocess.run([sys.executable, "-c", code, str(FIXTURE)], env={**os.environ, **env}, capture_output=True,
                       text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]


def test_no_jit_switch_reaches_the_compiled_qp_network():
    """robots/qp_ik_numba.py compiles through handsyn.jit: with HANDSYN_NO_JIT it is the NumPy solver itself (the
    same answer, numba never imported); with jit on, the compiled network agrees with it."""
    code = ("import sys; import numpy as np\n"
            "from handsyn.robots.qp_ik import RecurrentNetworkSolver\n"
            "from handsyn.robots.qp_ik_numba import network_solve_numba\n"
            "rng = np.random.default_rng(1); J = rng.normal(size=(3, 7)); rdot = rng.normal(size=3)\n"
            "lo, hi = -np.ones(7), np.ones(7)\n"
            "a, b = network_solve_numba(J, rdot, lo, hi), RecurrentNetworkSolver().solve(J, rdot, lo, hi)\n"
            "assert a.feasible and np.array_equal(a.velocity, b.velocity)\n"
            "assert 'numba' not in sys.modules, 'numba imported'")
    env = {"HANDSYN_NO_JIT": "1", "PYTHONPATH": str(Path(__file__).parents[1] / "src")}
    r = subprocess.run([sys.executable, "-c", code], env={**os.environ, **env}, capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    rng = np.random.default_rng(1)
    J, rdot, lo, hi = rng.normal(size=(3, 7)), rng.normal(size=3), -np.ones(7), np.ones(7)
    fast, ref = network_solve_numba(J, rdot, lo, hi), RecurrentNetworkSolver().solve(J, rdot, lo, hi)
    assert fast.feasible and ref.feasible
    np.testing.assert_allclose(fast.velocity, ref.velocity, rtol=0, atol=1e-9)


def test_compiled_safety_filter_equals_the_reference_on_hostile_targets():
    spec = load_robot("mitra")
    fast, ref = SafetyFilter(spec), SafetyFilter(spec, jit=False)
    assert fast.jit and not ref.jit
    rng = np.random.default_rng(5)
    span = spec.upper - spec.lower
    for k in range(300):
        t = spec.lower + rng.uniform(-0.5, 1.5, spec.n_joints) * span     # inside and far outside the limits
        if k % 7 == 0:
            t[rng.integers(spec.n_joints)] = [np.nan, np.inf, -np.inf][k % 3]
        dt = [1 / 30, 0.0, -1.0, np.nan, 5.0][k % 5]
        if k % 2:
            np.testing.assert_array_equal(fast(t, dt), ref(t, dt))
        else:           # the commander's call: a target with a non-finite value changes nothing
            a, b = fast.follow(t, dt), ref.follow(t, dt)
            assert (a is None) == (b is None) == (not np.all(np.isfinite(t)))
            if a is not None:
                np.testing.assert_array_equal(a, b)
        np.testing.assert_array_equal(fast.last, ref.last)
    assert (fast.rejected_values, fast.clamped, fast.rate_limited) == \
        (ref.rejected_values, ref.clamped, ref.rate_limited)
    assert ref.rejected_values > 0 and ref.clamped > 0 and ref.rate_limited > 0
    with pytest.raises(InputError, match="joint targets"):
        fast(np.zeros(spec.n_joints + 1), 0.1)


def _assert_fast_mapping_equals_reference(fast, ref, video) -> HandState:
    """200 frames of the bundled video, with a reset half-way (the moving average restarts on both)."""
    for i, w in enumerate(video["world"][:200]):
        st = HandState.from_landmarks(w)
        np.testing.assert_allclose(fast.map(st), ref.map(st), rtol=0, atol=1e-12)
        if i == 100:
            fast.reset()
            ref.reset()
    return st


def test_compiled_joint_mapping_equals_the_reference_with_its_moving_average(video):
    spec = load_robot("mitra")
    fast, ref = JointMapping(spec), JointMapping(spec, jit=False)
    assert fast.jit and not ref.jit
    assert fast.smoother.window > 1                     # the moving average is exercised
    _assert_fast_mapping_equals_reference(fast, ref, video)


def test_cholesky_shortcut_only_takes_active_sets_the_eigenvalue_test_calls_full_rank():
    """The search solves an active set by Cholesky only when that proves it full-rank: on every subset size of
    the live bank it solves (to rounding), and it declines rank-deficient and ill-conditioned sets."""
    gram = default_reconstructor()._problem.gram
    rng = np.random.default_rng(11)
    for _ in range(300):
        S = np.sort(rng.choice(gram.shape[0], size=int(rng.integers(1, gram.shape[0] + 1)), replace=False))
        M = np.ascontiguousarray(gram[np.ix_(S, S)])
        rhs, out = rng.normal(size=len(S)), np.empty(len(S))
        assert _certified_solve(M, rhs, out)
        np.testing.assert_allclose(out, np.linalg.solve(M, rhs), rtol=1e-10, atol=0)
    for k, cond in ((2, 1e3), (5, 1e12), (9, 1e20)):
        Q = np.linalg.qr(rng.normal(size=(k, k)))[0]
        M = np.ascontiguousarray(Q @ np.diag(np.geomspace(1.0, 1.0 / cond, k)) @ Q.T)
        w = np.linalg.eigvalsh(M)
        certified = _certified_solve(M, np.ones(k), np.empty(k))
        assert not (certified and w[0] <= RANK_TOL * w[-1])
        assert certified == (cond < 1e4)


def test_posture_coder_on_angle_vectors_equals_code_plus_with_posture(video):
    """code_angles (the live loop's one call) = code() of the paper joints + HandState.with_posture, and the
    NumPy path gives the same within the solver's tolerance; bad inputs raise the reference's errors."""
    coder, ref = PostureCoder(default_reconstructor()), PostureCoder(default_reconstructor(), jit=False)
    warm = warm_ref = None
    for w in video["world"][::3]:
        st = HandState.from_landmarks(w)
        angles, posture, code = coder.code_angles(st.angles_deg, warm)
        want_posture, want_code = coder.code(st.paper_posture(), warm)
        np.testing.assert_array_equal(posture, want_posture)
        np.testing.assert_array_equal(code, want_code)
        np.testing.assert_array_equal(angles, st.with_posture(posture).angles_deg)
        r_angles, r_posture, warm_ref = ref.code_angles(st.angles_deg, warm_ref)
        np.testing.assert_allclose(angles, r_angles, rtol=0, atol=1e-8)
        warm = code
    good = HandState.from_landmarks(video["world"][0]).angles_deg
    with pytest.raises(InputError, match="warm_start"):
        coder.code_angles(good, np.full(code.size, np.nan))
    with pytest.raises(InputError, match="warm_start"):
        coder.code_angles(good, np.zeros(code.size + 1))
    with pytest.raises(InputError, match="end_posture_deg"):
        coder.code_angles(np.where(np.arange(good.size) == 1, np.inf, good))
    with pytest.raises(InputError, match="nothing to encode"):
        coder.code_angles(np.zeros(good.size))
    with pytest.raises(InputError, match="angles_deg"):
        coder.code_angles(good[:5])


def test_compiled_synergy_mapping_equals_the_reference_with_its_moving_average(video):
    spec = load_robot("mitra")
    fast, ref = SynergyMapping.from_gestures(spec), SynergyMapping.from_gestures(spec, jit=False)
    assert fast.jit and not ref.jit and fast.smoothing > 1
    st = _assert_fast_mapping_equals_reference(fast, ref, video)
    with pytest.raises(InputError, match="not fitted"):
        SynergyMapping(spec).map(st)


@pytest.mark.parametrize("kind", ["joint", "synergy"])
def test_compiled_command_equals_the_commander_on_hostile_angles(kind):
    """RobotCommander.command_arrays with the compiled mapping (mapping + moving average) and filter against
    RobotCommander.command with the NumPy mapping and filter: commands, safety counters, mapping errors and the
    hold timer, over angles far outside a hand's range, overflowing ones (non-finite targets), lost hands and odd
    time steps."""
    spec = load_robot("mitra")
    if kind == "joint":
        fast_map, ref_map = JointMapping(spec), JointMapping(spec, jit=False)
    else:
        fast_map, ref_map = SynergyMapping.from_gestures(spec), SynergyMapping.from_gestures(spec, jit=False)
    fast, ref = RobotCommander(fast_map, hold_s=0.1), RobotCommander(ref_map, hold_s=0.1)
    assert fast.filter.jit and not ref.filter.jit     # the commander's filter follows its mapping
    rng = np.random.default_rng(4)
    n = len(HUMAN_ANGLES)
    for k in range(400):
        dt = [1 / 30, 0.0, -1.0, np.nan, 5.0, 0.05][k % 6]
        if k % 23 in (5, 6, 7, 8):                          # a lost hand: hold, then back to safe
            a, b = fast.command(None, dt), ref.command(None, dt)
        else:
            ang = rng.uniform(-200, 200, n) * (10.0 ** rng.integers(0, 4))
            if k % 17 == 0:
                ang[rng.integers(n)] = np.inf                # a non-finite target (and two averaged after it)
            with np.errstate(invalid="ignore", over="ignore"):
                a = fast.command_arrays(np.zeros((21, 3)), ang, None, dt)
            with np.errstate(invalid="ignore", over="ignore"):        # inf * 0 in the reference's matmul
                b = ref.command(HandState(np.zeros((21, 3)), ang), dt)
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-12)
        assert fast.since_hand == ref.since_hand
    f, r = fast.filter, ref.filter
    assert (f.rejected_values, f.clamped, f.rate_limited) == (r.rejected_values, r.clamped, r.rate_limited)
    assert fast.mapping_errors == ref.mapping_errors > 0 and r.clamped > 0 and r.rate_limited > 0


@pytest.mark.parametrize("mapping", ["joint", "synergy"])
def test_pipeline_bad_frames_are_skipped_as_the_numpy_path_skips_them(video, mapping):
    """NaN, degenerate and wrongly shaped landmarks between good frames: the same bad-frame count, the same
    commands (held, then safe) and the same recovery on both paths."""
    fast, ref = FramePipeline("mitra", mapping, jit=True), FramePipeline("mitra", mapping, jit=False)
    nan = video["world"][3].copy()
    nan[4, 1] = np.nan
    bad = {3: nan, 7: np.zeros((21, 3)), 8: np.zeros((21, 3)), 12: video["world"][12][:20]}
    for i in range(40):
        w = bad.get(i, video["world"][i])
        a = fast.process(w, video["image"][i], 1 / 30, video["hand"][i], video["size"])
        b = ref.process(w, video["image"][i], 1 / 30, video["hand"][i], video["size"])
        assert a.ok == b.ok == (i not in bad) and a.gesture == b.gesture
        np.testing.assert_allclose(a.command, b.command, rtol=0, atol=1e-12)
        if a.ok:
            np.testing.assert_allclose(a.posture_deg, b.posture_deg, rtol=0, atol=1e-8)
    assert fast.bad_frames == ref.bad_frames == len(bad)
    assert set(fast.timer.summary()) == set(ref.timer.summary()) == {"angles", "gesture", "synergy", "mapping"}


def test_hmm_bank_forward_kernel_equals_the_numpy_forward():
    """Trained models with unequal state counts (padding), long sequences (rescaling), and a bank in which some
    models cannot emit a symbol (-inf)."""
    rng = np.random.default_rng(2)
    models = []
    for k in range(6):
        hmm = DiscreteHMM(n_states=3 + k % 4, n_symbols=9, topology="left-right" if k % 2 else "ergodic",
                          n_iter=5, random_state=k)
        models.append(hmm.fit([rng.integers(0, 9, size=40) for _ in range(5)]))
    bank = HMMBank.from_models(models)
    for T in (1, 2, 9, 64, 300):
        seq = rng.integers(0, 9, size=T)
        np.testing.assert_allclose(bank.loglik(seq), bank.loglik(seq, jit=False), rtol=1e-12, atol=0)
    emit = bank.emissionprob_.copy()
    emit[::2, :, 8] = 0.0                              # even models never emit symbol 8
    emit /= emit.sum(axis=2, keepdims=True)
    holes = HMMBank(bank.startprob_, bank.transmat_, emit)
    seq = np.array([0, 1, 8, 2] * 5)
    fast, ref = holes.loglik(seq), holes.loglik(seq, jit=False)
    assert np.isneginf(ref[::2]).all() and np.isfinite(ref[1::2]).all()
    assert np.array_equal(np.isneginf(fast), np.isneginf(ref))
    np.testing.assert_allclose(fast[1::2], ref[1::2], rtol=1e-12)
    with pytest.raises(IndexError, match="symbols must be in 0..8"):
        holes.loglik(np.array([0, 9]))
