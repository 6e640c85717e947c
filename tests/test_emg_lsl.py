"""Live EMG over Lab Streaming Layer: a real outlet and inlet in this process carry real 3DC samples."""
from __future__ import annotations

import time
import uuid
from pathlib import Path

import numpy as np
import pytest

from handsyn.capture.emg import list_emg_files, read_3dc_file
from handsyn.capture.lsl import EmgChunk, LslEmgOutlet, LslEmgSource, LslStreamNotFoundError, replay_recording
from handsyn.gestures.emg_classifier import EmgGestureClassifier, EmgWindowStream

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
