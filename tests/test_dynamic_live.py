"""The start/stop SVM and the state machine / producer-consumer loop on a stream built from real SHREC'17 hands:
the 39 sequences bundled in ``tests/fixtures/shrec17``, so these tests run on every checkout."""
from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from _shrec_session import gesture_stream, write_session_table

from handsyn import link
from handsyn.datasets.landmark_table import landmarks_to_frame
from handsyn.datasets.shrec17 import read_shrec17
from handsyn.errors import InputError, ModelFileError
from handsyn.gestures.dynamic import CircularBuffer, DynamicGestureModel, GestureStateMachine, StartStopSVM, StreamFrame
from handsyn.runtime import CommandLoop, FrameQueue, ListSink, frames_from_table

SHREC_FIXTURE = Path(__file__).parent / "fixtures" / "shrec17"
TASK_OF_GESTURE = {7: "next", 8: "previous"}   # swipe right / swipe left


def fixture_session_parts():
    """Start/stop SVM, dynamic model, closed and open hands ``(n, 21, 3)``, and subject 25's test sequences, from
    the bundled SHREC'17 excerpt (subjects 2, 3, 4 train; 25 is unseen)."""
    grab = read_shrec17(SHREC_FIXTURE, gestures=[1], fingers=[2], subjects=[2, 3, 4, 25])
    expand = read_shrec17(SHREC_FIXTURE, gestures=[3], fingers=[2], subjects=[2, 3, 4, 25])
    fist = np.concatenate([s.landmarks[-3:] for s in grab])       # end of a grab: closed hand = start pose
    open_ = np.concatenate([s.landmarks[-3:] for s in expand])    # end of an expand: open hand = anything else
    ss = StartStopSVM().fit(StartStopSVM.features(np.concatenate([fist, open_])),
                            ["start"] * len(fist) + ["stop"] * len(open_))
    train = read_shrec17(SHREC_FIXTURE, gestures=[7, 8], subjects=[2, 3, 4])
    dyn = DynamicGestureModel("trajectory").fit([s.landmarks for s in train],
                                                [TASK_OF_GESTURE[s.gesture] for s in train])
    test = read_shrec17(SHREC_FIXTURE, gestures=[7, 8], subjects=[25])
    return ss, dyn, fist, open_, test


@pytest.fixture(scope="module")
def parts():
    return fixture_session_parts()


def test_startstop_svm_numpy_decision_matches_sklearn_and_round_trips(parts, tmp_path):
    from sklearn.svm import SVC

    ss, _, fist, open_, _ = parts
    X = StartStopSVM.features(np.concatenate([fist, open_]))
    y = np.r_[np.ones(len(fist)), np.zeros(len(open_))]
    Z = (X - ss.mean_) / ss.scale_
    ref = SVC(C=ss.C, kernel="rbf", gamma="scale").fit(Z, y)
    np.testing.assert_allclose(ss.decision_function(X), ref.decision_function(Z), atol=1e-8)
    assert np.mean(ss.predict(X) == np.where(y == 1, "start", "stop")) > 0.95
    p = ss.save(tmp_path / "ss.zip")
    np.testing.assert_allclose(StartStopSVM.load(p).decision_function(X), ss.decision_function(X), rtol=1e-12)
    with pytest.raises(InputError, match="X has 9 features, but StartStopSVM is expecting 15 features.*3-D landmarks"):
        ss.decision_function(StartStopSVM.features(fist[:, :, :2]))
    with pytest.raises(ModelFileError, match="expected 'start-stop-svm'"):
        _, dyn, *_ = parts
        StartStopSVM.load(dyn.save(tmp_path / "dyn.zip"))


def test_state_machine_detects_gestures_and_skips_bad_frames(parts):
    ss, dyn, fist, open_, test = parts
    frames, t, truth = [], 0.0, []
    for s in test:
        f, t = gesture_stream(fist, open_, s.landmarks, t, bad_every=10)
        frames += f
        truth.append(TASK_OF_GESTURE[s.gesture])
    frames.append(StreamFrame(t, np.zeros((20, 3)), None))  # wrong joint count
    sm = GestureStateMachine(ss, dyn)
    events = [e for f in frames for e in sm.step(f)]
    kinds = [e.kind for e in events]
    assert len(test) == 4 and kinds.count("START") == kinds.count("STOP") == 4
    assert kinds[:2] == ["START", "STOP"] and kinds[2] in ("DETECTED", "GARBAGE")
    detected = [e for e in events if e.kind in ("DETECTED", "GARBAGE")]
    assert len(detected) == 4
    right = sum(e.label == want for e, want in zip(detected, truth))
    assert right >= 3
    assert all(e.command == e.label for e in detected if e.kind == "DETECTED")  # next / previous are tasks
    n_bad = sum(1 for f in frames if f.right is not None and np.isnan(f.right).any()) + 1
    assert sm.stats.skipped_frames == n_bad and sm.state == 0


