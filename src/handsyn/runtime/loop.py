"""The real-time loop: frames -> landmarks -> gesture -> synergies -> mapping -> safe command -> robot.

A :class:`~handsyn.runtime.stream.Producer` thread reads frames into a bounded
:class:`~handsyn.runtime.stream.FrameQueue`; the consumer (the calling thread) detects landmarks and runs
:class:`FramePipeline`. For a live camera the queue keeps only the newest frames (stale ones are dropped and
counted); for a file every frame is processed unless ``drop_frames`` is set. Frames with no hand or bad values are
skipped and counted while the robot holds, then returns to its safe posture.

The stages of one frame are small functions: :func:`_next_frame` (wait), :func:`_process_frame` (landmarks,
pipeline), :func:`_send` (link, recording) and :meth:`LoopOutputs.show` (simulation, side-by-side video, the
annotated person video). ``handsyn demo`` runs this loop too: its annotated video and landmark table come from the
same pass (``LoopConfig.annotated``, ``annotate``, ``landmarks``).

Latency a user can read: the producer stamps every frame as it leaves the source (:class:`Captured`; a file
played in real time is paced there, frame by frame, as a camera delivers them), and each frame's capture ->
command time goes into the stage timer's ``capture->command`` row, the report (``capture_to_command_ms``: median,
p99) and the live outputs' :attr:`FrameEvent.latency_ms`. The run starts on the NumPy reference kernels and
switches to the compiled ones when they are ready (:mod:`handsyn.runtime.warmup`); ``startup`` in the report
holds the time from the process start to the first command.
"""
from __future__ import annotations

import dataclasses
import gc
import logging
import math
import os
import threading
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from handsyn.atomic import atomic_path
from handsyn.capture import (Frame, HandLandmarkDetector, HandObservation, frame_count, iter_frames,
                             observations_to_table, source_fps, source_kind)
from handsyn.datasets import write_landmark_table
from handsyn.link import JointStateRecorder
from handsyn.errors import HandsynError, InputError
from handsyn.robots import RobotSpec
from handsyn.robots.mimicry import MimicryMeter, RobotFingerDirections, mimicry_table
from handsyn.jit import jit_enabled
from handsyn.runtime.latency import CAPTURE_TO_COMMAND, StageTimer, process_age_s
from handsyn.gestures.choice import FrameGestureRecognizer
from handsyn.runtime.pipeline import FramePipeline, FrameResult
from handsyn.runtime.robot_link import RobotLink
from handsyn.runtime.sinks import FrameEvent, FrameSink
from handsyn.runtime.stream import Captured, FrameQueue, Producer, ProgressLine, detect_or_skip
from handsyn.runtime.warmup import CompiledSwitch, recognizer_twin
from handsyn.sim import RobotSim
from handsyn.sim.tracking import TrackingMeter, tracking_table
from handsyn.viz import VideoWriter, compose_side_by_side, draw_caption, draw_hand

__all__ = ["LoopConfig", "LoopOutputs", "run_loop", "Annotate"]

log = logging.getLogger(__name__)
BUILD_WAIT_S = 60.0
"""Longest wait, at the end of a run, for the background build of the compiled kernels (so that they land in
numba's cache for the next start); a run never hangs on it."""

Annotate = Callable[[Frame, list[HandObservation], FrameResult], np.ndarray]
"""``annotate(frame, hands, result) -> RGB uint8``: the picture of the person written to ``LoopConfig.annotated``."""


