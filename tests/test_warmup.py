"""Starting on the NumPy reference and switching to the compiled kernels mid-stream (handsyn.runtime.warmup): the
commands go on as if one pipeline had run throughout, on the real landmarks of the bundled video."""
from __future__ import annotations

import threading
from pathlib import Path

import numpy as np
import pytest

from handsyn.errors import InputError
from handsyn.gestures.choice import CommonFrameRecognizer, RuleFrameRecognizer, gesture_recognizer
from handsyn.jit import JIT_ENABLED
from handsyn.runtime import FramePipeline
from handsyn.runtime.warmup import CompiledSwitch, carry_state, recognizer_twin

FIXTURE = Path(__file__).parent / "fixtures" / "human_hand_video_landmarks.npz"
SWITCH_AT = 60
NO_HAND = range(40, 47)    # a lost hand before the switch: the hold timer and the safety filter's path matter

pytestmark = pytest.mark.skipif(not JIT_ENABLED, reason="HANDSYN_NO_JIT is set: only the NumPy path runs")


@pytest.fixture(scope="module")
def video():
    d = np.load(FIXTURE)
    n = 150
    return {"world": d["world"][:n].astype(float), "image": d["image"][:n].astype(float),
            "hand": [str(h) for h in d["handedness"][:n]], "size": tuple(int(v) for v in d["image_size"])}


def _step(pipe, video, i):
    if i in NO_HAND:
        return pipe.no_hand(1 / 30)
    return pipe.process(video["world"][i], video["image"][i], 1 / 30, video["hand"][i], video["size"])


@pytest.mark.parametrize("mapping, atol", [("joint", 1e-12), ("synergy", 1e-12), ("direction", 1e-9)])
def test_a_switch_mid_stream_gives_the_numpy_runs_commands(video, mapping, atol):
    ref = FramePipeline("mitra", mapping, jit=False)
    start = FramePipeline("mitra", mapping, jit=False)
    compiled, fresh = FramePipeline("mitra", mapping, jit=True), FramePipeline("mitra", mapping, jit=True)
    assert compiled.jit and not start.jit
    for i in range(SWITCH_AT):
        np.testing.assert_array_equal(_step(ref, video, i).command, _step(start, video, i).command)
    carry_state(start, compiled)
    for i in range(SWITCH_AT, len(video["hand"])):
        a, b = _step(ref, video, i), _step(compiled, video, i)
        assert a.ok == b.ok and a.gesture == b.gesture
        np.testing.assert_allclose(b.command, a.command, rtol=0, atol=atol, err_msg=f"frame {i}")
        if i == SWITCH_AT:   # what is carried matters: without it the robot would restart from its safe posture
            assert np.max(np.abs(_step(fresh, video, i).command - a.command)) > 1e-3
    f_ref, f_new = ref.commander.filter, compiled.commander.filter
    assert (f_new.clamped, f_new.rate_limited, f_new.rejected_values) == (f_ref.clamped, f_ref.rate_limited,
                                                                         f_ref.rejected_values)
    assert compiled.commander.mapping_errors == ref.commander.mapping_errors
    assert compiled.bad_frames == ref.bad_frames


def test_the_switch_waits_for_the_build_and_carries_the_state(video):
    gate = threading.Event()

    def build():
        gate.wait(60)
        return FramePipeline("mitra", "joint", jit=True)

    start = FramePipeline("mitra", "joint", jit=False)
    switch = CompiledSwitch(start, build)
    for i in range(5):
        assert switch.poll(i) is start and switch.pending
        _step(start, video, i)
    gate.set()
    assert switch.wait(60)
    pipe = switch.poll(5)
    assert pipe is not start and pipe.jit and not switch.pending
    assert switch.switched_at == 5 and switch.error is None and switch.ready_s is not None
    np.testing.assert_array_equal(pipe.commander.filter.last, start.commander.filter.last)
    assert pipe.timer is start.timer
    assert switch.summary() == {"compiled": True, "switched_at_frame": 5, "ready_s": switch.ready_s, "error": None}


def test_a_failed_build_leaves_the_reference_running():
    start = FramePipeline("mitra", "joint", jit=False)
    switch = CompiledSwitch(start, lambda: FramePipeline("no-such-robot", "joint", jit=True))
    assert switch.wait(60)
    assert switch.poll(0) is start and not switch.pending
    assert switch.error is not None and "no-such-robot" in switch.error
    assert switch.summary()["compiled"] is False


def test_without_a_build_the_start_pipeline_runs_throughout():
    start = FramePipeline("mitra", "joint", jit=False)
    switch = CompiledSwitch(start)
    assert not switch.pending and switch.poll(0) is start and switch.switched_at is None


def test_recognizer_twins_keep_the_model_and_threshold(video):
    numpy_common = gesture_recognizer("common", jit=False, reject_threshold=3.5)
    twin = recognizer_twin(numpy_common, True)
    assert isinstance(twin, CommonFrameRecognizer) and twin.jit and not numpy_common.jit
    assert twin.model is numpy_common.model and twin.reject_threshold == numpy_common.reject_threshold == 3.5
    assert recognizer_twin(twin, True) is twin
    for im in video["image"][::10]:
        assert twin.predict_one(im, video["size"]) == pytest.approx(numpy_common.predict_one(im, video["size"]))
    rules = gesture_recognizer("asl-rules", jit=False)
    fast = recognizer_twin(rules, True)
    assert isinstance(fast, RuleFrameRecognizer) and fast._frame.jit
    with pytest.raises(InputError):
        gesture_recognizer("no-such-model.zip")


def test_a_deferred_build_begins_when_asked():
    built = []

    def build():
        built.append(True)
        return FramePipeline("mitra", "joint", jit=True)

    start = FramePipeline("mitra", "joint", jit=False)
    switch = CompiledSwitch(start, build, begin=False)
    assert switch.wait(0) and not built and switch.pending    # not begun: nothing to wait for, nothing built
    assert switch.poll(0) is start
    switch.begin()
    switch.begin()                                              # once
    assert switch.wait(60) and built == [True]
    assert switch.poll(1) is not start and switch.switched_at == 1
