"""Record the MediaPipe landmarks of the hands labelled by eye (``tests/fixtures/robots/labelled_hands.csv``).

    python scripts/record_labelled_hands.py [--shared ../shared/data] [-o tests/fixtures/robots/labelled_hands.npz]

Also writes ``tests/fixtures/robots/human_hand_video_200-349.npz``: every frame 200..349 of the bundled video (open palm,
pinches, a fist and back), ``world``, ``image``, ``handedness``, ``size`` as above and ``t`` (n,) ms, for the test
that the live loop commands what the public mapping chain commands.

Videos are detected as ``handsyn run`` detects them (VIDEO mode, every frame in order, one hand), photos in IMAGE
mode (two hands; ``hand`` picks one by the wrist's image height). The npz holds, per labelled row in CSV order:
``world`` (n, 21, 3) m and ``image`` (n, 21, 3) normalised landmarks (float32), ``handedness`` (n,), ``size``
(n, 2) image width, height in pixels, ``source`` (n,), ``frame`` (n,). Tests and ``scripts/mimicry.py`` read it
without the videos.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import imageio.v3 as iio
import numpy as np
import pandas as pd

from handsyn.atomic import atomic_path
from handsyn.capture import HandLandmarkDetector, iter_frames

ROOT = Path(__file__).resolve().parents[1]
MEDIA = ROOT / "src" / "handsyn" / "data" / "media"
SEQUENCE = ("human_hand_video.mp4", 200, 350)


def read_labels(path: Path) -> pd.DataFrame:
    """The labelled rows (comment lines start with ``#``)."""
    return pd.read_csv(path, comment="#", dtype={"source": str, "kind": str}, keep_default_na=False)


def _find(source: str, shared: Path) -> Path:
    for folder in (MEDIA, shared / "hand_media"):
        if (folder / source).exists():
            return folder / source
    raise SystemExit(f"{source}: not in {MEDIA} nor {shared / 'hand_media'}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--labels", type=Path, default=ROOT / "tests" / "fixtures" / "robots" / "labelled_hands.csv")
    ap.add_argument("--shared", type=Path, default=ROOT.parent / "shared" / "data")
    ap.add_argument("--model", type=Path, default=None, help="hand_landmarker.task (default: the shared data's)")
    ap.add_argument("-o", "--out", type=Path, default=ROOT / "tests" / "fixtures" / "robots" / "labelled_hands.npz")
    args = ap.parse_args(argv)
    labels = read_labels(args.labels)
    model = str(args.model or args.shared / "models" / "hand_landmarker.task")
    found: dict[tuple[str, int, int], tuple] = {}
    sequence: list[tuple] = []
    for source, rows in labels.groupby("source", sort=False):
        path = _find(source, args.shared)
        if path.suffix.lower() in (".jpg", ".jpeg", ".png"):
            with HandLandmarkDetector(model_path=model, num_hands=2, mode="image") as det:
                obs = det.detect(iio.imread(path)[..., :3])
            obs = sorted(obs, key=lambda o: o.landmarks[0, 1])
            if len(obs) <= int(rows["hand"].max()):
                raise SystemExit(f"{source}: {len(obs)} hand(s) detected, the labels name hand {rows['hand'].max()}")
            for hand in rows["hand"]:
                o = obs[int(hand)]
                found[(source, 0, int(hand))] = (o.world_landmarks, o.landmarks, o.handedness,
                                                 (o.image_width, o.image_height))
            continue
        wanted = set(int(f) for f in rows["frame"])
        in_sequence = source == SEQUENCE[0]
        with HandLandmarkDetector(model_path=model, num_hands=1, mode="video") as det:
            for fr in iter_frames(path):
                if fr.index > max(wanted) and not (in_sequence and fr.index < SEQUENCE[2]):
                    break
                obs = det.detect(fr.rgb, timestamp_ms=fr.timestamp_ms, frame=fr.index)
                if in_sequence and SEQUENCE[1] <= fr.index < SEQUENCE[2]:
                    o = obs[0] if obs else None
                    sequence.append((np.full((21, 3), np.nan) if o is None else o.world_landmarks,
                                     np.full((21, 3), np.nan) if o is None else o.landmarks,
                                     "" if o is None else o.handedness,
                                     (fr.rgb.shape[1], fr.rgb.shape[0]), fr.timestamp_ms))
                if fr.index in wanted:
                    if not obs:
                        raise SystemExit(f"{source} frame {fr.index}: no hand detected; relabel")
                    o = obs[0]
                    found[(source, fr.index, 0)] = (o.world_landmarks, o.landmarks, o.handedness,
                                                    (o.image_width, o.image_height))
    keys = [(r.source, int(r.frame), int(r.hand)) for r in labels.itertuples()]
    world, image, hand, size = zip(*(found[k] for k in keys))
    with atomic_path(args.out) as tmp:
        with open(tmp, "wb") as fh:
            np.savez_compressed(fh, world=np.array(world, np.float32), image=np.array(image, np.float32),
                                handedness=np.array(hand), size=np.array(size, np.int32),
                                source=np.array([k[0] for k in keys]), frame=np.array([k[1] for k in keys]))
    print(f"wrote {args.out}: {len(keys)} hands", file=sys.stderr)
    seq_out = args.out.parent / f"{Path(SEQUENCE[0]).stem}_{SEQUENCE[1]}-{SEQUENCE[2] - 1}.npz"
    world, image, hand, size, t = zip(*sequence)
    with atomic_path(seq_out) as tmp:
        with open(tmp, "wb") as fh:
            np.savez_compressed(fh, world=np.array(world, np.float32), image=np.array(image, np.float32),
                                handedness=np.array(hand), size=np.array(size, np.int32), t=np.array(t, float))
    print(f"wrote {seq_out}: {len(sequence)} frames", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