def test_short_window_is_garbage_and_unknown_task_rejected(parts):
    ss, dyn, fist, open_, _ = parts
    sm = GestureStateMachine(ss, dyn)
    frames = [StreamFrame(0, fist[0], open_[0]), StreamFrame(1, fist[1], None), StreamFrame(2, open_[0]),
              StreamFrame(3, open_[1]), StreamFrame(4, open_[2])]
    ev = [e for f in frames for e in sm.step(f)]
    assert [e.kind for e in ev] == ["START", "STOP", "GARBAGE"] and "needs 2" in ev[-1].reason
    with pytest.raises(InputError, match="unknown robot task"):
        GestureStateMachine(ss, dyn, commands={"next": "dance"})


def test_producer_consumer_loop_survives_failing_sink(parts):
    ss, dyn, fist, open_, test = parts
    frames, _ = gesture_stream(fist, open_, test[0].landmarks)
    seen = ListSink()

    def flaky(ev):
        seen(ev)
        if ev.kind == "START":
            raise ConnectionError("robot link down")

    loop = CommandLoop(GestureStateMachine(ss, dyn), flaky, queue_frames=len(frames) + 1)
    stats = loop.run(iter(frames))
    assert stats.frames == len(frames) and stats.sink_errors == 1
    assert [e.kind for e in seen.events][:2] == ["START", "STOP"] and len(seen.events) == 3
    assert seen.events[-1].latency_s is not None and seen.events[-1].latency_s < 5.0


def test_buffers():
    b = CircularBuffer(3, (2,))
    for i in range(5):
        b.append(np.array([i, i]))
    np.testing.assert_array_equal(b.snapshot()[:, 0], [2, 3, 4])
    assert b.overwritten == 2
    r = FrameQueue(2, drop=True)
    for i in range(4):
        r.put(i)
    r.close()
    assert [r.get(), r.get(), r.get()] == [2, 3, None] and r.dropped == 2


def test_frames_from_table_replays_hands(parts):
    _, _, fist, open_, _ = parts
    left = landmarks_to_frame(fist[:3], world=fist[:3])
    left["handedness"], left["frame"] = "Left", [0, 1, 2]
    right = landmarks_to_frame(open_[:2], world=open_[:2])
    right["handedness"], right["frame"] = "Right", [1, 2]
    frames = list(frames_from_table(pd.concat([left, right], ignore_index=True)))
    assert len(frames) == 3 and frames[0].right is None
    np.testing.assert_allclose(frames[2].right, open_[1])
    with pytest.raises(InputError, match="'handedness' column"):
        next(frames_from_table(left.drop(columns="handedness")))


def test_command_loop_cli_replays_a_table_and_sends_tasks_over_the_link(parts, tmp_path, capsys):
    from handsyn.cli.main import main
    from handsyn.robots import load_robot

    ss, dyn, fist, open_, test = parts
    frames, _ = gesture_stream(fist, open_, test[0].landmarks)
    more, _ = gesture_stream(fist, open_, test[-1].landmarks, t0=frames[-1].timestamp_ms + 33)
    table = write_session_table(frames + more, tmp_path / "session.csv")
    ss.save(tmp_path / "ss.zip")
    dyn.save(tmp_path / "dyn.zip")
    backend = link.LogBackend(load_robot("mitra"))
    with link.ServerThread(link.CommandServer(load_robot("mitra"), backend=backend, stale_timeout=5.0)) as srv:
        rc = main(["command-loop", "--startstop", str(tmp_path / "ss.zip"), "--model", str(tmp_path / "dyn.zip"),
                   "--table", str(table), "--link", f"tcp://127.0.0.1:{srv.port}"])
        assert rc == 0
        deadline = time.monotonic() + 5
        while len(backend.tasks) < 2 and time.monotonic() < deadline:
            time.sleep(0.05)
    out = [json.loads(line) for line in capsys.readouterr().out.splitlines() if line.startswith("{")]
    detected = [e for e in out if e["kind"] == "DETECTED"]
    assert [e["kind"] for e in out].count("START") == 2
    assert backend.tasks == [e["command"] for e in detected] and len(detected) == 2
    want = [TASK_OF_GESTURE[s.gesture] for s in (test[0], test[-1])]
    assert [e["label"] for e in detected] == want
