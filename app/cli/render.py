"""``dualpose render PROJECT -o frames/`` (or ``-o walk.mp4``): the project's animation.

Renders without a display (an off-screen VTK window: EGL or Mesa) every frame of the timeline's
range (or ``--start``/``--end``), the key-poses interpolated as in the window (paper III-C) and
the mesh deformed by the project's method (the Deformation dock's: LBS, DQS, full-resolution
Taubin or dual-resolution, with its region and reference curves; ``--method`` overrides it),
into a folder of ``frame_NNNN.png`` or, when the output
ends in a video suffix, one video file at the timeline's frame rate (:mod:`app.media`).  The camera
is the project's saved view, or the window's default front view.
"""

from __future__ import annotations

import argparse
import dataclasses
import logging
import math
import time
from pathlib import Path

import numpy as np

from app.document.document import DocumentState
from app.document.project_io import load_project
from app.media import VIDEO_FORMATS, open_sink
from app.pipeline import METHODS, prepare_state
from geometry.animation import sample_key_poses
from geometry.camera import AXES, guess_up_axis
from geometry.deform import deform_solve
from geometry.errors import DualPoseError
from geometry.normals import normals_precompute
from geometry.rig import Pose, skinning_matrices
from geometry.skinning import lbs_precompute, lbs_solve
from geometry.types import FloatArray

logger = logging.getLogger(__name__)

MESH_COLOR = (0.80, 0.74, 0.68)
VIEW_ANGLE = 30.0
ELEVATION_DEG, AZIMUTH_DEG = 12.0, 25.0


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


def default_view(vertices: FloatArray) -> tuple[tuple[float, ...], ...]:
    """The window's default camera (front, a little above and to the side): position, focal, up."""
    lower, upper = vertices.min(axis=0), vertices.max(axis=0)
    centre = (lower + upper) / 2.0
    axis = guess_up_axis(vertices)
    up = np.zeros(3)
    up[AXES[axis]] = 1.0
    front = np.array([0.0, 0.0, 1.0]) if axis == "y" else np.array([0.0, -1.0, 0.0])
    side = np.cross(up, front)
    el, az = math.radians(ELEVATION_DEG), math.radians(AZIMUTH_DEG)
    direction = math.cos(el) * (math.cos(az) * front + math.sin(az) * side) + math.sin(el) * up
    radius = max(float(np.linalg.norm(upper - lower)) / 2.0, 1e-6)
    distance = radius / math.sin(math.radians(VIEW_ANGLE) / 2.0) * 0.82
    return tuple(centre + direction * distance), tuple(centre), tuple(up)


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(x) for x in text.lower().split("x"))
    except ValueError:
        raise DualPoseError(f"--size must look like 960x720, got {text!r}") from None
    if not (16 <= w <= 8192 and 16 <= h <= 8192):
        raise DualPoseError(f"--size {w}x{h} is out of range (16 to 8192 a side)")
    return w, h


def quiet_vtk(verbose: bool) -> None:
    """Keep VTK's own log lines (e.g. "bad X server connection" without a display) off stderr.

    VTK writes them from C++, past Python's logging; ``--verbose`` lets them through.
    """
    from vtkmodules.vtkCommonCore import vtkLogger, vtkObject

    if verbose:
        return
    vtkLogger.SetStderrVerbosity(vtkLogger.VERBOSITY_OFF)
    vtkObject.GlobalWarningDisplayOff()


def run(args: argparse.Namespace) -> int:
    import pyvista as pv

    src, out = Path(args.project), Path(args.output)
    size = _size(args.size)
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
    quiet_vtk(args.verbose)
    plotter = pv.Plotter(off_screen=True, window_size=size)
    try:
        plotter.set_background((0.20, 0.21, 0.23), top=(0.47, 0.50, 0.55))
        plotter.add_mesh(poly, color=MESH_COLOR, smooth_shading=False, interpolation="gouraud",
                         specular=0.15, specular_power=20.0, diffuse=0.85, ambient=0.12)
        plotter.camera.view_angle = VIEW_ANGLE
        plotter.camera_position = list(state.view) if state.view is not None else list(
            default_view(mesh.vertices))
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
