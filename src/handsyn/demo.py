"""The ``handsyn demo``: real sample media -> landmarks -> finger states -> static gesture, drawn for a person.

Runs on media bundled in ``handsyn/data/media`` (see its ``LICENSES.md``): three photos (thumbs up, victory,
pointing up) and a 21-second video of a right hand moving its fingers. No camera, no network, no
``../shared``. Writes into ``outdir``

- ``<photo>_annotated.jpg`` for each photo: landmarks, bones, handedness and gesture drawn, finger states listed;
- ``human_hand_video_annotated.mp4``: the same on every frame of the video (H.264, plays in browsers);
- ``human_hand_video_landmarks.csv``: the video's landmark table;
- ``robot_side_by_side.mp4`` / ``.png`` (``robot_video``): a simulated robot hand mimicking the person;
- ``demo_summary.json``: what :func:`run_demo` returns.

The video is read and detected once: the live loop (:func:`handsyn.runtime.run_loop`) writes the annotated video,
the table and the robot video from the same pass.

:func:`run_demo` is the whole demo; the CLI is a thin wrapper. ``side_panel`` lets a caller put another picture
(e.g. a simulated robot hand following the person) beside each video frame.
"""
from __future__ import annotations

import functools
import json
import os
from collections.abc import Callable, Sequence
from importlib import resources
from pathlib import Path

import cv2
import numpy as np

from handsyn.atomic import atomic_path, atomic_write_text
from handsyn.capture import HandLandmarkDetector, HandObservation, read_image
from handsyn.capture.frames import Frame
from handsyn.errors import InputError
from handsyn.gestures.choice import DEFAULT_GESTURES, FrameGestureRecognizer, gesture_recognizer
from handsyn.gestures.static_rules import StaticRuleRecognizer
from handsyn.hand import STATE_NAMES
from handsyn.runtime import FrameResult, LoopConfig, run_loop
from handsyn.runtime.stream import ProgressLine
from handsyn.viz import draw_caption, draw_hand

__all__ = ["DEMO_PHOTOS", "DEMO_VIDEO", "media_path", "run_demo", "annotate_hands", "format_summary"]

DEMO_PHOTOS: tuple[str, ...] = ("thumbs_up.jpg", "victory.jpg", "pointing_up.jpg")
DEMO_VIDEO = "human_hand_video.mp4"
_FINGER_SHORT = ("thumb", "index", "middle", "ring", "pinky")
SidePanel = Callable[[Frame, Sequence[HandObservation]], np.ndarray]


def media_path(name: str) -> Path:
    """Path of a bundled demo file (installed package data).

    Raises
    ------
    InputError
        The file is not in the installed package (a broken installation).
    """
    p = Path(str(resources.files("handsyn") / "data" / "media" / name))
    if not p.is_file():
        raise InputError(f"bundled demo file {name} is missing from {p.parent}; reinstall handsyn")
    return p


def _analyse(hands: Sequence[HandObservation], recognizer: FrameGestureRecognizer | None
             ) -> tuple[list[list[int]], list[str]]:
    """Finger states (n, 5) and gestures (the chosen recogniser's; "" for none) of one frame."""
    if not hands:
        return [], []
    lm = np.stack([h.landmarks for h in hands])
    w, h = hands[0].image_width, hands[0].image_height
    states = _rule_recognizer().cues(lm, image_size=(w, h))[:, :5]  # thumb..pinky finger states, the rules' first cues
    if recognizer is None:
        return states.astype(int).tolist(), [""] * len(hands)
    gestures = [str(g) for g in recognizer.predict(lm, (w, h), [x.handedness for x in hands])[0]]
    return states.astype(int).tolist(), gestures


@functools.lru_cache(maxsize=1)
def _rule_recognizer() -> StaticRuleRecognizer:
    return StaticRuleRecognizer()


def _states_text(states: Sequence[int]) -> str:
    return ", ".join(f"{f} {STATE_NAMES[int(s)]}" for f, s in zip(_FINGER_SHORT, states))


def annotate_hands(rgb: np.ndarray, hands: Sequence[HandObservation], gestures: Sequence[str]) -> np.ndarray:
    """Draw every hand with the label ``"<handedness>: <gesture>"``; returns a new image."""
    out = rgb.copy()
    for hand, gesture in zip(hands, gestures):
        out = draw_hand(out, hand.landmarks, f"{hand.handedness}: {gesture}".strip(": "), copy=False)
    return out


