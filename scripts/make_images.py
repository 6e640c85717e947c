"""Regenerate the pictures in docs/images from the demo (python scripts/make_images.py [--out docs/images]).

- ``side_by_side.png``: the still ``handsyn demo`` writes beside its side-by-side video (the person with landmarks
  and gesture, left; the simulated Mitra hand in MuJoCo mimicking it, right), 480 px high.
- ``demo_frame.png``: frame 300 of the demo's annotated video (landmarks, finger states, gesture), 640 px wide.

Runs the whole demo (all 621 video frames) in a temporary folder: a few minutes on 2 cores.
"""
from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import cv2
import imageio.v3 as iio

from handsyn.atomic import atomic_path

ROOT = Path(__file__).resolve().parents[1]
FRAME = 300
WIDTH = 640


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "images")
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        subprocess.run([sys.executable, "-m", "handsyn", "demo", "-o", tmp, "--no-progress"], check=True)
        with atomic_path(args.out / "side_by_side.png") as dest:
            shutil.copyfile(Path(tmp) / "robot_side_by_side.png", dest)
        frame = iio.imread(Path(tmp) / "human_hand_video_annotated.mp4", index=FRAME)
        h = round(frame.shape[0] * WIDTH / frame.shape[1])
        with atomic_path(args.out / "demo_frame.png") as dest:
            iio.imwrite(dest, cv2.resize(frame, (WIDTH, h), interpolation=cv2.INTER_AREA))
    print(f"wrote {args.out / 'side_by_side.png'}, {args.out / 'demo_frame.png'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
