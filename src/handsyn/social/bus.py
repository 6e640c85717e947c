"""Perception and behaviour as two processes over ZeroMQ on 127.0.0.1 (``handsyn social run``).

* **perception** replays a recorded skeleton and either streams its frames through a body gesture model
  (:class:`~handsyn.gestures.body.live.BodyStreamRecognizer`) or takes the gestures from a labels file, and
  pushes, per frame, ``{"type": "frame", "t", "joints", "hand"}``, on a change of the recognised label
  ``{"type": "gesture", "t", "label", "hand", "score", "source"}`` (the fields of a
  :class:`~handsyn.gestures.body.live.RecognisedGesture`), and at the end ``{"type": "end", "t", "perception"}``
  (frames seen, bad frames skipped, decisions made);
* **behaviour** pulls them, runs :class:`BehaviourEngine` on the stream's time and writes the outputs (WAV, viseme
  track, MCAP of the arm commands, events, the arm motion video beside the skeleton).

Both push a heartbeat to each other (behaviour every 0.1 s; perception's frames are its heartbeat). A side that
hears nothing for ``peer_timeout`` s goes safe and says so: behaviour sends the arms to the safe posture and
still writes its outputs; perception stops replaying. Messages are JSON (one per ZeroMQ frame), PUSH/PULL in each
direction (no subscription race, no message lost to a slow joiner).
"""
from __future__ import annotations

import csv
import json
import os
import signal
import sys
import time
from pathlib import Path
from typing import Any

from handsyn.mujoco_gl import configure_gl

configure_gl()
import mujoco  # noqa: E402  (after choosing the GL backend: the first import of mujoco fixes it)
import numpy as np
import zmq

from handsyn.atomic import atomic_write_text
from handsyn.datasets.skeletons import IDLE_LABEL
from handsyn.errors import InputError
from handsyn.gestures.body.live import BodyStreamRecognizer, DecisionGate, RecognisedGesture
from handsyn.gestures.body.model import load_body_model
from handsyn.link import JointStateRecorder
from handsyn.sim.robot_sim import RobotSim
from handsyn.social.behaviour import BehaviourEngine
from handsyn.social.reactions import load_reactions
from handsyn.social.skeleton import RIGHT_HAND, draw_skeleton, read_recording, skeleton_in_robot_frame
from handsyn.social.speech import Utterance
from handsyn.viz import VideoWriter, compose_side_by_side, draw_caption

__all__ = ["read_labels", "run_perception", "run_behaviour", "EXIT_PEER_LOST"]

EXIT_PEER_LOST = 3
_HEARTBEAT_S = 0.1


