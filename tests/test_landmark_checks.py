"""handsyn.landmark_checks: one check of landmark input, one message style, used by every stage that takes hands."""
from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from conftest import FIXTURES

from handsyn.datasets import landmarks_array
from handsyn.errors import InputError
from handsyn.hand_topology import N_LANDMARKS
from handsyn.landmark_checks import check_finite_frames, check_landmarks, landmark_shape


@pytest.fixture(scope="module")
def hands() -> np.ndarray:
    """Real MediaPipe image landmarks (n, 21, 3) of the hand_media fixture."""
    return landmarks_array(pd.read_csv(FIXTURES / "hand_media_landmarks.csv"))


def test_shape_text_is_one_style():
    assert landmark_shape() == "(n, 21, 2|3)"
    assert landmark_shape((3,), None) == "(21, 3)"
    assert landmark_shape((3,), "frames") == "(frames, 21, 3)"
    assert landmark_shape((2, 3), "...", flat=True) == "(..., 21, 2|3) or flat rows (..., 42|63)"
    assert landmark_shape((3,), 5) == "(5, 21, 3)"


def test_good_landmarks_come_back_as_the_same_floats(hands):
    out = check_landmarks(hands, dims=(3,), allow_nan=False)
    assert out is hands and out.dtype == float       # a float array is not copied
    one = check_landmarks(hands[0].tolist(), dims=(3,), lead=None)
    np.testing.assert_array_equal(one, hands[0])
    flat = check_landmarks(hands.reshape(len(hands), 3 * N_LANDMARKS), flat=True)
    np.testing.assert_array_equal(flat, hands)
    xy = check_landmarks(hands[..., :2].reshape(len(hands), -1), flat=True)
    np.testing.assert_array_equal(xy, hands[..., :2])
    batch = check_landmarks(hands[0], promote=True)
    assert batch.shape == (1, N_LANDMARKS, 3)
    assert check_landmarks(hands[None], lead="...").shape == (1, *hands.shape)


@pytest.mark.parametrize(("kwargs", "given", "text"), [
    ({}, (4, 20, 3), "seq: expected landmarks of shape (n, 21, 2|3), got (4, 20, 3)"),
    ({"dims": (3,), "lead": "frames"}, (4, 21, 2), "seq: expected landmarks of shape (frames, 21, 3), got (4, 21, 2)"),
    ({"lead": None}, (2, 21, 3), "seq: expected landmarks of shape (21, 2|3), got (2, 21, 3)"),
    ({"dims": (3,), "lead": 5}, (4, 21, 3), "seq: expected landmarks of shape (5, 21, 3), got (4, 21, 3)"),
    ({"flat": True}, (4, 64), "seq: expected landmarks of shape (n, 21, 2|3) or flat rows (n, 42|63), got (4, 64)"),
    ({"dims": (3,), "flat": True}, (4, 42), "seq: expected landmarks of shape (n, 21, 3) or flat rows (n, 63), "
                                            "got (4, 42)"),
    ({"lead": "..."}, (21,), "seq: expected landmarks of shape (..., 21, 2|3), got (21,)"),
])
def test_a_wrong_shape_is_one_message_naming_the_input_the_wanted_and_the_given_shape(kwargs, given, text):
    with pytest.raises(InputError) as err:
        check_landmarks(np.zeros(given), name="seq", **kwargs)
    assert str(err.value) == text


def test_a_hint_follows_the_shape():
    with pytest.raises(InputError, match=r"got \(4, 22, 3\) \(SHREC"):
        check_landmarks(np.zeros((4, 22, 3)), hint=" (SHREC'17 22-joint skeletons)")


def test_not_numbers_and_complex_numbers_are_input_errors():
    with pytest.raises(InputError, match=r"^landmarks: expected landmarks of shape \(n, 21, 2\|3\) as numbers"):
        check_landmarks([["a"] * 3] * N_LANDMARKS)
    with pytest.raises(InputError, match="^landmarks: expected landmarks as real numbers, got complex values"):
        check_landmarks(np.zeros((1, N_LANDMARKS, 3), dtype=complex))


def test_nan_frames_are_counted_and_the_first_is_named(hands):
    bad = hands.copy()
    bad[5, 3, 1] = np.nan
    bad[7, 0, 2] = np.inf
    with pytest.raises(InputError) as err:
        check_landmarks(bad, name="clip.csv", allow_nan=False)
    assert str(err.value) == f"clip.csv: 2 of {len(hands)} frames hold NaN or infinite values (first: frame 5)"
    check_landmarks(bad, name="clip.csv")                    # allowed by default: lost hands are NaN rows
    with pytest.raises(InputError, match=r"^hand: holds NaN or infinite values$"):
        check_landmarks(bad[7], name="hand", lead=None, allow_nan=False)
    with pytest.raises(InputError, match=r"rows hold NaN or infinite values \(first: row 5\); drop them$"):
        check_finite_frames(bad, unit="row", advice="; drop them")
    only_z = hands.copy()
    only_z[2, 5, 2] = np.nan
    check_finite_frames(only_z, coords=2)                    # x and y only: a missing z is fine
    with pytest.raises(InputError, match=r"1 of \d+ frames .*first: frame 2"):
        check_finite_frames(only_z)


def test_every_stage_speaks_the_same_message(hands):
    """The stages that take landmarks raise the module's message, not their own wording."""
    from handsyn.datasets.landmark_table import landmarks_to_frame
    from handsyn.gestures.dynamic.features import check_sequence, static_features
    from handsyn.hand import HandState, flexion_angles
    from handsyn.synergies.profiles import end_posture_from_landmarks
    from handsyn.viz.draw import landmarks_to_pixels

    wrong = np.zeros((3, 20, 3))
    for call in (landmarks_to_frame, check_sequence, static_features, flexion_angles, end_posture_from_landmarks):
        with pytest.raises(InputError, match=r": expected landmarks of shape \(.*, 21, .*\), got \(3, 20, 3\)"):
            call(wrong)
    with pytest.raises(InputError, match=r"expected landmarks of shape \(21, 2\|3\), got \(3, 20, 3\)"):
        landmarks_to_pixels(wrong, 640, 480)
    bad = hands[0].copy()
    bad[4, 0] = np.nan
    with pytest.raises(InputError, match="^hand landmarks: holds NaN or infinite values$"):
        HandState.from_landmarks(bad)
    seq = hands.copy()
    seq[3, 0, 0] = np.nan
    with pytest.raises(InputError, match=rf"^sequence: 1 of {len(hands)} frames hold NaN or infinite values "
                                         r"\(first: frame 3\)"):
        check_sequence(seq)
