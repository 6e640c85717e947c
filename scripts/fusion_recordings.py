"""Recordings with a body *and* hands, made from the shared videos: MediaPipe Pose + Hands on the same frames.

Of the shared media (``$HANDSYN_SHARED_DATA/hand_media``) only ``samples_gesture_test_video.mp4`` shows a body
(a woman, head to chest, 195 frames at 25 fps: arms down, then a fist raised past her face, then a thumbs-up held
towards the camera); ``human_hand_video.mp4`` shows a hand and forearm only (Pose still places a "body" in most of
its frames, which is why this script reports what each video holds rather than trusting it).

The gesture video is annotated by its frames (:data:`SEGMENTS`, from a contact sheet of every 10th frame; the
transitions between the holds are left out) and recorded twice: as it is, and mirrored left-right -- the same
person then gestures with her *left* arm and hand, so the labels swap sides. Each hold is cut into
:data:`N_BLOCKS` consecutive time blocks and each block into clips of :data:`CLIP` frames (one sequence each);
the npz's ``subject`` holds the time block, so every subject-disjoint split of ``train body`` or of
``scripts/evaluate_fusion.py`` is a time-block split, and a mirrored clip always sits in the same block as its
original (never one in training and the other in test).

    python scripts/fusion_recordings.py -o /tmp/fusion          # writes gesture_hands.npz, gesture_body_only.npz

``gesture_body_only.npz`` is the same clips written by ``handsyn pose`` without ``--with-hands`` (the bad input
of a model trained with hands).
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

from handsyn.body.pose import POSE_JOINTS, PoseHandsTracker
from handsyn.body.skeletons import SkeletonSet, write_skeleton_npz
from handsyn.capture.frames import iter_frames

#: (first frame, last frame, label) of the holds of samples_gesture_test_video.mp4 (25 fps), the right arm.
SEGMENTS: tuple[tuple[int, int, str], ...] = ((0, 23, "arms_down"), (38, 54, "right_fist_raised"),
                                              (62, 194, "right_thumb_up"))
N_BLOCKS = 3
CLIP = 5
VIDEO = "samples_gesture_test_video.mp4"


def track(video: Path, mirror: bool) -> tuple[np.ndarray, np.ndarray]:
    """Skeletons (T, 20, 3) (NaN: no body) and hands (T, 2, 21, 3) of every frame of ``video``."""
    joints, hands = [], []
    with PoseHandsTracker() as tracker:
        for f in iter_frames(str(video)):
            rgb = np.ascontiguousarray(f.rgb[:, ::-1]) if mirror else f.rgb
            j, h = tracker.detect(rgb, int(f.timestamp_ms))
            joints.append(np.full((len(POSE_JOINTS), 3), np.nan) if j is None else j)
            hands.append(h)
    return np.stack(joints), np.stack(hands)


def mirrored(label: str) -> str:
    return label.replace("right_", "@").replace("left_", "right_").replace("@", "left_")


def clips(joints: np.ndarray, hands: np.ndarray, mirror: bool) -> list[tuple[np.ndarray, np.ndarray, str, int, str]]:
    out = []
    for first, last, label in SEGMENTS:
        lab = mirrored(label) if mirror else label
        for b, block in enumerate(np.array_split(np.arange(first, last + 1), N_BLOCKS), start=1):
            for k in range(0, len(block) - CLIP + 1, CLIP):
                fr = block[k:k + CLIP]
                out.append((joints[fr], hands[fr], lab, b, f"{'m' if mirror else 'o'}{fr[0]:03d}"))
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("-o", "--output", default="fusion_recordings")
    ap.add_argument("--data", default=os.environ.get("HANDSYN_SHARED_DATA", "../shared/data"))
    a = ap.parse_args()
    media = Path(a.data) / "hand_media"
    out = Path(a.output)
    out.mkdir(parents=True, exist_ok=True)
    report: dict[str, object] = {}
    rows = []
    for mirror in (False, True):
        t0 = time.perf_counter()
        joints, hands = track(media / VIDEO, mirror)
        body = ~np.isnan(joints).any(axis=(1, 2))
        seen = ~np.isnan(hands).any(axis=(2, 3))
        key = f"{VIDEO}{' (mirrored)' if mirror else ''}"
        report[key] = {"frames": len(joints), "with_body": int(body.sum()), "left_hand": int(seen[:, 0].sum()),
                       "right_hand": int(seen[:, 1].sum()), "seconds": round(time.perf_counter() - t0, 1)}
        print(key, report[key], flush=True)
        rows += clips(joints, hands, mirror)
    seqs, hs, labels, blocks, ids = zip(*rows)
    data = SkeletonSet(list(seqs), POSE_JOINTS, np.array(labels), np.array(blocks), np.array(ids), "camera",
                       list(hs))
    write_skeleton_npz(out / "gesture_hands.npz", data)
    write_skeleton_npz(out / "gesture_body_only.npz",
                       SkeletonSet(list(seqs), POSE_JOINTS, np.array(labels), np.array(blocks), np.array(ids)))
    counts = {str(k): int(v) for k, v in zip(*np.unique(labels, return_counts=True))}
    report["clips"] = counts
    print(f"{len(seqs)} clips of {CLIP} frames ({counts}) -> {out / 'gesture_hands.npz'}")
    (out / "recordings.json").write_text(json.dumps(report, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
