"""Live EMG over Lab Streaming Layer: a real outlet and inlet in this process carry real 3DC samples."""
from __future__ import annotations

import dataclasses
import threading
import time
import uuid
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from conftest import one_error_line, shared_path

from handsyn.cli.main import main
from handsyn.emg.live import EmgChunk, LslEmgOutlet, LslEmgSource, LslStreamNotFoundError, replay_recording
from handsyn.emg.readers import list_emg_files, read_3dc_file, read_myo_file
from handsyn.emg.recognizer import EmgGestureClassifier, EmgWindowStream

pytest.importorskip("pylsl", reason="pylsl (LSL) is not installed: pip install 'handsyn[lsl]'")

FIX = Path(__file__).parent / "fixtures" / "emg" / "3dc"


def _collect(src: LslEmgSource, n: int, timeout_s: float = 10.0) -> list[EmgChunk]:
    chunks, got, t0 = [], 0, time.monotonic()
    while got < n and time.monotonic() - t0 < timeout_s:
        c = src.read(timeout_s=0.2)
        if len(c):
            chunks.append(c)
            got += len(c)
    return chunks


def test_real_emg_round_trips_through_lsl_and_is_recognised_live():
    rec = read_3dc_file(FIX / "test" / "3dc_EMG_gesture_0_7.txt")
    sid = f"handsyn-test-{uuid.uuid4().hex}"
    outlet = LslEmgOutlet("handsyn test 3dc", rec.rate_hz, rec.channel_names, source_id=sid)
    with LslEmgSource(source_id=sid, timeout_s=10.0) as src:
        assert (src.rate_hz, src.n_channels, src.channel_names) == (1000.0, 10, rec.channel_names)
        assert src.seconds_since_data() == float("inf")
        outlet.wait_for_consumers(5.0)
        replay_recording(rec, outlet, chunk=64, realtime=False)
        chunks = _collect(src, rec.n_samples)
    samples = np.concatenate([c.samples for c in chunks])
    stamps = np.concatenate([c.timestamps for c in chunks])
    np.testing.assert_array_equal(samples, rec.data)                   # int ADC counts survive float32 exactly
    assert np.all(np.diff(stamps) >= 0) and src.samples_received == rec.n_samples
    assert src.seconds_since_data() < 10.0
    # the chunks as they arrived give the recogniser's offline decisions
    model = EmgGestureClassifier().fit([read_3dc_file(i.path) for i in list_emg_files(FIX / "train", "3dc")])
    live = EmgWindowStream(model)
    decisions = [d for c in chunks for d in live.push(c.samples)]
    starts, pred, _ = model.predict_recording(rec)
    assert [d[0] for d in decisions] == list(starts) and [d[1] for d in decisions] == list(pred)


def test_a_missing_stream_is_a_clear_error():
    with pytest.raises(LslStreamNotFoundError, match=r"no LSL stream source_id='nobody-[0-9a-f]+'.*within 0.3 s"):
        LslEmgSource(stream_type=None, source_id=f"nobody-{uuid.uuid4().hex}", timeout_s=0.3).open()


def test_cli_replay_into_cli_live_recognises_the_file_as_offline(tmp_path, capsys):
    model = tmp_path / "m.hsm"
    assert main(["emg", "train", "--data", str(FIX / "train"), "--format", "3dc", "-o", str(model)]) == 0
    rec_path = FIX / "test" / "3dc_EMG_gesture_0_8.txt"
    sid = f"handsyn-cli-{uuid.uuid4().hex}"
    codes = []
    sender = threading.Thread(target=lambda: codes.append(main(
        ["emg", "replay", str(rec_path), "--source-id", sid, "--fast", "--wait", "20"])))
    sender.start()
    out = tmp_path / "live.csv"
    try:
        assert main(["emg", "live", str(model), "--lsl-source-id", sid, "--stop-when-stale", "1.5",
                     "--seconds", "30", "-o", str(out)]) == 0
    finally:
        sender.join(30)
    assert codes == [0]
    df = pd.read_csv(out)
    clf = EmgGestureClassifier.load(model)
    starts, pred, score = clf.predict_recording(read_3dc_file(rec_path))
    assert list(df.columns) == ["time_s", "start", "predicted", "score"]
    assert list(df["start"]) == list(starts) and list(df["predicted"]) == list(pred)
    np.testing.assert_allclose(df["score"], score, rtol=1e-5)
    assert np.all(np.diff(df["time_s"]) >= 0)
    assert "500 samples, 6 windows recognised" in capsys.readouterr().out  # 250 ms windows every 50 ms


