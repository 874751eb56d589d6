"""Onion skin and motion trail drawn into a :class:`widgets.viewport.Viewport`.

A view: it draws what it is given — translucent ghosts of the previous and next key-poses (their
skinned vertex positions over the mesh's faces) and a polyline with frame dots for the path of
one joint — and never computes a pose.
"""

from __future__ import annotations

import logging

import numpy as np
import pyvista as pv

from geometry.types import FloatArray, IntArray
from widgets.viewport import Viewport

logger = logging.getLogger(__name__)

#: ghost colours: the key before the current frame reddish, the one after greenish (Blender's)
PREVIOUS_COLOR = (0.90, 0.35, 0.30)
NEXT_COLOR = (0.30, 0.80, 0.40)
GHOST_OPACITY = 0.28
TRAIL_COLOR = (1.0, 0.75, 0.2)
TRAIL_CURRENT_COLOR = (1.0, 1.0, 1.0)


class OnionSkin:
    """Ghost meshes and a joint trail in ``viewport`` (actors named ``onion_*``)."""

    NAMES = ("onion_previous", "onion_next", "onion_trail", "onion_trail_dots", "onion_current")

    def __init__(self, viewport: Viewport) -> None:
        self.viewport = viewport
        #: what is drawn, for tests: name -> points (n, 3)
        self.shown: dict[str, FloatArray] = {}
        self._trail_source: FloatArray | None = None

    def _remove(self, name: str) -> None:
        self.viewport.plotter.remove_actor(name, render=False)
        self.shown.pop(name, None)

    def set_ghosts(self, previous: FloatArray | None, following: FloatArray | None,
                   faces: IntArray | None, *, render: bool = True) -> None:
        """Show the ghosts (None hides one).

        Parameters
        ----------
        previous, following : (n, 3) float or None
            Skinned vertex positions of the key before / after the current frame.
        faces : (m, 3) int
        """
        for name, pts, color in (("onion_previous", previous, PREVIOUS_COLOR),
                                 ("onion_next", following, NEXT_COLOR)):
            self._remove(name)
            if pts is None or faces is None:
                continue
            p = np.asarray(pts, dtype=np.float64)
            poly = pv.PolyData.from_regular_faces(p.astype(np.float32),
                                                  np.asarray(faces, dtype=np.int64))
            actor = self.viewport.plotter.add_mesh(
                poly, name=name, color=color, opacity=GHOST_OPACITY, lighting=True,
                render=False, reset_camera=False, pickable=False)
            actor.prop.backface_culling = True  # a ghost's far side would double its density
            self.shown[name] = p
        if render:
            self.viewport.render()

    def set_trail(self, positions: FloatArray | None, current: int | None = None, *,
                  render: bool = True) -> None:
        """Show one joint's path (``(F, 3)`` positions, one per frame); ``current`` is marked."""
        if positions is not None and positions is self._trail_source:
            self._set_current(positions, current)  # same path: only the marker moves
            if render:
                self.viewport.render()
            return
        self._trail_source = positions
        for name in ("onion_trail", "onion_trail_dots", "onion_current"):
            self._remove(name)
        if positions is not None and len(positions) >= 2:
            p = np.asarray(positions, dtype=np.float64)
            line = pv.lines_from_points(p.astype(np.float32))
            self.viewport.plotter.add_mesh(line, name="onion_trail", color=TRAIL_COLOR,
                                           line_width=2.0, render=False, reset_camera=False,
                                           pickable=False)
            self.viewport.plotter.add_mesh(pv.PolyData(p.astype(np.float32)),
                                           name="onion_trail_dots", color=TRAIL_COLOR,
                                           point_size=5.0, render_points_as_spheres=True,
                                           render=False, reset_camera=False, pickable=False)
            self.shown["onion_trail"] = p
            self._set_current(p, current)
        if render:
            self.viewport.render()

    def _set_current(self, positions: FloatArray, current: int | None) -> None:
        self._remove("onion_current")
        p = np.asarray(positions, dtype=np.float64)
        if current is not None and 0 <= current < len(p) and len(p) >= 2:
            self.viewport.plotter.add_mesh(
                pv.PolyData(p[current:current + 1].astype(np.float32)), name="onion_current",
                color=TRAIL_CURRENT_COLOR, point_size=9.0, render_points_as_spheres=True,
                render=False, reset_camera=False, pickable=False)
            self.shown["onion_current"] = p[current:current + 1]

    def clear(self, *, render: bool = True) -> None:
        self._trail_source = None
        for name in self.NAMES:
            self._remove(name)
        if render:
            self.viewport.render()
