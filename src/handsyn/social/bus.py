"""Perception and behaviour as two processes over ZeroMQ on 127.0.0.1 (``handsyn social run``).

* **perception** replays a recorded Kinect skeleton with its gesture labels (a recogniser's output, or labels
  written by hand) and pushes, per frame, ``{"type": "frame", "t", "joints", "hand"}``, on a label change
  ``{"type": "gesture", "t", "label", "hand"}``, and at the end ``{"type": "end", "t"}``;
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

import mujoco
import numpy as np
import zmq

from handsyn.atomic import atomic_write_text
from handsyn.errors import InputError
from handsyn.link import JointStateRecorder
from handsyn.sim.robot_sim import RobotSim
from handsyn.social.behaviour import BehaviourEngine
from handsyn.social.reactions import load_reactions
from handsyn.social.skeleton import RIGHT_HAND, draw_skeleton, read_kinect_joints, skeleton_in_robot_frame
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


def run_perception(skeleton: str, labels: str, connect: str, fps: float = 30.0, speed: float = 1.0,
                   distance: float = 1.0, peer_timeout: float = 2.0) -> int:
    """Replay the skeleton and its labels to the behaviour process at ``connect`` (``tcp://127.0.0.1:PORT``).

    Frame ``f`` is sent at stream time ``(f - first frame) / fps`` (UTKinect numbers frames at the camera's
    30 frames/s and keeps a skeleton every few), ``speed`` times faster than real time.
    """
    if speed <= 0 or fps <= 0:
        raise InputError(f"replay speed and frame rate must be > 0, got {speed}, {fps}")
    frames, joints = read_kinect_joints(skeleton)
    robot = skeleton_in_robot_frame(joints, distance)
    lab = read_labels(labels, frames)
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
        for i in range(len(frames)):
            t = (frames[i] - frames[0]) / fps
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
            hand = robot[i, RIGHT_HAND].tolist()
            push.send_json({"type": "frame", "t": t, "frame": int(frames[i]), "hand": hand,
                            "joints": np.round(robot[i], 4).tolist()})
            if lab[i] and lab[i] != prev:
                push.send_json({"type": "gesture", "t": t, "label": lab[i], "hand": hand})
            prev = lab[i]
        push.send_json({"type": "end", "t": (frames[-1] - frames[0]) / fps})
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
                skeleton_track.append((float(msg["t"]), msg["joints"]))
            elif kind == "gesture":
                r = engine.on_gesture(str(msg["label"]), np.asarray(msg["hand"], dtype=float))
                _log("behaviour", f"t={msg['t']:.2f}s gesture {msg['label']!r} -> "
                                  f"{'ignored' if r is None else r.motion + ', ' + repr(r.utterance)}")
            elif kind == "end":
                break
        engine.settle()
        if code == 0:   # perception may go; writing the outputs (the video) takes a while
            try:
                push.send_json({"type": "done", "t": engine.t}, zmq.NOBLOCK)
            except zmq.Again:
                pass
        _write_outputs(engine, out, skeleton_track, render, status)
        _log("behaviour", f"{status}; outputs in {out}")
        return code
    finally:
        pull.close()
        push.close()
        ctx.term()


def _write_outputs(engine: BehaviourEngine, out: Path, skeleton_track: list[tuple[float, Any]], render: bool,
                   status: str) -> dict[str, Any]:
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
               "ignored_unknown": engine.ignored_unknown, "utterances": len(engine.lines)}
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
