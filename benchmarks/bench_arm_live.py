"""Do the live outputs slow the arm loop? Frames/s of ``handsyn run --robot iiwa_mitra`` on the shared gesture video
with no live output, with ``--view`` and with ``--foxglove``, interleaved (off, view, foxglove, off, ...) so each
sees the same machine load; and the command link's equality: every arm and hand command sent over a real socket to
a robot server, max |dq| between what the loop sent and what the server received.

python benchmarks/bench_arm_live.py [--frames N] [--repeats R] [--json]

Needs the shared data (``$HANDSYN_SHARED_DATA``: hand_media, robot_arms, robot_hands). The view is a real
:class:`~handsyn.live.view.ViewSink` on 127.0.0.1 with no browser connected (a browser's own CPU is benchmarks/
bench_view.py's subject); Foxglove a real :class:`~handsyn.live.foxglove_server.FoxgloveSink` with no client. The
loop runs unpaced (as fast as it goes). ``fps`` is frames / wall seconds of the whole run (MediaPipe Pose + Hands,
the QP, the mapping, the safety filter, the sinks' hand-over, and the start: models, the sinks' servers);
``loop fps`` the frames after the first over their time (the running loop, no start-up); ``control ms`` the
controller's step alone.
"""
from __future__ import annotations

import argparse
import json
import os
import socket
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))
os.environ.setdefault("MUJOCO_GL", "egl")


def _shared() -> Path:
    return Path(os.environ.get("HANDSYN_SHARED_DATA", ROOT.parent / "shared" / "data"))


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _run(video: Path, setting: str, frames: int | None) -> dict[str, Any]:
    from handsyn.runtime.arm_loop import ArmLoopConfig, run_arm_loop

    sinks: list[Any] = []
    if setting == "view":
        from handsyn.live import ViewSink
        sinks = [ViewSink(f"127.0.0.1:{_free_port()}")]
    elif setting == "foxglove":
        from handsyn.live import FoxgloveSink
        sinks = [FoxgloveSink(port=0)]
    r = run_arm_loop(ArmLoopConfig(source=str(video), robot="iiwa_mitra", max_frames=frames, sinks=sinks))
    return {"setting": setting, "fps": r["fps"], "loop_fps": r["loop_fps"], "frames": r["frames"],
            "control_ms": r["control_ms"]["median"],
            "sinks": {k: {x: v[x] for x in ("published", "handled", "dropped", "errors")}
                      for k, v in r.get("sinks", {}).items()}}


def _link(video: Path, frames: int | None) -> dict[str, Any]:
    from handsyn.link import CommandServer, LogBackend, ServerThread, read_joint_states
    from handsyn.robots.arm_hand_spec import load_arm_hand
    from handsyn.runtime.arm_loop import ArmLoopConfig, run_arm_loop

    spec = load_arm_hand("iiwa_mitra").robot
    received: list[np.ndarray] = []

    class Kept(LogBackend):
        """Keeps the target of each accepted joint command (not the watchdog's catch-up steps between them)."""
        seen: float | None = None

        def apply(self, positions: np.ndarray, t: float) -> None:
            super().apply(positions, t)
            stamp = server.watchdog.last_command_t
            if stamp is not None and stamp != self.seen:
                self.seen = stamp
                received.append(server.actuator.target.copy())

    server = CommandServer(spec, Kept(spec), stale_timeout=5.0)
    with tempfile.TemporaryDirectory() as tmp, ServerThread(server) as srv:
        rec = Path(tmp) / "sent.mcap"
        r = run_arm_loop(ArmLoopConfig(source=str(video), robot="iiwa_mitra", max_frames=frames,
                                       link=f"tcp://127.0.0.1:{srv.port}", record=rec))
        time.sleep(0.3)
        sent = np.array([m["position"] for m in read_joint_states(rec)])
    got = np.array(received)
    return {"commands_sent": r["commands_sent"], "received": len(received), "joints": int(sent.shape[1]),
            "max_abs_dq_rad": float(np.abs(got - sent).max()) if got.shape == sent.shape else None,
            "link_errors": r["link_errors"], "replies": r["link_replies"], "fps_paced": r["fps"]}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, help="frames per run (default: the whole video, 195)")
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    os.environ.setdefault("HANDSYN_ROBOT_MODELS", os.pathsep.join(str(_shared() / d)
                                                                  for d in ("robot_hands", "robot_arms")))
    video = _shared() / "hand_media" / "samples_gesture_test_video.mp4"
    load0 = os.getloadavg()
    runs = [_run(video, s, args.frames) for _ in range(args.repeats) for s in ("off", "view", "foxglove")]
    link = _link(video, args.frames)
    load1 = os.getloadavg()
    table = {}
    for s in ("off", "view", "foxglove"):
        fps = [r["fps"] for r in runs if r["setting"] == s]
        loop = [r["loop_fps"] for r in runs if r["setting"] == s]
        table[s] = {"fps_runs": fps, "fps_median": float(np.median(fps)), "loop_fps_runs": loop,
                    "loop_fps_median": float(np.median(loop)),
                    "control_ms": float(np.median([r["control_ms"] for r in runs if r["setting"] == s]))}
    out = {"runs": runs, "table": table, "link": link, "load_avg_before": load0, "load_avg_after": load1,
           "cpus": os.cpu_count()}
    if args.json:
        print(json.dumps(out, indent=2))
        return 0
    print(f"iiwa_mitra on samples_gesture_test_video.mp4, {args.repeats} interleaved runs per setting; load average "
          f"{load0[0]:.1f} -> {load1[0]:.1f} on {os.cpu_count()} CPUs")
    print(f"{'setting':<10} {'fps (each run)':<30} {'median':>7} {'loop fps (each run)':<30} {'median':>7} "
          f"{'control ms':>11}")
    for s, row in table.items():
        print(f"{s:<10} {', '.join(f'{v:.2f}' for v in row['fps_runs']):<30} {row['fps_median']:>7.2f} "
              f"{', '.join(f'{v:.2f}' for v in row['loop_fps_runs']):<30} {row['loop_fps_median']:>7.2f} "
              f"{row['control_ms']:>11.2f}")
    print(f"link: {link['commands_sent']} commands of {link['joints']} joints sent, {link['received']} received; "
          f"max |dq| sent vs received {link['max_abs_dq_rad']} rad; {link['link_errors']} not sent")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