@dataclass
class LoopConfig:
    """Settings of :func:`run_loop` (the ``handsyn run`` options)."""

    source: str | int
    robot: str = "mitra"
    mapping: str = "default"             # the robot's own (its YAML's ``mapping``), or a mapping name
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
    gestures: str | FrameGestureRecognizer | bool | None = "common"  # --gestures (handsyn.gestures.choice)
    synergies: bool = True
    model_path: str | None = None        # MediaPipe hand landmarker
    hold_s: float = 0.5
    realtime: bool | None = None         # pace a file at its frame rate; None: when commanding a robot (link)
    reconnect_s: float = 1.0             # a lost link is retried this often, s (connect timeout 0.25 s)
    stop: threading.Event | None = None  # set it (e.g. from a signal handler) to end the loop cleanly: files kept
    progress: ProgressLine | None = None  # status line (frames, fps, gesture, link) and link events while it runs
    annotated: Path | None = None        # MP4 of the person, annotated (every frame; the demo's video)
    annotate: Annotate | None = None     # draws that picture (default: the hand, its label and the frame time)
    landmarks: Path | None = None        # landmark table (CSV / Parquet) of every hand detected
    sinks: list[FrameSink] = field(default_factory=list)  # live outputs (view, Foxglove): each frame, never blocking
    compile_in_background: bool = True   # start on the NumPy kernels, switch to the compiled ones when ready


