"""The real-time loop: frames -> landmarks -> gesture -> synergies -> mapping -> safe command -> robot.

A producer thread reads frames into a bounded queue; the consumer (the calling thread) detects landmarks and
runs :class:`FramePipeline`. For a live camera the queue keeps only the newest frames (stale ones are dropped and
counted); for a file every frame is processed unless ``drop_frames`` is set. Frames with no hand or bad values are
skipped and counted while the robot holds, then returns to its safe posture.
"""
from __future__ import annotations

import gc
import logging
import os
import queue
import threading
import time
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from handsyn.errors import HandsynError
from handsyn.runtime.latency import StageTimer
from handsyn.runtime.pipeline import FramePipeline

__all__ = ["LoopConfig", "run_loop", "FrameQueue"]

log = logging.getLogger(__name__)


@dataclass
class LoopConfig:
    """Settings of :func:`run_loop` (the ``handsyn run`` options)."""

    source: str | int
    robot: str = "mitra"
    mapping: str = "joint"
    link: str | None = None              # tcp://HOST:PORT of a robot server
    token: str | None = None
    record: Path | None = None           # MCAP of the commands sent
    render: Path | None = None           # side-by-side MP4
    render_height: int = 480
    snapshot: Path | None = None         # PNG of the middle rendered frame
    mjcf: str | os.PathLike[str] | None = None
    max_frames: int | None = None
    drop_frames: bool | None = None      # None: drop stale frames for cameras only
    queue_size: int = 2
    gestures: bool = True
    synergies: bool = True
    model_path: str | None = None        # MediaPipe hand landmarker
    hold_s: float = 0.5
    realtime: bool | None = None         # pace a file at its frame rate; None: when commanding a robot (link)
    reconnect_s: float = 1.0             # a lost link is retried this often, s (connect timeout 0.25 s)
    stop: threading.Event | None = None  # set it (e.g. from a signal handler) to end the loop cleanly: files kept


class FrameQueue:
    """Bounded frame queue; with ``drop`` a full queue discards its oldest frame (counted in :attr:`dropped`)."""

    _END = object()

    def __init__(self, maxsize: int, drop: bool) -> None:
        self.q: queue.Queue[Any] = queue.Queue(maxsize=max(int(maxsize), 1))
        self.drop = drop
        self.dropped = 0
        self.stop = threading.Event()

    def put(self, item: Any) -> None:
        while not self.stop.is_set():
            try:
                self.q.put(item, timeout=0.05)
                return
            except queue.Full:
                if self.drop:
                    try:
                        self.q.get_nowait()
                        self.dropped += 1
                    except queue.Empty:
                        pass

    def close(self) -> None:
        self.put(self._END)

    def get(self, stop: threading.Event | None = None) -> Any:
        """Next frame, or None at the end of the stream (or once ``stop`` is set)."""
        while True:
            try:
                item = self.q.get(timeout=0.1)
                break
            except queue.Empty:
                if stop is not None and stop.is_set():
                    return None
        return None if item is self._END else item


def _produce(source: str | int, fq: FrameQueue, max_frames: int | None, errors: list[BaseException]) -> None:
    from handsyn.capture import iter_frames
    try:
        for i, frame in enumerate(iter_frames(source)):
            if fq.stop.is_set() or (max_frames is not None and i >= max_frames):
                break
            fq.put(frame)
    except BaseException as exc:  # surfaced by the consumer
        errors.append(exc)
    finally:
        fq.close()


def _tally(client: Any, replies: dict[str, Any]) -> None:
    replies["acks"] += client.acks
    replies["errors"].update(client.errors)


def _reconnect(cfg: LoopConfig, robot: str, client: Any, replies: dict[str, Any], counts: dict[str, int],
               state: dict[str, float]) -> Any:
    """A new connection once the old one is gone (at most every ``cfg.reconnect_s``); None while it fails."""
    from handsyn.link import CommandClient
    if client is not None:
        _tally(client, replies)
        client.close()
    now = time.monotonic()
    if now < state["retry_at"]:
        return None
    state["retry_at"] = now + cfg.reconnect_s
    try:
        new = CommandClient(cfg.link, token=cfg.token, timeout=0.25)  # type: ignore[arg-type]
    except HandsynError:
        return None
    if new.robot != robot:
        new.close()
        return None
    counts["reconnects"] += 1
    log.warning("link: reconnected to %s", cfg.link)
    return new


