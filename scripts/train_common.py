"""Build the shipped ``common`` everyday-gesture model (src/handsyn/gestures/models/common.hsm) and measure it.

Training data (every licence here allows shipping a model trained on it; nothing of the data itself is shipped):

- ``../shared/data/asl_letters/asl_letters.csv`` -- ASL letters as raw MediaPipe landmarks, one signer
  (github.com/borisgraudt/asl-ai, MIT; Kaggle metadata CC0-1.0). Letters used as they are:
  S, E, M, N, T -> closed_fist; B -> open_palm; D -> pointing_up; V -> victory; C, F, G, H, I, J, O, P, Q, W, Y
  -> none (A, K, L, R, U, X, Z are left out: a thumb alongside the fist, a raised index with the thumb out, two
  raised fingers together or crossed, and an index raised and hooked (X) or pointing (Z) are ambiguous -- with X
  and Z as none, other people's pointing hands read none: held-out Kazuhito 65.9 %, without them 76.0 %).
  Derived hands (a finger of one frame spliced onto another frame of the same signer, in the palm's frame, then
  rotated in the image plane -- the augmentation the issue allows; checked by eye with ``--render``):
  B + L's spread thumb -> open_palm ("5"); Y + D's raised index -> i_love_you; S + D's raised index ->
  pointing_up; S + Y's extended thumb, rotated so
  the thumb points up (+/-35 deg) -> thumb_up, down -> thumb_down, sideways (90 +/- 15 deg) -> none; D rotated by
  90-180 deg (pointing sideways or down) -> none.
- ``../shared/data/hand_media/samples_gesture_test_video.mp4`` (MediaPipe samples, Apache-2.0; another person and
  camera), labelled by eye: frames 24-30 closed_fist, 54-194 a thumbs-up held towards the camera (45-53, the thumb
  cut off by the image's top edge, left out since issue 21: :data:`VIDEO_THUMB_FROM`); its thumbs-ups turned
  180 deg in the image are thumbs-downs of that person (:data:`THUMBS_DOWN_FROM_UP`, :func:`rotate_180`).
- ``../shared/data/hand_media/human_hand_video.mp4`` (dex-retargeting, MIT; another person), via the landmarks of
  ``tests/fixtures/human_hand_video_landmarks.npz``: open_palm frames (every finger straight in MediaPipe's world
  landmarks for 9 frames in a row, checked by eye) and closed_fist frames (by eye), see :func:`human_video_hands`.
- ``../shared/data/mediapipe_keypoints/keypoint.csv`` -- Kazuhito's 2-D keypoints (Apache-2.0): Open ->
  open_palm, Close -> closed_fist, Pointer with the index within 35 deg of up -> pointing_up, more than 80 deg
  from up -> none (the rest left out).

The ASL recording has no image size: its aspect (16:9, :data:`ASL_ASPECT`) is the one that makes the signer's palm
most rigid over all its frames (``--calibrate-aspect``, :func:`handsyn.hand.aspect.palm_rigidity`).

Every hand is then augmented at fit time (:func:`handsyn.gestures.common_gesture_model.augment_landmarks`, 4
copies: mirror, in-plane rotation within a per-label range that keeps the label (``COMMON_ROTATIONS``: +/-180 deg
for a fist, +/-110 for an open palm, +/-50 for victory and i_love_you, +/-25 for pointing_up and none, +/-20 on top
of the derived +/-35 for the thumbs), x/y aspect 0.7-1.43x, 1 % jitter).

The shipped settings (:func:`make_classifier`: ``COMMON_FEATURES`` "distances", ``COMMON_TILT`` 0) were chosen
by ``--compare`` (leave one source out, no image size): the finger-shape features and out-of-plane turns of the
3-D training rows lost points on held-out Kazuhito (``docs/gestures.md``).

The open-set thresholds (the distance to the nearest taught class, and the classifier's confidence: each held-out
person scored by a classifier fitted without them, four extra fits) are calibrated inside ``fit`` leaving one
training person out at a time (the ASL signer, Kazuhito, the two videos: ``groups``);
``benchmarks/bench_static_openset.py`` measures them with people and classes left out together.

Held-out checks (the ``--evaluate`` report): (1) split by time within each ASL letter (first 75 % of each
letter's frames train, last 20 % test after a 5 % gap; derived hands built inside each part) plus Kazuhito by
time in the same way; (2) leave one other-person source out: for each of Kazuhito, the gesture video and the
human-hand video, a model trained on the ASL signer and the other two is tested on it -- with the image size, raw
without it (the probabilities averaged over aspects, or the aspect estimated from the palm), and as cameras of
random aspect (9:16 .. 16:9) would give the hands -- with confusion tables, one per source and pooled; (3) the
photos of ``../shared/data/hand_media`` (MediaPipe samples, Apache-2.0), never trained on, by the shipped model;
(4) the palm-based aspect estimate against the true aspect of the 3-D sources.

Usage::

    python scripts/train_common.py --evaluate          # held-out report, then writes the shipped model
    python scripts/train_common.py --by-person [--before] [--no-views]  # per class, people not in training
    python scripts/train_common.py --compare           # feature sets / augmentations, leave one source out
    python scripts/train_common.py --finger-check      # the finger-state check on and off, leave one source out
    python scripts/train_common.py --render DIR        # draws derived hands for checking by eye
    python scripts/train_common.py --calibrate-aspect  # the aspect estimator's constants, from the ASL recording
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import pandas as pd

from handsyn.capture import detect_landmarks
from handsyn.datasets import landmarks_array
from handsyn.evaluation import confusion_table
from handsyn.gestures.common_gesture_model import (COMMON_FEATURES, COMMON_LABELS, COMMON_ROTATIONS, COMMON_TILT,
                                                  UNKNOWN_ASPECT_MODES, CommonGestureClassifier, common_model_path,
                                                  yaw_pitch_rotation)
from handsyn.hand.aspect import Z_GAIN, apply_aspect, estimate_aspect, palm_rigidity

DATA = Path(__file__).resolve().parents[1] / ".." / "shared" / "data"
FIXTURES = Path(__file__).resolve().parents[1] / "tests" / "fixtures"
ASL_AS_IS = {**{c: "closed_fist" for c in "SEMNT"}, "B": "open_palm", "D": "pointing_up", "V": "victory",
             **{c: "none" for c in "CFGHIJOPQWY"}}
PHOTOS = {"thumbs_up.jpg": "thumb_up", "thumbs_down.jpg": "thumb_down", "victory.jpg": "victory",
          "pointing_up.jpg": "pointing_up", "samples_hand_thumb_up.jpg": "thumb_up",
          "samples_hand_landmarker_test_image.jpg": "thumb_up"}
TRAIN_FRACTION, GAP_FRACTION = 0.75, 0.05
TILT_ALL: tuple[float, float] | None = None
"""Out-of-plane turn (yaw, pitch, degrees) of an extra copy of every ASL letter used as it is; off: (45, 45)
lowered the leave-Kazuhito-out accuracy from 67.6 % to 63.1 % (and raised the held-out gesture video under random
cameras from 90.4 % to 92.4 %)."""
ASL_ASPECT = 1.80
VIEWS = True
"""Add to the signer's hands (issue 21 §6): one copy of every fist turned to a uniformly random 3-D view
(:func:`turn_3d`), one of every open palm turned by :data:`OPEN_VIEW_DEG` (RMS), and S + D's raised index turned
to point sideways or down as ``none``. Held-out people (``--by-person``, seeds 0 / 1, Kazuhito's fold):
closed_fist 65.6 / 62.4 -> 69.6 / 69.0 %, open_palm 92.2 / 93.2 -> 96.8 / 95.8, none 73.9 / 73.8 -> 88.5 / 89.3,
pointing_up 97.0 / 96.7 -> 91.7 / 93.7 (``--by-person --no-views`` gives the recipe without them)."""
OPEN_VIEW_DEG = 60.0
"""RMS out-of-plane turn of the open-palm view copies (60 and 90 within a point of each other on Kazuhito)."""
"""Width/height of the ASL recording's camera, found by :func:`handsyn.hand.aspect.palm_rigidity` (16:9)."""


def _palm_frame(lm: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rotation (n, 2, 2) taking wrist->middle-MCP to image-up, and the palm length (n,)."""
    v = lm[:, 9] - lm[:, 0]
    length = np.linalg.norm(v, axis=1)
    ang = np.arctan2(v[:, 0], -v[:, 1])  # 0 when the palm points up (y down)
    c, s = np.cos(ang), np.sin(ang)
    rot = np.stack([np.stack([c, s], -1), np.stack([-s, c], -1)], -2)  # rotates v onto (0, -|v|)
    return rot, length


def _to_palm(lm: np.ndarray) -> np.ndarray:
    rot, length = _palm_frame(lm[..., :2])
    rel = lm - lm[:, :1]
    out = rel / length[:, None, None]
    out[..., :2] = np.einsum("nij,nkj->nki", rot, rel[..., :2]) / length[:, None, None]
    return out


def _from_palm(canon: np.ndarray, like: np.ndarray) -> np.ndarray:
    rot, length = _palm_frame(like[..., :2])
    out = canon * length[:, None, None]
    out[..., :2] = np.einsum("nji,nkj->nki", rot, canon[..., :2] * length[:, None, None])
    return out + like[:, :1]


def splice(base: np.ndarray, donor: np.ndarray, joints: tuple[int, ...], anchor: int) -> np.ndarray:
    """``base`` hands with ``joints`` taken from ``donor`` hands, placed relative to the base's ``anchor`` joint.

    Both are (n, 21, 2|3); the splice is done in each hand's palm frame (wrist at 0, palm up in the image, palm
    length 1; z offsets are copied as they are, both poses facing the camera), so a finger of one pose of the signer
    is moved onto another pose with its shape and its angle to the palm kept.
    """
    b, d = _to_palm(base), _to_palm(donor)
    out = b.copy()
    out[:, list(joints)] = b[:, anchor:anchor + 1] + d[:, list(joints)] - d[:, anchor:anchor + 1]
    return _from_palm(out, base)


def tilt(lm: np.ndarray, rng: np.random.Generator, yaw_deg: float, pitch_deg: float) -> np.ndarray:
    """Turn 3-D hands out of the image plane about the wrist (random yaw and pitch): (n, 21, 3).

    This is how a fist held towards the camera (knuckles facing it, as in most thumbs-up photos) looks, which the
    signer's frontal poses alone never show.
    """
    n = len(lm)
    a = np.radians(rng.uniform(-yaw_deg, yaw_deg, n))
    b = np.radians(rng.uniform(-pitch_deg, pitch_deg, n))
    rel = lm - lm[:, :1]
    out = np.einsum("nij,nkj->nki", yaw_pitch_rotation(a, b), rel)
    return out + lm[:, :1]


def rotate_to(lm: np.ndarray, a: int, b: int, target_deg: np.ndarray) -> np.ndarray:
    """Rotate each hand (n, 21, 2|3) in the image plane about its wrist so the a->b vector points ``target_deg``
    from image-up (clockwise +); z is kept."""
    v = lm[:, b] - lm[:, a]
    cur = np.arctan2(v[:, 0], -v[:, 1])
    th = np.radians(target_deg) - cur
    c, s = np.cos(th), np.sin(th)
    rot = np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)
    out = np.array(lm, dtype=float)
    out[..., :2] = np.einsum("nij,nkj->nki", rot, lm[..., :2] - lm[:, :1, :2]) + lm[:, :1, :2]
    return out


def _pairs(rng: np.random.Generator, base: np.ndarray, donor: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return base, donor[rng.integers(0, len(donor), len(base))]


def asl_hands(asl: pd.DataFrame, rng: np.random.Generator, tilt_all: tuple[float, float] | None = TILT_ALL,
              views: bool | None = None) -> tuple[np.ndarray, np.ndarray]:
    """ASL letters mapped to the common labels, plus the derived hands; (n, 21, 3) landmarks and labels.

    The recording's raw coordinates are first put in one unit with its aspect (:data:`ASL_ASPECT`, from the palm's
    rigidity), so the derived hands are rotated as true shapes.
    ``tilt_all`` (yaw, pitch in degrees) adds one copy of every letter used as it is, turned out of the image plane
    (other people hold their hands at other angles to other cameras). ``views`` (default :data:`VIEWS`): the
    viewpoint copies and the sideways pointers (issue 21 §6)."""
    views = VIEWS if views is None else views
    lm3 = apply_aspect(landmarks_array(asl, 3), ASL_ASPECT)
    lab = asl["label"].astype(str).to_numpy()
    by3 = {c: lm3[lab == c] for c in np.unique(lab)}
    by = by3
    xs, ys = [], []
    for c, g in ASL_AS_IS.items():
        if c in by:
            xs.append(by[c])
            ys += [g] * len(by[c])
            if tilt_all is not None:
                xs.append(tilt(by3[c], rng, *tilt_all))
                ys += [g] * len(by[c])

    def add(hands: np.ndarray, label: str) -> None:
        xs.append(hands)
        ys.extend([label] * len(hands))

    add(splice(*_pairs(rng, by["B"], by["L"]), (1, 2, 3, 4), 1), "open_palm")
    add(splice(*_pairs(rng, by["Y"], by["D"]), (5, 6, 7, 8), 5), "i_love_you")
    add(splice(*_pairs(rng, by["S"], by["D"]), (5, 6, 7, 8), 5), "pointing_up")
    # fists turned towards the camera stay fists
    fists = np.concatenate([by3[c] for c in "SEMNT"])
    add(tilt(fists, rng, 50.0, 70.0), "closed_fist")
    fist_thumb3 = np.concatenate([splice(*_pairs(rng, by3["S"], by3["Y"]), (1, 2, 3, 4), 1),
                                  splice(*_pairs(rng, by3["E"], by3["Y"]), (1, 2, 3, 4), 1)])
    # frontal, and turned out of the image plane (knuckles towards the camera), then the thumb set up or down
    fist_thumb = np.concatenate([fist_thumb3, tilt(fist_thumb3, rng, 50.0, 70.0)])
    n = len(fist_thumb)
    add(rotate_to(fist_thumb, 2, 4, rng.uniform(-35, 35, n)), "thumb_up")
    add(rotate_to(fist_thumb, 2, 4, 180 + rng.uniform(-35, 35, n)), "thumb_down")
    side = rng.choice([-90.0, 90.0], n // 2) + rng.uniform(-15, 15, n // 2)
    add(rotate_to(fist_thumb[rng.permutation(n)[: n // 2]], 2, 4, side), "none")
    d = by["D"]
    add(rotate_to(d, 5, 8, rng.choice([-1.0, 1.0], len(d)) * rng.uniform(90, 180, len(d))), "none")
    if views:
        X, y = np.concatenate(xs), np.asarray(ys)
        # other people show a fist from every side (the back, edge-on, from below) and an open palm tilted
        add(turn_3d(fists, rng, None), "closed_fist")
        add(turn_3d(X[y == "open_palm"], rng, OPEN_VIEW_DEG), "open_palm")
        # a fist with its index out, pointing sideways or down (Kazuhito's Pointer frames > 80 deg from up)
        ptr = splice(*_pairs(rng, by["S"], by["D"]), (5, 6, 7, 8), 5)
        add(rotate_to(ptr, 5, 8, rng.choice([-1.0, 1.0], len(ptr)) * rng.uniform(90, 180, len(ptr))), "none")
    return np.concatenate(xs), np.asarray(ys)


def turn_3d(lm: np.ndarray, rng: np.random.Generator, rms_deg: float | None) -> np.ndarray:
    """Hands (n, 21, 3) seen from another viewpoint: turned in 3-D about the wrist (MediaPipe's z put on x's scale
    by :data:`handsyn.hand.aspect.Z_GAIN` for the turn), by a uniformly random rotation (``rms_deg`` None: any
    view, the back and edge-on included) or about a random axis with a Gaussian rotation vector of this RMS
    angle (degrees). An orthographic camera then sees x and y."""
    from scipy.spatial.transform import Rotation

    rel = (lm - lm[:, :1]) * np.array([1.0, 1.0, Z_GAIN])
    if rms_deg is None:
        R = Rotation.random(len(lm), random_state=int(rng.integers(1 << 31))).as_matrix()
    else:
        R = Rotation.from_rotvec(rng.normal(size=(len(lm), 3)) / np.sqrt(3) * np.radians(rms_deg)).as_matrix()
    return np.einsum("nij,nkj->nki", R, rel) / np.array([1.0, 1.0, Z_GAIN]) + lm[:, :1]


def kazuhito_hands(kp: pd.DataFrame) -> tuple[np.ndarray, np.ndarray]:
    """Kazuhito's keypoints mapped to the common labels (pointers by the index's direction): (n, 21, 3) with z NaN
    (the file is 2-D), and labels."""
    cls = kp[0].to_numpy()
    lm = kp.iloc[:, 1:43].to_numpy(float).reshape(-1, 21, 2)
    v = lm[:, 8] - lm[:, 5]
    off_up = np.abs(np.degrees(np.arctan2(v[:, 0], -v[:, 1])))
    lab = np.full(len(lm), "", dtype=object)
    lab[cls == 0] = "open_palm"
    lab[cls == 1] = "closed_fist"
    lab[(cls == 2) & (off_up <= 35)] = "pointing_up"
    lab[(cls == 2) & (off_up > 80)] = "none"
    keep = lab != ""
    lm3 = np.concatenate([lm, np.full(lm.shape[:2] + (1,), np.nan)], axis=2)
    return lm3[keep], lab[keep].astype(str)


def split_by_time(groups: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """First 75 % of each group's rows (in row order) train, the last 20 % test after a 5 % gap."""
    tr, te = [], []
    for g in np.unique(groups):
        idx = np.flatnonzero(groups == g)
        a = int(len(idx) * TRAIN_FRACTION)
        b = int(len(idx) * (TRAIN_FRACTION + GAP_FRACTION))
        tr.append(idx[:a])
        te.append(idx[b:])
    return np.concatenate(tr), np.concatenate(te)


