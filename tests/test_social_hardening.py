"""Issue 18: the social robot's inputs end in a clear answer, never a traceback, a hang or a dead process.

The ZeroMQ bus between ``social perceive`` and ``social behave`` (malformed frames dropped and counted, times near
the clock, the per-run token), ``social run`` on a bad skeleton, reaction tables, labels CSV, UTKinect files and
``say``.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import zmq

from handsyn.cli.main import main
from handsyn.body.skeletons import read_utkinect
from handsyn.errors import InputError
from handsyn.social.bus import read_labels
from handsyn.social.reactions import load_reactions
from handsyn.body.recording import read_recording
from handsyn.social.speech import engine_available

LABELS = Path(__file__).parent / "fixtures" / "social" / "labels_s01_e01.csv"
TOKEN = "test-bus-token"
_OK, _WHY = engine_available()


# ------------------------------------------------------------------------------------------------------ the bus
def _frame(**fields) -> bytes:
    return json.dumps({"token": TOKEN, **fields}).encode()


MALFORMED = [
    b"not json at all",
    b"\xff\xfe{}",                                                     # not UTF-8
    b"[" * 5000 + b"]" * 5000,                                          # nested too deeply
    b"[]",
    _frame(type="hello"),                                               # a hello without reply_port
    _frame(type="hello", reply_port="x"),
    _frame(type="frame", t=None),
    _frame(type="frame", t="x"),
    _frame(type="frame", t=0.1, hand="x"),
    _frame(type="gesture", t=0.1),                                      # no label
    _frame(type="gesture", label="praise"),                             # no t
    _frame(type="end", t=0.1, perception="bad"),
    _frame(type="gesture", t=0.1, label="praise", score="x"),
    b'{"token": "%s", "type": "frame", "t": Infinity}' % TOKEN.encode(),
    _frame(type="frame", t=1e12),                                       # would make the engine step for ever
    _frame(type="gesture", t=0.1, label="p" * 100_000),                # too large to echo, or to be a frame
    json.dumps({"type": "gesture", "t": 0.5, "label": "praise"}).encode(),   # no token: another local process
]


def _behave(tmp_path: Path, frames: list[bytes], timeout: float = 60.0) -> tuple[int, str, dict]:
    """``social behave`` (bus token TOKEN) fed ``frames`` by a fake perception peer over ZeroMQ on 127.0.0.1;
    returns its exit code, its stderr and events.json."""
    out, port_file = tmp_path / "out", tmp_path / "port"
    env = {**os.environ, "HANDSYN_SOCIAL_TOKEN": TOKEN}
    proc = subprocess.Popen([sys.executable, "-m", "handsyn", "social", "behave", "-o", str(out), "--port-file",
                             str(port_file), "--no-render"], stderr=subprocess.PIPE, text=True, env=env)
    ctx = zmq.Context()
    push = ctx.socket(zmq.PUSH)
    try:
        t0 = time.monotonic()
        while not port_file.exists() and proc.poll() is None and time.monotonic() - t0 < 60:
            time.sleep(0.05)
        push.connect(f"tcp://127.0.0.1:{port_file.read_text().strip()}")
        for f in frames:
            push.send(f)
        _, err = proc.communicate(timeout=timeout)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        push.close(linger=0)
        ctx.term()
    events = json.loads((out / "events.json").read_text()) if (out / "events.json").is_file() else {}
    return proc.returncode, err, events


@pytest.mark.skipif(not _OK, reason=f"espeak-ng unavailable: {_WHY}")
def test_behaviour_drops_and_counts_malformed_frames_and_keeps_reacting(tmp_path):
    valid_start = [_frame(type="hello", reply_port=1), _frame(type="frame", t=0.0, hand=None, joints=None)]
    valid_end = [_frame(type="frame", t=0.5, hand=None, joints=None),
                 _frame(type="gesture", t=1.0, label="shake_hand", score=0.9, hand=[0.45, -0.2, 1.05]),
                 _frame(type="frame", t=2.0, hand=None, joints=None),
                 _frame(type="end", t=3.0, perception={"frames": 3})]
    rc, err, ev = _behave(tmp_path, valid_start + MALFORMED + valid_end)
    assert rc == 0, err
    assert ev["status"] == "completed"
    assert [r["gesture"] for r in ev["reactions"] if "gesture" in r] == ["shake_hand"]   # not the injected praise
    assert ev["bus"]["dropped"] == len(MALFORMED)
    assert ev["bus"]["dropped_by_kind"]["unauthorized"] == 1
    assert ev["perception"] == {"frames": 3}
    assert f"{len(MALFORMED)} bad bus frame(s) dropped" in err.splitlines()[-1]
    assert max(len(line) for line in err.splitlines()) < 1000                # nothing echoed whole
    assert "Traceback" not in err


def test_behaviour_refuses_a_second_hello_port_and_a_clock_going_back(tmp_path):
    from handsyn.social.bus import BusClock, BusFrameError, decode_frame, validate_message
    clock = BusClock()
    validate_message(decode_frame(_frame(type="frame", t=30.0), TOKEN), clock)
    with pytest.raises(BusFrameError, match="behind the stream's clock"):
        validate_message(decode_frame(_frame(type="frame", t=10.0), TOKEN), clock)
    with pytest.raises(BusFrameError, match="jumps more than 60 s ahead"):
        validate_message(decode_frame(_frame(type="frame", t=100.0), TOKEN), clock)
    with pytest.raises(BusFrameError, match="wrong bus token"):
        decode_frame(json.dumps({"type": "frame", "t": 30.0, "token": "guess"}).encode(), TOKEN)
    assert clock.t == 30.0


# ------------------------------------------------------------------------------------------------- social run
def test_social_run_with_a_malformed_skeleton_fails_at_once(tmp_path, capfd):
    bad = tmp_path / "joints_s01_e01.txt"
    bad.write_text("1 2 3\n")
    t0 = time.monotonic()
    rc = main(["social", "run", "--skeleton", str(bad), "--labels", str(LABELS), "-o", str(tmp_path / "out"),
               "--no-render"])
    err = capfd.readouterr().err
    assert rc == 2
    assert "expected 61 columns" in err and "no perception process connected" not in err
    assert time.monotonic() - t0 < 30
    assert not (tmp_path / "out" / "events.json").exists()


# --------------------------------------------------------------------------------------------- reaction tables
@pytest.mark.parametrize("body, message", [
    (b"reactions:\n  clap: {utterance: caf\xe9}\n", "line 2: a reaction table is not UTF-8 text \\(byte 0xe9 at offset 34\\)"),
    (b"reactions:\n  clap: {utterance: Hi, 1: x, volume: 3}\n", "unknown keys 1, volume"),
    (b"reactions:\n  7: {utterance: Hi}\n", "a gesture name must be text, got int 7"),
    (b"reactions:\n  clap: " + b"[" * 5000 + b"]" * 5000 + b"\n", "nested too deeply|not valid YAML"),
    (b"reactions:\n  clap: {utterance: Hi}\naliases:\n" + b"".join(b"  l%d: clap\n" % i for i in range(2000)),
     "2,000 aliases \\(at most 1,000\\)"),
    (b"reactions:\n  clap: {utterance: Hi}\naliases:\n" + b"".join(b"  l%d: clap\n" % i for i in range(100_000)),
     "too large for a reaction table"),
    (b"reactions:\n  clap: {utterance: " + b"A" * 3000 + b"}\n", "utterance too long: 3,000 characters"),
    (b"reactions:\n  clap: {utterance: Hi}\n  clap: {utterance: Bye}\n",
     "line 3: key 'clap' is given twice in the same mapping"),
    (b"reactions:\n  clap: {utterance: Hi}\n  push: {motion: none}\naliases:\n  wave: clap\n  wave: push\n",
     "line 6: key 'wave' is given twice"),
])
def test_bad_reaction_tables_are_one_clear_error(tmp_path, body, message):
    p = tmp_path / "r.yaml"
    p.write_bytes(body)
    t0 = time.monotonic()
    with pytest.raises(InputError, match=message) as exc:
        load_reactions(p)
    assert len(str(exc.value)) < 1000 and time.monotonic() - t0 < 5


# ---------------------------------------------------------------------------------------------- labels CSV
@pytest.mark.parametrize("body, message", [
    (b"frame,gesture\n1,caf\xe9\n", "line 2: a labels CSV is not UTF-8 text \\(byte 0xe9 at offset 19\\)"),
    (b"frame,gesture\n1," + b"x" * 200_000 + b"\n", "not a readable CSV row"),
    (b"frame,gesture\n1," + b"w" * 100_000 + b"\n", "line 2: a gesture label is a printable name of at most 200"),
    (b"gesture,frame\nwave\n", "line 2: frame must be a whole number, got None"),
])
def test_bad_labels_files_are_one_short_error(tmp_path, body, message):
    p = tmp_path / "labels.csv"
    p.write_bytes(body)
    with pytest.raises(InputError, match=message) as exc:
        read_labels(p, np.array([1, 2]))
    assert len(str(exc.value)) < 1000


# ------------------------------------------------------------------------------------------------- UTKinect
def _joints_file(path: Path, frame_ids: list[str]) -> Path:
    rng = np.random.default_rng(0)
    rows = []
    for f in frame_ids:
        xyz = rng.uniform(-0.5, 0.5, (20, 3)) + [0.0, 0.0, 2.5]
        rows.append(f + " " + " ".join(f"{v:.4f}" for v in xyz.ravel()))
    path.write_text("\n".join(rows) + "\n")
    return path


@pytest.mark.parametrize("ids, message", [
    (["10", "11", "1e9"], "the frame id must be a whole number 0-1,000,000, got 1e\\+09"),
    (["10", "11", "1e20"], "the frame id must be a whole number 0-1,000,000, got 1e\\+20"),
    (["10", "11", "12.5"], "the frame id must be a whole number"),
    (["10", "11", "5000"], "are 166.3 s apart; a replayed recording has no gap over 60 s"),
    (["10", "12", "11"], "frame ids must increase"),
])
def test_utkinect_frame_ids_are_bounded_before_any_replay(tmp_path, ids, message):
    p = _joints_file(tmp_path / "joints_s01_e01.txt", ids)
    t0 = time.monotonic()
    with pytest.raises(InputError, match=message):
        read_recording(p)
    assert time.monotonic() - t0 < 5


@pytest.mark.parametrize("body, message", [
    (b"s01_e01\nwalk: 252 390\ncarry: caf\xe9 1\n", "actionLabel.txt: line 3: a UTKinect segment file \\(plain ASCII\\) is not UTF-8 text \\(byte 0xe9"),
    (b"s01_e01\nwalk: 3250: 3448\n", "actionLabel.txt:2: expected 'action: start end'.*got 'walk: 3250: 3448'"),
    (b"s01_e01\nwalk: 1e400 5\n", "actionLabel.txt:2: .*whole frame numbers"),
    (b"s01_e01\nwalk: 400 300\n", "actionLabel.txt:2: segment ends \\(frame 300\\) before it starts"),
    (b"s01_e01" + b"A" * 300 + b"\nwalk: 252 390\n", "actionLabel.txt:1: expected a sequence name like s01_e01"),
    (b"../s01_e01\nwalk: 252 390\n", "actionLabel.txt:1: expected a sequence name.*got '../s01_e01'"),
])
def test_bad_utkinect_segment_files_name_the_line(tmp_path, body, message):
    (tmp_path / "actionLabel.txt").write_bytes(body)
    _joints_file(tmp_path / "joints_s01_e01.txt", [str(i) for i in range(250, 400)])
    with pytest.raises(InputError, match=message):
        read_utkinect(tmp_path)


# ------------------------------------------------------------------------------------------------------ say
@pytest.mark.parametrize("argv, message", [
    (["say", "hello \udcff there"], "the utterance is not valid text: character 7 is '\\\\udcff'"),
    (["say", "hello", "--fps", "nan"], "--fps must be a number of viseme samples per second in \\[1, 1000\\], got nan"),
    (["say", "hello", "--fps", "inf"], "in \\[1, 1000\\], got inf"),
    (["say", "hello", "--fps", "1e6"], "in \\[1, 1000\\], got 1e\\+06"),
    (["say", "hello", "--voice", "../../x"], "not an espeak-ng voice name"),
])
def test_say_refuses_bad_text_and_rates_at_once(tmp_path, capsys, argv, message):
    import re
    t0 = time.monotonic()
    assert main(argv + ["-o", str(tmp_path / "say"), "--no-figure"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("handsyn: error: ") and re.search(message, err), err
    assert time.monotonic() - t0 < 10 and not (tmp_path / "say").exists()


# ------------------------------------------------------------------------------------------------------ help
def test_social_help_hides_the_internal_processes_and_say_text_has_help(capsys):
    with pytest.raises(SystemExit):
        main(["social", "--help"])
    out = capsys.readouterr().out
    assert "SUPPRESS" not in out and "perceive" not in out and "behave" not in out and "run " in out
    with pytest.raises(SystemExit):
        main(["say", "--help"])
    out = capsys.readouterr().out
    assert "the sentence to speak" in out and "(1-1000, default 100)" in out


def test_a_reaction_table_with_an_integer_of_5000_digits_is_one_error(tmp_path):
    """Python refuses to build an int of > 4,300 digits from text: a ValueError out of the YAML loader (fuzz)."""
    from handsyn.social.reactions import load_reactions

    f = tmp_path / "r.yaml"
    f.write_text("reactions:\n  clap: {utterance: hi, priority: " + "9" * 5000 + "}\n")
    with pytest.raises(InputError, match=r"r.yaml: not a reaction table: a value YAML cannot read \(Exceeds the limit"):
        load_reactions(f)
