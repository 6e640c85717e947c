"""Joint angles and finger states: invariance properties (hypothesis) and values on real photos."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from handsyn.datasets import landmarks_array, read_landmark_table
from handsyn.demo import media_path
from handsyn.errors import InputError
from handsyn.hand import (CLOSED, HALF_OPEN, OPEN, FingerStateThresholds, abduction_angles, extension_ratios,
                          finger_states, flexion_angles, hand_pitch, to_pixels, mirror, normalize_landmarks,
                          palm_normal, paper_joint_angles, wrist_frame)

FIX = Path(__file__).parent / "fixtures" / "static"
REAL = to_pixels(landmarks_array(read_landmark_table(FIX / "asl_letters_sample.csv")), 640, 480)

rotations = st.integers(0, 2**32 - 1).map(lambda s: Rotation.random(random_state=s).as_matrix())
frames = st.integers(0, len(REAL) - 1)


@settings(max_examples=60, deadline=None)
@given(i=frames, R=rotations, t=st.tuples(*[st.floats(-1e3, 1e3)] * 3), s=st.floats(1e-3, 1e3))
def test_angles_invariant_to_rotation_translation_scale(i: int, R: np.ndarray, t: tuple, s: float) -> None:
    lm = REAL[i]
    moved = s * lm @ R.T + np.array(t)
    assert np.allclose(flexion_angles(moved), flexion_angles(lm), atol=1e-6)
    assert np.allclose(abduction_angles(moved), abduction_angles(lm), atol=1e-6)
    # the palm frame rotates with the hand
    assert np.allclose(wrist_frame(moved), R @ wrist_frame(lm), atol=1e-8)
    assert np.allclose(palm_normal(moved), R @ palm_normal(lm), atol=1e-8)


@settings(max_examples=60, deadline=None)
@given(i=frames, angle=st.floats(-np.pi, np.pi), t=st.tuples(st.floats(-1e3, 1e3), st.floats(-1e3, 1e3)),
       s=st.floats(1e-3, 1e3))
def test_finger_states_invariant_in_plane(i: int, angle: float, t: tuple, s: float) -> None:
    lm = REAL[i, :, :2]
    c, n = np.cos(angle), np.sin(angle)
    moved = s * lm @ np.array([[c, -n], [n, c]]).T + np.array(t)
    assert np.allclose(extension_ratios(moved), extension_ratios(lm), rtol=1e-9)
    assert np.allclose(flexion_angles(moved), flexion_angles(lm), atol=1e-6)


def test_vectorised_over_frames_matches_single_frames() -> None:
    batch = flexion_angles(REAL)
    assert batch.shape == (len(REAL), 15)
    assert np.allclose(batch[5], flexion_angles(REAL[5]))
    assert paper_joint_angles(REAL).shape == (len(REAL), 11)
    stacked = finger_states(REAL.reshape(2, -1, 21, 3))
    assert np.array_equal(stacked.reshape(-1, 5), finger_states(REAL))


def test_straight_and_bent_synthetic_finger() -> None:
    lm = np.zeros((21, 3))
    lm[:, 1] = -np.arange(21)  # a degenerate straight line: every joint 0 deg
    assert np.allclose(flexion_angles(lm), 0)
    lm2 = lm.copy()
    lm2[7] = lm2[6] + [1, 0, 0]  # index bends 90 deg at the PIP
    lm2[8] = lm2[7] + [1, 0, 0]
    f = dict(zip(("index_pip", "index_dip"), flexion_angles(lm2, ("index_pip", "index_dip"))))
    assert f["index_pip"] == pytest.approx(90) and f["index_dip"] == pytest.approx(0)


def test_mirror_and_normalize() -> None:
    lm = REAL[:4]
    assert np.allclose(mirror(mirror(lm)), lm)
    norm = normalize_landmarks(lm)
    assert np.allclose(norm[:, 0], 0) and np.allclose(np.abs(norm).max(axis=(1, 2)), 1)
    assert np.allclose(normalize_landmarks(norm), norm)  # idempotent: Kazuhito tables pass through
    left = normalize_landmarks(mirror(lm), mirror_left=True, handedness=["Left"] * 4)
    assert np.allclose(left, norm)


def test_hand_pitch_reads_orientation() -> None:
    lm = np.zeros((21, 2))
    lm[9] = [0, -1]  # middle MCP straight above the wrist (image y points down)
    assert hand_pitch(lm) == pytest.approx(0)
    lm[9] = [0, 1]
    assert hand_pitch(lm) == pytest.approx(180)


def test_thresholds_are_parameters() -> None:
    r = extension_ratios(REAL)
    loose = finger_states(REAL, FingerStateThresholds(finger_open=1e-3, finger_closed=1e-4, thumb_open=0.0))
    assert (loose == OPEN).all()
    strict = finger_states(REAL, FingerStateThresholds(finger_open=99, finger_closed=98, thumb_open=99))
    assert (strict == CLOSED).all() and r.shape == (len(REAL), 5)
    with pytest.raises(ValueError, match="must be below"):
        FingerStateThresholds(finger_open=1.0, finger_closed=1.5)


def test_bad_shape_is_rejected() -> None:
    with pytest.raises(InputError,
                       match=r"shape \(\.\.\., 21, 2\|3\) or flat rows \(\.\.\., 42\|63\), got \(20, 3\)"):
        flexion_angles(np.zeros((20, 3)))


@pytest.fixture(scope="module")
def photo_landmarks() -> dict[str, np.ndarray]:
    from handsyn.capture import detect_landmarks

    out = {}
    for name in ("thumbs_up", "victory"):
        df, _ = detect_landmarks(media_path(f"{name}.jpg"), num_hands=1)
        assert len(df) == 1
        out[name] = to_pixels(landmarks_array(df), df["image_width"].to_numpy(), df["image_height"].to_numpy())[0]
    return out


def test_thumbs_up_thumb_extended_fingers_flexed(photo_landmarks: dict[str, np.ndarray]) -> None:
    lm = photo_landmarks["thumbs_up"]
    assert finger_states(lm).tolist() == [OPEN, CLOSED, CLOSED, CLOSED, CLOSED]
    flex = dict(zip(("thumb_ip", "index_mcp", "middle_mcp", "ring_mcp", "pinky_mcp"),
                    flexion_angles(lm, ("thumb_ip", "index_mcp", "middle_mcp", "ring_mcp", "pinky_mcp"))))
    assert flex["thumb_ip"] < 40  # thumb straight
    assert min(flex[k] for k in ("index_mcp", "middle_mcp", "ring_mcp", "pinky_mcp")) > 60  # fist


def test_victory_index_middle_extended(photo_landmarks: dict[str, np.ndarray]) -> None:
    lm = photo_landmarks["victory"]
    s = finger_states(lm)
    assert s[1] == OPEN and s[2] == OPEN and s[3] == CLOSED and s[4] == CLOSED
    pip = flexion_angles(lm, ("index_pip", "middle_pip", "ring_pip", "pinky_pip"))
    assert pip[0] < 30 and pip[1] < 30 and pip[2] > 60 and pip[3] > 60
    assert HALF_OPEN not in s[1:3]


def test_wrist_frame_is_a_rotation_with_documented_axes() -> None:
    # real world landmarks of both hands (tests/fixtures/hand_media_landmarks.csv)
    import pandas as pd

    from handsyn.datasets import world_landmarks_array

    df = pd.read_csv(Path(__file__).parent / "fixtures" / "hand_media_landmarks.csv")
    lm = world_landmarks_array(df)
    R = wrist_frame(lm)
    np.testing.assert_allclose(R @ np.swapaxes(R, -1, -2), np.broadcast_to(np.eye(3), R.shape), atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-12)
    across = lm[:, 5] - lm[:, 17]  # little-finger MCP -> index MCP
    assert np.all(np.einsum("ni,ni->n", R[..., 0], across) > 0)
    up = lm[:, 9] - lm[:, 0]
    np.testing.assert_allclose(R[..., 1], up / np.linalg.norm(up, axis=1, keepdims=True), atol=1e-12)
    assert np.all(np.einsum("ni,ni->n", R[..., 2], palm_normal(lm)) > 0.9)


def test_fused_angles_match_the_separate_definitions() -> None:
    from handsyn.hand import HUMAN_ANGLES, all_joint_angles

    fused = all_joint_angles(REAL)
    assert fused.shape == (len(REAL), len(HUMAN_ANGLES))
    assert np.allclose(fused[:, :15], flexion_angles(REAL))
    assert np.allclose(fused[:, 15], hand_pitch(REAL))
    assert np.allclose(fused[:, 16:], abduction_angles(REAL))
    with pytest.raises(InputError, match=r"all_joint_angles \(3-D landmarks\): expected landmarks of shape "
                                        r"\(\.\.\., 21, 3\)"):
        all_joint_angles(REAL[..., :2])