def distort(lm: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Hide the aspect: x divided by a random camera aspect, log-uniform in 9:16 .. 16:9, per hand (what raw
    image-normalised coordinates of a camera of that aspect look like)."""
    out = np.array(lm[..., :2], dtype=float)
    out[..., 0] /= np.exp(rng.uniform(np.log(9 / 16), np.log(16 / 9), len(out)))[:, None]
    return out


def photo_hands() -> pd.DataFrame:
    """Landmarks of the labelled hand_media photos (MediaPipe, real detection)."""
    rows = []
    for name, label in PHOTOS.items():
        t, _ = detect_landmarks(DATA / "hand_media" / name, num_hands=1)
        rows.append(t.assign(label=label))
    return pd.concat(rows, ignore_index=True)


VIDEO_THUMB_FROM = 54
"""First thumbs-up frame of the gesture video. Frames 45-53 (labelled thumb_up before) show the hand at the top
edge of the image with the thumb cut off by it (checked by eye): MediaPipe puts the thumb tip 0.4-0.7 palm lengths
from the index MCP, as in the fist frames 24-30 (from frame 54 on: 1.1-3.1), so no model can read a thumb there."""


def video_hands(thumb_from: int = VIDEO_THUMB_FROM) -> pd.DataFrame:
    """Landmarks of MediaPipe's gesture test video (another person and camera), labelled by eye: frames 24-30 a
    closed fist, 54-194 a thumbs-up held towards the camera (31-53, the hand rising and its thumb cut off by the
    image's top edge, left out: :data:`VIDEO_THUMB_FROM`)."""
    t, _ = detect_landmarks(DATA / "hand_media" / "samples_gesture_test_video.mp4", num_hands=1)
    f = t["frame"].to_numpy()
    t = t.assign(label=np.where(f <= 30, "closed_fist", "thumb_up"))
    return t[(f <= 30) | (f >= thumb_from)].reset_index(drop=True)


def rotate_180(lm: np.ndarray) -> np.ndarray:
    """Hands (n, 21, 2|3) turned half a turn in the image plane about the wrist (z kept): a thumbs-up becomes
    a thumbs-down of the same person and camera."""
    out = np.array(lm, dtype=float)
    out[..., :2] = 2 * out[:, :1, :2] - out[..., :2]
    return out


def _angle(w: np.ndarray, a: int, b: int, c: int) -> np.ndarray:
    u, v = w[:, a] - w[:, b], w[:, c] - w[:, b]
    cos = np.sum(u * v, 1) / (np.linalg.norm(u, axis=1) * np.linalg.norm(v, axis=1))
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


def human_video_hands() -> tuple[np.ndarray, np.ndarray]:
    """dex-retargeting's ``human_hand_video.mp4`` (MIT; another person, 1280x720), from the landmarks of its 621
    frames in ``tests/fixtures/human_hand_video_landmarks.npz``: raw image landmarks (n, 21, 3) and labels.

    closed_fist: frames 257-278 and 608-620 (by eye). open_palm: frames where MediaPipe's world landmarks show every
    finger straight (PIP and DIP angles > 130 deg, MCP > 141 deg, thumb > 150 deg) for 9 frames in a row, checked
    by eye on a sample, except 549-577 (the hand edge-on, the thumb hidden). Everything else is left out.
    """
    npz = np.load(FIXTURES / "human_hand_video_landmarks.npz")
    w, img = npz["world"].astype(float), npz["image"].astype(float)
    straight = np.min([np.minimum(_angle(w, m, p, d), _angle(w, p, d, t))
                       for m, p, d, t in ((5, 6, 7, 8), (9, 10, 11, 12), (13, 14, 15, 16), (17, 18, 19, 20))], axis=0)
    mcp = np.min([_angle(w, 0, m, p) for m, p in ((5, 6), (9, 10), (13, 14), (17, 18))], axis=0)
    thumb = np.minimum(_angle(w, 2, 3, 4), _angle(w, 1, 2, 3))
    ok = (straight > 130) & (mcp > 141) & (thumb > 150)
    held = np.array([ok[max(0, i - 4): i + 5].all() for i in range(len(ok))])
    frames = np.arange(len(ok))
    open_idx = np.flatnonzero(held & ~((frames >= 549) & (frames <= 577)))
    fist_idx = np.r_[257:279, 608:621]
    idx = np.r_[open_idx, fist_idx]
    return img[idx], np.array(["open_palm"] * len(open_idx) + ["closed_fist"] * len(fist_idx))


def _source_sets(video: pd.DataFrame, photos: pd.DataFrame) -> dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """The other-person 3-D sources: raw image landmarks (n, 21, 3), their true width/height (n,), labels (n,)."""
    hv, hy = human_video_hands()
    return {"gesture_video": (landmarks_array(video, 3), (video["image_width"] / video["image_height"]).to_numpy(float),
                              video["label"].to_numpy().astype(str)),
            "human_video": (hv, np.full(len(hv), 1280 / 720), hy),
            "photos": (landmarks_array(photos, 3), (photos["image_width"] / photos["image_height"]).to_numpy(float),
                       photos["label"].to_numpy().astype(str))}


TRAINED_SOURCES = ("kazuhito", "gesture_video", "human_video")
"""Other-person sources the shipped model trains on (with the ASL signer); the photos are only ever tested on."""


def make_classifier(seed: int, features: str = COMMON_FEATURES, tilt_deg: float = COMMON_TILT,
                    rotation_deg: dict[str, float] | None = None) -> CommonGestureClassifier:
    """The shipped model's settings (:data:`handsyn.gestures.common_gesture_model.COMMON_FEATURES`, ``COMMON_TILT``,
    ``COMMON_ROTATIONS``), or a variant of them for ``--compare``."""
    return CommonGestureClassifier(rotation_deg=dict(COMMON_ROTATIONS) if rotation_deg is None else rotation_deg,
                                   features=features, tilt_deg=tilt_deg, random_state=seed)


THUMBS_DOWN_FROM_UP = True
"""Every other-person thumbs-up trained on is also trained on turned 180 deg as a thumbs-down (the only
thumbs-downs of people other than the ASL signer; ``--by-person``)."""


def _training_set(Xa: np.ndarray, ya: np.ndarray, kazuhito: tuple[np.ndarray, np.ndarray], sources: dict,
                  leave_out: str | None, thumbs_down: bool | None = None
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Training hands (n, 21, 3), labels and the person (source) of each, ``leave_out`` left out."""
    thumbs_down = THUMBS_DOWN_FROM_UP if thumbs_down is None else thumbs_down
    xs, ys, gs = [Xa], [ya], [np.full(len(ya), "asl_signer")]
    for name in TRAINED_SOURCES:
        if name == leave_out:
            continue
        if name == "kazuhito":
            lm, y = kazuhito
        else:
            raw, aspect, y = sources[name]
            lm = apply_aspect(raw, aspect)
        up = y == "thumb_up"
        if thumbs_down and up.any():
            lm = np.concatenate([lm, rotate_180(lm[up])])
            y = np.concatenate([y, np.full(int(up.sum()), "thumb_down")])
        xs.append(lm)
        ys.append(y)
        gs.append(np.full(len(y), name))
    return np.concatenate(xs), np.concatenate(ys), np.concatenate(gs)


def _camera_raw(lm: np.ndarray, aspect: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """The hands as raw landmarks of cameras of random width/height, log-uniform in 9:16 .. 16:9."""
    cam = np.exp(rng.uniform(np.log(9 / 16), np.log(16 / 9), len(lm)))
    return apply_aspect(apply_aspect(lm, aspect), 1.0 / cam)


def _held_out_report(clf: CommonGestureClassifier, lm: np.ndarray, aspect: np.ndarray, y: np.ndarray,
                     rng: np.random.Generator) -> tuple[dict, dict[str, np.ndarray]]:
    """Accuracy with the size, raw without it, and as random cameras give them; the unknown aspect handled as
    combined (the default), averaged or estimated
    (:data:`handsyn.gestures.common_gesture_model.UNKNOWN_ASPECT_MODES`)."""
    cam = _camera_raw(lm, aspect, rng)
    pred = {"with_size": clf.predict(apply_aspect(lm, aspect)),
            "raw_combined": clf.predict(lm), "raw_average": clf.predict(lm, unknown_aspect="average"),
            "raw_estimate": clf.predict(lm, unknown_aspect="estimate"),
            "camera_combined": clf.predict(cam), "camera_average": clf.predict(cam, unknown_aspect="average"),
            "camera_estimate": clf.predict(cam, unknown_aspect="estimate")}
    return {"rows": len(y), **{k: float((v == y).mean()) for k, v in pred.items()}}, pred


def _confusion(y: np.ndarray, pred: np.ndarray) -> pd.DataFrame:
    return confusion_table(y, pred, labels=list(COMMON_LABELS))


def aspect_report(sources: dict) -> dict:
    """How far :func:`estimate_aspect` is from each source's true width/height (as |log| error, in %)."""
    out = {}
    for name, (lm, aspect, _) in sources.items():
        err = np.abs(np.log(estimate_aspect(lm) / aspect))
        out[name] = {"rows": len(lm), "median_error_pct": round(100 * float(np.expm1(np.median(err))), 1),
                     "p90_error_pct": round(100 * float(np.expm1(np.quantile(err, 0.9))), 1)}
    return out


def evaluate(asl: pd.DataFrame, kp: pd.DataFrame, photos: pd.DataFrame, video: pd.DataFrame, seed: int) -> dict:
    """The held-out report: a split by time, then leave-one-source-out over the other people's sources."""
    rng = np.random.default_rng(seed)
    report: dict = {}
    sources = _source_sets(video, photos)
    report["aspect_estimate"] = aspect_report(sources)
    # (1) split by time within each letter / class (ASL signer and Kazuhito)
    atr, ate = split_by_time(asl["label"].to_numpy())
    ktr, kte = split_by_time(kp[0].to_numpy())
    Xa, ya = asl_hands(asl.iloc[atr], rng)
    Xk, yk = kazuhito_hands(kp.iloc[ktr])
    clf = make_classifier(seed)
    clf.fit(np.concatenate([Xa, Xk]), np.concatenate([ya, yk]))
    Ta, ta = asl_hands(asl.iloc[ate], rng)
    Tk, tk = kazuhito_hands(kp.iloc[kte])
    T, t = np.concatenate([Ta, Tk]), np.concatenate([ta, tk])
    pred = clf.predict(T[..., :2], unknown_aspect=1.0)
    report["time_split"] = {"rows": len(t), "with_size": float((pred == t).mean()),
                            "camera_average": float((clf.predict(distort(T, rng)) == t).mean()),
                            "confusion": _confusion(t, pred)}
    report.update(leave_one_source_out(asl, kp, sources, rng, seed))
    return report


def leave_one_source_out(asl: pd.DataFrame, kp: pd.DataFrame, sources: dict, rng: np.random.Generator, seed: int,
                         **variant: object) -> dict:
    """Leave one other-person source out: for each of :data:`TRAINED_SOURCES`, a model trained on the ASL signer
    and the other sources (``variant``: settings of :func:`make_classifier`) is tested on it; per source and
    pooled, with the confusion tables."""
    report: dict = {}
    Xa, ya = asl_hands(asl, rng)
    kaz = kazuhito_hands(kp)
    pooled: dict[str, list] = {"true": [], "with_size": [], "raw_combined": []}
    for name in TRAINED_SOURCES:
        X, y, g = _training_set(Xa, ya, kaz, sources, leave_out=name)
        clf = make_classifier(seed, **variant).fit(X, y, groups=g)
        if name == "kazuhito":  # 2-D, already in pixels: no z to estimate from
            p_size = clf.predict(kaz[0][..., :2], unknown_aspect=1.0)
            p_cam = clf.predict(distort(kaz[0], rng))
            rep = {"rows": len(kaz[1]), "with_size": float((p_size == kaz[1]).mean()),
                   "camera_average": float((p_cam == kaz[1]).mean())}
            preds = {"with_size": p_size, "raw_combined": p_cam}
            y = kaz[1]
        else:
            lm, aspect, y = sources[name]
            rep, preds = _held_out_report(clf, lm, aspect, y, rng)
        rep["confusion"] = _confusion(y, preds["with_size"])
        report[f"leave_out_{name}"] = rep
        pooled["true"].append(y)
        pooled["with_size"].append(preds["with_size"])
        pooled["raw_combined"].append(preds["raw_combined"])
    y = np.concatenate(pooled["true"])
    report["leave_one_source_out_pooled"] = {
        "rows": len(y), "with_size": float((np.concatenate(pooled["with_size"]) == y).mean()),
        "without_size": float((np.concatenate(pooled["raw_combined"]) == y).mean()),
        "confusion": _confusion(y, np.concatenate(pooled["with_size"])),
        "confusion_without_size": _confusion(y, np.concatenate(pooled["raw_combined"]))}
    return report


_OPEN110 = {**COMMON_ROTATIONS, "open_palm": 110.0}
VARIANTS: dict[str, dict] = {
    "distances": {"features": "distances", "tilt_deg": 0.0, "rotation_deg": _OPEN110},  # the previous model
    "distances+tilt30": {"features": "distances", "tilt_deg": 30.0, "rotation_deg": _OPEN110},
    "shape": {"features": "shape", "tilt_deg": 0.0, "rotation_deg": _OPEN110},
    "shape+open180": {"features": "shape", "tilt_deg": 0.0, "rotation_deg": {**COMMON_ROTATIONS, "open_palm": 180.0}},
    "shape+open180+tilt45": {"features": "shape", "tilt_deg": 45.0,
                             "rotation_deg": {**COMMON_ROTATIONS, "open_palm": 180.0}},
}
"""Feature sets and augmentations compared by ``--compare`` (leave one source out, no aspect given)."""


def compare(asl: pd.DataFrame, kp: pd.DataFrame, sources: dict, seed: int, names: list[str]) -> pd.DataFrame:
    """Leave-one-source-out accuracy of each variant: per source, pooled and the worst source."""
    rows = []
    for name in names:
        rep = leave_one_source_out(asl, kp, sources, np.random.default_rng(seed), seed, **VARIANTS[name])
        row = {"variant": name}
        for src in TRAINED_SOURCES:
            r = rep[f"leave_out_{src}"]
            row[src] = r["with_size"] if src == "kazuhito" else r["raw_combined"]
        row["pooled"] = rep["leave_one_source_out_pooled"]["without_size"]
        row["worst"] = min(row[src] for src in TRAINED_SOURCES)
        rows.append(row)
        print(json.dumps(row), flush=True)
    return pd.DataFrame(rows)


def finger_check_report(asl: pd.DataFrame, kp: pd.DataFrame, sources: dict, seed: int) -> pd.DataFrame:
    """Leave one source out with the shipped settings, each held-out source read by the same fitted model with
    and without the finger-state check (:func:`handsyn.gestures.common_gesture_model.finger_check`): accuracy with
    the size (Kazuhito: at its pixel proportions) and without it (Kazuhito averaged over aspects, the videos
    combined), and how many rows the check changed; the photos by the model trained on every source."""
    rng = np.random.default_rng(seed)
    Xa, ya = asl_hands(asl, rng)
    kaz = kazuhito_hands(kp)
    rows = []
    for name in (*TRAINED_SOURCES, "photos"):
        X, y, g = _training_set(Xa, ya, kaz, sources, leave_out=name)
        clf = make_classifier(seed).fit(X, y, groups=g)
        if name == "kazuhito":
            inputs = {"with_size": (kaz[0][..., :2], 1.0), "without_size": (kaz[0][..., :2], "average")}
            y = kaz[1]
        else:
            lm, aspect, y = sources[name]
            inputs = {"with_size": (apply_aspect(lm, aspect), 1.0), "without_size": (lm, "combined")}
        row: dict = {"held_out": name, "rows": len(y)}
        for what, (lm_in, mode) in inputs.items():
            pred = {}
            for check in (False, True):
                clf.check_fingers = check
                pred[check] = clf.predict(lm_in, unknown_aspect=mode)
            row[f"{what}_before"] = float((pred[False] == y).mean())
            row[f"{what}_checked"] = float((pred[True] == y).mean())
            row[f"{what}_changed"] = int((pred[True] != pred[False]).sum())
            row[f"{what}_wrong_to_right"] = int(((pred[False] != y) & (pred[True] == y)).sum())
            row[f"{what}_right_to_wrong"] = int(((pred[False] == y) & (pred[True] != y)).sum())
        rows.append(row)
        print(json.dumps(row), flush=True)
    return pd.DataFrame(rows)


def _person_tests(lm: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A held-out person's hands (x, y in one unit), their thumbs-ups turned 180 deg as thumbs-downs, and the
    mirror image of all of them (a left hand): (m, 21, 2) and labels."""
    up = y == "thumb_up"
    X = np.concatenate([lm[..., :2], rotate_180(lm[up])[..., :2]])
    t = np.concatenate([y, np.full(int(up.sum()), "thumb_down")])
    mirror = X.copy()
    mirror[..., 0] = 2 * mirror[:, :1, 0] - mirror[..., 0]
    return np.concatenate([X, mirror]), np.concatenate([t, t])


def by_person_report(asl: pd.DataFrame, kp: pd.DataFrame, sources: dict, seed: int, before: bool = False,
                     views: bool = VIEWS) -> pd.DataFrame:
    """Per-class accuracy on people not in training: each of :data:`TRAINED_SOURCES` held out in turn (model
    trained on the ASL signer and the other two), the photos by the model trained on all; every held-out hand
    also turned 180 deg where it is a thumbs-up (a thumbs-down of that person) and mirrored (a left hand).
    Columns: rows, accuracy without rejection (closed set) and at the stored open-set threshold.
    ``before``: the recipe before issue 21 (no thumbs-downs from other people in training; the gesture video's
    thumbs-ups from frame 45, thumb cut off by the image edge in 45-53). ``views``: the viewpoint copies and
    sideways pointers of :data:`VIEWS`."""
    rng = np.random.default_rng(seed)
    Xa, ya = asl_hands(asl, rng, views=views)
    kaz = kazuhito_hands(kp)
    rows: list[dict] = []
    truth, closed, opened = [], [], []
    for name in (*TRAINED_SOURCES, "photos"):
        if name == "photos":
            X, y, g = _training_set(Xa, ya, kaz, sources, leave_out=None, thumbs_down=not before)
            clf = make_classifier(seed).fit(X, y, groups=g)
        else:
            X, y, g = _training_set(Xa, ya, kaz, sources, leave_out=name, thumbs_down=not before)
            clf = make_classifier(seed).fit(X, y, groups=g)
        if name == "kazuhito":
            lm, t = kaz[0][..., :2], kaz[1]
        else:
            raw, aspect, t = sources[name]
            lm = apply_aspect(raw, aspect)
        T, t = _person_tests(lm, t)
        truth.append(t)
        closed.append(clf.predict(T, unknown_aspect=1.0, reject_threshold=float("inf")))
        opened.append(clf.predict(T, unknown_aspect=1.0))
        print(json.dumps({"held_out": name, "rows": len(t), "closed_set": float((closed[-1] == t).mean()),
                          "open_set": float((opened[-1] == t).mean()),
                          "threshold": clf.reject_threshold_}), flush=True)
    t, c, o = np.concatenate(truth), np.concatenate(closed), np.concatenate(opened)
    for lab in COMMON_LABELS:
        m = t == lab
        if m.any():
            rows.append({"class": lab, "rows": int(m.sum()), "closed_set": float((c[m] == lab).mean()),
                         "open_set": float((o[m] == lab).mean())})
    return pd.DataFrame(rows)


def calibrate_aspect(asl: pd.DataFrame) -> dict:
    """Recompute the aspect estimator's constants from the ASL recording: the (aspect, z gain) that make its palm
    most rigid over all its frames, and the palm shape there (``handsyn.hand.aspect.CANONICAL_PALM``)."""
    lm = landmarks_array(asl, 3)
    aspects = np.exp(np.linspace(np.log(1.4), np.log(2.3), 91))
    gains = np.exp(np.linspace(np.log(1.0), np.log(2.2), 81))
    cost = np.array([[palm_rigidity(lm, a, g)[0] for g in gains] for a in aspects])
    i, j = np.unravel_index(np.argmin(cost), cost.shape)
    shape = palm_rigidity(lm, aspects[i], gains[j])[1]
    return {"aspect": round(float(aspects[i]), 3), "z_gain": round(float(gains[j]), 3),
            "canonical_palm": [round(float(v), 4) for v in shape]}


def _print_report(rep: dict) -> None:
    print(json.dumps({k: {kk: vv for kk, vv in v.items() if not kk.startswith("confusion")} for k, v in rep.items()},
                     indent=1))
    for k, v in rep.items():
        for kk, vv in v.items():
            if kk.startswith("confusion"):
                print(f"{k} {kk} (rows true, columns predicted)")
                print(vv.to_string())


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--evaluate", action="store_true", help="print the held-out report first")
    ap.add_argument("--calibrate-aspect", action="store_true", help="recompute the aspect estimator's constants")
    ap.add_argument("--render", help="draw derived hands into this folder and stop")
    ap.add_argument("--compare", nargs="*", metavar="VARIANT", choices=sorted(VARIANTS),
                    help=f"leave-one-source-out table of these variants (default: all of {', '.join(VARIANTS)}), "
                         "then stop")
    ap.add_argument("--finger-check", action="store_true",
                    help="leave one source out, each source read with and without the finger-state check, then stop")
    ap.add_argument("--by-person", action="store_true",
                    help="per-class accuracy on people not in training (leave one person out), then stop")
    ap.add_argument("--before", action="store_true",
                    help="with --by-person: the recipe before issue 21 (gesture video thumbs-ups from frame 45, no "
                         "other-person thumbs-downs)")
    ap.add_argument("--no-views", action="store_true",
                    help="with --by-person: without the viewpoint copies and sideways pointers (VIEWS)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("-o", "--output", default=str(common_model_path()))
    args = ap.parse_args(argv)
    asl = pd.read_csv(DATA / "asl_letters" / "asl_letters.csv")
    kp = pd.read_csv(DATA / "mediapipe_keypoints" / "keypoint.csv", header=None)
    rng = np.random.default_rng(args.seed)
    if args.render:
        _render(asl, rng, Path(args.render))
        return 0
    if args.calibrate_aspect:
        print(json.dumps(calibrate_aspect(asl)))
        return 0
    photos = photo_hands()
    video = video_hands(45 if args.before else VIDEO_THUMB_FROM)
    if args.by_person:
        table = by_person_report(asl, kp, _source_sets(video, photos), args.seed, before=args.before,
                                 views=not args.no_views)
        print(table.to_string(index=False, float_format=lambda v: f"{100 * v:.1f}"))
        return 0
    if args.compare is not None:
        table = compare(asl, kp, _source_sets(video, photos), args.seed, args.compare or list(VARIANTS))
        print(table.to_string(index=False, float_format=lambda v: f"{100 * v:.1f}"))
        return 0
    if args.finger_check:
        table = finger_check_report(asl, kp, _source_sets(video, photos), args.seed)
        print(table.to_string(index=False))
        return 0
    if args.evaluate:
        _print_report(evaluate(asl, kp, photos, video, args.seed))
    sources = _source_sets(video, photos)
    Xa, ya = asl_hands(asl, rng)
    X, y, g = _training_set(Xa, ya, kazuhito_hands(kp), sources, leave_out=None)
    clf = make_classifier(args.seed).fit(X, y, groups=g)
    counts = {str(k): int(v) for k, v in pd.Series(y).value_counts().items()}
    prov = {"data": ["asl_letters/asl_letters.csv (MIT / CC0-1.0)", "mediapipe_keypoints/keypoint.csv (Apache-2.0)",
                     f"hand_media/samples_gesture_test_video.mp4 frames 24-30, {VIDEO_THUMB_FROM}-194 (Apache-2.0)"
                     + (", its thumbs-ups also turned 180 deg as thumbs-downs" if THUMBS_DOWN_FROM_UP else ""),
                     "hand_media/human_hand_video.mp4 open-palm and fist frames (MIT)"],
            "script": "scripts/train_common.py", "seed": args.seed, "rows_per_label": counts,
            "open_set": {"threshold": clf.reject_threshold_, **clf.novelty_.calibration}}
    clf.save(args.output, provenance=prov)
    lm, aspect, truth = sources["photos"]
    rep, _ = _held_out_report(clf, lm, aspect, truth, np.random.default_rng(args.seed))
    right = {mode: 0 for mode in UNKNOWN_ASPECT_MODES}
    for cam in (16 / 9, 4 / 3, 1.0, 3 / 4, 9 / 16):
        raw = apply_aspect(apply_aspect(lm, aspect), 1 / cam)
        for mode in right:
            right[mode] += int((clf.predict(raw, unknown_aspect=mode) == truth).sum())
    print("photos (never trained on), shipped model:", json.dumps(rep),
          "correct over 5 camera aspects", {k: f"{v}/{5 * len(truth)}" for k, v in right.items()})
    print(f"wrote {args.output} ({Path(args.output).stat().st_size} bytes); rows per label {counts}")
    return 0


def _render(asl: pd.DataFrame, rng: np.random.Generator, out: Path) -> None:
    import matplotlib.pyplot as plt

    from handsyn.hand_topology import HAND_CONNECTIONS

    X, y = asl_hands(asl, rng)
    out.mkdir(parents=True, exist_ok=True)
    labels = ["thumb_up", "thumb_down", "i_love_you", "open_palm", "none", "closed_fist", "pointing_up", "victory"]
    fig, axes = plt.subplots(len(labels), 6, figsize=(12, 2 * len(labels)))
    for r, lab in enumerate(labels):
        idx = rng.choice(np.flatnonzero(y == lab), 6, replace=False)
        for c, i in enumerate(idx):
            ax = axes[r, c]
            h = X[i]
            for a, b in HAND_CONNECTIONS:
                ax.plot(h[[a, b], 0], h[[a, b], 1], "k-", lw=1)
            ax.plot(h[4, 0], h[4, 1], "ro", ms=4)
            ax.plot(h[8, 0], h[8, 1], "bo", ms=4)
            ax.set_aspect("equal")
            ax.invert_yaxis()
            ax.set_xticks([])
            ax.set_yticks([])
            ax.set_title(lab, fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "derived_hands.png", dpi=70)


if __name__ == "__main__":
    sys.exit(main())
