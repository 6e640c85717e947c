"""The image aspect of raw landmarks, estimated from the palm: real hands of known aspect, cameras, bad input."""
from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from conftest import FIXTURES, shared_path

from handsyn.datasets import landmarks_array
from handsyn.errors import InputError
from handsyn.hand.aspect import CANONICAL_PALM, Z_GAIN, apply_aspect, estimate_aspect, palm_rigidity

VIDEO = FIXTURES / "human_hand_video_landmarks.npz"  # 621 real frames of a 1280x720 camera


@pytest.fixture(scope="module")
def video() -> np.ndarray:
    return np.load(VIDEO)["image"].astype(float)


def test_apply_aspect_scales_x_and_z_only(video):
    out = apply_aspect(video[:3], 2.0)
    np.testing.assert_allclose(out[..., 0], 2 * video[:3, :, 0])
    np.testing.assert_allclose(out[..., 1], video[:3, :, 1])
    np.testing.assert_allclose(out[..., 2], 2 * video[:3, :, 2])
    per_hand = apply_aspect(video[:2, :, :2], np.array([1.0, 3.0]))
    np.testing.assert_allclose(per_hand[1, :, 0], 3 * video[1, :, 0])
    assert per_hand.shape == (2, 21, 2)


@pytest.mark.parametrize("camera", [16 / 9, 4 / 3, 1.0, 9 / 16])
def test_estimate_follows_the_camera(video, camera):
    # the same real hands as raw landmarks of a camera of this width/height
    raw = apply_aspect(apply_aspect(video, 1280 / 720), 1 / camera)
    est = estimate_aspect(raw)
    assert est.shape == (len(video),)
    err = np.abs(np.log(est / camera))
    # measured: median 13, 7, 7, 29 % off (p90 21, 12, 20, 42 %); the prior pulls portrait cameras towards square
    assert np.median(err) < np.log(1.15 if camera >= 1 else 1.35)
    assert np.quantile(err, 0.9) < np.log(1.3 if camera >= 1 else 1.5)


def test_photos_of_known_size():
    photos = pd.read_csv(FIXTURES / "hand_media_landmarks.csv")
    truth = (photos["image_width"] / photos["image_height"]).to_numpy()
    est = estimate_aspect(landmarks_array(photos, 3))
    assert np.median(np.abs(np.log(est / truth))) < np.log(1.15)


def test_palm_is_most_rigid_near_the_true_aspect(video):
    right, shape = palm_rigidity(video, 1280 / 720, Z_GAIN)
    wrong, _ = palm_rigidity(video, 720 / 1280, Z_GAIN)
    assert right < 0.5 * wrong
    assert shape.shape == (10,) and np.isclose(np.exp(np.log(shape).mean()), 1.0)


def test_canonical_palm_comes_from_the_asl_recording():
    asl = pd.read_csv(shared_path("asl_letters", "asl_letters.csv"))
    _, shape = palm_rigidity(landmarks_array(asl, 3), 1.8044, Z_GAIN)
    np.testing.assert_allclose(shape, CANONICAL_PALM, atol=2e-3)


def test_two_d_landmarks_are_refused(video):
    with pytest.raises(InputError, match=r"3-D landmarks\): expected landmarks of shape \(n, 21, 3\) or flat rows "
                                        r"\(n, 63\), got \(\d+, 21, 2\)"):
        estimate_aspect(video[..., :2])
