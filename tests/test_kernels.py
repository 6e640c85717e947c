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
from handsyn.hand import HandState
from handsyn.hand._kernels import hand_state
from handsyn.jit import JIT_ENABLED
from handsyn.robots import SafetyFilter, load_robot
from handsyn.robots._kernels import FastJointMapping, FastSafetyFilter
from handsyn.robots.mapping import JointMapping
from handsyn.runtime import FramePipeline
from handsyn.synergies import default_reconstructor
from handsyn.synergies._feature_sign import feature_sign_kernel
from handsyn.synergies._kernels import PostureCoder
from handsyn.synergies.sparse import solve_l1_gram

FIXTURE = Path(__file__).parent / "fixtures" / "human_hand_video_landmarks.npz"

pytestmark = pytest.mark.skipif(not JIT_ENABLED, reason="HANDSYN_NO_JIT is set: only the NumPy path runs")


@pytest.fixture(scope="module")
def video():
    d = np.load(FIXTURE)
    return {"world": d["world"].astype(float), "image": d["image"].astype(float),
            "hand": [str(h) for h in d["handedness"]], "size": tuple(int(v) for v in d["image_size"])}


def test_angles_equal_the_numpy_reference(video):
    for w, h in zip(video["world"], video["hand"]):
        fast, ref = hand_state(w, h), HandState.from_landmarks(w, handedness=h)
        np.testing.assert_allclose(fast.angles_deg, ref.angles_deg, rtol=0, atol=1e-10)
        assert fast.handedness == h


def test_angles_raise_the_same_errors():
    lm = np.random.default_rng(0).normal(size=(21, 3))
    for bad, msg in ((lm[:20], "shape"), (np.where(np.arange(63).reshape(21, 3) == 4, np.nan, lm), "NaN"),
                     (np.zeros((21, 3)), "degenerate")):
        with pytest.raises(InputError, match=msg):
            hand_state(bad)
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


def test_no_jit_switch_never_imports_numba():
    code = ("import sys; from handsyn.runtime import FramePipeline; p = FramePipeline('mitra', 'joint'); "
            "assert not p.jit; assert 'numba' not in sys.modules, 'numba imported'")
    env = {"HANDSYN_NO_JIT": "1", "PYTHONPATH": str(Path(__file__).parents[1] / "src")}
    r = subprocess.run([sys.executable, "-c", code], env={**os.environ, **env}, capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]


def test_fast_safety_filter_equals_the_reference_on_hostile_targets():
    spec = load_robot("mitra")
    fast, ref = FastSafetyFilter(spec), SafetyFilter(spec)
    rng = np.random.default_rng(5)
    span = spec.upper - spec.lower
    for k in range(300):
        t = spec.lower + rng.uniform(-0.5, 1.5, spec.n_joints) * span     # inside and far outside the limits
        if k % 7 == 0:
            t[rng.integers(spec.n_joints)] = [np.nan, np.inf, -np.inf][k % 3]
        dt = [1 / 30, 0.0, -1.0, np.nan, 5.0][k % 5]
        np.testing.assert_array_equal(fast(t, dt), ref(t, dt))
    assert (fast.rejected_values, fast.clamped, fast.rate_limited) == \
        (ref.rejected_values, ref.clamped, ref.rate_limited)
    assert ref.rejected_values > 0 and ref.clamped > 0 and ref.rate_limited > 0
    with pytest.raises(InputError, match="joint targets"):
        fast(np.zeros(spec.n_joints + 1), 0.1)


def test_fast_joint_mapping_equals_the_reference_with_its_moving_average(video):
    spec = load_robot("mitra")
    fast, ref = FastJointMapping(spec), JointMapping(spec)
    assert fast.smoother.window > 1                     # the moving average is exercised
    for i, w in enumerate(video["world"][:200]):
        st = HandState.from_landmarks(w)
        np.testing.assert_allclose(fast.map(st), ref.map(st), rtol=0, atol=1e-12)
        if i == 100:
            fast.reset()
            ref.reset()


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
