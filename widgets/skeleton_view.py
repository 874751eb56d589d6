"""The skeleton and rig drawn over the character, a weight colour map, and screen-space picking.

:class:`SkeletonView` adds its actors to a :class:`widgets.viewport.Viewport`: skeleton nodes as
round points coloured by :class:`geometry.skeleton.NodeKind` (end / joint / connection), the root
ringed, the linkage chains as lines; the rig's bones (joint to parent, at the current pose) with
the selected bone highlighted.  In X-ray mode the mesh turns translucent and the skeleton is drawn
on a second renderer layer that clears depth, so it shows *on top* of the surface (a skeleton lies
inside the mesh, so without X-ray only what pokes out is visible).  The weight view colours the
mesh by one bone's weights through the mesh actor's own mapper (no copy of the mesh, so in-place
point updates of the viewport keep working).

Picking the nearest point, nearest polyline and front-most vertex under the cursor is
:mod:`geometry.picking` (plain numpy over a :class:`geometry.camera.CameraState`); its three pick
functions are imported here because ``app/controllers/rig_controller.py`` takes them from this
module.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence

import numpy as np
import pyvista as pv
from vtkmodules.vtkRenderingCore import vtkRenderer

from geometry.skeleton import NodeKind, Skeleton
from geometry.types import FloatArray, IntArray
from widgets.viewport import Viewport

logger = logging.getLogger(__name__)

#: node colours by kind (RGB 0-255): ends warm, joints blue, connections green
KIND_COLORS: dict[int, tuple[int, int, int]] = {
    int(NodeKind.END): (235, 80, 60),
    int(NodeKind.JOINT): (60, 130, 240),
    int(NodeKind.CONNECTION): (70, 200, 90),
}
LINK_COLOR = (1.0, 0.85, 0.25)
BONE_COLOR = (0.95, 0.95, 0.95)
SELECTED_COLOR = (1.0, 0.2, 0.9)
ROOT_COLOR = (1.0, 1.0, 1.0)
NODE_SIZE = 11.0
LINK_WIDTH = 3.0
#: mesh opacity in X-ray mode
XRAY_OPACITY = 0.35
WEIGHT_ARRAY = "rig_weight"
WEIGHT_CMAP = "viridis"


# --------------------------------------------------------------------------- view


def _lines_poly(polylines: Sequence[FloatArray]) -> pv.PolyData | None:
    chains = [np.asarray(p, dtype=np.float64).reshape(-1, 3) for p in polylines]
    chains = [c for c in chains if len(c) >= 2]
    if not chains:
        return None
    pts = np.vstack(chains).astype(np.float32)
    cells: list[int] = []
    start = 0
    for c in chains:
        cells += [len(c), *range(start, start + len(c))]
        start += len(c)
    return pv.PolyData(pts, lines=np.asarray(cells, dtype=np.int64))


def _actor(
    poly: pv.PolyData,
    *,
    color: tuple[float, float, float] | None = None,
    point_size: float | None = None,
    line_width: float | None = None,
    rgb: bool = False,
) -> pv.Actor:
    mapper = pv.DataSetMapper(poly)
    if rgb:
        mapper.SetScalarModeToUsePointFieldData()
        mapper.SelectColorArray("rgb")
        mapper.SetColorModeToDirectScalars()
        mapper.ScalarVisibilityOn()
    else:
        mapper.ScalarVisibilityOff()
    actor = pv.Actor(mapper=mapper)
    prop = actor.prop
    if color is not None:
        prop.color = color
    if point_size is not None:
        prop.point_size = point_size
        prop.render_points_as_spheres = True
    if line_width is not None:
        prop.line_width = line_width
        prop.render_lines_as_tubes = True
    prop.ambient = 0.35
    actor.SetPickable(False)
    return actor


class SkeletonView:
    """Skeleton, bones and weights drawn into a viewport.

    Parameters
    ----------
    viewport : Viewport
        The view to draw into (its plotter, camera and mesh actor are used, never replaced).
    """

    def __init__(self, viewport: Viewport) -> None:
        self.viewport = viewport
        plotter = viewport.plotter
        self._main: vtkRenderer = plotter.renderer
        self._overlay = vtkRenderer()
        self._overlay.SetLayer(1)
        self._overlay.InteractiveOff()
        self._overlay.SetActiveCamera(self._main.GetActiveCamera())
        ren_win = plotter.ren_win
        ren_win.SetNumberOfLayers(max(2, ren_win.GetNumberOfLayers()))
        ren_win.AddRenderer(self._overlay)
        self._actors: dict[str, pv.Actor] = {}
        self._xray = True
        self._skeleton_visible = True
        self._bones_visible = True
        self._weights: FloatArray | None = None
        #: what is drawn, for tests and picking
        self.skeleton: Skeleton | None = None
        self.bone_segments: FloatArray | None = None  # (B, 2, 3)
        self._bone_key: tuple[int, bytes] | None = None

    # -- state -----------------------------------------------------------------------------------
    @property
    def xray(self) -> bool:
        return self._xray

    @property
    def actor_names(self) -> tuple[str, ...]:
        return tuple(sorted(self._actors))

    def actor(self, name: str) -> pv.Actor | None:
        return self._actors.get(name)

    def _renderer(self) -> vtkRenderer:
        return self._overlay if self._xray else self._main

    def _set_actor(self, name: str, actor: pv.Actor | None, visible: bool = True) -> None:
        old = self._actors.pop(name, None)
        if old is not None:
            self._main.RemoveActor(old)
            self._overlay.RemoveActor(old)
        if actor is not None:
            actor.SetVisibility(visible)
            self._renderer().AddActor(actor)
            self._actors[name] = actor

    def _mesh_actor(self) -> pv.Actor | None:
        return self.viewport.plotter.renderer.actors.get("mesh")

    # -- skeleton --------------------------------------------------------------------------------
    def set_skeleton(
        self,
        skeleton: Skeleton | None,
        *,
        selected_nodes: Sequence[int] = (),
        selected_link: int | None = None,
        render: bool = True,
    ) -> None:
        """Draw a skeleton (None removes it) with the given selection highlighted."""
        self.skeleton = skeleton
        vis = self._skeleton_visible
        if skeleton is None or skeleton.n_nodes == 0:
            for name in ("nodes", "links", "root", "sel_nodes", "sel_link"):
                self._set_actor(name, None)
        else:
            nodes = pv.PolyData(skeleton.nodes.astype(np.float32))
            rgb = np.array([KIND_COLORS.get(int(k), (200, 200, 200)) for k in skeleton.kinds],
                           dtype=np.uint8)
            nodes.point_data["rgb"] = rgb
            self._set_actor("nodes", _actor(nodes, point_size=NODE_SIZE, rgb=True), vis)
            links = _lines_poly([lk.points for lk in skeleton.linkages])
            self._set_actor(
                "links",
                None if links is None else _actor(links, color=LINK_COLOR, line_width=LINK_WIDTH),
                vis,
            )
            root = pv.PolyData(skeleton.nodes[[skeleton.root]].astype(np.float32))
            self._set_actor("root", _actor(root, color=ROOT_COLOR, point_size=NODE_SIZE * 1.7),
                            vis)
            sel = [i for i in selected_nodes if 0 <= i < skeleton.n_nodes]
            self._set_actor(
                "sel_nodes",
                _actor(pv.PolyData(skeleton.nodes[sel].astype(np.float32)),
                       color=SELECTED_COLOR, point_size=NODE_SIZE * 1.5) if sel else None,
                vis,
            )
            link_poly = (
                _lines_poly([skeleton.linkages[selected_link].points])
                if selected_link is not None and 0 <= selected_link < len(skeleton.linkages)
                else None
            )
            self._set_actor(
                "sel_link",
                None if link_poly is None
                else _actor(link_poly, color=SELECTED_COLOR, line_width=LINK_WIDTH * 2),
                vis,
            )
        # the root actor sits under the nodes: re-add nodes last so they draw over it
        self._raise("nodes")
        self._raise("sel_nodes")
        if render:
            self.viewport.render()

    def _raise(self, name: str) -> None:
        actor = self._actors.get(name)
        if actor is not None:
            ren = self._renderer()
            ren.RemoveActor(actor)
            ren.AddActor(actor)

    def set_bones(
        self, positions: FloatArray | None, parents: IntArray | None, *,
        selected: int | None = None, render: bool = True,
    ) -> None:
        """Draw a rig's bones (each joint to its parent) at ``positions`` ``(J, 3)``.

        A new pose of the same rig moves the existing actors' points in place (posing calls
        this on every key press); only the selected bone's highlight is rebuilt.
        """
        if positions is None or parents is None:
            self.bone_segments = None
            self._bone_key = None
            self._set_actor("bones", None)
            self._set_actor("joints", None)
            self._set_actor("sel_bone", None)
        else:
            pos = np.asarray(positions, dtype=np.float64)
            par = np.asarray(parents)
            child = np.flatnonzero(par >= 0)
            seg = np.stack([pos[par[child]], pos[child]], axis=1)
            self.bone_segments = seg
            vis = self._bones_visible
            key = (len(pos), par.tobytes())
            bones, joints = self._actors.get("bones"), self._actors.get("joints")
            if key == getattr(self, "_bone_key", None) and bones is not None and joints is not None:
                for actor, pts in ((bones, seg.reshape(-1, 3)), (joints, pos)):
                    poly = actor.mapper.dataset
                    poly.points[:] = pts.astype(np.float32)
                    poly.GetPoints().Modified()
            else:
                lines = _lines_poly(list(seg))
                self._set_actor(
                    "bones",
                    None if lines is None else _actor(lines, color=BONE_COLOR, line_width=2.0),
                    vis,
                )
                self._set_actor("joints", _actor(pv.PolyData(pos.astype(np.float32)),
                                                 color=(0.3, 0.75, 1.0), point_size=6.0), vis)
                self._bone_key = key
            sel_poly = None
            if selected is not None and 0 <= selected < len(pos):
                kids = np.flatnonzero(par == selected)
                if kids.size:
                    sel_poly = _lines_poly([np.stack([pos[selected], pos[c]]) for c in kids])
                else:
                    sel_poly = pv.PolyData(pos[[selected]].astype(np.float32))
            self._set_actor(
                "sel_bone",
                None if sel_poly is None else _actor(
                    sel_poly, color=SELECTED_COLOR, line_width=5.0, point_size=10.0),
                vis,
            )
        if render:
            self.viewport.render()

    def set_visible(
        self, *, skeleton: bool | None = None, bones: bool | None = None, render: bool = True
    ) -> None:
        if skeleton is not None:
            self._skeleton_visible = bool(skeleton)
        if bones is not None:
            self._bones_visible = bool(bones)
        for name, actor in self._actors.items():
            if name == "marker":
                continue
            on = self._bones_visible if name in ("bones", "joints", "sel_bone") else \
                self._skeleton_visible
            actor.SetVisibility(on)
        if render:
            self.viewport.render()

    def set_marker(self, point: FloatArray | None, *, render: bool = True) -> None:
        """Mark one point (the vertex picked in the weight view); None removes the mark."""
        actor = None
        if point is not None:
            p = np.asarray(point, dtype=np.float32).reshape(1, 3)
            actor = _actor(pv.PolyData(p), color=SELECTED_COLOR, point_size=NODE_SIZE)
        self._set_actor("marker", actor, True)
        if render:
            self.viewport.render()

    # -- x-ray -----------------------------------------------------------------------------------
    def set_xray(self, on: bool) -> None:
        """Skeleton on top and the mesh translucent (on), or both drawn normally (off)."""
        on = bool(on)
        if on != self._xray:
            for actor in self._actors.values():
                (self._main if on else self._overlay).RemoveActor(actor)
                (self._overlay if on else self._main).AddActor(actor)
            self._xray = on
        self.refresh_mesh(render=False)
        self.viewport.render()

    # -- weights ---------------------------------------------------------------------------------
    def set_weights(self, values: FloatArray | None, *, render: bool = True) -> None:
        """Colour the mesh by ``values`` ``(n,)`` in [0, 1] (one bone's weights); None: plain."""
        self._weights = None if values is None else np.asarray(values, dtype=np.float32)
        self.refresh_mesh(render=render)

    @property
    def weights_shown(self) -> FloatArray | None:
        return self._weights

    def refresh_mesh(self, *, render: bool = True) -> None:
        """Re-apply X-ray opacity and the weight colours to the viewport's (possibly new) mesh."""
        actor = self._mesh_actor()
        poly = self.viewport.mesh_data
        if actor is None or poly is None:
            return
        actor.prop.opacity = XRAY_OPACITY if self._xray and self._has_overlay_content() else 1.0
        mapper = actor.mapper
        w = self._weights
        if w is not None and len(w) == poly.n_points:
            poly.point_data[WEIGHT_ARRAY] = w
            lut = pv.LookupTable(cmap=WEIGHT_CMAP)
            lut.scalar_range = (0.0, 1.0)
            mapper.lookup_table = lut
            mapper.SetScalarModeToUsePointFieldData()
            mapper.SelectColorArray(WEIGHT_ARRAY)
            mapper.SetScalarRange(0.0, 1.0)
            mapper.SetColorModeToMapScalars()
            mapper.ScalarVisibilityOn()
        else:
            mapper.ScalarVisibilityOff()
            if WEIGHT_ARRAY in poly.point_data:
                del poly.point_data[WEIGHT_ARRAY]
        if render:
            self.viewport.render()

    def _has_overlay_content(self) -> bool:
        return any(a.GetVisibility() for a in self._actors.values())

    def close(self) -> None:
        for name in list(self._actors):
            self._set_actor(name, None)
        self.viewport.plotter.ren_win.RemoveRenderer(self._overlay)
