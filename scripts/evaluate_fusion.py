"""Fused hand + body vs body-only vs hand-only (``fused-energy``, handsyn.body.fused), on honest splits.

Two data sets (no public set here records a body *and* finger articulation together: the Kinect sets have one
"hand" joint per arm, asl_letters / mediapipe_keypoints / cyberglove_grasps only hands):

1. ``video``: the recordings of ``scripts/fusion_recordings.py`` (one camera, MediaPipe Pose + Hands on the same
   frames of the shared gesture video, as it is and mirrored; 5 classes). Leave one *time block* out (3 blocks):
   the test clips are later/earlier frames than every training clip, and a mirrored clip shares its block.
2. ``paired``: a semi-synthetic set of two real recordings paired, the paper's sensor split (glove + Kinect):
   MSRAction3D body postures (the peak key frame +- 2 frames of actions 1 high arm wave, 5 forward punch, 11 two
   hand wave) each paired with a real ASL hand shape from asl_letters (letters A, B, V: 5 consecutive frames, as the
   right hand; the left hand unseen) -> 9 classes "action+letter" that need both parts. Split: MSRAction3D's odd
   subjects train, even test (cross-subject); the hand frames of each letter are cut into 10 time blocks and block
   b goes with subject b, so test hands are other frames than training hands.

For each: accuracy of the fusion (hand weight chosen by the model's inner subject/block-disjoint CV) against the
same classifier on the body part alone and on the hand part alone, every fixed hand weight for reference, and the
open set (each class left out in turn; the threshold calibrated on the training folds only): taught named right vs
untaught rejected on the test folds.

    python scripts/evaluate_fusion.py --video /tmp/fusion/gesture_hands.npz -o docs/results/fusion
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

from handsyn.body.fused import HAND_WEIGHTS
from handsyn.body.features import key_frames
from handsyn.body.sequences import BodySequenceRecognizer
from handsyn.body.skeletons import read_msr3d, read_skeleton_npz
from handsyn.body.rejection import REJECT_LABEL

PAIRED_ACTIONS = {1: "high_arm_wave", 5: "forward_punch", 11: "two_hand_wave"}
PAIRED_LETTERS = ("A", "B", "V")
HAND_BLOCKS = 10


def paired_set(data_dir: Path, seed: int = 0) -> dict:
    """The paired MSRAction3D x asl_letters set: sequences, hands, labels, subjects, train mask."""
    body = read_msr3d(data_dir / "kinect_skeletons" / "MSRAction3D", actions=tuple(PAIRED_ACTIONS))
    asl = pd.read_csv(data_dir / "asl_letters" / "asl_letters.csv")
    cols = [f"{c}{i}" for i in range(21) for c in "xyz"]
    hands_by = {}
    for letter in PAIRED_LETTERS:
        rows = asl[asl["label"] == letter].sort_values("frame")[cols].to_numpy(float).reshape(-1, 21, 3)
        hands_by[letter] = np.array_split(rows, HAND_BLOCKS)
    rng = np.random.default_rng(seed)
    seqs, hands, labels, subjects = [], [], [], []
    for s, lab, subj in zip(body.sequences, body.labels, body.subjects):
        kf = key_frames(s, body.joints, 1)[0]
        with np.errstate(invalid="ignore"):
            gap = np.max(np.abs(s - kf), axis=(1, 2))
        peak = int(np.argmin(np.where(np.isnan(gap), np.inf, gap)))   # the key frame's place (lost frames never)
        frames = s[max(0, peak - 2):peak + 3]
        for letter in PAIRED_LETTERS:
            block = hands_by[letter][(int(subj) - 1) % HAND_BLOCKS]
            start = int(rng.integers(0, len(block) - len(frames) + 1))
            h = np.full((len(frames), 2, 21, 3), np.nan)
            h[:, 1] = block[start:start + len(frames)]
            seqs.append(frames)
            hands.append(h)
            labels.append(f"{lab}+{letter}")
            subjects.append(int(subj))
    subjects_a = np.array(subjects)
    return {"sequences": seqs, "hands": hands, "labels": np.array(labels), "subjects": subjects_a,
            "joints": body.joints, "folds": [(np.flatnonzero(subjects_a % 2 == 1), np.flatnonzero(subjects_a % 2 == 0))],
            "split": "MSRAction3D odd subjects train / even test; hand frames by time block (block = subject)"}


def video_set(path: Path) -> dict:
    d = read_skeleton_npz(path)
    blocks = np.asarray(d.subjects)
    folds = [(np.flatnonzero(blocks != b), np.flatnonzero(blocks == b)) for b in np.unique(blocks)]
    return {"sequences": d.sequences, "hands": d.hands, "labels": d.labels, "subjects": blocks, "joints": d.joints,
            "folds": folds, "split": f"leave one time block out ({len(folds)} blocks)"}


def _fit(ds: dict, idx: np.ndarray, parts: str, weight: float | None, reject: bool) -> BodySequenceRecognizer:
    return BodySequenceRecognizer("fused-energy", fused_parts=parts, hand_weight=weight, reject=reject).fit(
        [ds["sequences"][i] for i in idx], ds["labels"][idx], ds["joints"], subjects=ds["subjects"][idx],
        hands=[ds["hands"][i] for i in idx])


def _predict(m: BodySequenceRecognizer, ds: dict, idx: np.ndarray, open_set: bool = False) -> np.ndarray:
    args = ([ds["sequences"][i] for i in idx], ds["joints"])
    hands = [ds["hands"][i] for i in idx]
    return m.predict_open(*args, hands=hands) if open_set else m.predict(*args, hands=hands)


def closed_set(ds: dict) -> list[dict]:
    rows = []
    variants = [("fused (inner-CV weight)", "both", None), ("body only", "body", None), ("hand only", "hands", None)]
    variants += [(f"fused, weight {w:g}", "both", w) for w in HAND_WEIGHTS]
    for name, parts, w in variants:
        right = total = 0
        chosen, t0 = [], time.perf_counter()
        for tr, te in ds["folds"]:
            m = _fit(ds, tr, parts, w, reject=False)
            right += int(np.sum(_predict(m, ds, te) == ds["labels"][te]))
            total += len(te)
            chosen.append(m.hand_weight_)
        rows.append({"variant": name, "accuracy": round(100.0 * right / total, 1), "n_test": total,
                     "hand_weights": ",".join(f"{c:g}" for c in chosen), "seconds": round(time.perf_counter() - t0, 1)})
        print(rows[-1], flush=True)
    return rows


def open_set(ds: dict) -> dict:
    """Each class left out of training in turn; the model's own calibrated threshold on the test folds."""
    named = n_known = rejected = n_unknown = 0
    for c in np.unique(ds["labels"]):
        for tr, te in ds["folds"]:
            teach = tr[ds["labels"][tr] != c]
            m = _fit(ds, teach, "both", None, reject=True)
            known, unknown = te[ds["labels"][te] != c], te[ds["labels"][te] == c]
            if len(known):
                named += int(np.sum(_predict(m, ds, known, True) == ds["labels"][known]))
                n_known += len(known)
            if len(unknown):
                rejected += int(np.sum(_predict(m, ds, unknown, True) == REJECT_LABEL))
                n_unknown += len(unknown)
    out = {"named_right": round(100.0 * named / n_known, 1), "untaught_rejected": round(100.0 * rejected / n_unknown, 1),
           "n_known": n_known, "n_untaught": n_unknown}
    print("open set", out, flush=True)
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--video", help="gesture_hands.npz of scripts/fusion_recordings.py")
    ap.add_argument("--data", default=os.environ.get("HANDSYN_SHARED_DATA", "../shared/data"))
    ap.add_argument("--sets", default="video,paired")
    ap.add_argument("--no-open-set", action="store_true")
    ap.add_argument("-o", "--output", default="fusion_results")
    a = ap.parse_args()
    out = Path(a.output)
    out.mkdir(parents=True, exist_ok=True)
    results = {}
    for name in [s.strip() for s in a.sets.split(",") if s.strip()]:
        ds = video_set(Path(a.video)) if name == "video" else paired_set(Path(a.data))
        print(f"== {name}: {len(ds['labels'])} sequences, {len(np.unique(ds['labels']))} classes; {ds['split']}")
        r = {"split": ds["split"], "n_sequences": len(ds["labels"]), "classes": sorted(set(ds["labels"])),
             "closed_set": closed_set(ds)}
        if not a.no_open_set:
            r["open_set"] = open_set(ds)
        results[name] = r
        pd.DataFrame(r["closed_set"]).to_csv(out / f"fusion_{name}.csv", index=False)
    (out / "fusion.json").write_text(json.dumps(results, indent=1))
    print(f"-> {out / 'fusion.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
