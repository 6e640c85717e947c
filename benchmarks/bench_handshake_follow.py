"""The following handshake vs the handshake to the hand's position at the start, on real UTKinect recordings.

For each subject's ``joints_sSS_e01.txt`` and each of the actions that offer a hand (``waveHands``, the gesture the
social robot answers with a handshake, and ``push``, a hand held out toward the robot), the handshake starts at the
annotated start of the action (``actionLabel.txt``) with the person placed ``--distance`` m in front of the
robot (the default of ``social run`` is 1 m; a person offering a hand stands closer). Both handshakes run on the
same recorded hand (:func:`handsyn.social.follow.follow_recording`, :func:`static_handshake_on_recording`):
reached (the palm within 30 mm of the person's real hand for 0.1 s, the same test for both), time to reach, distance to the real hand while
holding (median / p95 over all segments' hold steps), come-closer requests, commands outside the limits.
Then the same on MSRAction3D's ``high arm wave`` (``a01_sSS_e01``, the action the reaction table answers with a
handshake), from each clip's first frame (the clips last 2-4 s: the person is "lost" when the clip ends).

    python benchmarks/bench_handshake_follow.py [--distance 1.0,0.7] [--subjects 10] [--json]
"""
from __future__ import annotations

import argparse
import json
import os
import re
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
import numpy as np  # noqa: E402

from handsyn.body.recording import RIGHT_HAND, read_recording, skeleton_in_robot_frame  # noqa: E402
from handsyn.robots.dual_arm import DualArmIK  # noqa: E402
from handsyn.social.follow import follow_recording, static_handshake_on_recording  # noqa: E402

SKELETONS = Path(os.environ.get("HANDSYN_SHARED_DATA", "/work/shared/data")) / "kinect_skeletons"
ROOT = SKELETONS / "UTKinect" / "joints"
MSR = SKELETONS / "MSRAction3D" / "real_world_coordinates"
ACTIONS = ("waveHands", "push")


def segments(labels: Path) -> dict[str, dict[str, tuple[int, int]]]:
    out: dict[str, dict[str, tuple[int, int]]] = {}
    cur = None
    for line in labels.read_text().splitlines():
        line = line.strip()
        if re.fullmatch(r"s\d+_e\d+", line):
            cur = out.setdefault(line, {})
        elif cur is not None and ":" in line:
            name, rest = line.split(":", 1)
            a, b = rest.split()[:2]
            if a.isdigit() and b.isdigit():   # a few segments are NaN in the data set
                cur[name.strip()] = (int(a), int(b))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--distance", default="1.0,0.7")
    ap.add_argument("--subjects", type=int, default=10)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    segs = segments(ROOT / "actionLabel.txt")
    ik = DualArmIK("dual_iiwa")
    t_start = time.perf_counter()
    load0 = os.getloadavg()[0]
    table = {}
    for dist in (float(d) for d in args.distance.split(",")):
        rows = {"follow": [], "static": []}
        for s in range(1, args.subjects + 1):
            name = f"s{s:02d}_e01"
            rec = read_recording(ROOT / f"joints_{name}.txt")
            hands = skeleton_in_robot_frame(rec.in_kinect_order(), dist)[:, RIGHT_HAND]
            for act in ACTIONS:
                if act not in segs.get(name, {}):
                    continue
                k = int(np.searchsorted(rec.frame_ids, segs[name][act][0]))
                t0 = float(rec.times[min(k, len(rec.times) - 1)])
                for kind, fn in (("follow", follow_recording), ("static", static_handshake_on_recording)):
                    r = fn(rec.times, hands, t0, ik=ik)
                    touch = r.first_contact()
                    rows[kind].append({"rec": name, "action": act, "reached": touch is not None,
                                       "reach_s": touch, "hold": r.distance(("hold",)),
                                       "closer": sum(e["event"] == "come_closer" for e in r.events),
                                       "lost": sum(e["event"] == "contact_lost" for e in r.events),
                                       "ok": r.within_limits})
        table[dist] = rows
        mrows = {"follow": [], "static": []}
        for path in sorted(MSR.glob("a01_s*_e01_skeleton3D.txt")):
            rec = read_recording(path)
            hands = skeleton_in_robot_frame(rec.in_kinect_order(), dist)[:, RIGHT_HAND]
            for kind, fn in (("follow", follow_recording), ("static", static_handshake_on_recording)):
                r = fn(rec.times, hands, float(rec.times[0]), ik=ik)
                touch = r.first_contact()
                mrows[kind].append({"rec": path.name, "action": "high_arm_wave", "reached": touch is not None,
                                    "reach_s": touch, "hold": r.distance(("hold",)),
                                    "closer": sum(e["event"] == "come_closer" for e in r.events),
                                    "lost": sum(e["event"] == "contact_lost" for e in r.events),
                                    "ok": r.within_limits})
        table[f"{dist:g} MSR a01"] = mrows
    print(f"UTKinect, subjects 1-{args.subjects} (e01), actions {', '.join(ACTIONS)}: handshake started at the "
          f"annotated action start; {time.perf_counter() - t_start:.0f} s, load {load0:.1f} -> "
          f"{os.getloadavg()[0]:.1f}")
    print(f"{'distance':<14}{'handshake':<12}{'reached':>10}{'reach s (median)':>18}{'hold mm median / p95':>24}"
          f"{'asked closer':>14}{'contact lost':>14}{'outside limits':>16}")
    out = {}
    for dist, rows in table.items():
        for kind, rs in rows.items():
            hold = np.concatenate([r["hold"] for r in rs]) if rs else np.zeros(0)
            reach = [r["reach_s"] for r in rs if r["reach_s"] is not None]
            closer = sum(r["closer"] > 0 for r in rs)
            med = f"{np.median(hold) * 1000:.0f} / {np.percentile(hold, 95) * 1000:.0f}" if hold.size else "-"
            print(f"{str(dist):<14}{kind:<12}{sum(r['reached'] for r in rs):>6}/{len(rs):<3}"
                  f"{(f'{np.median(reach):.2f}' if reach else '-'):>18}{med:>24}{closer:>10}/{len(rs):<3}"
                  f"{sum(r['lost'] for r in rs):>14}"
                  f"{sum(not r['ok'] for r in rs):>16}")
            out[f"{dist}_{kind}"] = {"reached": sum(r["reached"] for r in rs), "segments": len(rs),
                                       "reach_s_median": float(np.median(reach)) if reach else None,
                                       "hold_mm_median": float(np.median(hold) * 1000) if hold.size else None,
                                       "hold_mm_p95": float(np.percentile(hold, 95) * 1000) if hold.size else None,
                                       "asked_closer": closer}
    if args.json:
        print(json.dumps(out))


if __name__ == "__main__":
    main()
