"""Grasp force from EMG on the robot synergies (Kim et al. Eqs. 9-10) and its safety."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from handsyn.emg import RestThreshold, linear_envelope
from handsyn.emg.grasp import GRASP_POSTURES, EmgGraspController, grasp_coefficients
from handsyn.emg.readers import read_3dc_file
from handsyn.errors import InputError
from handsyn.robots import SynergyMapping, load_robot

FIX = Path(__file__).parent / "fixtures" / "emg" / "3dc" / "train"


@pytest.fixture(scope="module")
def mapping() -> SynergyMapping:
    return SynergyMapping.from_gestures(load_robot("mitra"))


def test_eq9_moves_every_coefficient_at_the_same_ratio():
    c = np.array([3.0, -4.0, 0.0, 12.0])
    c_r = grasp_coefficients(c, 0.5, gain=26.0)
    np.testing.assert_allclose(c_r, c + 26.0 * 0.5 * c / 13.0)          # |c| = 13
    nz = c != 0
    np.testing.assert_allclose(c_r[nz] / c[nz], 2.0)                   # (|c| + K V) / |c| = 26 / 13
    assert c_r[~nz] == 0
    series = grasp_coefficients(c, np.array([0.0, 1.0, -2.0]), gain=13.0)
    np.testing.assert_allclose(series, [c, 2 * c, c])                   # negative V counts as 0
    np.testing.assert_array_equal(grasp_coefficients(np.zeros(4), 1.0, 10.0), np.zeros(4))


def test_eq10_targets_are_the_robot_synergies_times_the_raised_coefficients(mapping):
    ctrl = EmgGraspController(mapping, gain=20.0)
    p = GRASP_POSTURES["power_grip"]
    c = mapping.human_synergies_ @ p                                   # from the straight hand (paper: q = B c)
    c_r = c + 20.0 * 0.7 * c / np.linalg.norm(c)
    c_mean = mapping.human_synergies_ @ mapping.human_mean_
    np.testing.assert_allclose(ctrl.targets(p, 0.7), mapping.robot_mean_ + mapping.robot_synergies_ @ (c_r - c_mean))
    np.testing.assert_allclose(ctrl.targets(p, 0.0), mapping.map_posture(p), atol=1e-12)


def test_stronger_emg_closes_the_power_grip_further_within_the_limits(mapping):
    ctrl = EmgGraspController(mapping, gain=30.0)
    p = GRASP_POSTURES["power_grip"]
    q = ctrl.targets(p, np.array([0.0, 0.5, 1.0]))
    fingers = q[:, 1:]                                                   # mitra: thumb + four flexion joints
    assert np.all(np.diff(fingers, axis=0) > 0)
    spec = mapping.spec
    cmds = ctrl.run(p, np.r_[np.zeros(50), np.full(200, 1e6), np.nan, np.zeros(10)], rate_hz=100.0)
    assert np.all(cmds >= spec.lower - 1e-12) and np.all(cmds <= spec.upper + 1e-12)
    assert np.all(np.abs(np.diff(cmds, axis=0)) <= spec.velocity * 0.01 + 1e-12)
    np.testing.assert_array_equal(cmds[250], cmds[249])                 # NaN V holds the joint
    assert ctrl.filter.rejected_values == spec.n_joints
    with pytest.raises(InputError, match="11 finite joint angles"):
        ctrl.targets(np.zeros(5), 0.1)


def test_a_real_power_grip_drives_the_grasp_above_the_rest_posture(mapping):
    rest, power = read_3dc_file(FIX / "3dc_EMG_gesture_0_0.txt"), read_3dc_file(FIX / "3dc_EMG_gesture_0_7.txt")
    thr = RestThreshold().fit(linear_envelope(rest)).set_maximum(linear_envelope(power))
    ctrl = EmgGraspController(mapping, gain=30.0)
    p = GRASP_POSTURES["power_grip"]
    q_power = ctrl.targets(p, thr.activation(linear_envelope(power)))
    q_rest = ctrl.targets(p, thr.activation(linear_envelope(rest)))
    assert np.median(q_power[:, 1:] - mapping.map_posture(p)[1:]) > 0.05      # rad of extra closure
    assert np.median(np.abs(q_rest - mapping.map_posture(p))) < 0.01
