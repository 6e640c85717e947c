"""Drawing landmarks on images and writing browser-playable MP4 files."""
from __future__ import annotations

import imageio_ffmpeg
import numpy as np
import pytest

from handsyn.errors import InputError
from handsyn.hand_topology import HAND_CONNECTIONS
from handsyn.viz import FINGER_COLORS, VideoWriter, draw_caption, draw_hand, landmarks_to_pixels


def _open_hand() -> np.ndarray:
    """A flat open hand in normalised image coordinates, shape (21, 3): five straight rays from the wrist."""
    lm = np.zeros((21, 3))
    lm[0] = (0.5, 0.85, 0.0)
    for digit, angle in enumerate((-60, -25, -5, 15, 35)):  # degrees from vertical, thumb first
        direction = np.array([np.sin(np.radians(angle)), -np.cos(np.radians(angle))])
        for k, r in enumerate((0.15, 0.3, 0.4, 0.48)):
            lm[1 + 4 * digit + k, :2] = lm[0, :2] + r * direction * np.array([0.66, 1.0])
    return lm


def test_draw_hand_marks_joints_and_bones_and_keeps_input():
    img = np.zeros((200, 300, 3), np.uint8)
    lm = _open_hand()
    out = draw_hand(img, lm, "Right: 5")
    assert out.shape == img.shape and out.dtype == np.uint8
    assert not img.any()  # input untouched
    px = np.round(landmarks_to_pixels(lm, 300, 200)).astype(int)
    tip = px[8]  # index fingertip: drawn in the index colour
    assert tuple(out[tip[1], tip[0]]) == FINGER_COLORS["index"]
    a, b = HAND_CONNECTIONS[5]  # (5, 6), an index bone: its midpoint is painted
    mid = np.round((px[a] + px[b]) / 2).astype(int)
    assert out[mid[1], mid[0]].any()
    # the label box sits above the hand
    top = px[:, 1].min()
    assert out[: top - 2].any()
    assert not draw_hand(img, lm)[: top - 8].any()  # no label, nothing above


def test_draw_hand_skips_nan_hand_and_rejects_bad_shapes():
    img = np.zeros((50, 50, 3), np.uint8)
    lm = _open_hand()
    lm[3] = np.nan
    assert not draw_hand(img, lm, "x").any()
    with pytest.raises(InputError, match=r"expected landmarks of shape \(21, 2\|3\), got \(20, 3\)"):
        draw_hand(img, np.zeros((20, 3)))
    with pytest.raises(InputError, match="RGB uint8"):
        draw_hand(img.astype(float), _open_hand())
    pixels = landmarks_to_pixels(_open_hand(), 50, 50)
    assert np.array_equal(draw_hand(img, pixels, normalized=False), draw_hand(img, _open_hand()))


def test_draw_caption_darkens_band_and_writes_text():
    img = np.full((120, 400, 3), 200, np.uint8)
    out = draw_caption(img, ["line one", "line two"])
    assert (out[2, 2] < 100).all()            # darkened band top-left
    assert (out[110, 390] == 200).all()       # rest untouched
    assert (out[:60, :100] == 255).any()      # white text


def test_video_writer_h264_yuv420p_odd_size(tmp_path):
    path = tmp_path / "clip.mp4"
    with VideoWriter(path, fps=12) as vw:
        for i in range(15):
            vw.write(np.full((47, 65, 3), 10 * i, np.uint8))
    assert vw.frames_written == 15
    reader = imageio_ffmpeg.read_frames(str(path))
    meta = next(reader)
    frames = [np.frombuffer(f, np.uint8).reshape(48, 66, 3) for f in reader]
    assert meta["codec"] == "h264" and meta["pix_fmt"].startswith("yuv420p")
    assert meta["fps"] == pytest.approx(12) and meta["size"] == (66, 48)  # padded to even, not scaled
    assert len(frames) == 15
    assert abs(int(frames[-1][10, 10, 0]) - 140) < 6  # content survives compression
    assert [p.name for p in tmp_path.iterdir()] == ["clip.mp4"]  # no temp files left


def test_video_writer_leaves_nothing_on_error(tmp_path):
    path = tmp_path / "broken.mp4"
    with pytest.raises(InputError, match="all frames must have one size"):
        with VideoWriter(path, fps=10) as vw:
            vw.write(np.zeros((32, 32, 3), np.uint8))
            vw.write(np.zeros((16, 16, 3), np.uint8))
    assert list(tmp_path.iterdir()) == []
    old = tmp_path / "old.mp4"
    old.write_bytes(b"previous video")
    with pytest.raises(RuntimeError):
        with VideoWriter(old, fps=10) as vw:
            vw.write(np.zeros((32, 32, 3), np.uint8))
            raise RuntimeError("crash half-way")
    assert old.read_bytes() == b"previous video"  # replaced only when complete
    with pytest.raises(InputError, match="must end in .mp4"):
        VideoWriter(tmp_path / "x.avi")
