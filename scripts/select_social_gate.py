"""Choose ``social run --min-score/--hold`` on UTKinect's training subjects, then measure it on the unseen subject.

    python scripts/select_social_gate.py [--method temporal-lda] [-o docs/results/body/social_gate.json]

For each of subjects 2-10, a body model trained on the other eight streams that subject's two recordings
(window 20, hop 5, as ``social run``); every decision goes through :class:`handsyn.body.DecisionGate`
and the behaviour's busy rule (a reaction blocks others for its duration, taken from the engine). Counted:
reactions inside their own action's annotated segment (+1 s), reactions outside, gestures answered (wave / clap
/ push segments). Objective: gestures answered - reactions outside. Subject 1 (model trained on 2-10) is then
measured for every setting; only the inner totals choose. Written as JSON (provenance: scripts/provenance.py).
``--idle``: also train an ``idle`` class on the unannotated frames between the training subjects' segments
(:func:`handsyn.body.skeletons.read_utkinect_idle`: runs of >= 20 frames, pieces of at most 60), so the model
itself can say "no gesture" (as ``handsyn train body --idle``).
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from handsyn.body.skeletons import read_utkinect, read_utkinect_idle, read_utkinect_recording
from handsyn.body import BodySequenceRecognizer, BodyStreamRecognizer, DecisionGate
from handsyn.social.behaviour import BehaviourEngine
from handsyn.social.reactions import load_reactions

ROOT = Path(__file__).resolve().parents[1]
SEGMENT = {"wave_hands": "waveHands", "clap_hands": "clapHands", "push": "push"}


def _segments(lines: list[str], rec: str) -> dict[str, tuple[int, int] | None]:
    i = lines.index(rec)
    out: dict[str, tuple[int, int] | None] = {}
    for ln in lines[i + 1:i + 11]:
        name, rest = ln.split(":")
        a, b = rest.split()
        out[name.strip()] = None if "NaN" in (a, b) else (int(a), int(b))
    return out


def _durations() -> dict[str, float]:
    table = load_reactions()
    out = {}
    for label in SEGMENT:
        eng = BehaviourEngine(table, speak=True)
        eng.on_gesture(label)
        out[label] = float(eng.events[-1]["duration_s"])
    return out


def _simulate(decisions, first: int, seg, dur, min_score: float, hold: int) -> tuple[int, int, int]:
    gate, prev, busy, fired = DecisionGate(min_score, hold), "", -1.0, []
    for g in decisions:
        p = gate.update(g)
        label = p.label if p is not None else ""
        if p is not None and label != prev and label in SEGMENT and g.time >= busy:
            fired.append((g.time, label))
            busy = g.time + max(dur[label], 1.0)
        prev = label
    inside = outside = 0
    hit = set()
    for t, label in fired:
        s = seg[SEGMENT[label]]
        if s is not None and (s[0] - first) / 30 <= t <= (s[1] - first) / 30 + 1.0:
            inside += 1
            hit.add(label)
        else:
            outside += 1
    return inside, outside, len(hit)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=ROOT.parent / "shared" / "data" / "kinect_skeletons" / "UTKinect")
    ap.add_argument("--method", default="temporal-lda")
    ap.add_argument("--scores", default="0,0.5,0.7,0.9", help="min-score grid")
    ap.add_argument("--holds", default="1,2,3,4", help="hold grid")
    ap.add_argument("--idle", action="store_true", help="add an idle class from the unannotated frames")
    ap.add_argument("-o", "--output", type=Path)
    args = ap.parse_args(argv)
    joints = args.data / "joints"
    data = read_utkinect(joints)
    lines = [ln.strip() for ln in (joints / "actionLabel.txt").read_text().splitlines() if ln.strip()]
    dur = _durations()
    configs = [(float(s), int(h)) for s in args.scores.split(",") for h in args.holds.split(",")]

    def run(train: list[int], subject: int) -> dict[tuple[float, int], list[int]]:
        tr = data.subset(np.isin(data.subjects, train))
        seqs, labels = list(tr.sequences), list(tr.labels)
        if args.idle:
            idle = read_utkinect_idle(joints, subjects=train)
            seqs, labels = seqs + list(idle.sequences), labels + list(idle.labels)
        model = BodySequenceRecognizer(args.method).fit(seqs, labels, tr.joints)
        res = {c: [0, 0, 0] for c in configs}
        for e in ("e01", "e02"):
            rec = f"s{subject:02d}_{e}"
            ids, frames = read_utkinect_recording(joints / f"joints_{rec}.txt")
            live = BodyStreamRecognizer(model, data.joints, window=20, hop=5)
            decisions = [g for g in (live.push(f, float((i - ids[0]) / 30)) for i, f in zip(ids, frames))
                         if g is not None]
            for c in configs:
                for k, v in enumerate(_simulate(decisions, int(ids[0]), _segments(lines, rec), dur, *c)):
                    res[c][k] += v
        return res

    inner = {c: [0, 0, 0] for c in configs}
    for v in range(2, 11):
        for c, r in run([s for s in range(2, 11) if s != v], v).items():
            inner[c] = [a + b for a, b in zip(inner[c], r)]
        print(f"inner fold: subject {v} held out", file=sys.stderr, flush=True)
    best = max(configs, key=lambda c: (inner[c][2] - inner[c][1], -c[1], -c[0]))
    outer = run(list(range(2, 11)), 1)
    print("min_score hold | inner inside outside answered objective | subject 1 inside outside answered")
    for c in configs:
        i, o = inner[c], outer[c]
        mark = "  <- chosen" if c == best else ""
        print(f"{c[0]:9.2f} {c[1]:4d} | {i[0]:6d} {i[1]:7d} {i[2]:8d} {i[2] - i[1]:9d} | "
              f"{o[0]:6d} {o[1]:7d} {o[2]:8d}{mark}")
    if args.output:
        from provenance import provenance  # scripts/provenance.py

        from handsyn.atomic import atomic_write_text

        atomic_write_text(args.output, json.dumps({
            "experiment": "social gate (min_score, hold) on UTKinect", "method": args.method, "idle_class": args.idle,
            "reaction_durations_s": dur, "chosen": {"min_score": best[0], "hold": best[1]},
            "inner_subjects_2_10": [{"min_score": c[0], "hold": c[1], "inside": inner[c][0], "outside": inner[c][1],
                                     "answered": inner[c][2]} for c in configs],
            "subject_1": [{"min_score": c[0], "hold": c[1], "inside": outer[c][0], "outside": outer[c][1],
                           "answered": outer[c][2]} for c in configs],
            "provenance": provenance()}, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
