"""Reactions as data, the behaviour engine, and perception + behaviour as two processes over ZeroMQ."""
from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import shared_path

from handsyn.cli.main import main
from handsyn.errors import InputError
from handsyn.link import read_joint_states
from handsyn.robots import load_robot
from handsyn.social.behaviour import BehaviourEngine
from handsyn.social.bus import EXIT_PEER_LOST, read_labels
from handsyn.social.reactions import load_reactions
from handsyn.social.speech import engine_available, read_wav

LABELS = Path(__file__).parent / "fixtures" / "social" / "labels_s01_e01.csv"
_OK, _WHY = engine_available()


def test_shipped_table_is_the_papers_table_1():
    t = load_reactions()
    assert len(t.reactions) == 12 and set(t.reactions) == set(t.gestures)
    assert t.get("shake_hand").utterance == "Nice to meet you." and t.get("shake_hand").motion == "handshake"
    assert t.get("call").expression == "head_shake" and t.get("object").expression == "sad"
    with pytest.raises(InputError, match="recogniser does not know: be_confident"):
        t.check_vocabulary([g for g in t.gestures if g != "be_confident"])


@pytest.mark.parametrize("body, message", [
    ("gestures: [wave]\nreactions:\n  clap: {utterance: Hi}\n", "unknown gesture 'clap'"),
    ("reactions:\n  clap: {motion: backflip}\n", "unknown motion 'backflip'; known: none, handshake"),
    ("reactions:\n  clap: {expression: angry}\n", "unknown expression 'angry'"),
    ("reactions:\n  clap: {utterance: '  '}\n", "empty utterance"),
    ("reactions:\n  clap: {utterance: Hi, volume: 3}\n", "unknown keys volume"),
    ("reactions: {}\n", "non-empty 'reactions'"),
    ("reactions:\n  clap: {}\nidle: {period_s: 0}\n", "idle.period_s"),
])
def test_bad_reaction_tables_are_named(tmp_path, body, message):
    p = tmp_path / "r.yaml"
    p.write_text(body)
    with pytest.raises(InputError, match=message):
        load_reactions(p)


def test_labels_hold_until_the_next_row(tmp_path):
    assert read_labels(LABELS, np.array([190, 530, 600, 1750, 1800])) == ["", "be_confident", "", "shake_hand", ""]
    bad = tmp_path / "l.csv"
    bad.write_text("frame,label\n1,x\n")
    with pytest.raises(InputError, match="columns frame,gesture"):
        read_labels(bad, np.array([1]))


def test_engine_reacts_ignores_while_busy_and_keeps_commands_safe():
    eng = BehaviourEngine(load_reactions(), speak=False)
    spec = load_robot("dual_iiwa")
    eng.run_until(0.5)
    idle = np.array(eng.commands)
    assert np.ptp(idle, axis=0).max() > 1e-4                       # idle: never completely still
    assert eng.on_gesture("wave_unknown") is None and eng.ignored_unknown == 1
    assert eng.on_gesture("shake_hand").motion == "handshake"
    eng.run_until(1.0)
    assert eng.on_gesture("praise") is None and eng.ignored_busy == 1
    eng.settle()
    cmds = np.array(eng.commands)
    assert all(spec.within_limits(q) for q in cmds)
    assert np.all(np.abs(np.diff(cmds, axis=0)) <= spec.velocity * eng.dt + 1e-9)
    assert eng.events[0]["handshake"]["reached"]
    np.testing.assert_allclose(cmds[-1], spec.safe, atol=1e-9)


