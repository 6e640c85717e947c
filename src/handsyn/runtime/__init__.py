"""The live loops: ``handsyn run`` (frames -> safe joint commands) and ``handsyn command-loop`` (start/stop-gated
dynamic gestures -> task commands), on one core of producer/consumer frames, pacing, safe detection and a
reconnecting link; per-stage latency; the side-by-side video."""
from handsyn.runtime.command_loop import (CommandLoop, LinkSink, ListSink, PrintSink, frames_from_capture,
                                          frames_from_table)
from handsyn.runtime.latency import StageTimer
from handsyn.runtime.loop import LoopConfig, LoopOutputs, run_loop
from handsyn.runtime.pipeline import FramePipeline, FrameResult
from handsyn.runtime.robot_link import RobotLink
from handsyn.runtime.side_by_side import render_side_by_side
from handsyn.runtime.sinks import FrameEvent, FrameSink, LatestOnlySink
from handsyn.runtime.stream import FrameQueue, Pacer, Producer, detect_or_skip

__all__ = [
    "LoopConfig", "LoopOutputs", "run_loop", "render_side_by_side",
    "CommandLoop", "LinkSink", "ListSink", "PrintSink", "frames_from_capture", "frames_from_table",
    "FrameQueue", "Pacer", "Producer", "detect_or_skip", "RobotLink",
    "FramePipeline", "FrameResult", "StageTimer", "FrameEvent", "FrameSink", "LatestOnlySink",
]