class LoopOutputs:
    """What a run writes besides the commands: the MCAP recording, the simulated robot, the side-by-side video.

    Build it, then :meth:`open` (inside the caller's ``try``, so a failure half-way is cleaned up by
    :meth:`abort`); :meth:`finish` completes the files, :meth:`close` releases the simulator.
    """

    def __init__(self, cfg: LoopConfig, spec: RobotSpec) -> None:
        self.cfg, self.spec = cfg, spec
        self.recorder: JointStateRecorder | None = None
        self.sim: RobotSim | None = None
        self.writer: VideoWriter | None = None
        self.person_writer: VideoWriter | None = None
        self.observations: list[HandObservation] = []   # every hand detected, when a landmark table is written
        self.snapshot_at: int | None = None
        self._t0_mono_ns = time.monotonic_ns()
        self._t0_unix_ns = time.time_ns()           # the stamp of frame time 0 (see stamp_ns)
        self.tracking_error: list[float] = []   # per simulated frame: max |sim - command|, rad
        self.tracking = TrackingMeter(spec.joints)   # per joint and simulated frame
        self.gestures: Counter[str] = Counter()  # frames per recognised gesture (frames with a hand)
        self.video_labels: Counter[str] = Counter()  # frames per label drawn on the person in the video
        self.mimicry: MimicryMeter | None = None
        self.mimicry_unavailable: str | None = None
        if spec.mimicry:
            try:
                self.mimicry = MimicryMeter(RobotFingerDirections(spec, mjcf=cfg.mjcf))
            except InputError as exc:   # e.g. a menagerie robot driven by the joint map without its MJCF
                self.mimicry_unavailable = str(exc)
        else:
            self.mimicry_unavailable = f"robot {spec.name!r} has no 'mimicry' block"

    def open(self) -> LoopOutputs:
        cfg = self.cfg
        if cfg.record:
            self.recorder = JointStateRecorder(cfg.record, frame_id=self.spec.name, robot=self.spec, mjcf=cfg.mjcf)
        if cfg.render:
            self.sim = RobotSim(self.spec, mjcf=cfg.mjcf)
            self.writer = VideoWriter(cfg.render, fps=source_fps(cfg.source) or 30.0)
            self.writer.__enter__()
            if cfg.snapshot is not None:
                self.snapshot_at = _middle_frame(cfg)
        if cfg.annotated:
            self.person_writer = VideoWriter(cfg.annotated, fps=source_fps(cfg.source) or 30.0)
            self.person_writer.__enter__()
        return self

    def stamp_ns(self, frame_t: float) -> int:
        """The Unix time stamp, ns, of the command of the frame captured at ``frame_t`` (s, the source's clock:
        presentation time of a file, monotonic time since a camera opened).

        It is the Unix time at which the run began plus ``frame_t``: stamps are as far apart as the frames (the
        step the safety filter was given), however fast a file is processed; the server's recording
        (:class:`~handsyn.link.actuator.Actuator`) is stamped the same way, one monotonic clock with a wall-clock
        offset taken once. A frame without a timestamp (NaN) is stamped on the monotonic clock since the start.
        """
        if math.isfinite(frame_t):
            return self._t0_unix_ns + round(frame_t * 1e9)
        return self._t0_unix_ns + time.monotonic_ns() - self._t0_mono_ns

    def record(self, command: np.ndarray, stamp_ns: int) -> None:
        """Record a command stamped ``stamp_ns`` (MCAP log and publish time and ``header.stamp``)."""
        if self.recorder is not None:
            self.recorder.write_ns(self.spec.joints, command, stamp_ns)

    def show(self, frame: Frame, obs: list[HandObservation], res: FrameResult, dt: float, index: int,
             timer: StageTimer) -> None:
        """Step the simulated robot to the command and write the person | robot picture of this frame; write the
        annotated person picture (``annotated``)."""
        if self.person_writer is not None:
            with timer.stage("annotate"):
                self.person_writer.write(self._annotate(frame, obs, res))
        if self.sim is None or self.writer is None:
            return
        with timer.stage("sim"):
            self.sim.set_target(res.command)
            self.sim.step(dt if dt > 0 else 1 / 30)
            q = self.sim.positions()
            self.tracking_error.append(self.tracking.add(res.command, q, self.sim.self_contacts()))
        with timer.stage("render"):
            h = self.cfg.render_height
            person = frame.rgb
            if obs:
                label = f"{obs[0].handedness}: {res.gesture or ''}".strip(": ")
                self.video_labels[label] += 1
                person = draw_hand(person, obs[0].landmarks, label=label)
            robot_img = draw_caption(self.sim.render(h, h, hand=obs[0] if obs else None, dt=dt),
                                     [f"{self.spec.name} ({self.cfg.mapping})"])
            out = compose_side_by_side(person, robot_img, h)
            self.writer.write(out)
            if index == self.snapshot_at and self.cfg.snapshot is not None:
                try:
                    ok, encoded = cv2.imencode(self.cfg.snapshot.suffix or ".png", cv2.cvtColor(out, cv2.COLOR_RGB2BGR))
                except cv2.error:   # an extension OpenCV has no encoder for
                    ok = False
                if not ok:
                    raise InputError(f"{self.cfg.snapshot}: cannot write the snapshot (use .png or .jpg)")
                with atomic_path(self.cfg.snapshot) as tmp:
                    tmp.write_bytes(encoded.tobytes())

    def _annotate(self, frame: Frame, obs: list[HandObservation], res: FrameResult) -> np.ndarray:
        if self.cfg.annotate is not None:
            return self.cfg.annotate(frame, obs, res)
        img = frame.rgb
        if obs:
            img = draw_hand(img, obs[0].landmarks, label=f"{obs[0].handedness}: {res.gesture or ''}".strip(": "))
        return draw_caption(img, [f"frame {frame.index}  t = {frame.timestamp_ms / 1000:.2f} s"]
                            + ([] if obs else ["no hand"]))

    def measure(self, obs: list[HandObservation], res: FrameResult, timer: StageTimer) -> None:
        """Count this frame's gesture; mimicry of this frame: person vs the command (and the simulated posture,
        when simulated)."""
        if res.ok and res.gesture is not None:
            self.gestures[res.gesture] += 1
        if self.cfg.landmarks is not None:
            self.observations.extend(obs)
        if self.recorder is not None and res.ok and obs:   # the hand and gesture, stamped as this frame's command
            self.recorder.write_hand(obs[0].world_landmarks, res.gesture, obs[0].handedness, frame=obs[0].frame)
        if self.mimicry is None or not res.ok or not obs:
            return
        o = obs[0]
        lm = o.world_landmarks if o.world_landmarks is not None else o.landmarks
        with timer.stage("mimicry"):
            self.mimicry.add(lm, o.handedness, res.command, None if self.sim is None else self.sim.data.qpos)

    def finish(self) -> None:
        """Complete the videos, the landmark table and the recording (renamed into place)."""
        for writer in (self.writer, self.person_writer):
            if writer is not None:
                writer.__exit__(None, None, None)
        self.writer = self.person_writer = None
        if self.cfg.landmarks is not None and self.observations:
            write_landmark_table(observations_to_table(self.observations), self.cfg.landmarks)
        if self.recorder is not None:
            self.recorder.close()

    def abort(self, exc: BaseException) -> None:
        """Drop the partial files."""
        for writer in (self.writer, self.person_writer):
            if writer is not None:
                writer.__exit__(type(exc), exc, exc.__traceback__)
        self.writer = self.person_writer = None
        if self.recorder is not None:
            self.recorder.abort()

    def close(self) -> None:
        if self.sim is not None:
            self.sim.close()

    @property
    def recorded(self) -> int:
        return self.recorder.count if self.recorder is not None else 0


