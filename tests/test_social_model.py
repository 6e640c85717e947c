"""``handsyn social run --model``: gestures recognised live from a skeleton drive the social robot's reactions.

The body model is trained here on UTKinect subjects 2-10 and run on subject 1's recording (an unseen person).
"""
from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import shared_path

from handsyn.cli.main import main
from handsyn.body.skeletons import read_utkinect
from handsyn.errors import InputError
from handsyn.body import BodySequenceRecognizer, save_body_model
from handsyn.link import read_joint_states
from handsyn.robots import load_robot
from handsyn.social.behaviour import BehaviourEngine
from handsyn.social.reactions import load_reactions
from handsyn.body.recording import read_recording
from handsyn.body.skeletons import KINECT_V1_JOINTS
from handsyn.social.speech import engine_available, read_wav

_OK, _WHY = engine_available()


@pytest.fixture(scope="module")
def utk_model(tmp_path_factory):
    """temporal-lda on UTKinect subjects 2-10 (subject 1 held out)."""
    data = read_utkinect(shared_path("kinect_skeletons/UTKinect"))
    train = data.subset(data.subjects != 1)
    model = BodySequenceRecognizer("temporal-lda").fit(train.sequences, train.labels, train.joints)
    return save_body_model(model, tmp_path_factory.mktemp("model") / "utk.zip")


def _segments(label_file, seq: str) -> dict[str, tuple[int, int]]:
    """Ground-truth action segments (frame ids) of one sequence, read straight from actionLabel.txt."""
    lines = [ln.strip() for ln in label_file.read_text().splitlines() if ln.strip()]
    i = lines.index(seq)
    out = {}
    for ln in lines[i + 1:i + 11]:
        name, rest = ln.split(":")
        a, b = rest.split()
        out[name.strip()] = (int(a), int(b))
    return out


def test_aliases_map_dataset_labels_and_are_validated(tmp_path):
    t = load_reactions()
    assert t.get("wave_hands").gesture == "shake_hand" and t.get("clap_hands").utterance == "Thank you for your praise."
    assert t.get("walk") is None
    answered, silent = t.coverage(["walk", "push", "praise"])
    assert answered == {"push": "stop", "praise": "praise"} and silent == ["walk"]
    for body, message in [
        ("reactions:\n  praise: {utterance: Hi}\naliases: {clap: applause}\n",
         "'applause' is not a gesture the table answers"),
        ("reactions:\n  praise: {utterance: Hi}\n  stop: {}\naliases: {stop: praise}\n", "cannot shadow"),
        ("reactions:\n  praise: {utterance: Hi}\naliases: [clap]\n", "'aliases' must be a mapping"),
    ]:
        p = tmp_path / "r.yaml"
        p.write_text(body)
        with pytest.raises(InputError, match=message):
            load_reactions(p)
    eng = BehaviourEngine(t, speak=False)
    assert eng.on_gesture("walk") is None and eng.on_gesture("walk") is None and eng.unanswered == {"walk": 2}
    assert eng.on_gesture("clap_hands", score=0.9).gesture == "praise"
    assert eng.events[-1]["label"] == "clap_hands" and eng.events[-1]["gesture"] == "praise"


def test_recording_reader_uses_the_dataset_joint_names(tmp_path):
    rec = read_recording(shared_path("kinect_skeletons/UTKinect/joints/joints_s01_e01.txt"))
    assert rec.joint_names == KINECT_V1_JOINTS and rec.frame_ids[0] == 190 and rec.times[0] == 0.0
    np.testing.assert_allclose(rec.times[1:], (rec.frame_ids[1:] - 190) / 30.0)
    msr = read_recording(shared_path("kinect_skeletons/MSRAction3D/real_world_coordinates/a01_s01_e01_skeleton3D.txt"))
    k = msr.in_kinect_order()                          # MSRAction3D's own joint order, found by name
    np.testing.assert_array_equal(k[:, KINECT_V1_JOINTS.index("head")], msr.joints[:, msr.joint_names.index("head")])