def _write_jpeg(path: Path, rgb: np.ndarray) -> None:
    ok, buf = cv2.imencode(".jpg", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, 92])
    if not ok:
        raise InputError(f"{path}: could not encode JPEG")
    with atomic_path(path) as tmp:
        tmp.write_bytes(buf.tobytes())


def _demo_photos(outdir: Path, model_path: str | os.PathLike[str] | None,
                 recognizer: FrameGestureRecognizer | None) -> list[dict]:
    results = []
    with HandLandmarkDetector(model_path, num_hands=2, mode="image") as det:
        for name in DEMO_PHOTOS:
            rgb = read_image(media_path(name))
            hands = det.detect(rgb, frame=0, source=name)
            states, gestures = _analyse(hands, recognizer)
            img = annotate_hands(rgb, hands, gestures)
            lines = [f"{name}: {len(hands)} hand(s)"]
            lines += [f"{h.handedness} {g}: {_states_text(s)}" for h, g, s in zip(hands, gestures, states)]
            img = draw_caption(img, lines, copy=False)
            out = outdir / f"{Path(name).stem}_annotated.jpg"
            _write_jpeg(out, img)
            results.append({"name": name, "hands": len(hands), "handedness": [h.handedness for h in hands],
                            "handedness_score": [round(h.handedness_score, 3) for h in hands],
                            "finger_states": states, "gestures": gestures, "output": str(out)})
    return results


def _demo_video(outdir: Path, model_path: str | os.PathLike[str] | None, max_frames: int | None,
                progress: bool, side_panel: SidePanel | None, recognizer: FrameGestureRecognizer | None,
                robot: str, mapping: str, robot_video: bool) -> dict:
    """The video through the live loop (:func:`handsyn.runtime.run_loop`), once: the annotated person video, the
    landmark table and, with ``robot_video``, the robot side by side in MuJoCo all come from the same pass."""
    src = media_path(DEMO_VIDEO)
    out_video = outdir / f"{Path(DEMO_VIDEO).stem}_annotated.mp4"
    out_table = outdir / f"{Path(DEMO_VIDEO).stem}_landmarks.csv"

    def annotate(frame: Frame, hands: list[HandObservation], res: FrameResult) -> np.ndarray:
        gestures = [res.gesture or ""] * len(hands)       # the loop's recogniser, one hand per frame
        states, _ = _analyse(hands, None)
        img = annotate_hands(frame.rgb, hands, gestures)
        caption = [f"{DEMO_VIDEO}  frame {frame.index}  t = {frame.timestamp_ms / 1000:.2f} s"]
        caption += [f"{h.handedness} {g}: {_states_text(st)}" for h, g, st in zip(hands, gestures, states)]
        if not hands:
            caption.append("no hand")
        img = draw_caption(img, caption, copy=False)
        if side_panel is not None:
            panel = np.asarray(side_panel(frame, hands))
            if panel.dtype != np.uint8 or panel.ndim != 3 or panel.shape[0] != img.shape[0]:
                raise InputError(f"side_panel must return RGB uint8 of height {img.shape[0]},"
                                 f" got {panel.dtype} {panel.shape}")
            img = np.hstack([img, panel])
        return img

    cfg = LoopConfig(source=str(src), robot=robot, mapping=mapping, gestures=recognizer,
                     model_path=None if model_path is None else str(model_path), max_frames=max_frames,
                     drop_frames=False, annotated=out_video, annotate=annotate, landmarks=out_table,
                     render=outdir / "robot_side_by_side.mp4" if robot_video else None,
                     snapshot=outdir / "robot_side_by_side.png" if robot_video else None,
                     progress=ProgressLine() if progress else None)
    report = run_loop(cfg)
    n_frames, n_with, seconds = report["frames"], report["frames_with_hand"], report["seconds"]
    video = {"name": DEMO_VIDEO, "frames": n_frames, "frames_with_hand": n_with,
             "hand_fraction": n_with / n_frames if n_frames else 0.0, "gestures": report["gestures"],
             "seconds": round(seconds, 2), "fps": round(n_frames / seconds, 1) if seconds > 0 else 0.0,
             "output": str(out_video), "landmarks": report["landmarks"]}
    if robot_video:
        video["robot"] = {"robot": report["robot"], "mapping": report["mapping"],
                          "frames": n_frames, "frames_with_hand": n_with,
                          "tracking_error_rad": report.get("tracking_error_rad", {}),
                          "output": str(cfg.render), "still": str(cfg.snapshot)}
    return video


