"""``dualpose render``: PNG frames or a video of a project's animation, off screen, clear errors."""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from app.cli import main
from app.core.render import frame_poses
from app.document.project_io import save_project
from geometry.animation import pose_at
from geometry.deform import Method
from tests.app.test_media import decode_video
from tests.app.test_project_io import make_state


def _image(path: Path) -> np.ndarray:
    return np.asarray(Image.open(path).convert("RGB")).astype(np.int64)


def test_render_writes_one_png_per_frame_of_the_posed_mesh(tmp_path: Path,
                                                           capsys: pytest.CaptureFixture) -> None:
    state = make_state()
    proj = save_project(tmp_path / "tube.dualpose", state)
    out = tmp_path / "frames"
    assert main(["render", str(proj), "-o", str(out), "--size", "96x72", "--start", "10",
                 "--end", "13"]) == 0
    assert "4 frames (10..13) at 96x72" in capsys.readouterr().out
    files = sorted(out.glob("*.png"))
    assert [f.name for f in files] == [f"frame_{k:04d}.png" for k in (10, 11, 12, 13)]
    imgs = [_image(f) for f in files]
    assert all(i.shape == (72, 96, 3) for i in imgs)
    assert all(i.std() > 5.0 for i in imgs)  # the tube is there, not a blank background
    # the tube moves between frames (interpolated keys), so consecutive frames differ
    assert all(np.abs(a - b).sum() > 0 for a, b in itertools.pairwise(imgs))
    # the same frame renders the same picture
    again = tmp_path / "again"
    assert main(["render", str(proj), "-o", str(again), "--size", "96x72", "--start", "12",
                 "--end", "12"]) == 0
    assert np.abs(_image(again / "frame_0012.png") - imgs[2]).max() <= 1


def test_frame_poses_are_the_interpolated_keys() -> None:
    state = make_state()
    frames = np.array([1.0, 5.0, 12.0, 20.0, 40.0])
    got = frame_poses(state, frames)
    keys = state.keys
    for f, pose in zip(frames, got, strict=True):
        want = pose_at([k for k, _ in keys], [kp.pose for _, kp in keys],
                       [kp.easing for _, kp in keys], f)
        assert pose.equals(want, atol=1e-12)


def test_render_errors_are_one_clear_line(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    assert main(["render", str(tmp_path / "none.dualpose"), "-o", str(tmp_path / "f")]) == 2
    assert "none.dualpose" in capsys.readouterr().err
    proj = save_project(tmp_path / "tube.dualpose", make_state())
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    assert main(["render", str(proj), "-o", str(blocker / "sub")]) == 2
    assert "cannot create the output folder" in capsys.readouterr().err
    assert main(["render", str(proj), "-o", str(tmp_path / "f"), "--size", "big"]) == 2
    assert "--size must look like" in capsys.readouterr().err


def test_render_to_a_video_file_that_ffmpeg_reads_back(tmp_path: Path,
                                                       capsys: pytest.CaptureFixture) -> None:
    proj = save_project(tmp_path / "tube.dualpose", make_state())
    pngs = tmp_path / "frames"
    assert main(["render", str(proj), "-o", str(pngs), "--size", "96x72", "--start", "10",
                 "--end", "15"]) == 0
    video = tmp_path / "tube.mp4"
    assert main(["render", str(proj), "-o", str(video), "--size", "96x72", "--start", "10",
                 "--end", "15", "--fps", "12"]) == 0
    assert "6 frames (10..15)" in capsys.readouterr().out
    meta, frames = decode_video(video)
    frames = frames.astype(np.int64)
    assert meta["size"] == (96, 72) and meta["fps"] == pytest.approx(12.0)
    assert len(frames) == 6
    # each video frame is the PNG of the same frame, up to the codec's loss
    for frame, png in zip(frames, sorted(pngs.glob("*.png")), strict=True):
        assert np.abs(frame - _image(png)).mean() < 4.0
    # and the frames are not all the same picture
    assert np.abs(frames[0] - frames[-1]).mean() > 1.0
    assert not list(tmp_path.glob(".tube.*"))  # no temporary file left behind


def test_render_uses_the_projects_deformation_method(tmp_path: Path) -> None:
    state = make_state()
    assert state.smoothing.method == Method.DUAL_RESOLUTION
    proj = save_project(tmp_path / "tube.dualpose", state)
    common = ["--size", "96x72", "--start", "12", "--end", "12"]
    pictures = {}
    for name, extra in (("project", []), ("again", []), ("lbs", ["--method", "LBS"]),
                        ("taubin", ["--method", "TAUBIN_FULL"])):
        assert main(["render", str(proj), "-o", str(tmp_path / name), *common, *extra]) == 0
        pictures[name] = _image(tmp_path / name / "frame_0012.png")
    assert np.abs(pictures["project"] - pictures["again"]).max() <= 1  # deterministic
    # the smoothed methods draw a different surface from plain skinning at a posed key
    assert np.abs(pictures["project"] - pictures["lbs"]).mean() > 0.05
    assert np.abs(pictures["taubin"] - pictures["lbs"]).mean() > 0.05


@pytest.mark.parametrize("size", [(960, 720), (400, 900)])
def test_the_default_camera_is_home_for_the_projects_orientation(size) -> None:
    from dataclasses import replace

    from app.core.render import default_view
    from geometry.camera import CameraState
    from geometry.mesh import TriMesh
    from geometry.orientation import Orientation

    state = make_state()
    # the tube (3 tall along Y) laid down along X and said to stand along -X, facing +Z
    v = state.mesh.vertices[:, [1, 0, 2]]
    state = replace(state, mesh=TriMesh(v, state.mesh.faces), view=None,
                    orientation=Orientation("-x", "+z"))
    position, focal, up = default_view(state, size)
    np.testing.assert_allclose(up, [-1.0, 0.0, 0.0])
    cam = CameraState(position, focal, up, 30.0, *size)
    lo, hi = state.mesh.bounds
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                        for z in (lo[2], hi[2])])
    px = cam.project(corners)
    assert np.all((px >= 0) & (px <= size))
    assert np.subtract(position, focal)[2] > 0  # in front: the side it faces