def _middle_frame(cfg: LoopConfig) -> int:
    n = frame_count(cfg.source)
    n = min(n, cfg.max_frames) if n and cfg.max_frames else (n or cfg.max_frames or 1)
    return n // 2


@dataclass
class _Clock:
    """Frame time bookkeeping: the step ``dt`` between frames (a file is paced by the producer, as a camera)."""

    last_t: float | None = None

    def tick(self, frame: Frame) -> float:
        t = frame.timestamp_ms / 1000.0
        dt = 1 / 30 if self.last_t is None else max(t - self.last_t, 0.0)
        self.last_t = t
        return dt


def _frame_time(frame: Frame) -> float:
    """A frame's stream time, s (the producer's pacing)."""
    return frame.timestamp_ms / 1000.0


def _next_frame(cfg: LoopConfig, frames: FrameQueue, timer: StageTimer) -> Captured | None:
    """The next frame (stamped at capture), or None at the end of the source or once ``cfg.stop`` is set."""
    if cfg.stop is not None and cfg.stop.is_set():
        return None
    with timer.stage("wait"):
        return frames.get(cfg.stop)


def _process_frame(frame: Frame, det: HandLandmarkDetector, pipe: FramePipeline, dt: float,
                   counts: dict[str, int]) -> tuple[list[HandObservation], FrameResult]:
    """Landmarks -> pipeline. A frame MediaPipe fails on, or without a hand, gives the safe hold command."""
    with pipe.timer.stage("landmarks"):
        obs = detect_or_skip(det, frame)
    if obs is None:
        counts["detector_errors"] += 1
        obs = []
    if not obs:
        counts["no_hand"] += 1
        return obs, pipe.no_hand(dt)
    counts["frames_with_hand"] += 1
    o = obs[0]
    return obs, pipe.process(o.world_landmarks, o.landmarks, dt, handedness=o.handedness,
                             image_size=(o.image_width, o.image_height))


def _send(res: FrameResult, frame: Frame, link: RobotLink | None, outputs: LoopOutputs,
          timer: StageTimer) -> int:
    """A safe command goes to the robot (when linked) and into the recording, stamped with its frame's time;
    returns the stamp (ns)."""
    stamp_ns = outputs.stamp_ns(frame.timestamp_ms / 1000.0)
    if not res.ok:
        return stamp_ns
    if link is not None:
        with timer.stage("send"):
            link.send_joint_command(res.command, t=stamp_ns / 1e9)
    outputs.record(res.command, stamp_ns)
    return stamp_ns


def _publish(sinks: list[FrameSink], event: FrameEvent, timer: StageTimer) -> None:
    """Hand the frame to the live outputs (each ``publish`` returns at once)."""
    with timer.stage("sinks"):
        for sink in sinks:
            sink.publish(event)


class _Status:
    """The text of the progress line: frames (of how many), frame rate since the last line, gesture, link."""

    def __init__(self, total: int | None) -> None:
        self.total = total
        self._last = (time.monotonic(), 0)

    def text(self, frames: int, res: FrameResult, link: RobotLink | None) -> str:
        now = time.monotonic()
        t0, n0 = self._last
        self._last = (now, frames)
        fps = (frames - n0) / (now - t0) if now > t0 else 0.0
        done = f"frame {frames}" + (f"/{self.total}" if self.total else "")
        gesture = (res.gesture or "-") if res.ok else "no hand"
        out = f"{done}  {fps:.1f} fps  gesture {gesture}"
        if link is not None:
            out += f"  link {link.state} ({link.sent} sent, {link.lost} lost, {link.reconnects} reconnects)"
        return out