@pytest.mark.skipif(not _OK, reason=f"espeak-ng unavailable: {_WHY}")
def test_social_run_end_to_end_over_the_bus(tmp_path):
    skel = shared_path("kinect_skeletons/UTKinect/joints/joints_s01_e01.txt")
    out = tmp_path / "out"
    rc = main(["social", "run", "--skeleton", str(skel), "--labels", str(LABELS), "-o", str(out),
               "--speed", "20", "--no-render"])
    assert rc == 0
    ev = json.loads((out / "events.json").read_text())
    assert ev["status"] == "completed" and ev["within_limits"] and ev["max_joint_speed_ratio"] <= 1 + 1e-9
    assert [r["gesture"] for r in ev["reactions"]] == ["be_confident", "shake_hand", "succeed"]
    assert [r["motion"] for r in ev["reactions"]] == ["open_arms", "handshake", "wave"]
    hs = ev["reactions"][1]["handshake"]
    # the handshake follows the live hand: at 1 m the person pulls it back out of the arm's reach (the push ends),
    # so the robot asks them to come closer (spoken: the come-closer line is in the audio) and then gives up
    assert hs["follow"] and not hs["reached"] and len(hs["come_closer"]) >= 1
    assert [e["event"] for e in hs["events"]][-1] == "give_up"
    assert ev["utterances"] == 3 + len(hs["come_closer"])
    audio, rate = read_wav(out / "speech.wav")
    assert len(audio) / rate == pytest.approx(ev["duration_s"], abs=0.05)
    t_speech = int(ev["reactions"][0]["t"] * rate)
    assert np.abs(audio[t_speech:t_speech + rate]).max() > 1000 and np.abs(audio[:t_speech - 10]).max() == 0
    assert (out / "visemes.csv").read_text().startswith("time_s,viseme,weight\n")
    assert len(read_joint_states(out / "arm_commands.mcap")) == ev["commands"]


def _behave_and_perceive(tmp_path, **perceive_kw):
    """Start ``social behave`` (its stderr piped), wait for its port file, then ``social perceive`` replaying UTKinect
    s01_e01 at 5x into it; ``perceive_kw`` go to that Popen. Returns (behave, perceive, output folder)."""
    skel = shared_path("kinect_skeletons/UTKinect/joints/joints_s01_e01.txt")
    out, port_file = tmp_path / "out", tmp_path / "port"
    py = [sys.executable, "-m", "handsyn", "social"]
    behave = subprocess.Popen(py + ["behave", "-o", str(out), "--port-file", str(port_file), "--no-render"],
                              stderr=subprocess.PIPE, text=True)
    t0 = time.monotonic()
    while not port_file.exists() and time.monotonic() - t0 < 60:
        time.sleep(0.05)
    perceive = subprocess.Popen(py + ["perceive", "--skeleton", str(skel), "--labels", str(LABELS),
                                      "--connect", f"tcp://127.0.0.1:{port_file.read_text().strip()}",
                                      "--speed", "5"], **perceive_kw)
    return behave, perceive, out


def test_behaviour_goes_safe_when_perception_dies(tmp_path):
    behave, perceive, out = _behave_and_perceive(tmp_path)
    seen = []
    for line in behave.stderr:                                      # until the first reaction has started
        seen.append(line)
        if "gesture 'be_confident'" in line:
            break
    perceive.send_signal(signal.SIGKILL)                            # dies without a word
    perceive.wait()
    _, err = behave.communicate(timeout=120)
    err = "".join(seen) + err
    assert behave.returncode == EXIT_PEER_LOST
    assert "perception silent for 1.0 s: arms to the safe posture" in err
    ev = json.loads((out / "events.json").read_text())
    assert ev["status"].startswith("perception silent") and ev["within_limits"]
    msgs = read_joint_states(out / "arm_commands.mcap")
    np.testing.assert_allclose(msgs[-1]["position"], load_robot("dual_iiwa").safe, atol=1e-9)


def test_social_run_bad_input(tmp_path, capsys):
    assert main(["social", "run", "--skeleton", str(tmp_path / "none.txt"), "--labels", str(LABELS),
                 "-o", str(tmp_path)]) == 2
    assert "skeleton file" in capsys.readouterr().err


def test_perception_stops_and_says_so_when_behaviour_dies(tmp_path):
    behave, perceive, out = _behave_and_perceive(tmp_path, stderr=subprocess.PIPE, text=True)
    for line in behave.stderr:
        if "gesture 'be_confident'" in line:
            break
    behave.send_signal(signal.SIGKILL)
    behave.wait()
    _, err = perceive.communicate(timeout=60)
    assert perceive.returncode == EXIT_PEER_LOST
    assert "behaviour process silent for 2.0 s: stopping the replay" in err
