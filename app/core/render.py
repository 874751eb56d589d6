"""The frames of a document drawn off screen: one render set-up for the command line and the window.

``dualpose render`` (:mod:`app.cli.render`) and the window's clean render (File > Render
Animation / Render Video with the overlays off, :mod:`app.controllers.interchange_controller`) both
draw through :class:`FrameRenderer`: the key-poses interpolated as in the window (paper III-C,
:func:`frame_poses`), the fine mesh deformed by the given pipeline (or plain LBS), the clay
material and the sky gradient of the viewport, and nothing else — no grid, no axes, no skeleton.
So a frame the window renders is the frame the command line renders from the same project, the
same camera and the same size.

No Qt here: an off-screen VTK window (EGL, Mesa, or a hidden X window) does the drawing.
"""

from __future__ import annotations

import logging
from types import TracebackType

import numpy as np

from app.core.pipeline import Prepared
from app.core.playback import sample_action, usable_keys
from app.document.document import DocumentState
from geometry.camera import VIEW_ANGLE, CameraState, home_view
from geometry.deform import deform_solve
from geometry.errors import DualPoseError
from geometry.normals import normals_precompute
from geometry.rig import Pose, skinning_matrices
from geometry.skinning import lbs_precompute, lbs_solve
from geometry.types import FloatArray

logger = logging.getLogger(__name__)

#: the viewport's look (widgets/viewport.py), repeated here because that module is Qt
MESH_COLOR = (0.80, 0.74, 0.68)
BACKGROUND_BOTTOM = (0.20, 0.21, 0.23)
BACKGROUND_TOP = (0.47, 0.50, 0.55)


def frame_poses(state: DocumentState, frames: np.ndarray) -> list[Pose | None]:
    """The pose at each frame: the keys interpolated, else the document's pose (None: rest)."""
    rig = state.rig
    if rig is None:
        return [None] * len(frames)
    usable = usable_keys(state)
    if not usable:
        return [state.pose] * len(frames)
    return list(sample_action(usable, state.timing, frames))


def default_view(state: DocumentState,
                 size: tuple[int, int]) -> tuple[tuple[float, ...], ...]:
    """The window's Home camera for the document's mesh and orientation at an image size
    ``(w, h)`` (:func:`geometry.camera.home_view`): position, focal point, up."""
    assert state.mesh is not None
    lower, upper = state.mesh.bounds
    return home_view(lower, upper, state.orientation, aspect=size[0] / size[1])


def document_camera(state: DocumentState, size: tuple[int, int], *,
                    framed: bool = False) -> CameraState:
    """The document's saved view (or, with ``framed`` or without one, the default framing of
    the rest mesh) at an image size ``(w, h)``."""
    if state.mesh is None:
        raise DualPoseError("there is no mesh to render")
    view = state.view if state.view is not None and not framed else default_view(state, size)
    pos, focal, up = (tuple(float(x) for x in v) for v in view)
    return CameraState(position=pos, focal_point=focal, view_up=up,  # type: ignore[arg-type]
                       view_angle=VIEW_ANGLE, width=int(size[0]), height=int(size[1]))


class FrameRenderer:
    """Draws the frames of ``state`` off screen, one :meth:`image` per timeline frame.

    Parameters
    ----------
    state : DocumentState
        The mesh, rig, keys (or pose) to draw.
    camera : CameraState
        The view; its ``width`` and ``height`` are the image size.
    prepared : Prepared, optional
        The deformation pipeline (:func:`app.core.pipeline.prepare_state`, or the window's ready
        one); None skins with plain LBS when the rig has weights for the mesh.
    """

    def __init__(self, state: DocumentState, camera: CameraState, *,
                 prepared: Prepared | None = None) -> None:
        import pyvista as pv

        mesh, rig = state.mesh, state.rig
        if mesh is None:
            raise DualPoseError("there is no mesh to render")
        self.state = state
        self.prepared = prepared
        self.size = (int(camera.width), int(camera.height))
        self._lbs = None
        if prepared is None and rig is not None and rig.weights is not None and \
                rig.weights.shape[0] == mesh.n_vertices:
            self._lbs = lbs_precompute(mesh.vertices, rig.weights)
        self._normals = normals_precompute(mesh.faces, mesh.n_vertices)
        poly = pv.PolyData.from_regular_faces(mesh.vertices.astype(np.float32), mesh.faces)
        poly.point_data["Normals"] = self._normals(mesh.vertices).astype(np.float32)
        poly.point_data.active_normals_name = "Normals"
        self.poly = poly
        self.plotter = pv.Plotter(off_screen=True, window_size=self.size)
        p = self.plotter
        p.set_background(BACKGROUND_BOTTOM, top=BACKGROUND_TOP)
        p.add_mesh(poly, color=MESH_COLOR, smooth_shading=False, interpolation="gouraud",
                   specular=0.15, specular_power=20.0, diffuse=0.85, ambient=0.12)
        cam = p.camera
        cam.position, cam.focal_point, cam.up = (camera.position, camera.focal_point,
                                                 camera.view_up)
        cam.view_angle = camera.view_angle
        cam.parallel_projection = camera.parallel_projection
        cam.parallel_scale = camera.parallel_scale
        p.reset_camera_clipping_range()

    def points(self, frame: float) -> tuple[FloatArray, FloatArray | None]:
        """The fine mesh's vertices at ``frame`` and their normals (None: compute them)."""
        mesh, rig = self.state.mesh, self.state.rig
        assert mesh is not None
        pose = frame_poses(self.state, np.array([float(frame)]))[0]
        if pose is not None and self.prepared is not None:
            result = deform_solve(self.prepared.data, pose)
            return result.vertices, result.normals
        if pose is not None and self._lbs is not None and rig is not None:
            return lbs_solve(self._lbs, skinning_matrices(rig, pose)), None
        return mesh.vertices, None

    def draw(self, points: FloatArray, normals: FloatArray | None = None) -> np.ndarray:
        """The picture of the mesh at ``points``, ``(h, w, 3)`` uint8 RGB."""
        self.poly.points[:] = points
        self.poly.GetPoints().Modified()
        self.poly.point_data["Normals"][:] = self._normals(points) if normals is None else normals
        self.poly.GetPointData().GetNormals().Modified()
        self.plotter.render()
        return np.asarray(self.plotter.screenshot(return_img=True))

    def image(self, frame: float) -> np.ndarray:
        """The picture of timeline frame ``frame``, ``(h, w, 3)`` uint8 RGB."""
        return self.draw(*self.points(frame))

    def close(self) -> None:
        self.plotter.close()

    def __enter__(self) -> FrameRenderer:
        return self

    def __exit__(self, kind: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()
