"""Pinned joints drawn as small orange cubes with dark edges, over the mesh and the skeleton.

The cubes keep a constant size on screen (:class:`widgets.viewport_tool.ToolLayer`) and stand
apart from the skeleton view's round joints (widgets/skeleton_view.py).  Which joints are pinned
is the caller's (``geometry.ik.Pin``); this only draws them.
"""

from __future__ import annotations

import numpy as np
import pyvista as pv

from geometry.camera import CameraState
from geometry.types import FloatArray
from widgets.viewport import Viewport
from widgets.viewport_tool import ToolLayer, flat_actor, set_points, world_per_pixel

PIN_COLOR = (1.0, 0.5, 0.08)
EDGE_COLOR = (0.12, 0.07, 0.02)
#: a cube's edge length in pixels
PIN_SIZE_PX = 12.0

_CUBE = pv.Cube(x_length=1.0, y_length=1.0, z_length=1.0)
_CUBE_POINTS = np.asarray(_CUBE.points, dtype=np.float64)
_CUBE_FACES = np.asarray(_CUBE.faces, dtype=np.int64).reshape(-1, 5)


class PinMarkers:
    """Cubes on pinned joints.

    Parameters
    ----------
    viewport : Viewport
    size : float
        Edge length in pixels.
    """

    def __init__(self, viewport: Viewport, *, size: float = PIN_SIZE_PX) -> None:
        self.viewport = viewport
        self.size_px = float(size)
        self.layer = ToolLayer(viewport, self._update)
        self._positions = np.zeros((0, 3))
        self._actor: pv.Actor | None = None

    @property
    def positions(self) -> FloatArray:
        """``(k, 3)``: the pinned joints drawn."""
        return self._positions.copy()

    def set_pins(self, positions: FloatArray | None) -> None:
        """Draw a cube on each of ``positions`` ``(k, 3)`` (None or none: nothing)."""
        pts = np.zeros((0, 3)) if positions is None else \
            np.asarray(positions, dtype=np.float64).reshape(-1, 3)
        if len(pts) != len(self._positions) or self._actor is None:
            if self._actor is not None:
                self.layer.renderer.RemoveActor(self._actor)
                self._actor = None
            if len(pts):
                k = len(pts)
                faces = _CUBE_FACES.copy()
                offsets = (np.arange(k) * len(_CUBE_POINTS))[:, None, None]
                faces = np.tile(faces, (k, 1, 1))
                faces[:, :, 1:] += offsets
                poly = pv.PolyData(np.zeros((k * len(_CUBE_POINTS), 3), np.float32),
                                   faces=faces.ravel())
                actor = flat_actor(poly, PIN_COLOR, lit=True)
                actor.prop.show_edges = True
                actor.prop.edge_color = EDGE_COLOR
                actor.prop.line_width = 1.5
                actor.prop.ambient = 0.45
                self._actor = self.layer.add(actor)
        self._positions = pts.copy()
        self.layer.set_shown(len(pts) > 0)
        self.layer.request_render()

    def _update(self, camera: CameraState) -> None:
        if self._actor is None or len(self._positions) == 0:
            return
        edge = self.size_px * world_per_pixel(camera, self._positions)
        pts = self._positions[:, None, :] + edge[:, None, None] * _CUBE_POINTS[None]
        set_points(self._actor, pts.reshape(-1, 3))

    def close(self) -> None:
        self.layer.close()
