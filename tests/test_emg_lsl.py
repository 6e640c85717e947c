"""Live EMG over Lab Streaming Layer: a real outlet and inlet in this process carry real 3DC samples."""
from __future__ import annotations

import threading
import time
import uuid
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from handsyn.cli.main import main
from handsyn.emg.live import EmgChunk, LslEmgOutlet, LslEmgSource, LslStreamNotFoundError, replay_recording
from handsyn.emg.readers import list_emg_files, read_3dc_file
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
