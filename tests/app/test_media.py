"""Frame sinks: PNG sequences and video files, and what a failed render leaves on disk."""

from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from app.media import PngSequence, VideoFile, is_video, open_sink
from geometry.errors import DualPoseError


def decode_video(path: Path) -> tuple[dict, np.ndarray]:
    """A video's metadata and ``(n, h, w, 3)`` RGB frames, decoded by the ffmpeg binary.

    The metadata comes from imageio-ffmpeg's reader, closed right after it (read to the end,
    that reader leaves its pipes open); the frames from one ``ffmpeg -f rawvideo`` run.
    """
    import imageio_ffmpeg

    reader = imageio_ffmpeg.read_frames(str(path))
    meta = next(reader)
    reader.close()
    w, h = meta["size"]
    raw = subprocess.run(
        [imageio_ffmpeg.get_ffmpeg_exe(), "-v", "error", "-i", str(path), "-f", "rawvideo",
         "-pix_fmt", "rgb24", "-"], capture_output=True, check=True, timeout=60).stdout
    return meta, np.frombuffer(raw, np.uint8).reshape(-1, h, w, 3)


def _frame(i: int, w: int = 65, h: int = 47) -> np.ndarray:
    img = np.zeros((h, w, 3), dtype=np.uint8)
    img[:, : 4 * i + 4] = (220, 120, 30)
    return img


def test_open_sink_picks_the_kind_from_the_name(tmp_path: Path) -> None:
    assert is_video("a.MP4") and is_video("b.webm") and not is_video("frames")
    assert isinstance(open_sink(tmp_path / "frames", fps=24), PngSequence)
    sink = open_sink(tmp_path / "walk.mkv", fps=24)
    assert isinstance(sink, VideoFile)
    sink.abort()
    assert list(tmp_path.iterdir()) == [tmp_path / "frames"]


def test_png_sequence_writes_exact_pixels(tmp_path: Path) -> None:
    sink = PngSequence(tmp_path / "out", digits=5)
    for i in (3, 4):
        sink.write(i, _frame(i))
    files = sink.close()
    assert [f.name for f in files] == ["frame_00003.png", "frame_00004.png"]
    np.testing.assert_array_equal(np.asarray(Image.open(files[1])), _frame(4))
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == [f.name for f in files]


@pytest.mark.parametrize("suffix", [".mp4", ".webm"])
def test_video_of_odd_size_decodes_to_the_frames(tmp_path: Path, suffix: str) -> None:
    path = tmp_path / f"clip{suffix}"
    sink = VideoFile(path, fps=10)
    for i in range(8):
        sink.write(i, _frame(i))
    assert sink.close() == [path]
    meta, frames = decode_video(path)
    assert meta["fps"] == pytest.approx(10.0)
    assert meta["size"] == (66, 48)  # padded to even sizes by one black column and row
    assert frames.shape == (8, 48, 66, 3)
    for i, got in enumerate(frames):
        want = _frame(i)
        assert np.abs(got[:47, :65].astype(int) - want).mean() < 6.0
        assert got[47:, :].mean() < 12 and got[:, 65:].mean() < 12  # the padding is black


def test_a_failed_video_leaves_the_old_file_and_no_litter(tmp_path: Path) -> None:
    path = tmp_path / "walk.mp4"
    path.write_bytes(b"the previous render")
    sink = VideoFile(path, fps=24)
    sink.write(1, _frame(1))
    with pytest.raises(DualPoseError, match="changed size"):
        sink.write(2, _frame(2, w=80))
    sink.abort()
    assert path.read_bytes() == b"the previous render"
    assert [p.name for p in tmp_path.iterdir()] == ["walk.mp4"]
    # a render with no frame at all writes nothing either
    empty = VideoFile(tmp_path / "empty.mp4", fps=24)
    with pytest.raises(DualPoseError, match="no frames"):
        empty.close()
    assert [p.name for p in tmp_path.iterdir()] == ["walk.mp4"]


def test_bad_video_outputs_are_clear_errors(tmp_path: Path) -> None:
    with pytest.raises(DualPoseError, match="does not exist"):
        VideoFile(tmp_path / "missing" / "a.mp4", fps=24)
    with pytest.raises(DualPoseError, match="frame rate"):
        VideoFile(tmp_path / "a.mp4", fps=0)
    with pytest.raises(DualPoseError, match="unknown video format"):
        VideoFile(tmp_path / "a.avi", fps=24)
    with pytest.raises(DualPoseError, match=r"\(h, w, 3\) uint8"):
        PngSequence(tmp_path / "f").write(1, np.zeros((4, 4), dtype=np.float32))
