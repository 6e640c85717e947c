"""One static-gesture recogniser choice for every command (issue 19 §4): ``--gestures common|asl-rules|none|MODEL``
on ``run``, ``demo`` and ``recognize``, resolved by :func:`handsyn.gestures.choice.gesture_recognizer`; the label
drawn in the run video comes from it; a hand whose finger states say open is not named a fist (woman_hands.jpg)."""
from __future__ import annotations

import json
from pathlib import Path

import imageio.v3 as iio
import numpy as np
import pandas as pd
import pytest
from conftest import FIXTURES, one_error_line, shared_path

from handsyn.cli.main import main
from handsyn.demo import media_path
from handsyn.errors import HandsynError, InputError
from handsyn.gestures import COMMON_LABELS, StaticGestureClassifier, StaticRuleRecognizer, load_static_model
from handsyn.gestures._kernels import FrameRuleRecognizer
from handsyn.gestures.choice import (CommonFrameRecognizer, ModelFrameRecognizer, RuleFrameRecognizer,
                                     gesture_recognizer)
from handsyn.gestures.common_gesture_model import finger_check
from handsyn.hand.finger_states import extension_ratios
from handsyn.runtime import FramePipeline

VIDEO = media_path("human_hand_video.mp4")
ASL_TABLE = FIXTURES / "static" / "asl_letters_sample.csv"
ASL_LETTERS = set("ABCDEFGHIJKLMNOPQRSTUVWXYZ") | set("123456789") | {"unknown"}


@pytest.fixture(scope="module")
def video() -> dict:
    d = np.load(FIXTURES / "human_hand_video_landmarks.npz")
    return {"image": d["image"].astype(float), "size": tuple(int(v) for v in d["image_size"]),
            "world": d["world"].astype(float), "hand": d["handedness"]}


@pytest.fixture(scope="module")
def asl_model(tmp_path_factory) -> Path:
    """A model written by ``handsyn train static`` (ASL letters)."""
    path = tmp_path_factory.mktemp("model") / "asl.hsm"
    assert main(["train", "static", "--data", str(ASL_TABLE), "--no-holdout", "-o", str(path)]) == 0
    return path


# -- the one resolver ----------------------------------------------------------------------------------------------

def test_each_choice_resolves_to_its_recogniser(asl_model):
    assert isinstance(gesture_recognizer("common"), CommonFrameRecognizer)
    assert isinstance(gesture_recognizer(None), CommonFrameRecognizer)        # the default
    assert isinstance(gesture_recognizer("asl-rules"), RuleFrameRecognizer)
    assert gesture_recognizer("none") is None
    rec = gesture_recognizer(str(asl_model))
    assert isinstance(rec, ModelFrameRecognizer) and rec.name == str(asl_model)


@pytest.mark.parametrize("value", ["bogus", "", "asl", "Common"])
def test_a_bad_choice_is_one_input_error_naming_the_choices(value):
    with pytest.raises(InputError, match="not one of common, asl-rules, none and no such model file"):
        gesture_recognizer(value)


def test_a_file_that_is_not_a_gesture_model_is_an_error(tmp_path):
    bad = tmp_path / "x.hsm"
    bad.write_text("not a model")
    with pytest.raises(HandsynError, match="x.hsm"):
        gesture_recognizer(bad)


def test_compiled_common_model_equals_the_reference_on_every_video_frame(video):
    fast, ref = gesture_recognizer("common"), load_static_model("common")
    proba = ref.predict_proba(video["image"], video["size"])
    want = ref.classes_[np.argmax(proba, axis=1)]
    closed = gesture_recognizer("common", reject_threshold=np.inf)     # no open-set refusal
    got = [closed.predict_one(im, video["size"]) for im in video["image"]]
    assert [g for g, _ in got] == list(want)
    np.testing.assert_allclose([s for _, s in got], proba.max(axis=1), atol=1e-12)
    # at the stored point: the same hands refused as the reference (the distance and the confidence checks)
    names, score = ref.predict_with_score(video["image"], video["size"])
    got = [fast.predict_one(im, video["size"]) for im in video["image"]]
    assert [g for g, _ in got] == list(names)
    np.testing.assert_allclose([s for _, s in got], score, atol=1e-12)
    slow = gesture_recognizer("common", jit=False)
    assert [slow.predict_one(im, video["size"])[0] for im in video["image"][::40]] == list(names[::40])
    # the video is mostly an open hand: the common model names it so (not an ASL letter)
    assert np.mean(want == "open_palm") > 0.6 and np.mean(names == "open_palm") > 0.5


def test_rule_choice_gives_the_rules_label_and_score(video):
    rec, ref = gesture_recognizer("asl-rules"), StaticRuleRecognizer()
    names, score = ref.predict_with_score(video["image"], video["size"])
    got = [rec.predict_one(im, video["size"]) for im in video["image"]]
    assert [g for g, _ in got] == list(names)
    np.testing.assert_allclose([s for _, s in got], score)
    assert rec.predict_one(np.full((21, 3), np.nan), video["size"]) == ("unknown", 0.0)


