"""The shipped ``common`` everyday-gesture model: held-out photos, unknown aspect, orientation, files, CLI."""
from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from _common_photos import TRUTH, labelled_photos, shipped_common

from handsyn.cli.main import main
from handsyn.datasets import landmarks_array
from handsyn.errors import InputError, ModelFileError
from handsyn.gestures.common_gesture_model import (COMMON_LABELS, CommonGestureClassifier, augment_landmarks,
                                                  common_model_path, finger_shape_features, gesture_features,
                                                  load_static_model, parse_aspect, tilt_landmarks)
from handsyn.gestures.recognize import recognize_table
from handsyn.gestures.static_classifier import StaticGestureClassifier
from handsyn.hand import to_pixels

@pytest.fixture(scope="module")
def model() -> CommonGestureClassifier:
    return shipped_common()


@pytest.fixture(scope="module")
def photos() -> pd.DataFrame:
    return labelled_photos()


def test_shipped_model_has_exactly_the_canned_labels(model):
    assert sorted(model.classes_) == sorted(COMMON_LABELS)
    assert common_model_path().stat().st_size < 2_000_000


def test_photos_with_and_without_the_image_size(model, photos):
    truth = photos["source"].map(TRUTH).to_numpy()
    pred, score = model.predict_table(photos)
    assert list(pred) == list(truth) and (score > 0.5).all()
    no_size = photos.drop(columns=["image_width", "image_height"])
    assert list(model.predict_table(no_size)[0]) == list(truth)


@pytest.mark.parametrize("aspect", [16 / 9, 4 / 3, 1.0, 3 / 4, 9 / 16])
def test_unknown_aspect_raw_coordinates(model, photos, aspect):
    # the same hands as raw image-normalised landmarks of a camera with this width/height, size not given
    px = to_pixels(landmarks_array(photos), photos["image_width"].to_numpy(float),
                   photos["image_height"].to_numpy(float))
    raw = px / np.array([aspect, 1.0, aspect])
    truth = photos["source"].map(TRUTH).to_numpy()
    assert list(model.predict(raw)) == list(truth)


@pytest.mark.parametrize("aspect", [16 / 9, 1.0, 9 / 16])
def test_unknown_aspect_estimated_from_the_palm(model, photos, aspect):
    px = to_pixels(landmarks_array(photos), photos["image_width"].to_numpy(float),
                   photos["image_height"].to_numpy(float))
    raw = px / np.array([aspect, 1.0, aspect])
    truth = photos["source"].map(TRUTH).to_numpy()
    assert list(model.predict(raw, unknown_aspect="estimate")) == list(truth)
    pred, _ = model.predict_table(photos.drop(columns=["image_width", "image_height"]), unknown_aspect="estimate")
    assert list(pred) == list(truth)


def test_unknown_aspect_mode_and_dimensions_are_checked(model, photos):
    lm = landmarks_array(photos)
    with pytest.raises(InputError, match="unknown_aspect must be one of"):
        model.predict(lm, unknown_aspect="guess")
    with pytest.raises(InputError, match="needs 3-D landmarks"):
        model.predict(lm[..., :2], unknown_aspect="estimate")
    # 2-D tables (no z) still work with the default, averaged handling
    assert list(model.predict(lm[..., :2])) == list(photos["source"].map(TRUTH))


def test_orientation_matters_and_mirroring_does_not(model, photos):
    lm = landmarks_array(photos)
    up = lm[photos["source"] == "hand_media/thumbs_up.jpg"]
    # rotate 180 deg in the image plane about the wrist (x, y) -> (-x, -y): the thumb now points down
    down = up.copy()
    down[..., :2] = 2 * up[:, :1, :2] - up[..., :2]
    assert model.predict(down)[0] == "thumb_down"
    mirrored = lm.copy()
    mirrored[..., 0] = 2 * lm[:, :1, 0] - lm[..., 0]
    size = (photos["image_width"].to_numpy(float), photos["image_height"].to_numpy(float))
    assert list(model.predict(mirrored, size)) == list(photos["source"].map(TRUTH))


def test_fit_save_load_round_trip(tmp_path, photos):
    lm = landmarks_array(photos)
    y = photos["source"].map(TRUTH).to_numpy()
    rng = np.random.default_rng(0)
    X = np.concatenate([augment_landmarks(lm, rng, rotation_deg=5.0) for _ in range(20)])
    clf = CommonGestureClassifier(n_augment=1, hidden=16, random_state=1).fit(X, np.tile(y, 20))
    clf.save(tmp_path / "c.hsm", provenance={"data": "test"})
    back = load_static_model(tmp_path / "c.hsm")
    assert isinstance(back, CommonGestureClassifier)
    np.testing.assert_allclose(back.predict_proba(lm), clf.predict_proba(lm))
    with pytest.raises(InputError, match="two gesture classes"):
        CommonGestureClassifier().fit(lm, ["a"] * len(lm))


