"""Time shifts of the bank, windows of recorded movements, and what the shifts buy."""
from __future__ import annotations

import numpy as np
import pytest

from handsyn.errors import InputError
from handsyn.synergies import (
    SparseSynergyReconstructor,
    movement_windows,
    shift_profile,
    smooth_angles,
    synthetic_gesture_profiles,
)
from handsyn.synergies.paper_reproduction import movement_summary


def test_shifted_banks_rebuild_delayed_gestures():
    names, P = synthetic_gesture_profiles(100)
    delayed = shift_profile(P[names.index("S")], 10)  # the same fist, 10 samples later
    aligned = SparseSynergyReconstructor(n_synergies=6, shifts=[0], l1_penalty=1e-4).fit(P)
    shifted = SparseSynergyReconstructor(n_synergies=6, shifts=[-10, 0, 10], l1_penalty=1e-4).fit(P)
    assert aligned.accuracy(delayed) < 0.7
    # the delayed fist is rebuilt as well as the original one is without shifts
    assert shifted.accuracy(delayed) == pytest.approx(aligned.accuracy(P[names.index("S")]), abs=2e-3)
    assert shifted.accuracy(delayed) > 0.99
    code = shifted.encode(delayed)
    used = shifted.bank_index_[np.abs(code) > 1e-6 * np.abs(code).max()]
    assert set(used[:, 1]) == {10}  # only the +10 copies are used


def _recording(rng: np.random.Generator) -> np.ndarray:
    """A joint-angle recording (frames, 11): synthetic gestures performed one after another, closing then
    opening, with random onsets and durations, plus a little jitter."""
    _, P = synthetic_gesture_profiles(30)
    chunks = []
    for k in range(9):
        g = P[rng.integers(len(P))]
        pause = np.zeros((11, rng.integers(0, 12)))
        chunks += [pause, g, -g]
    vel = np.concatenate(chunks, axis=1).T
    return np.cumsum(vel, axis=0) + rng.normal(scale=0.3, size=vel.shape)


def test_movement_windows_profiles_integrate_to_the_window_displacement():
    ang = _recording(np.random.default_rng(0))
    P = movement_windows(ang, 20, n_samples=50)
    assert P.shape == ((ang.shape[0] - 1) // 20, 11, 50)
    np.testing.assert_allclose(P[3].sum(axis=1), ang[80] - ang[60], atol=1e-9)
    S = movement_windows(ang, 20, step_frames=10, n_samples=50, smooth_frames=7)
    np.testing.assert_allclose(S[1].sum(axis=1), (smooth_angles(ang, 7)[30] - smooth_angles(ang, 7)[10]),
                               atol=1e-9)
    with pytest.raises(InputError, match="odd integer >= 3"):
        smooth_angles(ang, 4)
    with pytest.raises(InputError, match="fewer than one window"):
        movement_windows(ang[:10], 20)


def test_time_shifts_pay_off_on_movements_with_varying_timing():
    ang = _recording(np.random.default_rng(1))
    res = movement_summary(ang, "synthetic recording", window_frames=20, smooth_frames=None, n_samples=40)
    acc = {k: v["mean_accuracy"] for k, v in res["raw"].items()}
    assert res["n_windows"] >= 20
    assert acc["none"] < acc["paper (5)"] < acc["dense"]
    assert acc["dense"] - acc["none"] > 0.1