def test_live_refuses_a_stream_the_model_was_not_trained_for(tmp_path, capsys):
    model = tmp_path / "m.hsm"
    assert main(["emg", "train", "--data", str(FIX / "train"), "--format", "3dc", "-o", str(model)]) == 0
    sid = f"handsyn-myo-{uuid.uuid4().hex}"
    outlet = LslEmgOutlet("myo", 200.0, [f"e{i}" for i in range(1, 9)], source_id=sid)
    assert main(["emg", "live", str(model), "--lsl-source-id", sid, "--seconds", "1"]) == 2
    assert (f"source_id='{sid}' streams 8 channels at 200 Hz but the model was trained on 10 at 1000 Hz"
            in capsys.readouterr().err)
    del outlet


def test_without_pylsl_the_source_gives_one_clear_error(monkeypatch):
    import sys

    from handsyn.emg.live import LslUnavailableError
    monkeypatch.setitem(sys.modules, "pylsl", None)          # what an interpreter without pylsl sees
    with pytest.raises(LslUnavailableError, match=r"live EMG over LSL needs pylsl.*pip install 'handsyn\[lsl\]'"):
        LslEmgSource(name="x").open()


def _replay_into_live(path: Path, fmt: str, live_args: list[str], pace: list[str]) -> int:
    """``emg replay`` of ``path`` (``pace``: --fast or --speed X) in a thread into ``emg live`` (its exit code);
    the replay must succeed."""
    sid = f"handsyn-cli-{uuid.uuid4().hex}"
    codes = []
    sender = threading.Thread(target=lambda: codes.append(main(
        ["emg", "replay", str(path), "--format", fmt, "--source-id", sid, *pace, "--wait", "20"])))
    sender.start()
    try:
        code = main(["emg", "live", *live_args, "--lsl-source-id", sid, "--stop-when-stale", "1.5"])
    finally:
        sender.join(30)
    assert codes == [0]
    return code


@pytest.mark.shared_data
@pytest.mark.slow
def test_live_adapt_on_a_new_myo_session_uses_the_adapted_model_and_beats_the_model_as_trained(tmp_path, capsys):
    root = shared_path("emg_myo", "_readings_right_hand")
    person = "12345"          # the participant session 3 leaves furthest behind (docs/results.md)
    train = [read_myo_file(i.path) for s in "12" for i in list_emg_files(root / f"{person}-{s}", "myo")]
    model = EmgGestureClassifier().fit(train).save(tmp_path / "m.hsm")
    # session 3 as one stream: 10 s of each gesture's recording (cue: rest / the gesture every 5 s) to adapt on,
    # then the next 10 s of each to recognise
    test = [read_myo_file(i.path) for i in list_emg_files(root / f"{person}-3", "myo")]
    n = 2000
    data = np.concatenate([r.data[:n] for r in test] + [r.data[n: 2 * n] for r in test])
    labels = np.concatenate([r.sample_labels[:n] for r in test] + [r.sample_labels[n: 2 * n] for r in test])
    stream = tmp_path / "session3.txt"
    np.savetxt(stream, np.column_stack([data, labels]), fmt="%d", delimiter=",")
    out = tmp_path / "live.csv"
    assert _replay_into_live(stream, "myo", [str(model), "--adapt", "80", "--seconds", "100", "-o", str(out)],
                             ["--speed", "20"]) == 0      # 160 s of EMG in 8 s, paced: an LSL inlet keeps 10 s
    cap = capsys.readouterr()
    assert "adapting to this session on the first 80 s" in cap.err and "(16000 samples, unlabelled)" in cap.err
    assert "session adapted from 1596 windows (80 s, unlabelled)" in cap.err
    assert ("32000 samples, 1600 windows recognised; adapted to the session from its first 1596 windows"
            in cap.out), cap.out
    df = pd.read_csv(out)
    rec = read_myo_file(stream)
    clf = EmgGestureClassifier.load(model)
    offline = EmgGestureClassifier.load(model).adapt_session([dataclasses.replace(
        rec, data=rec.data[:16000], sample_labels=None)])
    starts, pred, score = offline.predict_recording(rec)
    after = starts + clf.window_ - 1 >= 16000                     # no decision before the adaptation ends
    assert list(df["start"]) == list(starts[after]) and list(df["predicted"]) == list(pred[after])
    np.testing.assert_allclose(df["score"], score[after], rtol=1e-5)
    truth = rec.sample_labels[df["start"].to_numpy() + clf.window_ - 1]
    as_trained = clf.predict_recording(rec)[1][after]
    adapted_acc, trained_acc = np.mean(df["predicted"] == truth), np.mean(as_trained == truth)
    assert adapted_acc >= trained_acc + 0.015, (adapted_acc, trained_acc)          # measured 0.862 vs 0.837


