"""Where rendered frames go: a PNG sequence in a folder, or one video file.

Both the window (File > Render Animation) and ``dualpose render`` draw frames as ``(h, w, 3)``
``uint8`` RGB arrays and hand them to a :class:`FrameSink` made by :func:`open_sink`, which picks
the kind from the output's name: a known video suffix (``.mp4``, ``.mkv``, ``.mov``, ``.webm``)
writes a video through the ``imageio-ffmpeg`` package (which brings its own ffmpeg
binary on Linux, Windows and macOS), anything else is a folder of ``frame_NNNN.png``.

Nothing on disk is damaged by a failed or cancelled render: a video is written to a hidden
temporary file beside the target and renamed over it only when the last frame is in; PNG frames
are each written to a temporary name and renamed, so a frame file is never half-written (both
through :mod:`geometry.atomic`, the writer of every file the program makes).

No Qt and no VTK here, so the command line and the tests use it as they are.
"""

from __future__ import annotations

import io
import logging
from collections.abc import Generator
from pathlib import Path
from typing import Protocol

import numpy as np

from geometry.atomic import atomic_path, write_atomic
from geometry.errors import DualPoseError

logger = logging.getLogger(__name__)

#: video suffix -> (ffmpeg codec, output pixel format)
VIDEO_FORMATS: dict[str, tuple[str, str]] = {
    ".mp4": ("libx264", "yuv420p"),
    ".mkv": ("libx264", "yuv420p"),
    ".mov": ("libx264", "yuv420p"),
    ".webm": ("libvpx-vp9", "yuv420p"),
}


def is_video(path: str | Path) -> bool:
    """Whether ``path`` names a video file (by its suffix) rather than a folder of frames."""
    return Path(path).suffix.lower() in VIDEO_FORMATS


class FrameSink(Protocol):
    """Receives the frames of one render in order."""

    #: what the render produced so far, for messages ("frame_0007.png", "walk.mp4")
    target: Path

    def write(self, frame: int, image: np.ndarray) -> None:
        """Add the picture of timeline frame ``frame``: ``(h, w, 3)`` uint8 RGB."""

    def close(self) -> list[Path]:
        """Finish; returns the files written."""

    def abort(self) -> None:
        """Stop and leave the disk as it was before the render (frames already written stay)."""


def _check_image(image: np.ndarray, size: tuple[int, int] | None) -> np.ndarray:
    img = np.asarray(image)
    if img.ndim != 3 or img.shape[2] not in (3, 4) or img.dtype != np.uint8:
        raise DualPoseError(f"a rendered frame must be (h, w, 3) uint8, got {img.shape} "
                            f"{img.dtype}")
    img = np.ascontiguousarray(img[:, :, :3])
    if size is not None and (img.shape[1], img.shape[0]) != size:
        raise DualPoseError(f"the frames changed size during the render ({size[0]}x{size[1]} "
                            f"-> {img.shape[1]}x{img.shape[0]}): keep the window's size fixed")
    return img


class PngSequence:
    """``frame_NNNN.png`` files in a folder (created if missing)."""

    def __init__(self, folder: str | Path, *, digits: int = 4) -> None:
        from PIL import Image  # Pillow comes with pyvista

        self._image = Image
        self.target = Path(folder)
        self.digits = digits
        self.written: list[Path] = []
        try:
            self.target.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise DualPoseError(f"cannot create the output folder {self.target}: "
                                f"{exc.strerror or exc}") from None

    def write(self, frame: int, image: np.ndarray) -> None:
        img = _check_image(image, None)
        path = self.target / f"frame_{int(frame):0{self.digits}d}.png"
        buf = io.BytesIO()
        self._image.fromarray(img, "RGB").save(buf, format="PNG")
        write_atomic(path, buf.getvalue(),
                     hint="; check that the folder is writable and the disk is not full")
        self.written.append(path)

    def close(self) -> list[Path]:
        return list(self.written)

    def abort(self) -> None:
        pass


