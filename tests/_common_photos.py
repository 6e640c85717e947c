"""MediaPipe's sample photos the shipped ``common`` model never saw, with what each shows by eye (shared by the
tests of the model and of its open-set check)."""
from __future__ import annotations

import pandas as pd
from conftest import FIXTURES

from handsyn.gestures.common_gesture_model import CommonGestureClassifier, load_static_model

PHOTOS = FIXTURES / "hand_media_landmarks.csv"
TRUTH = {"hand_media/thumbs_up.jpg": "thumb_up", "hand_media/thumbs_down.jpg": "thumb_down",
         "hand_media/victory.jpg": "victory", "hand_media/pointing_up.jpg": "pointing_up",
         "hand_media/samples_hand_thumb_up.jpg": "thumb_up",
         "hand_media/samples_hand_landmarker_test_image.jpg": "thumb_up"}


def shipped_common() -> CommonGestureClassifier:
    """The packaged ``common`` model."""
    m = load_static_model("common")
    assert isinstance(m, CommonGestureClassifier)
    return m


def labelled_photos() -> pd.DataFrame:
    """The rows of the photos in :data:`TRUTH`, from the recorded landmark table."""
    df = pd.read_csv(PHOTOS)
    return df[df["source"].isin(TRUTH)].reset_index(drop=True)