def test_model_or_labels_exactly_one(tmp_path, capsys, utk_model):
    skel = shared_path("kinect_skeletons/UTKinect/joints/joints_s01_e01.txt")
    with pytest.raises(SystemExit):
        main(["social", "run", "--skeleton", str(skel), "-o", str(tmp_path)])
    assert "one of the arguments --model --labels is required" in capsys.readouterr().err
    table = tmp_path / "r.yaml"
    table.write_text("reactions:\n  praise: {utterance: Thanks}\n")
    assert main(["social", "run", "--skeleton", str(skel), "--model", str(utk_model), "--reactions", str(table),
                 "-o", str(tmp_path / "o")]) == 2
    assert "answers none of the classes of body model" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


@pytest.mark.skipif(not _OK, reason=f"espeak-ng unavailable: {_WHY}")
def test_social_run_with_a_body_model_end_to_end(tmp_path, utk_model):
    joints = shared_path("kinect_skeletons/UTKinect/joints")
    out = tmp_path / "out"
    rc = main(["social", "run", "--skeleton", str(joints / "joints_s01_e01.txt"), "--model", str(utk_model),
               "-o", str(out), "--speed", "20", "--no-render"])
    assert rc == 0
    ev = json.loads((out / "events.json").read_text())
    assert ev["status"] == "completed" and ev["perception"]["decisions"] > 50 and ev["perception"]["bad_frames"] == 0
    reactions = [r for r in ev["reactions"] if "gesture" in r]
    assert reactions and all(r["label"] in ("wave_hands", "clap_hands", "push") for r in reactions)
    assert ev["unanswered"] and "walk" in ev["unanswered"] and ev["ignored_unknown"] == sum(ev["unanswered"].values())
    # the greeting: the person's wave (ground truth from the data set's own annotation) answered by a handshake
    wave = _segments(joints / "actionLabel.txt", "s01_e01")["waveHands"]
    shakes = [r for r in reactions if r["gesture"] == "shake_hand"]
    assert shakes and all((wave[0] - 190) / 30 <= r["t"] <= (wave[1] - 190) / 30 + 1.0 for r in shakes)
    audio, rate = read_wav(out / "speech.wav")
    t0 = int(reactions[0]["t"] * rate)
    assert np.abs(audio[t0:t0 + rate]).max() > 1000 and np.abs(audio[:t0 - 10]).max() == 0
    assert (out / "visemes.csv").read_text().startswith("time_s,viseme,weight\n")
    spec = load_robot("dual_iiwa")
    msgs = read_joint_states(out / "arm_commands.mcap")
    q = np.array([m["position"] for m in msgs])
    assert len(q) == ev["commands"] and all(spec.within_limits(x) for x in q)
    assert np.all(np.abs(np.diff(q, axis=0)) <= spec.velocity * 0.01 + 1e-9)
    np.testing.assert_allclose(q[-1], spec.safe, atol=1e-9)


_SEGMENT = {"wave_hands": "waveHands", "clap_hands": "clapHands", "push": "push"}


@pytest.mark.skipif(not _OK, reason=f"espeak-ng unavailable: {_WHY}")
def test_gated_decisions_react_inside_the_annotated_gesture(tmp_path, utk_model):
    """``--min-score 0.9 --hold 4`` (chosen on subjects 2-10, each held out in turn, docs/body.md): on the unseen
    subject every reaction falls inside the annotated segment of the action that set it off."""
    joints = shared_path("kinect_skeletons/UTKinect/joints")
    out = tmp_path / "out"
    rc = main(["social", "run", "--skeleton", str(joints / "joints_s01_e01.txt"), "--model", str(utk_model),
               "-o", str(out), "--speed", "20", "--no-render", "--min-score", "0.9", "--hold", "4"])
    assert rc == 0
    ev = json.loads((out / "events.json").read_text())
    reactions = [r for r in ev["reactions"] if "gesture" in r]
    seg = _segments(joints / "actionLabel.txt", "s01_e01")
    assert reactions
    for r in reactions:
        a, b = seg[_SEGMENT[r.get("label", r["gesture"])]]
        assert (a - 190) / 30 <= r["t"] <= (b - 190) / 30 + 1.0, r


def test_hold_is_checked_before_anything_starts(tmp_path, capsys, utk_model):
    skel = shared_path("kinect_skeletons/UTKinect/joints/joints_s01_e01.txt")
    assert main(["social", "run", "--skeleton", str(skel), "--model", str(utk_model), "--hold", "0",
                 "-o", str(tmp_path / "o")]) == 2
    assert "--hold must be at least 1" in capsys.readouterr().err and not (tmp_path / "o").exists()
