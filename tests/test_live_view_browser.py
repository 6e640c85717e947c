"""The live view in a real headless browser (issue 22 §1): ``handsyn run --view`` on the bundled video (three times over), Debian's
chromium driven by Playwright (``executable_path=/usr/bin/chromium``: no browser download), WebGL by SwiftShader.

The page must load with every request to 127.0.0.1 (no CDN: any other address is refused and counted), show frames
(the panel's frame number grows), and two screenshots a second apart must show the person's hand (its coloured
bones) and the robot (its meshes, right of the hand), both moving: pixels differ in both places.

``HANDSYN_VIEW_SCREENSHOTS=DIR`` keeps the two screenshots there (docs/images/view_1.png, view_2.png come from it).
"""
from __future__ import annotations

import json
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
CHROMIUM = shutil.which("chromium") or ("/usr/bin/chromium" if Path("/usr/bin/chromium").exists() else None)
pytestmark = pytest.mark.slow

if CHROMIUM is None:
    pytest.skip("no chromium on PATH (apt-get install chromium)", allow_module_level=True)
pytest.importorskip("playwright.sync_api", reason="the browser driver needs playwright (pip install playwright)")
pytest.importorskip("viser", reason="the live view needs the 'view' extra (pip install viser)")
pytest.importorskip("mujoco", reason="the live view needs the 'sim' extra")

BROWSER_ARGS = ["--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--no-sandbox", "--disable-dev-shm-usage"]
VIEWPORT = {"width": 960, "height": 500}


def _long_video(src: Path, path: Path, times: int = 3) -> Path:
    """``src`` ``times`` over at half size (the bundled video: about 62 s at 30 frames/s): the run outlasts a
    browser that SwiftShader makes slow on a loaded machine; the test stops it (SIGINT) once it has its pictures."""
    import cv2

    cap = cv2.VideoCapture(str(src))
    fps = cap.get(cv2.CAP_PROP_FPS) or 30.0
    frames = []
    while True:
        ok, f = cap.read()
        if not ok:
            break
        frames.append(cv2.resize(f, (f.shape[1] // 2, f.shape[0] // 2), interpolation=cv2.INTER_AREA))
    cap.release()
    h, w = frames[0].shape[:2]
    out = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), fps, (w, h))
    for _ in range(times):
        for f in frames:
            out.write(f)
    out.release()
    return path


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _wait_http(url: str, proc: subprocess.Popen, timeout: float = 120.0) -> None:
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        if proc.poll() is not None:
            raise AssertionError(f"handsyn run ended before the view came up: {proc.stderr.read()[-2000:]}")
        try:
            with urllib.request.urlopen(url, timeout=2) as r:
                if r.status == 200:
                    return
        except OSError:
            time.sleep(0.3)
    raise AssertionError(f"the view at {url} did not come up in {timeout} s")


def _frame_number(page) -> int:
    m = re.search(r"frame (\d+)", page.inner_text("body"))
    return int(m.group(1)) if m else -1


def _shot(page, path: Path) -> np.ndarray:
    import imageio.v3 as iio

    page.screenshot(path=str(path), timeout=180_000)
    return iio.imread(path)[..., :3].astype(int)


def view_run_screenshots(cmd: list[str], env: dict[str, str], url: str, ready: str, shots: list[Path],
                         settle_ms: int, viewport: dict[str, int]) -> dict:
    """Run ``cmd`` (a ``handsyn run ... --view PORT --json``), open ``url`` in headless chromium with every request
    off 127.0.0.1 refused, wait for the text ``ready``, hide the notices, and take ``shots`` one second apart.
    Stops the run cleanly (SIGINT) and returns its JSON report, the screenshots (RGB arrays), the panel's frame
    number at the first and last shot, the panel's box and the refused addresses."""
    from playwright.sync_api import sync_playwright

    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    external: list[str] = []
    pictures: list[np.ndarray] = []
    try:
        _wait_http(url, proc)
        with sync_playwright() as pw:
            browser = pw.chromium.launch(executable_path=CHROMIUM, args=BROWSER_ARGS)
            page = browser.new_page(viewport=viewport)

            def route(r):
                u = r.request.url
                if u.startswith(("http://127.0.0.1", "ws://127.0.0.1", "data:", "blob:")):
                    r.continue_()
                else:
                    external.append(u)
                    r.abort()

            page.route("**/*", route)
            page.goto(url)
            page.wait_for_selector(f"text={ready}", timeout=180_000)
            # the "software WebGL" notice is about SwiftShader, not the view: keep it out of the pictures
            page.add_style_tag(content=".mantine-Notifications-root, .mantine-Notification-root "
                                       "{display: none !important}")
            page.wait_for_timeout(settle_ms)
            f1 = _frame_number(page)
            for k, path in enumerate(shots):
                if k:
                    page.wait_for_timeout(1000)
                pictures.append(_shot(page, path))
            f2 = _frame_number(page)
            panel = page.locator("text=handsyn run").first.bounding_box()
            browser.close()
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)     # a clean stop: the report still comes
        out, err = proc.communicate(timeout=180)
    assert proc.returncode == 0, err[-2000:]
    report = json.loads(out[out.index("{"):])
    view = report["sinks"]["view"]
    assert view["max_clients"] >= 1 and view["drawn"] > 10 and view["errors"] == 0, view
    assert not external, f"the page asked for addresses off this machine: {external[:5]}"
    assert f2 > f1 > 0, (f1, f2)            # frames arrived between the first and the last shot
    return {"report": report, "shots": pictures, "frames": (f1, f2), "panel": panel}


