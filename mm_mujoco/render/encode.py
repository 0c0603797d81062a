"""Writing the video files: H.264 through ffmpeg, PNG stills; complete files only (the encoding
half of :mod:`mm_mujoco.render.video`)."""

from __future__ import annotations

import os
import queue
import threading
from pathlib import Path

import numpy as np

from mm_mujoco.errors import RenderError
from mm_mujoco.runs.rundir import atomic_file, temporary_name

# ultrafast: the cheapest H.264 encoding leaves the CPU to llvmpipe (paper video: 2 MB, 24 s of 720p)
X264 = ["-preset", "ultrafast", "-crf", "20", "-movflags", "+faststart"]
_QUEUE_FRAMES = 8  # frames buffered between the renderer and each encoder


class Mp4Writer:
    """H.264/yuv420p mp4 through imageio-ffmpeg's ffmpeg, fed by a thread from a bounded queue.

    Frames arrive bottom row first (as ``mjr_readPixels`` gives them); ffmpeg flips them. The file
    is written under a temporary name: :meth:`close` moves it into place, :meth:`abort` removes it.
    """

    def __init__(self, path: Path, size: tuple[int, int], fps: int) -> None:
        import imageio_ffmpeg

        self.path = path
        self._tmp = temporary_name(path)  # renamed to path once complete
        self._writer = imageio_ffmpeg.write_frames(
            str(self._tmp),
            size,
            fps=fps,
            codec="libx264",
            pix_fmt_out="yuv420p",
            quality=None,
            macro_block_size=2,
            ffmpeg_log_level="error",
            output_params=["-vf", "vflip", *X264],
        )
        self._writer.send(None)  # starts ffmpeg
        self._queue: queue.Queue[np.ndarray | None] = queue.Queue(maxsize=_QUEUE_FRAMES)
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._drain, name=f"mp4:{path.name}", daemon=True)
        self._thread.start()
        self._closed = False
        self.frames = 0

    def _drain(self) -> None:
        while (frame := self._queue.get()) is not None:
            if self._error is None:
                try:
                    self._writer.send(frame)
                except BaseException as exc:  # noqa: BLE001 — re-raised in the caller's thread
                    self._error = exc

    def write(self, frame: np.ndarray, repeat: int = 1) -> None:
        if self._error is not None:
            raise RenderError(f"video: ffmpeg failed writing {self.path.name}: {self._error}")
        for _ in range(repeat):
            self._queue.put(frame)
        self.frames += repeat

    def _finish(self) -> None:
        self._closed = True
        self._queue.put(None)
        self._thread.join()
        try:
            self._writer.close()
        except Exception as exc:  # noqa: BLE001
            self._error = self._error or exc

    def close(self) -> Path:
        """Flush the queue, finish the file and move it into place; RenderError if ffmpeg failed."""
        if not self._closed:
            self._finish()
            if self._error is None:
                os.replace(self._tmp, self.path)
        if self._error is not None:
            self._tmp.unlink(missing_ok=True)
            raise RenderError(f"video: ffmpeg failed writing {self.path.name}: {self._error}")
        return self.path

    def abort(self) -> None:
        """Stop ffmpeg and remove the partial file (after an error or an interrupt)."""
        if not self._closed:
            self._finish()
        self._tmp.unlink(missing_ok=True)


def write_png(path: Path, image: np.ndarray) -> Path:
    import imageio.v3 as iio

    with atomic_file(path) as tmp:
        iio.imwrite(tmp, image)
    return path