class _Startup:
    """When the first frame was processed and the first command went out, s since the process started (or, where
    that cannot be read, since the loop started)."""

    def __init__(self) -> None:
        age = process_age_s()
        self.origin = "process start" if age is not None else "loop start"
        self._t0 = time.monotonic() - (age or 0.0)
        self.first_frame_s: float | None = None
        self.first_command_s: float | None = None

    def frame(self, ok: bool) -> None:
        if self.first_command_s is not None:
            return
        now = time.monotonic() - self._t0
        if self.first_frame_s is None:
            self.first_frame_s = now
        if ok:
            self.first_command_s = now

    def summary(self) -> dict[str, Any]:
        return {"first_frame_s": self.first_frame_s, "first_command_s": self.first_command_s, "from": self.origin}


def _consume(cfg: LoopConfig, frames: FrameQueue, det: HandLandmarkDetector, switch: CompiledSwitch,
             link: RobotLink | None, outputs: LoopOutputs, clock: _Clock, counts: dict[str, int],
             startup: _Startup) -> bool:
    """The consumer: every frame through the stages until the source ends; True when ``cfg.stop`` ended it."""
    progress = cfg.progress
    status = _Status(_frames_expected(cfg)) if progress is not None and progress.updates else None
    if progress is not None:
        progress.start()
    pipe = switch.pipe
    latency = pipe.timer.recorder(CAPTURE_TO_COMMAND)
    while True:
        captured = _next_frame(cfg, frames, pipe.timer)
        if captured is None:
            return cfg.stop is not None and cfg.stop.is_set()
        frame = captured.item
        if switch.pending:
            pipe = switch.poll(counts["frames"])
        counts["frames"] += 1
        dt = clock.tick(frame)
        obs, res = _process_frame(frame, det, pipe, dt, counts)
        if link is not None:
            link.maintain()
        stamp_ns = _send(res, frame, link, outputs, pipe.timer)
        lat_s = (time.monotonic_ns() - captured.t_ns) / 1e9
        if res.ok:
            latency(lat_s)
        startup.frame(res.ok)
        if counts["frames"] == 1:   # the first frame is through: now build the compiled pipeline in the background
            switch.begin()
        if cfg.sinks:
            lat = {"capture_to_command": lat_s * 1e3} if res.ok else {}
            _publish(cfg.sinks, FrameEvent(counts["frames"] - 1, frame, obs, res, stamp_ns, lat), pipe.timer)
        outputs.show(frame, obs, res, dt, counts["frames"] - 1, pipe.timer)
        outputs.measure(obs, res, pipe.timer)
        if status is not None and progress is not None and progress.due():
            progress.show(status.text(counts["frames"], res, link))


def _frames_expected(cfg: LoopConfig) -> int | None:
    """How many frames the run will read (None for a camera or a video that does not say)."""
    try:
        n = frame_count(cfg.source)
    except (HandsynError, OSError):   # only for the progress line: never fail a run over it
        n = None
    if n and cfg.max_frames:
        return min(n, cfg.max_frames)
    return n or None


