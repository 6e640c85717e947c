"""What ``--foxglove`` and the recording's Foxglove channels cost the loop, in one run
(``python benchmarks/bench_foxglove.py [--frames 90] [--repeats 3] [--json]``).

1. Whole loop on the bundled video (MediaPipe included, not paced), five configurations interleaved
   ``--repeats`` times so machine load falls on all alike: no live output; ``--foxglove`` (the sink's work in its
   worker thread, the default) with no client and with a WebSocket client (its own process, as a browser would be)
   subscribed to every channel; the same with the work on the loop's thread (``inline``,
   ``FoxgloveSink(inline=True)``). Per
   configuration: frames/s (median of the repeats), the per-frame period (time between consecutive frames
   reaching the sinks: the loop's whole per-frame cost) median / p99 over all repeats' frames, the ``sinks`` stage
   (what ``publish`` costs the loop thread) median / p99, the loop process's CPU time per frame (all its threads,
   the server's included; less noisy than wall time on a shared machine), and the sink's dropped updates.
2. The MCAP recorder per frame (CPU time of ``write_ns`` + ``write_hand``): commands only (the recording before
   these channels) against commands + ``/joint_states`` + ``/tf`` + the hand and gesture, in the same run.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from handsyn.demo import media_path  # noqa: E402
from handsyn.live import FoxgloveSink  # noqa: E402
from handsyn.runtime import LoopConfig, run_loop  # noqa: E402
from handsyn.runtime.sinks import FrameEvent  # noqa: E402


class PeriodSink:
    """Times each frame's arrival at the sinks (cost: one perf_counter_ns per frame)."""

    name = "period"

    def __init__(self) -> None:
        self.t: list[int] = []
        self.cpu: list[float] = []

    def open(self, spec: Any, mjcf: Any = None) -> None:
        pass

    def publish(self, event: FrameEvent) -> None:
        self.t.append(time.perf_counter_ns())
        self.cpu.append(time.process_time())

    def close(self) -> dict[str, Any]:
        return {}


_CLIENT = r"""
import asyncio, json, sys, websockets
async def run(url):
    for _ in range(2000):
        try:
            ws = await websockets.connect(url, subprotocols=["foxglove.sdk.v1"], max_size=None)
            break
        except OSError:
            await asyncio.sleep(0.01)
    n = 0
    async with ws:
        try:
            async for raw in ws:
                if isinstance(raw, str):
                    msg = json.loads(raw)
                    if msg["op"] == "advertise":
                        subs = [{"id": c["id"], "channelId": c["id"]} for c in msg["channels"]]
                        await ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
                else:
                    n += 1
        except websockets.ConnectionClosed:
            pass
    print(n)
asyncio.run(run(sys.argv[1]))
"""


def _client(url: str) -> subprocess.Popen:
    """A Foxglove client in its own process (as a browser would be), subscribed to every channel."""
    return subprocess.Popen([sys.executable, "-c", _CLIENT, url], stdout=subprocess.PIPE, text=True)


def one_run(config: str, frames: int) -> dict[str, Any]:
    period = PeriodSink()
    sinks: list[Any] = [period]
    fox = None
    if config != "none":
        fox = FoxgloveSink(port=0, inline=config.startswith("inline"))
        sinks.append(fox)
    cfg = LoopConfig(source=str(media_path("human_hand_video.mp4")), robot="mitra", max_frames=frames,
                     realtime=False, sinks=sinks)
    counts: dict[str, int] = {}
    client: list[subprocess.Popen] = []
    if config.endswith("+client"):
        def start_client() -> None:
            while not fox.url:
                time.sleep(0.002)
            client.append(_client(fox.url))
        threading.Thread(target=start_client, daemon=True).start()
    report = run_loop(cfg)
    if client:
        out, _ = client[0].communicate(timeout=30)
        counts["messages"] = int(out.strip() or 0)
    dt_ms = np.diff(np.array(period.t[5:])) / 1e6     # after a 5-frame warm-up
    lat = report["latency"].get("sinks", {})
    cpu_ms = (period.cpu[-1] - period.cpu[5]) / (len(period.cpu) - 6) * 1e3
    out = {"config": config, "fps": report["fps"], "period_ms": dt_ms.tolist(), "cpu_ms": cpu_ms,
           "sinks_median_ms": lat.get("median_ms"), "sinks_p99_ms": lat.get("p99_ms"),
           "client_messages": counts.get("messages", 0)}
    if fox is not None:
        rep = report["sinks"]["foxglove"]
        out.update(dropped=rep["dropped"], handled=rep["handled"], errors=rep["errors"])
    return out