def test_the_pipeline_labels_frames_with_the_chosen_recogniser(video, asl_model):
    rules = FrameRuleRecognizer()
    common = load_static_model("common")
    frames = range(0, 621, 60)
    for choice in ("common", "asl-rules", str(asl_model), "none"):
        pipe = FramePipeline("mitra", "joint", gestures=choice)
        got = [pipe.process(video["world"][k], video["image"][k], 1 / 30, str(video["hand"][k]), video["size"])
               .gesture for k in frames]
        if choice == "common":
            want = list(common.predict(video["image"][list(frames)], video["size"]))
        elif choice == "asl-rules":
            want = [rules.predict_one(video["image"][k], video["size"]) for k in frames]
        elif choice == "none":
            want = [None] * len(got)
        else:
            model = StaticGestureClassifier.load(asl_model)
            want = list(model.predict(video["image"][list(frames)], list(video["hand"][list(frames)]),
                                      video["size"]))
        assert got == want, choice
    assert FramePipeline("mitra", "joint").gesture_name == "common"


# -- the option on each command ------------------------------------------------------------------------------------

def _run(tmp_path: Path, capsys, choice: str) -> tuple[dict, np.ndarray]:
    out = tmp_path / f"run_{choice.replace('/', '_')}.mp4"
    rc = main(["run", "--source", str(VIDEO), "--robot", "mitra", "--mapping", "joint", "--max-frames", "6",
               "--gestures", choice, "--render", str(out), "--json", "-q"])
    assert rc == 0
    report = json.loads(capsys.readouterr().out)
    return report, iio.imread(out, index=3)


def test_run_draws_the_chosen_recognisers_label(tmp_path, capsys):
    common, img_common = _run(tmp_path, capsys, "common")
    rules, img_rules = _run(tmp_path, capsys, "asl-rules")
    none, img_none = _run(tmp_path, capsys, "none")
    assert common["gesture_recognizer"] == "common" and rules["gesture_recognizer"] == "asl-rules"
    assert none["gesture_recognizer"] == "none" and none["gestures"] == {}
    # the label on the person in the video: handedness and the chosen recogniser's gesture
    assert sum(common["video_labels"].values()) == 6
    assert {lab.split(": ")[1] for lab in common["video_labels"]} <= set(COMMON_LABELS)
    assert {lab.split(": ")[1] for lab in rules["video_labels"]} <= ASL_LETTERS
    assert set(none["video_labels"]) == {"Right"}
    assert set(common["gestures"]) == {lab.split(": ")[1] for lab in common["video_labels"]}
    # the person half differs (its label), the robot half is the same (same commands)
    half = img_common.shape[1] // 2

    def diff(a: np.ndarray, b: np.ndarray) -> float:    # fraction of pixels changed beyond H.264 noise
        return float(np.mean(np.abs(a.astype(int) - b).max(axis=-1) > 40))

    assert diff(img_common[:, :half], img_rules[:, :half]) > 1e-3
    assert diff(img_common[:, :half], img_none[:, :half]) > 1e-3
    assert diff(img_common[:, half + 8:], img_rules[:, half + 8:]) < 1e-4


def test_run_prints_the_gestures_it_saw(capsys):
    assert main(["run", "--source", str(VIDEO), "--mapping", "joint", "--max-frames", "3", "-q"]) == 0
    line = [ln for ln in capsys.readouterr().out.splitlines() if ln.startswith("gestures (")]
    assert line and line[0].startswith("gestures (common): ")


def test_demo_takes_the_option(tmp_path, capsys):
    assert main(["demo", "-o", str(tmp_path / "a"), "--max-frames", "2", "--no-robot", "--no-progress",
                 "--gestures", "asl-rules"]) == 0
    res = json.loads((tmp_path / "a" / "demo_summary.json").read_text())
    assert res["recognizer"] == "asl-rules"
    by_name = {im["name"]: im["gestures"] for im in res["images"]}
    assert by_name["victory.jpg"] == ["V"]
    assert main(["demo", "-o", str(tmp_path / "b"), "--max-frames", "2", "--no-robot", "--no-progress"]) == 0
    res = json.loads((tmp_path / "b" / "demo_summary.json").read_text())
    assert res["recognizer"] == "common"
    assert {im["name"]: im["gestures"] for im in res["images"]}["victory.jpg"] == ["victory"]
    assert "gesture (common)" in capsys.readouterr().out


def test_recognize_takes_the_option(tmp_path, asl_model):
    for choice in ("common", "asl-rules", str(asl_model)):
        out = tmp_path / "g.csv"
        assert main(["recognize", str(ASL_TABLE), "--gestures", choice, "-o", str(out)]) == 0
        got = set(pd.read_csv(out, keep_default_na=False)["gesture"].astype(str))
        if choice == "common":
            assert got <= set(COMMON_LABELS)
        else:
            assert got <= ASL_LETTERS and len(got) > 3
    # the older spellings still work and agree
    assert main(["recognize", str(ASL_TABLE), "--rules", "asl", "-o", str(tmp_path / "r.csv")]) == 0
    assert main(["recognize", str(ASL_TABLE), "--gestures", "asl-rules", "-o", str(tmp_path / "s.csv")]) == 0
    pd.testing.assert_frame_equal(pd.read_csv(tmp_path / "r.csv"), pd.read_csv(tmp_path / "s.csv"))