def test_live_adapt_refuses_bad_values_before_it_listens(tmp_path, capsys):
    model, flat = tmp_path / "m.hsm", tmp_path / "flat.hsm"
    assert main(["emg", "train", "--data", str(FIX / "train"), "--format", "3dc", "-o", str(model)]) == 0
    assert main(["emg", "train", "--data", str(FIX / "train"), "--format", "3dc", "--no-recenter",
                 "-o", str(flat)]) == 0
    capsys.readouterr()
    sid = f"nobody-{uuid.uuid4().hex}"              # no stream: each error comes before the stream is looked for
    cases = [
        ([str(model), "--adapt", "-1"], "--adapt must be a positive number of seconds of the stream to adapt on, "
                                        "got -1"),
        ([str(model), "--adapt", "nan"], "got nan"),
        ([str(model), "--adapt", "inf"], "got inf"),
        ([str(model), "--adapt", "0"], "got 0"),
        ([str(model), "--adapt", "10", "--seconds", "10"], "--adapt 10 s is not shorter than --seconds 10: the run "
                                                           "would end before the adaptation does"),
        ([str(model), "--adapt", "0.1"], "--adapt 0.1 s is shorter than one 250 ms window of the model"),
        ([str(model), "--adapt", "1e308"], "--adapt 1e+308 s is longer than the 3600 s"),   # found by the fuzzer
        ([str(model), "--seconds", "nan"], "--seconds must be a positive number of seconds, got nan"),
        ([str(model), "--stop-when-stale", "-1"], "--stop-when-stale must be a positive number of seconds, got -1"),
        ([str(flat), "--adapt", "2"], "flat.hsm: trained without re-centring (or before model version 3); --adapt "
                                      "needs a model trained with it"),
    ]
    for argv, message in cases:
        assert main(["emg", "live", *argv, "--lsl-source-id", sid, "--timeout", "0.2"]) == 2, argv
        line = one_error_line(capsys)
        assert message in line and "no LSL stream" not in line, (argv, line)


def test_live_adapt_warns_on_rest_only_and_fails_when_the_stream_ends_first(tmp_path, capsys):
    model = tmp_path / "m.hsm"
    assert main(["emg", "train", "--data", str(FIX / "train"), "--format", "3dc", "-o", str(model)]) == 0
    rest = FIX / "test" / "3dc_EMG_gesture_0_0.txt"           # 0.5 s of rest only
    out = tmp_path / "live.csv"
    assert _replay_into_live(rest, "3dc", [str(model), "--adapt", "0.3", "-o", str(out)], ["--fast"]) == 0
    cap = capsys.readouterr()
    assert "handsyn: warning: adapt_session: class(es) " in cap.err and "hardly seen in the 2 adaptation windows" \
        in cap.err
    assert "500 samples, 4 windows recognised; adapted to the session from its first 2 windows (0.3 s" in cap.out
    assert list(pd.read_csv(out)["start"]) == [100, 150, 200, 250]   # windows ending after sample 300 only
    assert _replay_into_live(rest, "3dc", [str(model), "--adapt", "2"], ["--fast"]) == 2
    line = one_error_line(capsys)
    assert ("the stream gave 0.50 s of EMG before no sample came for 1.5 s, --adapt needs 2 s: the session was not "
            "adapted and no gesture was recognised") in line