def run_demo(outdir: str | os.PathLike[str] = "demo_out", *, model_path: str | os.PathLike[str] | None = None,
             max_video_frames: int | None = None, progress: bool = False,
             side_panel: SidePanel | None = None, rules: str | None = None,
             gestures: str | os.PathLike[str] | None = None, robot: str = "mitra", mapping: str = "default",
             robot_video: bool = False) -> dict:
    """Run the demo on the bundled media and write annotated pictures and video to ``outdir``.

    The video goes once through the live loop (:func:`handsyn.runtime.run_loop`: landmarks, gesture, synergies,
    ``robot``'s mapping and safety filter), which writes the annotated video and the landmark table and, with
    ``robot_video``, the robot hand mimicking the person in MuJoCo beside them (``robot_side_by_side.mp4`` and
    its middle frame, ``robot_side_by_side.png``).

    Gestures are named by the shipped ``common`` model (thumb_up, victory, pointing_up, ...), or by the
    recogniser ``gestures`` names (``asl-rules``, the paper's finger-state rules; ``none``; a model file); finger
    states are always listed.

    Parameters
    ----------
    outdir : path-like
        Output folder (created).
    model_path : path-like, optional
        Hand landmarker model (see :func:`handsyn.capture.resolve_model_path`).
    max_video_frames : int, optional
        Process only the first frames of the video (quick look); default all 621.
    progress : bool
        tqdm progress bar on stderr for the video.
    side_panel : callable, optional
        ``side_panel(frame, hands) -> RGB uint8 (H, W2, 3)`` with the video's height, placed right of each
        annotated frame.
    rules : {"asl"} or None
        The older spelling of ``gestures="asl-rules"``.
    gestures : str or path, optional
        A ``--gestures`` value (:func:`handsyn.gestures.choice.gesture_recognizer`); default ``common``.
    robot, mapping : str
        The robot hand the loop commands and its mapping (``default``: the robot's own).
    robot_video : bool
        Also simulate and render the robot beside the person.

    Returns
    -------
    dict
        ``{"outdir", "images": [per photo: name, hands, handedness, handedness_score, finger_states (n, 5),
        gestures, output], "video": {name, frames, frames_with_hand, hand_fraction, gestures (name -> frames
        with a hand), seconds, fps, output, landmarks, and with ``robot_video`` robot: {robot, mapping, frames,
        frames_with_hand, tracking_error_rad, output, still}}, "summary"}``; also written to
        ``outdir/demo_summary.json``.
    """
    if max_video_frames is not None and max_video_frames < 1:
        raise InputError(f"max_video_frames must be >= 1, got {max_video_frames}")
    if rules not in (None, "asl"):
        raise InputError(f"unknown rule set {rules!r}; known: asl")
    if rules is not None and gestures not in (None, "asl-rules"):
        raise InputError(f"rules={rules!r} and gestures={gestures!r}: give one")
    choice = "asl-rules" if rules is not None else (DEFAULT_GESTURES if gestures is None else str(gestures))
    recognizer = gesture_recognizer(choice)
    out = Path(outdir)
    if out.exists() and not out.is_dir():
        raise InputError(f"{out}: exists and is not a folder")
    out.mkdir(parents=True, exist_ok=True)
    result = {"outdir": str(out), "images": _demo_photos(out, model_path, recognizer),
              "video": _demo_video(out, model_path, max_video_frames, progress, side_panel, recognizer, robot,
                                   mapping, robot_video),
              "recognizer": "none" if recognizer is None else recognizer.name}
    result["summary"] = str(out / "demo_summary.json")
    atomic_write_text(out / "demo_summary.json", json.dumps(result, indent=2) + "\n")
    return result


def format_summary(result: dict) -> str:
    """The demo's result as a plain-text table for the terminal."""
    rows = [("input", "hands", "handedness", f"gesture ({result.get('recognizer', 'common')})", "output")]
    for im in result["images"]:
        rows.append((im["name"], str(im["hands"]), ", ".join(im["handedness"]) or "-",
                     ", ".join(im["gestures"]) or "-", Path(im["output"]).name))
    v = result["video"]
    top = ", ".join(f"{g}: {n}" for g, n in list(v["gestures"].items())[:4]) or "-"
    rows.append((v["name"], f"{v['frames_with_hand']}/{v['frames']} frames", "", top, Path(v["output"]).name))
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    lines = ["  ".join(c.ljust(w) for c, w in zip(r, widths)).rstrip() for r in rows]
    lines.insert(1, "  ".join("-" * w for w in widths))
    lines.append("")
    lines.append(f"video: {100 * v['hand_fraction']:.1f} % of frames with a hand, {v['fps']} frames/s processed"
                 f" ({v['seconds']} s); outputs in {result['outdir']}")
    return "\n".join(lines)
