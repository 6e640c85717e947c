"""Does the live view slow the loop? Frames/s and per-frame cost of ``handsyn run`` with and without ``--view``, in
one run (python benchmarks/bench_view.py [--frames N] [--repeats R] [--no-browser] [--json]).

The loop runs on the bundled video (``src/handsyn/data/media/human_hand_video.mp4``, robot mitra, the default
mapping and gestures, unpaced: as fast as it goes), alternating the two settings ``--repeats`` times each (``off``,
``view``, ``off``, ``view``, ...), so both see the same machine load. The view is a real
:class:`~handsyn.live.view.ViewSink` on 127.0.0.1 with, unless ``--no-browser``, a real headless Chromium
(``/usr/bin/chromium`` driven by Playwright, in its own process) showing it: the page reconnects to each run's
server by itself. Per-frame cost is the interval between two frames' hand-over to the sinks (a probe sink, in both
settings): its median and p99 over all frames after the first 10; ``loop CPU ms`` is the loop thread's own CPU time
per frame (median), which other processes' load on the machine does not change.

Target (issue 22): frames/s with the view within 5 % of without; the per-frame path unchanged (the view's
``publish`` is one mailbox write).
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))
os.environ.setdefault("MUJOCO_GL", "egl")

BROWSER = r'''
import socket, sys, time
from playwright.sync_api import sync_playwright
url, port = sys.argv[1], int(sys.argv[2])
while True:       # the view's server exists only while a view run goes on; the page then reconnects by itself
    try:
        socket.create_connection(("127.0.0.1", port), timeout=0.5).close()
        break
    except OSError:
        time.sleep(0.2)
with sync_playwright() as p:
    b = p.chromium.launch(executable_path="/usr/bin/chromium",
                          args=["--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--no-sandbox"])
    page = b.new_page(viewport={"width": 960, "height": 600})
    while True:
        try:
            page.goto(url, timeout=5000)
            page.wait_for_selector("canvas", timeout=10000)
            break
        except Exception:
            time.sleep(0.3)
    print("open", flush=True)
    sys.stdin.read()          # until the benchmark closes our stdin
    b.close()
'''


class Probe:
    """A sink that stamps each frame's hand-over (the loop's own thread): frame-to-frame intervals."""

    name = "probe"

    def __init__(self) -> None:
        self.t: list[float] = []
        self.cpu: list[float] = []

    def open(self, spec: Any, mjcf: Any = None) -> None:
        self.t, self.cpu = [], []

    def publish(self, event: Any) -> None:
        self.t.append(time.perf_counter())
        self.cpu.append(time.thread_time())      # the loop thread's own CPU time: load on other cores aside

    def close(self) -> dict[str, Any]:
        return {}


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _one(video: str, frames: int, view_port: int | None) -> dict[str, Any]:
    from handsyn.live.view import ViewSink
    from handsyn.runtime import LoopConfig, run_loop

    probe = Probe()
    sinks: list[Any] = [probe]
    if view_port is not None:
        sinks.append(ViewSink(f"127.0.0.1:{view_port}"))
    rep = run_loop(LoopConfig(source=video, robot="mitra", max_frames=frames, sinks=sinks, realtime=False))
    t = np.array(probe.t[10:])
    dt = np.diff(t) * 1e3
    # steady state: frames over the time between the 11th and the last hand-over (the view's start-up, a process
    # of its own, is not the loop's speed)
    cpu = np.diff(np.array(probe.cpu[10:])) * 1e3
    out = {"fps": (len(t) - 1) / (t[-1] - t[0]), "fps_report": rep["fps"], "cpu_ms_median": float(np.median(cpu)), "frame_ms_median": float(np.median(dt)), "frame_ms_p99": float(np.percentile(dt, 99)),
           "sinks_p99_ms": rep["latency"].get("sinks", {}).get("p99_ms")}
    if view_port is not None:
        v = rep["sinks"]["view"]
        out.update({"drawn": v.get("drawn", 0), "dropped": v["dropped"] + v.get("dropped_in_view", 0),
                    "browsers": v.get("max_clients", 0), "draw_ms_median": v.get("draw_ms_median")})
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=300)
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--no-browser", action="store_true", help="no headless Chromium on the view")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    from handsyn.demo import media_path

    video = str(media_path("human_hand_video.mp4"))
    port = _free_port()
    browser = None
    if not args.no_browser:
        try:
            import playwright  # noqa: F401
            ok = shutil.which("chromium") is not None
        except ImportError:
            ok = False
        if ok:
            browser = subprocess.Popen([sys.executable, "-c", BROWSER, f"http://127.0.0.1:{port}/", str(port)],
                                       stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
        else:
            print("no chromium / playwright: the view runs without a browser", file=sys.stderr)
    _one(video, 30, None)     # warm-up: MediaPipe, numba caches, the OS file cache
    runs: dict[str, list[dict[str, Any]]] = {"off": [], "view": []}
    try:
        for _ in range(args.repeats):
            runs["off"].append(_one(video, args.frames, None))
            runs["view"].append(_one(video, args.frames, port))
    finally:
        if browser is not None:
            browser.stdin.close()  # type: ignore[union-attr]
            try:
                browser.wait(timeout=20)
            except subprocess.TimeoutExpired:
                browser.kill()
    res = {mode: {k: float(np.median([r[k] for r in rs if r.get(k) is not None]))
                  for k in rs[0] if any(r.get(k) is not None for r in rs)} for mode, rs in runs.items()}
    base = res["off"]["fps"]
    print(f"handsyn run on human_hand_video.mp4, mitra, {args.frames} frames, unpaced; median of {args.repeats} "
          f"interleaved runs each; browser: {'headless chromium' if browser is not None else 'none'}")
    print(f"{'setting':8} {'frames/s':>9} {'vs off':>7} {'frame ms median':>16} {'frame ms p99':>13} "
          f"{'sinks p99 ms':>13} {'loop CPU ms':>12} {'drawn':>6} {'dropped':>8} {'browsers':>9} {'draw ms':>8}")
    for mode, r in res.items():
        print(f"{mode:8} {r['fps']:9.1f} {100 * (r['fps'] / base - 1):+6.1f}% {r['frame_ms_median']:16.2f} "
              f"{r['frame_ms_p99']:13.2f} {r.get('sinks_p99_ms') or 0:13.3f} {r['cpu_ms_median']:12.2f} {r.get('drawn', 0):6.0f} "
              f"{r.get('dropped', 0):8.0f} {r.get('browsers', 0):9.0f} {r.get('draw_ms_median') or 0:8.2f}")
    if args.json:
        print(json.dumps({"runs": runs, "median": res}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