def test_load_static_model_dispatches_by_kind(tmp_path, photos):
    lm = landmarks_array(photos)
    y = photos["source"].map(TRUTH).to_numpy()
    StaticGestureClassifier(model="lda").fit(np.concatenate([lm] * 4) + 0.001 * np.arange(4 * len(lm))[:, None, None],
                                             np.tile(y, 4)).save(tmp_path / "s.hsm")
    assert isinstance(load_static_model(tmp_path / "s.hsm"), StaticGestureClassifier)
    with pytest.raises(InputError, match="model file not found"):
        load_static_model(tmp_path / "nope.hsm")


def test_predict_common_cli_and_recognize_default(tmp_path, photos, capsys):
    table = tmp_path / "t.csv"
    photos.drop(columns=["image_width", "image_height"]).to_csv(table, index=False)
    out = tmp_path / "o.csv"
    assert main(["predict", "common", str(table), "-o", str(out)]) == 0
    res = pd.read_csv(out)
    assert list(res["predicted"]) == list(photos["source"].map(TRUTH)) and len(res) == len(photos)
    assert set(res["predicted"]) <= set(COMMON_LABELS)
    rec = recognize_table(photos)
    assert list(rec["gesture"]) == list(photos["source"].map(TRUTH))
    rules = recognize_table(photos, rules="asl")
    assert rules.loc[photos["source"] == "hand_media/victory.jpg", "gesture"].item() == "V"
    assert main(["recognize", str(table), "--rules", "asl", "-o", str(tmp_path / "r.csv")]) == 0
    assert "V" in set(pd.read_csv(tmp_path / "r.csv")["gesture"])
    with pytest.raises(InputError, match="unknown rule set"):
        recognize_table(photos, rules="bsl")


def test_wrong_kind_of_model_is_refused(tmp_path, shrec17_root):
    out = tmp_path / "dyn.zip"
    assert main(["train", "dynamic", "--data", str(shrec17_root), "--format", "shrec17", "--method", "temporal",
                 "-o", str(out)]) == 0
    with pytest.raises(ModelFileError, match="is not a static-gesture model"):
        load_static_model(out)


@pytest.mark.parametrize("text, expected", [("combined", "combined"), ("average", "average"),
                                            ("estimate", "estimate"), ("16:9", 16 / 9), ("4:3", 4 / 3),
                                            ("1.5", 1.5), (" 9:16 ", 9 / 16)])
def test_parse_aspect_accepts_modes_and_ratios(text, expected):
    got = parse_aspect(text)
    assert got == pytest.approx(expected) if isinstance(expected, float) else got == expected


@pytest.mark.parametrize("bad", ["wide", "16:0", "0:9", "-4:3", "0", "-1.2", "16:9:1", "", "nan", "inf", "a:b"])
def test_parse_aspect_refuses_bad_values(bad):
    with pytest.raises(InputError, match="aspect must be one of"):
        parse_aspect(bad)


def test_fixed_aspect_equals_the_true_image_size(model, photos):
    # telling the model the camera's width/height is the same as giving it the image size
    lm = landmarks_array(photos)
    w, h = photos["image_width"].to_numpy(float), photos["image_height"].to_numpy(float)
    for i in range(len(photos)):
        np.testing.assert_allclose(model.predict_proba(lm[i:i + 1], unknown_aspect=w[i] / h[i]),
                                   model.predict_proba(lm[i:i + 1], (w[i], h[i])), atol=1e-9)
    for bad in (0.0, -1.0, float("nan"), True, "16:9"):
        with pytest.raises(InputError, match="unknown_aspect"):
            model.predict(lm, unknown_aspect=bad)