class VideoFile:
    """One video file, encoded by ffmpeg (from ``imageio-ffmpeg``) as the frames arrive.

    Odd widths and heights are padded by one black row or column, since the usual 4:2:0 video
    formats need even sizes; the file appears at ``path`` only after :meth:`close`.
    """

    def __init__(self, path: str | Path, *, fps: float, quality: float = 8.0) -> None:
        self.target = Path(path)
        suffix = self.target.suffix.lower()
        if suffix not in VIDEO_FORMATS:
            raise DualPoseError(f"{self.target.name}: unknown video format; use one of "
                                f"{', '.join(VIDEO_FORMATS)}")
        if not (0.1 <= fps <= 240.0):
            raise DualPoseError(f"a video needs a frame rate between 0.1 and 240, got {fps:g}")
        self.fps = float(fps)
        self.quality = quality
        self.codec, self.pix_fmt = VIDEO_FORMATS[suffix]
        folder = self.target.parent
        if not folder.is_dir():
            raise DualPoseError(f"cannot write {self.target}: the folder {folder} does not exist")
        # ffmpeg picks the container by the name's suffix: the temporary ends in it too
        self._file = atomic_path(self.target, suffix=suffix,
                                 hint="; check that the folder is writable and the disk is "
                                      "not full")
        self._tmp = self._file.__enter__()
        self._size: tuple[int, int] | None = None
        self._padded: tuple[int, int] | None = None
        self._gen: Generator[None, bytes | None, None] | None = None
        self.frames = 0

    def _open(self, w: int, h: int) -> None:
        import imageio_ffmpeg

        self._size = (w, h)
        pw, ph = w + w % 2, h + h % 2  # 4:2:0 chroma needs even sizes
        self._padded = (pw, ph)
        self._gen = imageio_ffmpeg.write_frames(
            str(self._tmp), (pw, ph), fps=self.fps, codec=self.codec, pix_fmt_out=self.pix_fmt,
            quality=self.quality, macro_block_size=1, ffmpeg_log_level="error")
        self._gen.send(None)

    def write(self, frame: int, image: np.ndarray) -> None:
        img = _check_image(image, self._size)
        if self._gen is None:
            self._open(img.shape[1], img.shape[0])
        assert self._padded is not None and self._gen is not None
        pw, ph = self._padded
        if (img.shape[1], img.shape[0]) != (pw, ph):
            pad = np.zeros((ph, pw, 3), dtype=np.uint8)
            pad[: img.shape[0], : img.shape[1]] = img
            img = pad
        try:
            self._gen.send(img.tobytes())
        except (OSError, RuntimeError) as exc:
            self.abort()
            logger.debug("the video encoder stopped", exc_info=True)
            raise DualPoseError(f"cannot write {self.target}: the video encoder stopped "
                                f"({_first_line(exc)}); check the disk space") from None
        self.frames += 1

    def close(self) -> list[Path]:
        if self._gen is None:
            self.abort()
            raise DualPoseError(f"{self.target.name}: no frames were rendered, so no video "
                                "was written")
        try:
            self._gen.close()
        except (OSError, RuntimeError) as exc:
            self.abort()
            logger.debug("the video encoder failed", exc_info=True)
            raise DualPoseError(f"cannot write {self.target}: {_first_line(exc)}") from None
        self._gen = None
        self._file.__exit__(None, None, None)  # fsync, rename; a DualPoseError if refused
        return [self.target]

    def abort(self) -> None:
        gen, self._gen = self._gen, None
        if gen is not None:
            try:
                gen.close()
            except (OSError, RuntimeError):
                logger.debug("the video encoder ended with an error while aborting",
                             exc_info=True)
        if self._tmp.exists():
            stop = DualPoseError("aborted")
            self._file.__exit__(DualPoseError, stop, None)  # removes the temporary


def _first_line(exc: BaseException) -> str:
    """The first line of an encoder error: imageio-ffmpeg appends ffmpeg's whole log to it."""
    text = str(exc).strip()
    return text.splitlines()[0] if text else exc.__class__.__name__


def open_sink(output: str | Path, *, fps: float, digits: int = 4) -> FrameSink:
    """A :class:`VideoFile` when ``output`` has a video suffix, else a :class:`PngSequence`.

    Raises
    ------
    DualPoseError
        When the folder cannot be created or the video cannot be started there.
    """
    if is_video(output):
        return VideoFile(output, fps=fps)
    return PngSequence(output, digits=digits)
