"""The product's signature picture: the person's frame with landmarks next to the robot hand mimicking it."""
from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from handsyn.runtime.loop import LoopConfig, run_loop

__all__ = ["render_side_by_side"]


def render_side_by_side(video_path: str | os.PathLike[str], out_path: str | os.PathLike[str],
                        robot: str = "mitra", mapping: str = "default", mjcf: str | os.PathLike[str] | None = None,
                        max_frames: int | None = None, height: int = 480,
                        png_path: str | os.PathLike[str] | None = None) -> dict[str, Any]:
    """Run the whole loop on a video and write the side-by-side MP4 (robot hand in MuJoCo mimicking the person).

    Parameters
    ----------
    video_path : path
        Input video (e.g. ``human_hand_video.mp4``).
    out_path : path
        Output MP4 (written atomically).
    robot, mapping : str
        Robot name and mapping kind (``joint``, ``synergy``, ``vector``, ``direction``; ``default``: the robot's own).
    max_frames : int, optional
        Stop after this many frames.
    height : int
        Height of the output video, pixels.
    png_path : path, optional
        Also save the middle frame of the video as a PNG.

    Returns
    -------
    dict
        The loop report (frames, frames_with_hand, skipped, latency per stage, fps, tracking error) plus ``out``.
    """
    cfg = LoopConfig(source=str(video_path), robot=robot, mapping=mapping, mjcf=mjcf, render=Path(out_path),
                     render_height=height, max_frames=max_frames,
                     snapshot=Path(png_path) if png_path is not None else None, drop_frames=False)
    report = run_loop(cfg)
    report["out"] = str(out_path)
    return report