def test_predict_and_recognize_aspect_option(tmp_path, photos, capsys):
    truth = list(photos["source"].map(TRUTH))
    table = tmp_path / "t.csv"
    photos.drop(columns=["image_width", "image_height"]).to_csv(table, index=False)
    for aspect in ("estimate", "average", "combined"):
        out = tmp_path / f"o_{aspect}.csv"
        assert main(["predict", "common", str(table), "--aspect", aspect, "-o", str(out)]) == 0
        assert list(pd.read_csv(out)["predicted"]) == truth
    # each photo's own width:height, one photo at a time
    for i, row in photos.iterrows():
        one = tmp_path / f"p{i}.csv"
        photos.iloc[[i]].drop(columns=["image_width", "image_height"]).to_csv(one, index=False)
        out = tmp_path / f"o{i}.csv"
        assert main(["predict", "common", str(one), "--aspect",
                     f"{int(row['image_width'])}:{int(row['image_height'])}", "-o", str(out)]) == 0
        assert pd.read_csv(out)["predicted"].item() == truth[i]
    assert main(["recognize", str(table), "--aspect", "estimate", "-o", str(tmp_path / "r.csv")]) == 0
    assert list(pd.read_csv(tmp_path / "r.csv")["gesture"]) == truth
    assert main(["predict", "common", str(table), "--aspect", "wide", "-o", str(tmp_path / "x.csv")]) != 0
    assert "aspect must be one of" in capsys.readouterr().err
    assert not (tmp_path / "x.csv").exists()
    assert main(["recognize", str(table), "--rules", "asl", "--aspect", "16:9"]) != 0
    assert "only the common model" in capsys.readouterr().err


def test_finger_shape_features_hold_when_the_hand_turns(photos):
    # a turn out of the image plane changes the projected lengths of the fingers, but a straight finger stays
    # straight: the chord ratios of the victory photo's raised index and middle stay near 1, its folded ring's below
    lm = landmarks_array(photos)
    w, h = photos["image_width"].to_numpy(float), photos["image_height"].to_numpy(float)
    px = to_pixels(lm, w, h)
    v = px[photos["source"] == "hand_media/victory.jpg"]
    flat = finger_shape_features(v)
    assert flat.shape == (1, 30)
    turned = tilt_landmarks(v, np.array([40.0]), np.array([-40.0]))
    f = finger_shape_features(turned)
    assert (f[0, [1, 2]] > 0.9).all() and f[0, 3] < 0.8  # index, middle straight; ring curled
    np.testing.assert_allclose(f[0, [1, 2]], flat[0, [1, 2]], atol=0.05)
    assert gesture_features(v, "shape").shape == (1, 64) and gesture_features(v).shape == (1, 34)
    with pytest.raises(InputError, match="features must be one of"):
        gesture_features(v, "angles")


def test_tilt_keeps_up_and_2d_rows_are_not_turned():
    rng = np.random.default_rng(0)
    hand = np.zeros((1, 21, 3))
    hand[0, :, 1] = -np.linspace(0, 1, 21)  # every joint straight above the wrist (y down)
    hand[0, :, 2] = np.linspace(0, 0.3, 21)
    turned = tilt_landmarks(np.repeat(hand, 50, 0), rng.uniform(-60, 60, 50), rng.uniform(-60, 60, 50))
    up = turned[:, 20] / np.linalg.norm(turned[:, 20], axis=1, keepdims=True)
    assert (up[:, 1] < -0.5).all()  # still points up in the image
    flat = hand.copy()
    flat[..., 2] = np.nan  # a 2-D source: z unknown, so never turned
    a = augment_landmarks(flat, np.random.default_rng(1), rotation_deg=0.0, mirror=False, jitter=0.0,
                          aspect_range=(1.0, 1.0), tilt_deg=45.0)
    np.testing.assert_allclose(a[0], hand[0, :, :2] - hand[0, :1, :2], atol=1e-12)
    b = augment_landmarks(hand, np.random.default_rng(1), rotation_deg=0.0, mirror=False, jitter=0.0,
                          aspect_range=(1.0, 1.0), tilt_deg=45.0)
    assert not np.allclose(b[0], a[0])


def test_shape_features_and_tilt_round_trip(tmp_path, photos):
    lm = landmarks_array(photos)
    px = to_pixels(lm, photos["image_width"].to_numpy(float), photos["image_height"].to_numpy(float))
    y = photos["source"].map(TRUTH).to_numpy()
    rng = np.random.default_rng(0)
    X = np.concatenate([px] + [np.concatenate([augment_landmarks(px, rng, rotation_deg=5.0), px[..., 2:]], axis=2)
                               for _ in range(9)])
    clf = CommonGestureClassifier(n_augment=1, hidden=16, features="shape", tilt_deg=20.0, random_state=1)
    clf.fit(X, np.tile(y, 10))
    assert clf.n_features_in_ == 64
    back = load_static_model(clf.save(tmp_path / "s.hsm"))
    assert back.features == "shape" and back.tilt_deg == 20.0
    np.testing.assert_allclose(back.predict_proba(lm), clf.predict_proba(lm))
    with pytest.raises(InputError, match="features must be one of"):
        CommonGestureClassifier(features="angles").fit(X, np.tile(y, 10))
