"""Write MP4 videos that browsers play: H.264, yuv420p, ``+faststart``, written atomically.

Frames go to an FFmpeg process (the binary bundled with ``imageio-ffmpeg``) writing a temporary file beside the
destination; the file is renamed onto the destination only when the video is complete, so an error or Ctrl-C
never leaves a half-written video.
"""
from __future__ import annotations

import contextlib
import math
import os
from pathlib import Path
from types import TracebackType

import numpy as np

from handsyn.atomic import atomic_path
from handsyn.errors import InputError

__all__ = ["VideoWriter"]


def _h264_codec() -> str:
    from imageio_ffmpeg._io import get_first_available_h264_encoder
    # libx264 is in imageio-ffmpeg's static build; another H.264 encoder (openh264, ...) is the fallback
    return get_first_available_h264_encoder()


class VideoWriter:
    """Write RGB frames to an H.264 MP4 file.

    Parameters
    ----------
    path : path-like
        Destination ``.mp4`` (replaced only once the new video is complete).
    fps : float
        Frame rate stored in the file.
    quality : float
        1 (smallest) .. 10 (best); imageio-ffmpeg's scale, mapped to x264's CRF.
    audio : path-like, optional
        A sound file (e.g. WAV) muxed into the video as AAC.

    Notes
    -----
    yuv420p needs even width and height: odd frames are padded by one black row/column on the bottom/right
    (never rescaled). All frames must have the size of the first one.

    Examples
    --------
    >>> with VideoWriter("out.mp4", fps=30) as vw:            # doctest: +SKIP
    ...     for rgb in frames:
    ...         vw.write(rgb)
    """

    def __init__(self, path: str | os.PathLike[str], fps: float = 30.0, quality: float = 7.0,
                 audio: str | os.PathLike[str] | None = None) -> None:
        self.path = Path(path)
        self.audio = None if audio is None else Path(audio)
        if self.audio is not None and not self.audio.is_file():
            raise InputError(f"{self.audio}: no such sound file to put in {self.path}")
        if self.path.suffix.lower() != ".mp4":
            raise InputError(f"{self.path}: video output must end in .mp4")
        if not (isinstance(fps, (int, float)) and math.isfinite(fps) and fps > 0):
            raise InputError(f"fps must be a positive number, got {fps!r}")
        if not 1 <= quality <= 10:
            raise InputError(f"quality must be between 1 and 10, got {quality}")
        self.fps = float(fps)
        self.quality = float(quality)
        self.frames_written = 0
        self.size: tuple[int, int] | None = None  # (width, height) of the input frames
        self._stack: contextlib.ExitStack | None = None
        self._tmp: Path | None = None
        self._gen = None
        self._padded: tuple[int, int] | None = None

    def __enter__(self) -> VideoWriter:
        self._stack = contextlib.ExitStack()
        self._tmp = self._stack.enter_context(atomic_path(self.path, suffix=".mp4"))
        return self

    def _start(self, width: int, height: int) -> None:
        import imageio_ffmpeg
        self.size = (width, height)
        self._padded = (width + width % 2, height + height % 2)
        self._gen = imageio_ffmpeg.write_frames(
            str(self._tmp), self._padded, fps=self.fps, quality=self.quality, codec=_h264_codec(),
            pix_fmt_in="rgb24", pix_fmt_out="yuv420p", macro_block_size=2,
            output_params=["-movflags", "+faststart"],
            audio_path=None if self.audio is None else str(self.audio),
            audio_codec=None if self.audio is None else "aac")
        self._gen.send(None)

    def write(self, rgb: np.ndarray) -> None:
        """Append one frame, RGB uint8 of shape (H, W, 3)."""
        if self._stack is None:
            raise InputError("VideoWriter must be used as a context manager (with VideoWriter(...) as vw:)")
        img = np.asarray(rgb)
        if img.dtype != np.uint8 or img.ndim != 3 or img.shape[2] != 3:
            raise InputError(f"video frame must be RGB uint8 of shape (H, W, 3), got {img.dtype} {img.shape}")
        h, w = img.shape[:2]
        if self._gen is None:
            self._start(w, h)
        elif (w, h) != self.size:
            raise InputError(f"video frame {self.frames_written} is {w}x{h}, but the video is"
                             f" {self.size[0]}x{self.size[1]} (all frames must have one size)")
        pw, ph = self._padded  # type: ignore[misc]
        if (pw, ph) != (w, h):
            img = np.pad(img, ((0, ph - h), (0, pw - w), (0, 0)))
        self._gen.send(np.ascontiguousarray(img))
        self.frames_written += 1

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        stack, self._stack = self._stack, None
        gen, self._gen = self._gen, None
        try:
            if gen is not None:
                gen.close()  # waits for FFmpeg to finish the file
            if exc_type is None and self.frames_written == 0:
                raise InputError(f"{self.path}: no frames were written, so no video was made")
        except BaseException as err:
            if stack is not None:
                stack.__exit__(type(err), err, err.__traceback__)  # removes the temporary file
            raise
        if stack is not None:
            stack.__exit__(exc_type, exc, tb)