def read_labels(path: str | os.PathLike[str], frames: np.ndarray) -> list[str]:
    """Per-frame gesture labels from a CSV ``frame,gesture`` (a label holds until the next row; empty = none)."""
    p = Path(path)
    if not p.is_file():
        raise InputError(f"labels file {p} does not exist")
    with p.open(newline="", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    if not rows or not {"frame", "gesture"} <= set(rows[0]):
        raise InputError(f"{p}: expected a CSV with columns frame,gesture")
    marks = []
    for i, r in enumerate(rows, start=2):
        try:
            marks.append((int(r["frame"]), (r["gesture"] or "").strip()))
        except ValueError:
            raise InputError(f"{p}: line {i}: frame must be a whole number, got {r['frame']!r}") from None
    marks.sort()
    out, k, cur = [], 0, ""
    for fr in frames:
        while k < len(marks) and marks[k][0] <= fr:
            cur = marks[k][1]
            k += 1
        out.append(cur)
    return out


class _Stop:
    """SIGTERM / SIGINT -> a flag (clean shutdown: outputs complete, arms safe)."""

    def __init__(self) -> None:
        self.requested = False
        for sig in (signal.SIGTERM, signal.SIGINT):
            signal.signal(sig, self._set)

    def _set(self, *_: Any) -> None:
        self.requested = True


def _log(who: str, msg: str) -> None:
    print(f"handsyn social {who}: {msg}", file=sys.stderr, flush=True)


class _Recogniser:
    """Frames -> recognised gestures: a body model's stream recogniser, or labels from a file."""

    def __init__(self, frame_ids: np.ndarray, joint_names: tuple[str, ...], source: str, labels: str | None,
                 model: str | None, window: int, hop: int, min_score: float, hold: int = 1):
        if (labels is None) == (model is None):
            raise InputError("give exactly one of --model (a body gesture model) and --labels (a CSV frame,gesture)")
        if not 0.0 <= min_score <= 1.0:
            raise InputError(f"--min-score must be in [0, 1], got {min_score}")
        self.gate = DecisionGate(min_score, hold)
        self.stream: BodyStreamRecognizer | None = None
        self.labels: list[str] = []
        self.idle_decisions = 0   # passed decisions of the model's idle class: no gesture
        if model is not None:
            recogniser, _ = load_body_model(model)
            self.stream = BodyStreamRecognizer(recogniser, joint_names, window=window, hop=hop, source=source)
        else:
            self.labels = read_labels(str(labels), frame_ids)

    def push(self, i: int, frame: np.ndarray, t: float) -> tuple[bool, RecognisedGesture | None]:
        """(whether this frame brought a decision, the gesture it passes or None for idle).

        A decision labelled :data:`~handsyn.datasets.skeletons.IDLE_LABEL` (a model trained with ``--idle``, or a
        labels file saying ``idle``) is no gesture: it passes as None and is counted in ``idle_decisions``.
        """
        if self.stream is None:
            label = self.labels[i]
            return True, (RecognisedGesture(label, 1.0, t, "labels") if label and label != IDLE_LABEL else None)
        g = self.stream.push(frame, t)
        if g is None:
            return False, None
        passed = self.gate.update(g)
        if passed is not None and passed.label == IDLE_LABEL:
            self.idle_decisions += 1
            return True, None
        return True, passed

    def counters(self) -> dict[str, int]:
        if self.stream is None:
            return {}
        c = self.stream.counters
        return {"frames": c.frames, "bad_frames": c.bad_frames, "decisions": c.decisions,
                "idle_decisions": self.idle_decisions}


def run_perception(skeleton: str, labels: str | None, connect: str, fps: float = 30.0, speed: float = 1.0,
                   distance: float = 1.0, peer_timeout: float = 2.0, model: str | None = None, window: int = 20,
                   hop: int = 5, min_score: float = 0.0, hold: int = 1) -> int:
    """Replay the skeleton to the behaviour process at ``connect`` (``tcp://127.0.0.1:PORT``) with the gestures
    a body ``model`` recognises in it (every ``hop`` frames over the last ``window``; a decision is idle unless it
    scores at least ``min_score`` and the last ``hold`` decisions agree, see
    :class:`~handsyn.gestures.body.live.DecisionGate`) or, instead, those of a ``labels`` CSV ``frame,gesture``.

    Frames are sent at their recording times (UTKinect numbers frames at the camera's 30 frames/s and keeps a
    skeleton every few; ``fps`` is the rate of a skeleton-npz file), ``speed`` times faster than real time. A
    gesture message goes out when the recognised label changes (an idle decision clears it, so the same gesture
    recognised again after an idle spell is sent again).
    """
    if speed <= 0 or fps <= 0:
        raise InputError(f"replay speed and frame rate must be > 0, got {speed}, {fps}")
    rec = read_recording(skeleton, fps=fps)
    robot = skeleton_in_robot_frame(rec.in_kinect_order(), distance)
    recogniser = _Recogniser(rec.frame_ids, rec.joint_names, Path(skeleton).name, labels, model, window, hop,
                             min_score, hold)
    stop = _Stop()
    ctx = zmq.Context()
    push = ctx.socket(zmq.PUSH)
    pull = ctx.socket(zmq.PULL)
    push.setsockopt(zmq.LINGER, 2000)
    pull.setsockopt(zmq.LINGER, 0)
    try:
        push.connect(connect)
        back = pull.bind_to_random_port("tcp://127.0.0.1")
        push.send_json({"type": "hello", "reply_port": back})
        last_peer = time.monotonic()
        t0 = time.monotonic()
        prev = ""
        for i in range(len(rec.times)):
            t = float(rec.times[i])
            wait = t0 + t / speed - time.monotonic()
            if wait > 0:
                time.sleep(wait)
            while pull.poll(0):
                pull.recv_json()
                last_peer = time.monotonic()
            if stop.requested:
                _log("perception", "stopped by signal")
                push.send_json({"type": "end", "t": t, "reason": "perception stopped"})
                return 0
            if time.monotonic() - last_peer > peer_timeout:
                _log("perception", f"behaviour process silent for {peer_timeout:.1f} s: stopping the replay")
                return EXIT_PEER_LOST
            tracked = bool(np.isfinite(robot[i]).all())
            hand = robot[i, RIGHT_HAND].tolist() if tracked else None
            if tracked:
                push.send_json({"type": "frame", "t": t, "frame": int(rec.frame_ids[i]), "hand": hand,
                                "joints": np.round(robot[i], 4).tolist()})
            else:   # a lost frame still beats the heartbeat
                push.send_json({"type": "frame", "t": t, "frame": int(rec.frame_ids[i]), "hand": None, "joints": None})
            decided, g = recogniser.push(i, rec.joints[i], t)
            label = g.label if g is not None else ("" if decided else prev)
            if g is not None and label != prev:
                push.send_json({"type": "gesture", "t": t, "label": g.label, "score": g.score,
                                "source": g.source, "hand": hand})
            prev = label
        push.send_json({"type": "end", "t": float(rec.times[-1]), "perception": recogniser.counters()})
        # wait for the behaviour side to finish writing (it says "done"), or give up when it goes silent
        while True:
            if pull.poll(int(peer_timeout * 1000)):
                if pull.recv_json().get("type") == "done":
                    return 0
            else:
                _log("perception", f"behaviour process silent for {peer_timeout:.1f} s after the end")
                return EXIT_PEER_LOST
    finally:
        push.close()
        pull.close()
        ctx.term()


def run_behaviour(out_dir: str, port_file: str, reactions: str | None = None, peer_timeout: float = 1.0,
                  render: bool = True, speak: bool = True) -> int:
    """Pull perception's messages, react, and write the outputs to ``out_dir``; the bound port goes to
    ``port_file``. Returns 0, or :data:`EXIT_PEER_LOST` when perception went silent (arms sent safe)."""
    table = load_reactions(reactions)
    engine = BehaviourEngine(table, speak=speak)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    stop = _Stop()
    ctx = zmq.Context()
    pull = ctx.socket(zmq.PULL)
    push = ctx.socket(zmq.PUSH)
    pull.setsockopt(zmq.LINGER, 0)
    push.setsockopt(zmq.LINGER, 1000)
    status, code = "completed", 0
    skeleton_track: list[tuple[float, list[list[float]]]] = []
    perception: dict[str, int] = {}
    try:
        port = pull.bind_to_random_port("tcp://127.0.0.1")
        atomic_write_text(port_file, f"{port}\n")
        if not pull.poll(60_000):
            raise InputError("no perception process connected within 60 s")
        last_msg = time.monotonic()
        last_beat = 0.0
        while True:
            now = time.monotonic()
            if now - last_beat > _HEARTBEAT_S:
                try:
                    push.send_json({"type": "heartbeat", "t": engine.t}, zmq.NOBLOCK)
                except zmq.Again:
                    pass
                last_beat = now
            if stop.requested:
                status = "stopped by signal"
                engine.go_safe(status)
                break
            if not pull.poll(int(_HEARTBEAT_S * 1000)):
                if time.monotonic() - last_msg > peer_timeout:
                    status = f"perception silent for {peer_timeout:.1f} s: arms to the safe posture"
                    _log("behaviour", status)
                    engine.go_safe(status)
                    code = EXIT_PEER_LOST
                    break
                continue
            msg = pull.recv_json()
            last_msg = time.monotonic()
            kind = msg.get("type")
            if kind == "hello":
                push.connect(f"tcp://127.0.0.1:{int(msg['reply_port'])}")
                continue
            if "t" in msg:
                engine.run_until(float(msg["t"]))
            if kind == "frame":
                if msg.get("joints") is not None:
                    skeleton_track.append((float(msg["t"]), msg["joints"]))
            elif kind == "gesture":
                hand = None if msg.get("hand") is None else np.asarray(msg["hand"], dtype=float)
                label = str(msg["label"])
                r = engine.on_gesture(label, hand, msg.get("score"))
                if r is not None:
                    answer = f"{r.gesture}: {r.motion}, {r.utterance!r}"
                else:
                    answer = "no reaction" if engine.table.get(label) is None else "ignored (busy)"
                _log("behaviour", f"t={msg['t']:.2f}s gesture {label!r} -> {answer}")
            elif kind == "end":
                perception = msg.get("perception") or {}
                break
        engine.settle()
        if code == 0:   # perception may go; writing the outputs (the video) takes a while
            try:
                push.send_json({"type": "done", "t": engine.t}, zmq.NOBLOCK)
            except zmq.Again:
                pass
        summary = _write_outputs(engine, out, skeleton_track, render, status, perception)
        if engine.unanswered:
            _log("behaviour", f"{sum(engine.unanswered.values())} recognised gesture(s) with no reaction in the "
                              f"table: " + ", ".join(f"{k} x{v}" for k, v in sorted(engine.unanswered.items())))
        _log("behaviour", f"{status}; {len([e for e in summary['reactions'] if 'gesture' in e])} reaction(s), "
                          f"{engine.ignored_busy} gesture(s) ignored while busy; outputs in {out}")
        return code
    finally:
        pull.close()
        push.close()
        ctx.term()


def _write_outputs(engine: BehaviourEngine, out: Path, skeleton_track: list[tuple[float, Any]], render: bool,
                   status: str, perception: dict[str, int] | None = None) -> dict[str, Any]:
    spec = engine.ik.spec
    cmds = np.array(engine.commands)
    audio, rate = engine.audio()
    Utterance("", audio, rate, ()).write_wav(out / "speech.wav")
    engine.write_visemes(out / "visemes.csv")
    t_wall = time.time()
    with JointStateRecorder(out / "arm_commands.mcap") as rec:
        for t, q in zip(engine.times, cmds):
            rec.write(spec.joints, q, t_wall + t)
    summary = {"status": status, "duration_s": round(engine.t, 3), "commands": len(cmds),
               "within_limits": bool(all(spec.within_limits(q) for q in cmds)),
               "max_joint_speed_ratio": float(np.max(np.abs(np.diff(cmds, axis=0)) / (spec.velocity * engine.dt)))
               if len(cmds) > 1 else 0.0,
               "reactions": engine.events, "ignored_busy": engine.ignored_busy,
               "ignored_unknown": engine.ignored_unknown, "unanswered": dict(sorted(engine.unanswered.items())),
               "perception": dict(perception or {}), "utterances": len(engine.lines)}
    if render and len(cmds):
        _render(engine, cmds, skeleton_track, out / "arms.mp4")
        summary["video"] = str(out / "arms.mp4")
    atomic_write_text(out / "events.json", json.dumps(summary, indent=2) + "\n")
    return summary


def _render(engine: BehaviourEngine, cmds: np.ndarray, skeleton_track: list[tuple[float, Any]], path: Path,
            every: int = 4) -> None:
    """MuJoCo replay of the arm commands beside the skeleton the robot saw, 25 frames/s."""
    times = np.array(engine.times)
    sk_t = np.array([s[0] for s in skeleton_track]) if skeleton_track else np.zeros(0)
    events = [(e["t"], e) for e in engine.events if "gesture" in e]
    with RobotSim(engine.ik.spec) as sim, VideoWriter(path, fps=1.0 / (engine.dt * every)) as vw:
        sim.reset(engine.ik.spec.safe)
        marker = mujoco.mj_name2id(sim.model, mujoco.mjtObj.mjOBJ_SITE, "person_hand")
        for k, q in enumerate(cmds):
            sim.set_target(q)
            sim.step(engine.dt)
            if k % every:
                continue
            t = times[k]
            if len(sk_t) and marker >= 0:
                j = int(np.clip(np.searchsorted(sk_t, t), 0, len(sk_t) - 1))
                sim.model.site_pos[marker] = np.asarray(skeleton_track[j][1])[RIGHT_HAND]
            robot_img = sim.render(480, 480)
            current = [e for te, e in events if te <= t <= te + float(e["duration_s"])]
            caption = f"t={t:.2f}s  " + (f"{current[-1]['gesture']} -> {current[-1]['motion']}, "
                                         f"{current[-1]['expression']}" if current else "idle")
            robot_img = draw_caption(robot_img, caption)
            if len(sk_t):
                i = int(np.clip(np.searchsorted(sk_t, t), 0, len(sk_t) - 1))
                person = draw_skeleton(np.asarray(skeleton_track[i][1]), caption="person (Kinect)")
                vw.write(compose_side_by_side(person, robot_img))
            else:
                vw.write(robot_img)
