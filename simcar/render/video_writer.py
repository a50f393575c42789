"""H.264 MP4 writer: RGB frames piped to imageio-ffmpeg's bundled ffmpeg.

The file is H.264, yuv420p, with the index at the front (`+faststart`), so
it plays in a browser. Frames go through a pipe and never touch the disk as
images. The video is written to a hidden temporary name beside the output
and renamed when complete; on any error, or Ctrl-C, the temporary file is
removed, so a failed render leaves no partial MP4.
"""
from __future__ import annotations

import os
from pathlib import Path

import imageio_ffmpeg
import numpy as np

from simcar.errors import SimcarError

X264_PRESET = "veryfast"
X264_CRF = 23


class H264Writer:
    """Context manager: `with H264Writer(path, (w, h), fps) as video: video.write(frame)`."""

    def __init__(self, path: str | Path, size_px: tuple[int, int], fps: float) -> None:
        self.path = Path(path)
        self.size_px = size_px
        self.fps = fps
        self.tmp = self.path.parent / f".{self.path.stem}.{os.getpid()}.tmp.mp4"
        self.frames = 0
        self._gen = None

    def __enter__(self) -> "H264Writer":
        self._gen = imageio_ffmpeg.write_frames(
            str(self.tmp), self.size_px, fps=self.fps, codec="libx264", pix_fmt_in="rgb24",
            pix_fmt_out="yuv420p", quality=None, macro_block_size=1, ffmpeg_log_level="error",
            output_params=["-preset", X264_PRESET, "-crf", str(X264_CRF), "-movflags", "+faststart"])
        try:
            self._gen.send(None)
        except BaseException:
            self._discard()
            raise
        return self

    def write(self, frame: np.ndarray) -> None:
        """Append one (H, W, 3) uint8 C-contiguous frame."""
        try:
            self._gen.send(frame)
        except OSError as exc:
            raise SimcarError(f"ffmpeg stopped while writing {self.path} "
                              f"({str(exc).splitlines()[0]}); is the disk full?") from None
        self.frames += 1

    def _discard(self) -> None:
        try:
            if self._gen is not None:
                self._gen.close()
        finally:
            self.tmp.unlink(missing_ok=True)

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is not None:
            self._discard()
            return
        try:
            self._gen.close()
        except BaseException:
            self.tmp.unlink(missing_ok=True)
            raise
        if self.frames == 0 or not self.tmp.is_file() or self.tmp.stat().st_size == 0:
            self.tmp.unlink(missing_ok=True)
            raise SimcarError(f"ffmpeg wrote no video for {self.path}")
        try:
            os.replace(self.tmp, self.path)
        except OSError as exc:
            self.tmp.unlink(missing_ok=True)
            raise SimcarError(f"cannot write {self.path} ({exc.strerror}); choose a writable -o") from None