def _report(cfg: LoopConfig, pipe: FramePipeline, counts: dict[str, int], frames: FrameQueue,
            link: RobotLink | None, outputs: LoopOutputs, interrupted: bool, seconds: float) -> dict[str, Any]:
    f = pipe.commander.filter
    latency = pipe.timer.summary()
    e2e = latency.get(CAPTURE_TO_COMMAND)
    report: dict[str, Any] = {
        **counts, "commands_sent": link.sent if link else 0, "link_errors": link.lost if link else 0,
        "reconnects": link.reconnects if link else 0, "link_losses": link.losses if link else 0,
        "bad_frames": pipe.bad_frames, "dropped": frames.dropped,
        "robot": pipe.spec.name, "mapping": cfg.mapping, "interrupted": interrupted, "seconds": seconds,
        "fps": counts["frames"] / seconds if seconds > 0 else 0.0,
        "latency": latency, "latency_table": pipe.timer.table(), "recorded": outputs.recorded,
        "capture_to_command_ms": None if e2e is None else {k: e2e[k] for k in ("n", "median_ms", "p99_ms",
                                                                                "max_ms")},
        "safety": {"clamped": f.clamped, "rate_limited": f.rate_limited, "rejected_values": f.rejected_values},
    }
    if link is not None:
        report["link_replies"] = link.replies()
    if cfg.annotated:
        report["annotated"] = str(cfg.annotated)
    if cfg.landmarks is not None:
        report["landmarks"] = str(cfg.landmarks) if outputs.observations else None
    report["gesture_recognizer"] = pipe.gesture_name
    report["gestures"] = dict(outputs.gestures.most_common())
    if outputs.video_labels:
        report["video_labels"] = dict(outputs.video_labels.most_common())
    if outputs.tracking_error:
        track = outputs.tracking_error
        report["tracking_error_rad"] = {"median": float(np.median(track)), "max": float(np.max(track))}
        report["tracking"] = outputs.tracking.summary()
        report["tracking_table"] = tracking_table(report["tracking"])
    if outputs.mimicry is not None and outputs.mimicry.command_cos:
        report["mimicry"] = outputs.mimicry.summary()
        report["mimicry_table"] = mimicry_table(report["mimicry"])
    elif outputs.mimicry_unavailable:
        report["mimicry_unavailable"] = outputs.mimicry_unavailable
    return report