def test_live_view_draws_the_hand_and_the_robot_moving(tmp_path):
    port = _free_port()
    from handsyn.demo import media_path

    video = _long_video(media_path("human_hand_video.mp4"), tmp_path / "hand_x3.mp4")
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"), MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"),
               OMP_NUM_THREADS="1")
    cmd = [sys.executable, "-m", "handsyn", "run", "--source", str(video), "--view", str(port), "--view-hz", "5",
           "--realtime", "-q", "--json"]
    got = view_run_screenshots(cmd, env, f"http://127.0.0.1:{port}/", "mimicry cos",   # a frame with a hand
                               [tmp_path / "view_1.png", tmp_path / "view_2.png"], 500, VIEWPORT)
    a, b = got["shots"]
    panel = got["panel"]
    keep = os.environ.get("HANDSYN_VIEW_SCREENSHOTS")
    if keep:
        Path(keep).mkdir(parents=True, exist_ok=True)
        for n in ("view_1.png", "view_2.png"):
            shutil.copy(tmp_path / n, Path(keep) / n)

    right = int(panel["x"]) - 25 if panel else a.shape[1]          # the scene left of the panel
    a, b = a[:, :right], b[:, :right]
    sat = lambda im: (im.max(axis=2) - im.min(axis=2)) > 70          # noqa: E731  the bones' colours
    bones = sat(a) | sat(b)
    assert sat(a).sum() > 150 and sat(b).sum() > 150, "the person's hand (coloured bones) is not drawn"
    cols = np.flatnonzero(bones.any(axis=0))
    x0, x1 = cols.min(), cols.max()
    person = (slice(None), slice(max(x0 - 10, 0), x1 + 10))
    robot = (slice(None), slice(x1 + 20, right))
    # the robot: grey-beige meshes (mitra), not white, not a bone colour
    lum = a.mean(axis=2)
    robot_px = ((lum > 60) & (lum < 235) & ~sat(a))[robot]
    assert robot_px.sum() > 800, f"the robot is not drawn right of the hand ({robot_px.sum()} pixels)"
    moved = np.abs(a - b).max(axis=2) > 40
    assert moved[person].sum() > 100, f"the hand did not move between the shots ({moved[person].sum()} px)"
    assert moved[robot].sum() > 100, f"the robot did not move between the shots ({moved[robot].sum()} px)"
