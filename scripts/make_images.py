"""Regenerate the pictures in docs/images from the demo (python scripts/make_images.py [--out docs/images]).

- ``side_by_side.png``: the still ``handsyn demo`` writes beside its side-by-side video (the person with landmarks
  and gesture, left; the simulated Mitra hand in MuJoCo mimicking it, right), 480 px high.
- ``demo_frame.png``: frame 300 of the demo's annotated video (landmarks, finger states, gesture), 640 px wide.
- ``robots_grid.png``: frames of both videos (open palm, open hand edge-on, fists, a pinch, a thumbs-up; picked by
  eye, :data:`GRID_ROWS`), one row each: the person (cropped to the hand) | each shipped robot at the command of
  its default mapping for that frame (each video played through ``handsyn run``'s stages up to it), simulated
  (0.5 s of physics holding the command) and shown by the palm camera (:mod:`handsyn.sim.camera`) as the person's
  camera shows the hand. Needs ``--shared`` (the held-out video and the menagerie models).

Runs the whole demo (all 621 video frames) in a temporary folder and both videos through MediaPipe and each robot's
mapping: a few minutes on 2 cores. ``--grid-only`` makes only ``robots_grid.png``.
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
import numpy as np

from handsyn.atomic import atomic_path

ROOT = Path(__file__).resolve().parents[1]
FRAME = 300
WIDTH = 640
#: (label, video, frame index): the grid's rows, picked by eye
GRID_ROWS = (("open palm", "human_hand_video", 10), ("edge-on", "human_hand_video", 560),
             ("fist", "human_hand_video", 270), ("fist", "gesture_test_video", 40),
             ("pinch", "human_hand_video", 460), ("thumbs-up", "gesture_test_video", 140))
GRID_ROBOTS = ("mitra", "sr_fingers", "allegro", "shadow", "leap_right")
TILE = 150          # px, one picture of the grid
SETTLE = 0.5        # s of physics holding the command before the picture


def _hand_crop(rgb: np.ndarray, image_lm: np.ndarray) -> np.ndarray:
    """A square around the hand (1.5 times its landmarks' extent), TILE px."""
    h, w = rgb.shape[:2]
    p = image_lm[:, :2] * (w, h)
    c, half = (p.min(0) + p.max(0)) / 2, max(float((p.max(0) - p.min(0)).max()) * 0.75, 40.0)
    pad = int(half) + 1
    big = cv2.copyMakeBorder(rgb, pad, pad, pad, pad, cv2.BORDER_CONSTANT, value=(0, 0, 0))
    x0, y0 = int(c[0] - half) + pad, int(c[1] - half) + pad
    side = int(2 * half)
    return cv2.resize(big[y0:y0 + side, x0:x0 + side], (TILE, TILE), interpolation=cv2.INTER_AREA)


def _header(text: str, width: int, height: int = 24) -> np.ndarray:
    band = np.full((height, width, 3), 255, np.uint8)
    size = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, 0.5, 1)[0]
    cv2.putText(band, text, ((width - size[0]) // 2, (height + size[1]) // 2), cv2.FONT_HERSHEY_SIMPLEX, 0.5,
                (0, 0, 0), 1, cv2.LINE_AA)
    return band


def robots_grid(shared: Path, cache: Path | None = None) -> np.ndarray:
    """The grid picture (rows :data:`GRID_ROWS`, columns person | :data:`GRID_ROBOTS`), RGB uint8."""
    sys.path.insert(0, str(ROOT / "scripts"))
    from mimicry import load_video, videos_in  # noqa: PLC0415 (a sibling script)

    from handsyn.capture import iter_frames
    from handsyn.errors import InputError
    from handsyn.robots import load_robot, resolve_mjcf
    from handsyn.runtime.pipeline import FramePipeline
    from handsyn.sim import RobotSim
    from handsyn.viz import draw_caption, draw_hand

    paths = videos_in(shared)
    menagerie = shared / "robot_hands"
    videos = {name: load_video(name, paths[name], cache) for name in dict.fromkeys(v for _, v, _ in GRID_ROWS)}
    rows = {}
    for name, video in videos.items():
        want = {f for _, v, f in GRID_ROWS if v == name}
        frames = {f.index: f.rgb for f in iter_frames(str(video.path)) if f.index in want}
        rows[name] = {f: int(np.flatnonzero(video.frames == f)[0]) for f in want}
        missing = want - set(frames) | {f for f in want if f not in video.frames}
        if missing:
            raise InputError(f"{video.path}: no hand found at frame(s) {sorted(missing)} of the grid")
        video.rgb = frames   # type: ignore[attr-defined]
    tiles = [[_header("person", TILE)] + [_header(r, TILE) for r in GRID_ROBOTS]]
    pics: dict[tuple[str, int], list[np.ndarray]] = {(v, f): [] for _, v, f in GRID_ROWS}
    for robot in GRID_ROBOTS:
        spec = load_robot(robot)
        try:
            mjcf = resolve_mjcf(spec)
        except InputError:
            mjcf = menagerie / spec.mjcf.get("search", "")
            if not mjcf.is_file():
                raise
        with RobotSim(spec, mjcf=mjcf) as sim:
            for name, video in videos.items():
                pipe = FramePipeline(spec, "default", gestures=False, synergies=True, mjcf=mjcf)
                last = max(rows[name].values())
                cmds = [pipe.process(w, im, dt, handedness=h).command
                        for w, im, h, dt in zip(video.world[:last + 1], video.image[:last + 1],
                                                video.handedness, video.dt)]
                for f, row in rows[name].items():
                    sim.reset(cmds[row])
                    sim.step(SETTLE)
                    size = video.rgb[f].shape   # type: ignore[attr-defined]
                    hand = video.image[row] * np.array([size[1], size[0], size[1]], dtype=float)
                    sim.camera.reset()
                    sim.camera.update(hand, video.handedness[row], dt=60.0)   # no smoothing: this frame's view
                    pics[(name, f)].append(cv2.resize(sim.render(2 * TILE, 2 * TILE), (TILE, TILE),
                                                      interpolation=cv2.INTER_AREA))
    for label, name, f in GRID_ROWS:
        video = videos[name]
        row = rows[name][f]
        person = draw_hand(video.rgb[f], video.image[row])   # type: ignore[attr-defined]
        person = draw_caption(_hand_crop(person, video.image[row]), [label])
        tiles.append([person] + pics[(name, f)])
    out = np.concatenate([np.concatenate(r, axis=1) for r in tiles], axis=0)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "images")
    ap.add_argument("--shared", type=Path, default=ROOT.parent / "shared" / "data",
                    help="the shared data folder (hand_media/samples_gesture_test_video.mp4, robot_hands/)")
    ap.add_argument("--cache", type=Path, default=None, help="keep / reuse the videos' landmark tables here")
    ap.add_argument("--grid-only", action="store_true", help="make only robots_grid.png")
    args = ap.parse_args(argv)
    need = [args.shared / "hand_media" / "samples_gesture_test_video.mp4", args.shared / "robot_hands"]
    missing = [str(p) for p in need if not p.exists()]
    if missing:
        ap.error(f"robots_grid.png needs {', '.join(missing)}: pass --shared PATH/TO/shared/data")
    args.out.mkdir(parents=True, exist_ok=True)
    grid = robots_grid(args.shared, args.cache)
    with atomic_path(args.out / "robots_grid.png") as dest:
        iio.imwrite(dest, grid, extension=".png", compress_level=9)
    print(f"wrote {args.out / 'robots_grid.png'}")
    if args.grid_only:
        return 0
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