def run_loop(cfg: LoopConfig) -> dict[str, Any]:
    """Run the loop until the source ends (or ``max_frames``); returns a report.

    Returns
    -------
    dict
        ``frames``, ``frames_with_hand``, ``no_hand``, ``detector_errors``, ``bad_frames``, ``dropped``,
        ``commands_sent``, ``link_errors`` (commands that could not be sent), ``link_losses`` (times the link
        went down), ``reconnects``, ``link_replies``,
        ``latency`` (per stage: n, median_ms, p99_ms, max_ms; ``capture->command``: a frame leaving its source to
        its command sent, frames with a command), ``capture_to_command_ms`` (that row: n, median_ms, p99_ms,
        max_ms; None without a command), ``startup`` (``first_frame_s``, ``first_command_s``: seconds from the
        process start, ``from`` says where they count from), ``compiled_kernels`` (``compiled``: the last frames
        ran compiled; ``switched_at_frame``: the first frame that did, 0 every frame, None no switch; ``ready_s``:
        the background build's seconds; ``error``), ``fps``, ``seconds``, ``safety`` (clamped,
        rate-limited, rejected values), ``tracking_error_rad`` (median / max over frames of the largest
        |sim - command| when simulated), ``tracking`` (per joint: median, p95, max, share held off by the robot's
        own body; :class:`handsyn.sim.tracking.TrackingMeter`),
        ``gesture_recognizer`` (``common``, ``asl-rules``, ``none`` or the model file), ``gestures`` (frames per
        recognised gesture), ``video_labels`` (frames per label drawn on the person, when rendered),
        ``mimicry`` (per source ``command`` / ``sim`` and digit: median, p10 and n of the cosine between the
        person's and the robot's fingertip direction in the palm frame, :mod:`handsyn.robots.mimicry`),
        ``recorded``, ``interrupted`` (True when ``cfg.stop`` ended the loop; the recording and the video are
        still complete), ``sinks`` (per live output of ``cfg.sinks``: published, handled, dropped, errors, ...).
    """
    startup = _Startup()
    switch = _pipelines(cfg)
    pipe = switch.pipe
    if cfg.mapping == "default":            # report and caption the mapping actually used
        cfg = dataclasses.replace(cfg, mapping=pipe.mapping_kind)
    is_camera = source_kind(cfg.source) == "camera"
    frames = FrameQueue(cfg.queue_size, drop=is_camera if cfg.drop_frames is None else cfg.drop_frames)
    # a real robot lives in wall time: a file is played no faster than it was filmed, paced where a camera's frames
    # arrive (the producer), so a dropping queue sees what a camera would give it
    pace = (cfg.link is not None and not is_camera) if cfg.realtime is None else cfg.realtime
    producer = Producer(iter_frames(cfg.source), frames, cfg.max_frames, stamp=True,
                        pace=_frame_time if pace and not is_camera else None)
    counts = {"frames": 0, "frames_with_hand": 0, "no_hand": 0, "detector_errors": 0}
    outputs = LoopOutputs(cfg, pipe.spec)
    link: RobotLink | None = None
    opened: list[FrameSink] = []
    sink_reports: dict[str, Any] = {}
    t_start = time.perf_counter()
    try:
        for sink in cfg.sinks:
            sink.open(pipe.spec, cfg.mjcf)
            opened.append(sink)
        if cfg.link:
            link = RobotLink(cfg.link, pipe.spec.name, token=cfg.token, reconnect_s=cfg.reconnect_s,
                             notify=None if cfg.progress is None else cfg.progress.say)
        outputs.open()
        # everything built so far (models, MediaPipe, the synergy bank) lives for the whole loop: keep the garbage
        # collector from rescanning it every few frames (shorter, rarer GC pauses in the hot loop)
        gc.collect()
        gc.freeze()
        if is_camera:       # the camera opens while MediaPipe loads (a dropping queue keeps its newest frames)
            producer.start()
        with HandLandmarkDetector(model_path=cfg.model_path, num_hands=1, mode="video") as det:
            if not is_camera:   # a file starts once the loop is ready: its first frames do not wait for MediaPipe
                producer.start()
            interrupted = _consume(cfg, frames, det, switch, link, outputs, _Clock(), counts, startup)
        pipe = switch.pipe
        if producer.error is not None and not interrupted:
            raise producer.error
        outputs.finish()
    except BaseException as exc:
        outputs.abort(exc)
        raise
    finally:
        gc.unfreeze()
        if cfg.progress is not None:
            cfg.progress.close()
        producer.stop()
        if link is not None:
            link.close()
        for sink in opened:
            key = sink.name if sink.name not in sink_reports else f"{sink.name}-{len(sink_reports) + 1}"
            sink_reports[key] = sink.close()
        outputs.close()
    # a short run: let the background build end, so that its kernels are in numba's cache for the next start
    if not switch.wait(1.0 if interrupted else BUILD_WAIT_S):
        log.warning("the compiled kernels were not ready %.0f s after the run ended; not waiting longer",
                    BUILD_WAIT_S)
    pipe = switch.pipe
    report = _report(cfg, pipe, counts, frames, link, outputs, interrupted, time.perf_counter() - t_start)
    report["startup"] = startup.summary()
    report["compiled_kernels"] = switch.summary()
    if sink_reports:
        report["sinks"] = sink_reports
    return report


def _pipelines(cfg: LoopConfig) -> CompiledSwitch:
    """The run's pipeline: compiled from the start (``HANDSYN_NO_JIT``, or ``compile_in_background`` off: the
    kernels are compiled or loaded before the first frame), or NumPy until the compiled one, built in a
    background thread, is ready (:class:`~handsyn.runtime.warmup.CompiledSwitch`)."""
    timer = StageTimer()

    def build(jit: bool) -> FramePipeline:
        gestures = cfg.gestures
        if gestures is not None and not isinstance(gestures, (bool, str, os.PathLike)):
            gestures = recognizer_twin(gestures, jit)
        return FramePipeline(cfg.robot, cfg.mapping, gestures=gestures, synergies=cfg.synergies, mjcf=cfg.mjcf,
                             timer=timer, hold_s=cfg.hold_s, jit=jit)

    if not (jit_enabled() and cfg.compile_in_background):
        return CompiledSwitch(build(jit_enabled()))
    return CompiledSwitch(build(False), lambda: build(True), begin=False)