def recorder_cost(n: int = 300) -> dict[str, dict[str, float]]:
    """CPU time per frame of the recorder, commands only vs all channels, interleaved."""
    from handsyn.link import JointStateRecorder
    from handsyn.robots import load_robot

    spec = load_robot("mitra")
    rng = np.random.default_rng(0)
    cmds = rng.uniform(spec.lower, spec.upper, size=(n, spec.n_joints))
    hand = rng.normal(0, 0.03, size=(21, 3))
    times: dict[str, list[float]] = {"commands only": [], "all channels": []}
    with tempfile.TemporaryDirectory() as tmp:
        recs = {"commands only": JointStateRecorder(Path(tmp) / "a.mcap", frame_id="mitra"),
                "all channels": JointStateRecorder(Path(tmp) / "b.mcap", frame_id="mitra", robot=spec)}
        for i in range(n):
            for name, rec in recs.items():
                t0 = time.process_time_ns()
                rec.write_ns(spec.joints, cmds[i], 10**18 + i * 33_333_333)
                if name == "all channels":
                    rec.write_hand(hand, "open_palm", "Right")
                times[name].append((time.process_time_ns() - t0) / 1e3)
        for rec in recs.values():
            rec.close()
    return {k: {"median_us": float(np.median(v[20:])), "p99_us": float(np.percentile(v[20:], 99))}
            for k, v in times.items()}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=90)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    configs = ["none", "foxglove", "foxglove+client", "inline", "inline+client"]
    runs: dict[str, list[dict[str, Any]]] = {c: [] for c in configs}
    one_run("none", 10)   # warm-up: MediaPipe model, numba cache, first imports
    for r in range(args.repeats):
        for c in configs if r % 2 == 0 else configs[::-1]:
            runs[c].append(one_run(c, args.frames))
    rows = []
    for c in configs:
        period = np.concatenate([np.array(x["period_ms"]) for x in runs[c]])
        sinks_med = [x["sinks_median_ms"] for x in runs[c] if x["sinks_median_ms"] is not None]
        sinks_p99 = [x["sinks_p99_ms"] for x in runs[c] if x["sinks_p99_ms"] is not None]
        rows.append({"config": c, "fps": float(np.median([x["fps"] for x in runs[c]])),
                     "fps_each": [round(x["fps"], 1) for x in runs[c]],
                     "period_median_ms": float(np.median(period)), "period_p99_ms": float(np.percentile(period, 99)),
                     "sinks_median_ms": float(np.median(sinks_med)), "sinks_p99_ms": float(np.max(sinks_p99)),
                     "cpu_ms_per_frame": float(np.median([x["cpu_ms"] for x in runs[c]])),
                     "dropped": sum(x.get("dropped", 0) for x in runs[c]),
                     "client_messages": sum(x["client_messages"] for x in runs[c])})
    print(f"whole loop, human_hand_video.mp4, {args.frames} frames x {args.repeats} interleaved repeats, mitra")
    print(f"{'config':<16} {'fps':>5} {'fps each':<32} {'period med':>10} {'p99':>7} {'sinks med':>10} {'p99':>8} "
          f"{'cpu/frame':>9} {'dropped':>7} {'msgs':>5}")
    for r in rows:
        print(f"{r['config']:<16} {r['fps']:5.1f} {str(r['fps_each']):<32} {r['period_median_ms']:8.1f}ms "
              f"{r['period_p99_ms']:5.0f}ms {r['sinks_median_ms'] * 1e3:8.0f}us {r['sinks_p99_ms'] * 1e3:6.0f}us "
              f"{r['cpu_ms_per_frame']:7.2f}ms {r['dropped']:7d} {r['client_messages']:5d}")
    rec = recorder_cost()
    print("\nMCAP recorder, CPU time per frame (same run, interleaved)")
    for k, v in rec.items():
        print(f"  {k:<14} median {v['median_us']:7.1f} us   p99 {v['p99_us']:7.1f} us")
    if args.json:
        print(json.dumps({"loop": rows, "recorder": rec}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
