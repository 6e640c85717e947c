"""The real-time loop (``handsyn run``): producer/consumer frames, per-frame pipeline, per-stage latency."""
from handsyn.runtime.latency import StageTimer
from handsyn.runtime.loop import FrameQueue, LoopConfig, run_loop
from handsyn.runtime.pipeline import FramePipeline, FrameResult

__all__ = ["LoopConfig", "run_loop", "FrameQueue", "FramePipeline", "FrameResult", "StageTimer"]
