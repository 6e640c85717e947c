"""Gaussian and real angular-velocity profiles, and the packaged gesture table."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from handsyn.datasets import read_landmark_table
from handsyn.errors import InputError
from handsyn.hand.angles import PAPER_JOINTS, to_pixels, paper_joint_angles
from handsyn.synergies import (
    angles_to_velocity_profile,
    gaussian_bell,
    landmarks_to_velocity_profile,
    load_gesture_table,
    posture_to_velocity_profile,
    synthetic_gesture_postures,
    synthetic_gesture_profiles,
    velocity_profile_to_posture,
)
from handsyn.synergies.inputs import demonstration_profile

FIXTURES = Path(__file__).parent / "fixtures" / "synergies"
J = {j: i for i, j in enumerate(PAPER_JOINTS)}


def test_gaussian_bell_is_a_centred_unit_bell():
    b = gaussian_bell(100)
    assert b.shape == (100,)
    assert b.sum() == pytest.approx(1.0, abs=1e-12)
    assert np.argmax(b) in (49, 50)
    np.testing.assert_allclose(b, b[::-1], atol=1e-15)
    # sigma = 0.1 T: the bell's second moment about its centre is sigma^2
    t = np.arange(100)
    assert np.sum(b * (t - 49.5) ** 2) == pytest.approx(100.0, rel=1e-3)


@settings(max_examples=40, deadline=None)
@given(end=st.lists(st.floats(-30, 150), min_size=11, max_size=11),
       ref=st.lists(st.floats(-20, 40), min_size=11, max_size=11), n=st.integers(1, 300))
def test_posture_profile_round_trip(end, ref, n):
    prof = posture_to_velocity_profile(np.array(end), n, np.array(ref))
    assert prof.shape == (11, n)
    np.testing.assert_allclose(velocity_profile_to_posture(prof, np.array(ref)), end, atol=1e-9)


def test_profile_is_gaussian_scaled_by_excursion():
    end = np.zeros(11)
    end[J["index_pip"]] = 100.0
    prof = posture_to_velocity_profile(end, 100)
    np.testing.assert_allclose(prof[J["index_pip"]], 100.0 * gaussian_bell(100))
    assert np.count_nonzero(prof.sum(axis=1)) == 1
    peak = 100 / (10 * np.sqrt(2 * np.pi)) * np.exp(-0.5 * 0.05 ** 2)  # centre 49.5 falls between samples
    assert prof[J["index_pip"]].max() == pytest.approx(peak, rel=1e-6)


@pytest.mark.parametrize("bad, match", [
    (np.zeros(10), r"expected shape \(11,\), got \(10,\)"),
    (np.full(11, np.nan), "NaN"),
    (np.zeros((11, 1)), r"expected shape \(11,\)"),
])
def test_posture_to_profile_rejects_bad_postures(bad, match):
    with pytest.raises(InputError, match=match):
        posture_to_velocity_profile(bad)


def test_bad_profiles_and_lengths_are_named():
    with pytest.raises(InputError, match="n_samples: must be a positive integer, got 0"):
        posture_to_velocity_profile(np.zeros(11), 0)
    with pytest.raises(InputError, match="zero-length"):
        velocity_profile_to_posture(np.zeros((11, 0)))
    with pytest.raises(InputError, match="has 10 joints, expected 11"):
        velocity_profile_to_posture(np.zeros((10, 50)))


def test_angles_to_profile_constant_velocity_with_irregular_timestamps():
    ts = np.array([0.0, 10.0, 35.0, 60.0, 100.0])
    angles = np.stack([0.5 * ts, -0.2 * ts], axis=1)  # degrees, linear in time
    prof = angles_to_velocity_profile(angles, 20, ts)
    np.testing.assert_allclose(prof[0], 50.0 / 20, atol=1e-12)
    np.testing.assert_allclose(prof[1], -20.0 / 20, atol=1e-12)
    with pytest.raises(InputError, match="strictly increasing"):
        angles_to_velocity_profile(angles, 20, ts[::-1])
    with pytest.raises(InputError, match="at least 2 frames"):
        angles_to_velocity_profile(angles[:1], 20)
    angles[2, 1] = np.nan
    with pytest.raises(InputError, match="1 frames hold NaN .*frame 2"):
        angles_to_velocity_profile(angles, 20)


def test_real_movement_profile_from_landmark_table():
    df = read_landmark_table(FIXTURES / "asl_B_to_A.csv")
    lm = to_pixels(np.asarray(df[[f"{a}{i}" for i in range(21) for a in "xyz"]], float).reshape(-1, 21, 3),
                   640, 480)
    prof = landmarks_to_velocity_profile(lm, 100, df["timestamp_ms"].to_numpy())
    assert prof.shape == (11, 100)
    ang = paper_joint_angles(lm)
    np.testing.assert_allclose(prof.sum(axis=1), ang[-1] - ang[0], atol=1e-9)
    # B (open fingers) -> A (fist): the finger PIPs flex by a lot
    for j in ("index_pip", "middle_pip", "ring_pip", "pinky_pip"):
        assert prof[J[j]].sum() > 60
    # the same through the demonstration reader, in both modes
    np.testing.assert_allclose(demonstration_profile(FIXTURES / "asl_B_to_A.csv", 100, "movement"), prof,
                               atol=1e-9)
    post = demonstration_profile(FIXTURES / "asl_B_to_A.csv", 100, "posture")
    # the end posture is the held final quarter (2 of 8 frames: the fist A), not a blend with the approach from B
    np.testing.assert_allclose(post.sum(axis=1), np.median(ang[-2:], axis=0), atol=1e-9)
    for j in ("index_pip", "middle_pip", "ring_pip", "pinky_pip"):
        assert post[J[j]].sum() > np.median(ang[:, J[j]]) + 10


def test_gesture_table_has_the_papers_28_gestures_and_exclusions():
    post = synthetic_gesture_postures()
    letters = [c for c in "ABCDEFGHIKLMNOPQSTVWXY"]
    assert list(post) == letters + ["1", "3", "4", "5", "7", "8"]
    for excluded in ("2", "6", "9", "U", "R", "J", "Z"):
        assert excluded not in post
    fingers = [J[j] for j in PAPER_JOINTS[:-1]]
    cmc = J["wrist_cmc"]
    # H is V plus a CMC profile; Q = G + CMC; P = K + CMC
    for plain, turned in (("V", "H"), ("G", "Q"), ("K", "P")):
        np.testing.assert_array_equal(post[plain][fingers], post[turned][fingers])
        assert post[plain][cmc] == 0 and post[turned][cmc] > 45
    # 4: pinky flexed instead of the thumb (else it would equal B)
    assert post["4"][J["pinky_mcp"]] > 45 and post["4"][J["thumb_mcp"]] == 0
    assert post["B"][J["thumb_mcp"]] > 0 and post["B"][J["pinky_mcp"]] == 0
    # partial flexion as lower amplitude: X's index is less flexed than the fist's
    assert 0 < post["X"][J["index_pip"]] < post["A"][J["index_pip"]]
    # all distinct, all with a reason
    rows = np.array(list(post.values()))
    assert len(np.unique(rows, axis=0)) == 28
    assert all(spec.reason for spec in load_gesture_table().values())
    names, profiles = synthetic_gesture_profiles(50, exclude="Q")
    assert profiles.shape == (27, 11, 50) and "Q" not in names


def test_gesture_table_errors_name_the_gesture(tmp_path):
    bad = tmp_path / "t.toml"
    bad.write_text('[gestures.A]\nreason = "x"\nangles = { index_mcpp = 90 }\n')
    with pytest.raises(InputError, match="gesture 'A': unknown joint 'index_mcpp'"):
        load_gesture_table(bad)
    bad.write_text('[gestures.A]\nangles = { index_mcp = "ninety" }\n')
    with pytest.raises(InputError, match="angle of index_mcp must be a number"):
        load_gesture_table(bad)
    with pytest.raises(InputError, match="unknown gesture 'ZZ'"):
        synthetic_gesture_profiles(exclude="ZZ")