@pytest.mark.parametrize("argv", [
    ["run", "--source", str(VIDEO), "--max-frames", "2"],
    ["demo", "--no-robot", "--max-frames", "1"],
    ["recognize", str(ASL_TABLE)],
])
def test_a_bad_value_is_one_error_and_exit_2_on_each_command(argv, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main([*argv, "--gestures", "asl_rulez"]) == 2
    line = one_error_line(capsys)
    assert "--gestures 'asl_rulez': not one of common, asl-rules, none" in line
    assert list(tmp_path.iterdir()) == []          # nothing written before the check


def test_recognize_refuses_none_and_two_choices(capsys):
    assert main(["recognize", str(ASL_TABLE), "--gestures", "none"]) == 2
    assert "recognize needs a recogniser" in one_error_line(capsys)
    assert main(["recognize", str(ASL_TABLE), "--gestures", "common", "--rules", "asl"]) == 2
    assert "--gestures and --rules: give one" in one_error_line(capsys)


# -- woman_hands.jpg: open fingers are not a fist ------------------------------------------------------------------

@pytest.fixture(scope="module")
def woman_hands() -> tuple[np.ndarray, tuple[int, int]]:
    """Both hands of woman_hands.jpg, found by the real MediaPipe model; the upper hand (on the forehead) first."""
    from handsyn.capture import HandLandmarkDetector, read_image
    img = shared_path("hand_media", "woman_hands.jpg")
    task = shared_path("models", "hand_landmarker.task")
    rgb = read_image(img)
    with HandLandmarkDetector(task, num_hands=2, mode="image") as det:
        hands = det.detect(rgb, frame=0, source=img.name)
    assert len(hands) == 2
    hands.sort(key=lambda h: h.landmarks[0, 1])
    return np.stack([h.landmarks for h in hands]), (hands[0].image_width, hands[0].image_height)


def test_the_open_hand_on_the_forehead_is_not_a_fist(woman_hands):
    lm, size = woman_hands
    px = lm[..., :2] * np.array(size)
    assert (extension_ratios(px)[0, 1:] >= 1.5).all()          # its finger states: all four fingers open
    model = load_static_model("common")
    # named open_palm with and without the open-set checks (at the stored point the confidence check keeps 99 % of
    # held-out people's hands; at 0.85 it refused this one, largest probability 0.88)
    inf = np.inf
    assert model.predict(lm, size, reject_threshold=inf)[0] == "open_palm"
    assert gesture_recognizer("common", reject_threshold=inf).predict_one(lm[0], size)[0] == "open_palm"
    assert model.predict(lm, size)[0] == gesture_recognizer("common").predict_one(lm[0], size)[0] == "open_palm"
    # without the finger-state check the model alone reads it a fist: the check is what fixes it
    model.check_fingers = False
    assert model.predict(lm, size, reject_threshold=inf)[0] == "closed_fist"
    model.check_fingers = True
    # raw landmarks without the image size (a table): not a fist either
    assert model.predict(lm)[0] != "closed_fist"


def test_recognize_names_the_open_hand_open_palm(woman_hands, tmp_path):
    out = tmp_path / "w.csv"
    img = shared_path("hand_media", "woman_hands.jpg")
    task = shared_path("models", "hand_landmarker.task")
    assert main(["recognize", str(img), "--hand-model", str(task), "-o", str(out)]) == 0
    res = pd.read_csv(out)
    fingers = res[["index", "middle", "ring", "pinky"]].eq("open").all(axis=1)
    assert fingers.any()
    assert (res.loc[fingers, "gesture"] != "closed_fist").all()


def test_finger_check_moves_only_the_fist_probability():
    classes = np.array(["closed_fist", "none", "open_palm"])
    open_hand = np.zeros((1, 21, 2))
    for mcp in (5, 9, 13, 17):                         # each finger straight out, twice its MCP's distance
        open_hand[0, mcp] = [mcp / 20, -1.0]
        open_hand[0, mcp + 1: mcp + 4] = [[mcp / 20, -1.4], [mcp / 20, -1.7], [mcp / 20, -2.0]]
    fist = open_hand.copy()
    fist[0, [8, 12, 16, 20], 1] = -0.8                 # tips back at the palm
    p = np.array([[0.6, 0.1, 0.3]])
    np.testing.assert_allclose(finger_check(open_hand, p, classes), [[0.0, 0.25, 0.75]])
    assert finger_check(fist, p, classes) is p
    np.testing.assert_allclose(finger_check(open_hand, np.array([[1.0, 0.0, 0.0]]), classes), [[0, 1, 0]])