def run_loop(cfg: LoopConfig) -> dict[str, Any]:
    """Run the loop until the source ends (or ``max_frames``); returns a report.

    Returns
    -------
    dict
        ``frames``, ``frames_with_hand``, ``no_hand``, ``bad_frames``, ``dropped``, ``commands_sent``,
        ``link_errors`` (commands that could not be sent), ``reconnects``, ``latency`` (per stage: n, median_ms, p99_ms, max_ms), ``fps``, ``seconds``,
        ``tracking_error_rad`` (median / max |sim - command| when simulated), ``recorded``, ``interrupted``
        (True when ``cfg.stop`` ended the loop; the recording and the video are still complete).
    """
    from handsyn.capture import HandLandmarkDetector, source_kind

    timer = StageTimer()
    pipe = FramePipeline(cfg.robot, cfg.mapping, gestures=cfg.gestures, synergies=cfg.synergies, mjcf=cfg.mjcf,
                         timer=timer, hold_s=cfg.hold_s)
    spec = pipe.spec
    client = recorder = sim = writer = None
    is_camera = source_kind(cfg.source) == "camera"
    drop = is_camera if cfg.drop_frames is None else cfg.drop_frames
    counts = {"frames": 0, "frames_with_hand": 0, "no_hand": 0, "commands_sent": 0, "link_errors": 0,
              "detector_errors": 0, "reconnects": 0}
    replies = {"acks": 0, "errors": Counter()}   # summed over the connections of this run
    track: list[float] = []
    t_start = time.perf_counter()
    fq = FrameQueue(cfg.queue_size, drop)
    errors: list[BaseException] = []
    interrupted = False
    producer = threading.Thread(target=_produce, args=(cfg.source, fq, cfg.max_frames, errors),
                                name="handsyn-frames", daemon=True)
    try:
        if cfg.link:
            from handsyn.link import CommandClient
            client = CommandClient(cfg.link, token=cfg.token)
            if client.robot != spec.name:
                raise HandsynError(f"the robot at {cfg.link} is {client.robot!r}, not {spec.name!r}")
        if cfg.record:
            from handsyn.link import JointStateRecorder
            recorder = JointStateRecorder(cfg.record, frame_id=spec.name)
        if cfg.render:
            from handsyn.sim import RobotSim
            from handsyn.sim.side_by_side import compose_side_by_side
            from handsyn.viz import VideoWriter, draw_caption, draw_hand
            sim = RobotSim(spec, mjcf=cfg.mjcf)
            from handsyn.capture import source_fps
            writer = VideoWriter(cfg.render, fps=source_fps(cfg.source) or 30.0)
            writer.__enter__()
        snapshot_at = None
        if cfg.snapshot is not None:
            from handsyn.capture import frame_count
            n = frame_count(cfg.source)
            n = min(n, cfg.max_frames) if n and cfg.max_frames else (n or cfg.max_frames or 1)
            snapshot_at = n // 2
        link_state = {"retry_at": 0.0}
        pace = (cfg.link is not None and not is_camera) if cfg.realtime is None else cfg.realtime
        # everything built so far (models, MediaPipe, the synergy bank) lives for the whole loop: keep the garbage
        # collector from rescanning it every few frames (shorter, rarer GC pauses in the hot loop)
        gc.collect()
        gc.freeze()
        producer.start()
        last_t: float | None = None
        first: tuple[float, float] | None = None  # (wall, frame time) of the first frame, for pacing
        with HandLandmarkDetector(model_path=cfg.model_path, num_hands=1, mode="video") as det:
            while True:
                if cfg.stop is not None and cfg.stop.is_set():
                    interrupted = True
                    break
                with timer.stage("wait"):
                    frame = fq.get(cfg.stop)
                if frame is None:
                    interrupted = cfg.stop is not None and cfg.stop.is_set()
                    break
                counts["frames"] += 1
                t_frame = frame.timestamp_ms / 1000.0
                if pace:  # a real robot lives in wall time: play a file no faster than it was filmed
                    if first is None:
                        first = (time.perf_counter(), t_frame)
                    ahead = (t_frame - first[1]) - (time.perf_counter() - first[0])
                    if ahead > 0:
                        time.sleep(ahead)
                dt = 1 / 30 if last_t is None else max(t_frame - last_t, 0.0)
                last_t = t_frame
                with timer.stage("landmarks"):
                    try:
                        obs = det.detect(frame.rgb, timestamp_ms=frame.timestamp_ms, frame=frame.index)
                    except (HandsynError, RuntimeError, ValueError) as exc:  # a corrupt frame: skip it, stay safe
                        log.warning("frame %d: %s", frame.index, exc)
                        counts["detector_errors"] += 1
                        obs = []
                if obs:
                    counts["frames_with_hand"] += 1
                    o = obs[0]
                    res = pipe.process(o.world_landmarks, o.landmarks, dt, handedness=o.handedness,
                                       image_size=(o.image_width, o.image_height))
                else:
                    counts["no_hand"] += 1
                    res = pipe.no_hand(dt)
                if cfg.link and (client is None or not client.connected):
                    client = _reconnect(cfg, spec.name, client, replies, counts, link_state)
                if res.ok:
                    if cfg.link and client is None:
                        counts["link_errors"] += 1      # link down, reconnect pending: this command is lost
                    if client is not None:
                        with timer.stage("send"):
                            try:
                                client.send_joint_command(res.command)
                                counts["commands_sent"] += 1
                            except HandsynError as exc:
                                counts["link_errors"] += 1
                                if counts["link_errors"] == 1:  # once, not 30 times a second
                                    log.warning("link: %s (the robot side goes to its safe posture; the loop "
                                                "reconnects every %.1f s)", exc, cfg.reconnect_s)
                    if recorder is not None:
                        recorder.write(spec.joints, res.command, time.time())
                if sim is not None:
                    with timer.stage("sim"):
                        sim.set_target(res.command)
                        sim.step(dt if dt > 0 else 1 / 30)
                        track.append(float(np.max(np.abs(sim.positions() - res.command))))
                    with timer.stage("render"):
                        person = frame.rgb
                        if obs:
                            person = draw_hand(person, obs[0].landmarks,
                                               label=f"{obs[0].handedness}: {res.gesture or ''}".strip(": "))
                        robot_img = sim.render(cfg.render_height, cfg.render_height)
                        robot_img = draw_caption(robot_img, [f"{spec.name} ({cfg.mapping})"])
                        out = compose_side_by_side(person, robot_img, cfg.render_height)
                        writer.write(out)
                        if snapshot_at is not None and counts["frames"] - 1 == snapshot_at:
                            import imageio.v3 as iio
                            from handsyn.atomic import atomic_path
                            with atomic_path(cfg.snapshot) as tmp:
                                iio.imwrite(tmp, out)
        if errors and not interrupted:
            raise errors[0]
        if writer is not None:
            writer.__exit__(None, None, None)
            writer = None
        if recorder is not None:
            recorder.close()
    except BaseException as exc:
        if writer is not None:
            writer.__exit__(type(exc), exc, exc.__traceback__)
        if recorder is not None:
            recorder.abort()
        raise
    finally:
        gc.unfreeze()
        fq.stop.set()
        if producer.is_alive():
            producer.join(5)
        if client is not None:
            client.close()
        if sim is not None:
            sim.close()
    seconds = time.perf_counter() - t_start
    report: dict[str, Any] = {
        **counts, "bad_frames": pipe.bad_frames, "dropped": fq.dropped, "robot": spec.name,
        "mapping": cfg.mapping, "interrupted": interrupted, "seconds": seconds,
        "fps": counts["frames"] / seconds if seconds > 0 else 0.0,
        "latency": timer.summary(), "latency_table": timer.table(),
        "recorded": recorder.count if recorder is not None else 0,
        "safety": {"clamped": pipe.commander.filter.clamped, "rate_limited": pipe.commander.filter.rate_limited,
                   "rejected_values": pipe.commander.filter.rejected_values},
    }
    if cfg.link:
        if client is not None:
            _tally(client, replies)
        report["link_replies"] = {"acks": replies["acks"], "errors": dict(replies["errors"])}
    if track:
        report["tracking_error_rad"] = {"median": float(np.median(track)), "max": float(np.max(track))}
    return report
