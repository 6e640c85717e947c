"""The live view of an arm + hand robot in a real headless browser (issue 23): ``handsyn run --robot iiwa_mitra
--view`` on the shared gesture video (a person raising a hand), Debian's chromium driven by Playwright (no browser
download), WebGL by SwiftShader, as tests/test_live_view_browser.py does for a robot hand.

The page loads from 127.0.0.1 only; four screenshots a second apart show the iiwa (its orange links) and the scene
moving, and the one with the most of the person's arm shows it scaled into the robot's frame (green segments, ending
at the palm target) beside the person's hand landmarks. ``HANDSYN_VIEW_SCREENSHOTS=DIR`` keeps the judged one as DIR/view_arm.png
(docs/images/view_arm.png comes from it).
"""
from __future__ import annotations

import os
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import shared_path
from test_live_view_browser import CHROMIUM, _free_port, _long_video, view_run_screenshots

ROOT = Path(__file__).resolve().parents[1]
pytestmark = pytest.mark.slow
VIEWPORT = {"width": 960, "height": 540}


def test_the_view_draws_the_arm_robot_posed_like_the_person(tmp_path):
    assert CHROMIUM is not None
    video = _long_video(shared_path("hand_media", "samples_gesture_test_video.mp4"), tmp_path / "gesture_x3.mp4")
    models = os.pathsep.join([str(shared_path("robot_hands")), str(shared_path("robot_arms"))])
    port = _free_port()
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"), MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"),
               OMP_NUM_THREADS="1", HANDSYN_ROBOT_MODELS=models)
    cmd = [sys.executable, "-m", "handsyn", "run", "--robot", "iiwa_mitra", "--source", str(video), "--view",
           str(port), "--view-hz", "5", "--realtime", "-q", "--json"]
    names = [tmp_path / f"view_arm_{k}.png" for k in range(4)]
    got = view_run_screenshots(cmd, env, f"http://127.0.0.1:{port}/", "gesture -",   # the person's arm followed
                               names, 1500, VIEWPORT)
    panel = got["panel"]
    right = int(panel["x"]) - 25 if panel else got["shots"][0].shape[1]   # the scene left of the panel
    shots = [im[:, :right] for im in got["shots"]]

    def colours(im: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        r, g, bl = (im[..., k].astype(float) for k in range(3))
        # the iiwa's orange links by hue, lit pale (~(220, 150, 110)) or deep (~(200, 80, 20)) as SwiftShader gives
        # them: 14-32 degrees; not the person's bones (thumb (230, 80, 60): 7 degrees, index (240, 170, 40): 39)
        hue = 60 * (g - bl) / np.maximum(r - bl, 1)
        orange = (r > 150) & (r >= g) & (g >= bl) & (r - bl > 0.3 * r) & (hue > 14) & (hue < 32)
        green = (g > 190) & (g - r > 35) & (g - bl > 40)                 # the person's arm in the robot's frame
        return orange, green

    # the video has stretches with the arm out of view (it loops, the person lowers her hand): of four shots a
    # second apart, the one with the most of the person's arm is judged
    masks = [colours(im) for im in shots]
    k = int(np.argmax([green.sum() for _, green in masks]))
    orange, green = masks[k]
    keep = os.environ.get("HANDSYN_VIEW_SCREENSHOTS")
    if keep:
        Path(keep).mkdir(parents=True, exist_ok=True)
        shutil.copy(names[k], Path(keep) / "view_arm.png")
    assert all(o.sum() > 200 for o, _ in masks), \
        f"the robot arm is not drawn ({[int(o.sum()) for o, _ in masks]} orange pixels)"
    assert green.sum() > 100, f"the person's arm is not drawn ({[int(g.sum()) for _, g in masks]} green pixels)"
    # the green arm ends where the robot's hand is: near the orange links' far end (the wrist), not elsewhere
    gy, gx = np.nonzero(green)
    oy, ox = np.nonzero(orange)
    assert abs(np.median(gx) - np.median(ox)) < right / 4, (np.median(gx), np.median(ox))
    a, b = shots[0], shots[-1]
    moved = np.abs(a - b).max(axis=2) > 40
    assert moved.sum() > 50, f"nothing moved between the shots ({moved.sum()} px)"
