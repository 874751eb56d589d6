"""``dualpose render PROJECT -o frames/`` (or ``-o walk.mp4``): the project's animation.

Renders without a display (an off-screen VTK window: EGL or Mesa) every frame of the timeline's
range (or ``--start``/``--end``), the key-poses interpolated as in the window (paper III-C) and
the mesh deformed by the project's method (the Deformation dock's: LBS, DQS, full-resolution
Taubin or dual-resolution, with its region and reference curves; ``--method`` overrides it),
into a folder of ``frame_NNNN.png`` or, when the output
ends in a video suffix, one video file at the timeline's frame rate (:mod:`app.media`).  The camera
is the project's saved view, or the window's Home view (the whole character from its front).
"""

from __future__ import annotations

import argparse
import dataclasses
import logging
import time
from pathlib import Path

import numpy as np

from app.document.document import DocumentState
from app.document.project_io import load_project
from app.media import VIDEO_FORMATS, is_video, open_sink
from app.pipeline import METHODS, prepare_state
from geometry.animation import sample_key_poses
from geometry.atomic import check_folder_writable, check_writable
from geometry.camera import VIEW_ANGLE, home_view
from geometry.deform import deform_solve
from geometry.errors import DualPoseError
from geometry.normals import normals_precompute
from geometry.rig import Pose, skinning_matrices
from geometry.skinning import lbs_precompute, lbs_solve

logger = logging.getLogger(__name__)

MESH_COLOR = (0.80, 0.74, 0.68)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("project", metavar="PROJECT", help="a .dualpose project")
    parser.add_argument("-o", "--output", required=True, metavar="FOLDER_OR_VIDEO",
                        help="folder of the PNG frames (created if missing), or a video file "
                             f"({', '.join(VIDEO_FORMATS)})")
    parser.add_argument("--fps", type=float,
                        help="frame rate of a video (default: the timeline's)")
    parser.add_argument("--method", choices=tuple(METHODS),
                        help="deformation method (default: the project's)")
    parser.add_argument("--size", default="960x720", metavar="WxH", help="image size")
    parser.add_argument("--start", type=int, help="first frame (default: the timeline's)")
    parser.add_argument("--end", type=int, help="last frame (default: the timeline's)")


def frame_poses(state: DocumentState, frames: np.ndarray) -> list[Pose | None]:
    """The pose at each frame: the keys interpolated, else the document's pose (None: rest)."""
    rig = state.rig
    if rig is None:
        return [None] * len(frames)
    usable = [k for k in state.keys if k[1].pose.rotations.shape[0] == rig.n_joints]
    if not usable:
        return [state.pose] * len(frames)
    return list(sample_key_poses([f for f, _ in usable], [k.pose for _, k in usable],
                                 [k.easing for _, k in usable], frames))


def default_view(state: DocumentState,
                 size: tuple[int, int]) -> tuple[tuple[float, ...], ...]:
    """The window's Home camera for the project's mesh and orientation at this image size
    (:func:`geometry.camera.home_view`): position, focal point, up."""
    assert state.mesh is not None
    lower, upper = state.mesh.bounds
    return home_view(lower, upper, state.orientation, aspect=size[0] / size[1])


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(x) for x in text.lower().split("x"))
    except ValueError:
        raise DualPoseError(f"--size must look like 960x720, got {text!r}") from None
    if not (16 <= w <= 8192 and 16 <= h <= 8192):
        raise DualPoseError(f"--size {w}x{h} is out of range (16 to 8192 a side)")
    return w, h


def _check_output(out: Path) -> None:
    """Refuse an output the render could not write, before any work: a video's folder must
    take a file; a folder of frames must exist and take files, or be creatable."""
    if is_video(out):
        check_writable(out)
        return
    folder = out
    while not folder.exists() and folder != folder.parent:
        folder = folder.parent
    if not folder.is_dir():
        raise DualPoseError(f"cannot create the output folder {out}: {folder} is not a folder")
    check_folder_writable(folder, what=f"the frames into {folder}")


def run(args: argparse.Namespace) -> int:
    import pyvista as pv

    src, out = Path(args.project), Path(args.output)
    size = _size(args.size)
    _check_output(out)
    state = load_project(src)
    if state.mesh is None:
        raise DualPoseError(f"{src.name} holds no mesh to render")
    t = state.timeline
    start = t.start if args.start is None else args.start
    end = t.end if args.end is None else args.end
    if end < start:
        raise DualPoseError(f"the frame range {start}..{end} is empty")
    t0 = time.perf_counter()
    mesh, rig = state.mesh, state.rig
    frames = np.arange(start, end + 1)
    poses = frame_poses(state, frames.astype(np.float64))
    lbs = prepared = None
    if rig is not None and rig.weights is not None and rig.weights.shape[0] == mesh.n_vertices:
        if args.method is not None:
            state = dataclasses.replace(state, smoothing=dataclasses.replace(
                state.smoothing, method=args.method))
        prepared = prepare_state(state)
        if prepared is None:
            lbs = lbs_precompute(mesh.vertices, rig.weights)
    normals = normals_precompute(mesh.faces, mesh.n_vertices)
    poly = pv.PolyData.from_regular_faces(mesh.vertices.astype(np.float32), mesh.faces)
    poly.point_data["Normals"] = normals(mesh.vertices).astype(np.float32)
    poly.point_data.active_normals_name = "Normals"
    digits = max(4, len(str(int(frames[-1]))))
    sink = open_sink(out, fps=t.fps if args.fps is None else args.fps, digits=digits)
    plotter = pv.Plotter(off_screen=True, window_size=size)
    try:
        plotter.set_background((0.20, 0.21, 0.23), top=(0.47, 0.50, 0.55))
        plotter.add_mesh(poly, color=MESH_COLOR, smooth_shading=False, interpolation="gouraud",
                         specular=0.15, specular_power=20.0, diffuse=0.85, ambient=0.12)
        plotter.camera.view_angle = VIEW_ANGLE
        plotter.camera_position = list(state.view) if state.view is not None else list(
            default_view(state, size))
        plotter.reset_camera_clipping_range()
        for frame, pose in zip(frames, poses, strict=True):
            pts, nrm = mesh.vertices, None
            if pose is not None and prepared is not None:
                result = deform_solve(prepared.data, pose)
                pts, nrm = result.vertices, result.normals
            elif pose is not None and lbs is not None:
                pts = lbs_solve(lbs, skinning_matrices(rig, pose))
            poly.points[:] = pts
            poly.GetPoints().Modified()
            poly.point_data["Normals"][:] = normals(pts) if nrm is None else nrm
            poly.GetPointData().GetNormals().Modified()
            plotter.render()
            sink.write(int(frame), plotter.screenshot(return_img=True))
        sink.close()
    except BaseException:
        sink.abort()
        raise
    finally:
        plotter.close()
    print(f"{src.name}: {len(frames)} frames ({start}..{end}) at {size[0]}x{size[1]}, "
          f"{time.perf_counter() - t0:.2f} s -> {out}")
    return 0
