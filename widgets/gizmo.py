"""Rotate and move gizmos drawn in the viewport, as in Blender and Maya.

- :class:`RotateGizmo` sits on a joint: three axis rings (the joint's local axes, or the world's)
  and a larger view ring facing the screen.  The axis rings show their front half (a little
  more, so that a ring seen nearly face on stays whole); dragging a ring turns about its axis by
  the angle the pointer sweeps around the gizmo's projected centre (a 45° arc of the pointer is
  45°), or, for a ring seen nearly edge on (a line on screen), by the pointer's travel along
  that line over the ring's radius, as if rolling the ring's front point.  Ctrl snaps to
  :attr:`RotateGizmo.snap_degrees`.
- :class:`MoveGizmo` sits on the root: three axis arrows, a square on the ground plane and a
  dot on the root.  An arrow drag moves along its axis to the point of the axis nearest the
  pointer's ray; the square drag moves in the ground plane, the dot's in the view plane, to the
  point under the pointer.  Ctrl snaps an arrow's or the square's move to
  :attr:`MoveGizmo.snap_step` (off while it is 0).

Both keep a constant size on screen and draw over the mesh (:class:`widgets.viewport_tool.
ToolLayer`); colours follow Blender: X red, Y green, Z blue, the view ring white.  The live
values are relative to the drag's start, so a controller applies each to the pose it kept at
the start: ``geometry.rig.rotated_local(rig, start_pose, joint, axis, degrees(angle))`` for a
rotation, the root's start translation plus the vector for a move; and pushes one command for
the final signal.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np
import pyvista as pv
from PySide6.QtCore import QPointF, Qt, Signal
from PySide6.QtGui import QPolygonF
from scipy.spatial.transform import Rotation

from geometry.camera import CameraState
from geometry.picking import pick_polyline
from geometry.types import FloatArray
from widgets.viewport import Viewport
from widgets.viewport_tool import (
    AXIS_COLORS,
    HIGHLIGHT_WIDTH,
    LINE_WIDTH,
    PICK_RADIUS,
    VIEW_COLOR,
    DragTool,
    flat_actor,
    highlighted,
    line_poly,
    screen_circle,
    set_points,
    towards_eye,
    world_per_pixel,
)

logger = logging.getLogger(__name__)

AXES = ("x", "y", "z")

#: rotate gizmo: radius of the axis rings (pixels; Blender's default gizmo size is 75)
RING_RADIUS_PX = 75.0
#: the view ring's radius over the axis rings'
VIEW_RING_SCALE = 1.2
RING_SAMPLES = 97
#: an axis ring is drawn where it lies in front of a plane this far behind the centre (a fraction
#: of the radius, facing the eye): its front half and a little more, all of it seen face on
BACK_CLIP = 0.15
#: an axis ring whose axis is closer than this to the screen plane (|cos| of its angle to the
#: view direction) turns by the pointer's travel along its tangent
EDGE_ON = 0.25
SNAP_DEGREES = 5.0
#: the swept sector shown during a rotation
SECTOR_SAMPLES = 65
SECTOR_OPACITY = 0.3

#: move gizmo: arrow length (pixels), where the shaft starts, the cone's length and radius
ARROW_LENGTH_PX = 100.0
SHAFT_START = 0.18
CONE_LENGTH = 0.22
CONE_RADIUS = 0.09
#: the ground square's corners along the two ground axes (fractions of the arrow length)
PLANE_NEAR, PLANE_FAR = 0.3, 0.55
PLANE_OPACITY = 0.45
#: arrows nearer than this to the view direction (|cos|) are hidden: a drag along them is
#: ill-conditioned; so is the square when the ground plane is this close to edge on
HIDE_ALONG_VIEW = 0.97
HIDE_PLANE_EDGE_ON = 0.12
#: the line along the dragged arrow's axis reaches this many arrow lengths either way (short of
#: the eye: a line through the near plane is drawn as a wide band)
GUIDE_REACH = 6.0
#: the white dot on the moved point: dragged, it moves in the view plane
CENTRE_DOT_PX = 8.0
CENTRE_DOT_HOT_PX = 13.0


def _unit(v: FloatArray) -> FloatArray:
    return np.asarray(v, dtype=np.float64) / float(np.linalg.norm(v))


def _perpendicular(a: FloatArray, hint: FloatArray) -> tuple[FloatArray, float]:
    """A unit vector orthogonal to unit ``a``, towards ``hint`` when it can, and how far
    ``hint`` stands off ``a`` (the sine of their angle, for a unit ``hint``)."""
    h = hint - (hint @ a) * a
    s = float(np.linalg.norm(h))
    if s > 1e-9:
        return h / s, s
    other = np.eye(3)[int(np.argmin(np.abs(a)))]
    return _unit(other - (other @ a) * a), 0.0


def _frame_axes(axes: FloatArray | None) -> FloatArray:
    """Columns: the three axes, made unit length (the world's when None)."""
    if axes is None:
        return np.eye(3)
    m = np.asarray(axes, dtype=np.float64).reshape(3, 3)
    return m / np.linalg.norm(m, axis=0, keepdims=True)


def _screen_angle(pixel: FloatArray, centre: FloatArray) -> float:
    """The pointer's angle around the centre, counter-clockwise on screen (pixels are y down)."""
    return math.atan2(-(pixel[1] - centre[1]), pixel[0] - centre[0])


def _point_at_fraction(polyline: FloatArray, fraction: float) -> FloatArray:
    seg = np.linalg.norm(np.diff(polyline, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    at = fraction * s[-1]
    return np.array([np.interp(at, s, polyline[:, k]) for k in range(3)])


def _fan_poly(n: int) -> pv.PolyData:
    """Triangles fanning from point 0 over points ``1..n``."""
    tri = np.column_stack([np.full(n - 1, 3), np.zeros(n - 1, dtype=np.int64),
                           np.arange(1, n), np.arange(2, n + 1)]).ravel()
    return pv.PolyData(np.zeros((n + 1, 3), dtype=np.float32), faces=tri)


class _Gizmo(DragTool):
    """A gizmo on a point, with three axes."""

    def __init__(self, viewport: Viewport) -> None:
        super().__init__(viewport)
        self._centre: FloatArray | None = None
        self._axes = np.eye(3)

    @property
    def centre(self) -> FloatArray | None:
        return None if self._centre is None else self._centre.copy()

    @property
    def axes(self) -> FloatArray:
        """``(3, 3)``: the gizmo's axes as columns (world units, unit length)."""
        return self._axes.copy()

    def _place(self, centre: FloatArray | None, axes: FloatArray | None) -> None:
        """Show the gizmo at ``centre`` along ``axes`` (the world's when None); None hides it."""
        if centre is None:
            self._centre = None
            self.set_visible(False)
            return
        self._centre = np.asarray(centre, dtype=np.float64).reshape(3).copy()
        self._axes = _frame_axes(axes)
        self.set_visible(True)
        self.layer.request_render()


# --------------------------------------------------------------------------- rotate


@dataclass
class _Turn:
    """One rotation drag: what it turns about and how the pointer maps to the angle."""

    handle: str
    axis: FloatArray  # world unit axis, right-handed, as emitted
    centre: FloatArray
    centre_px: FloatArray
    start_px: FloatArray
    grab: FloatArray  # the ring's point under the press
    sign: float  # +1: the axis points towards the eye (counter-clockwise on screen is positive)
    tangent_px: FloatArray | None  # edge-on rings: the screen direction its front point turns to
    radius_px: float  # pixels of travel along the tangent per radian
    previous: float  # the pointer's last screen angle
    swept: float = 0.0  # the pointer's unwrapped screen angle since the press
    angle: float = 0.0  # the value emitted last


class RotateGizmo(_Gizmo):
    """Axis rings and a view ring on a joint; a drag turns about the ring's axis.

    Parameters
    ----------
    viewport : Viewport
    radius : float
        The axis rings' radius in pixels.

    Signals
    -------
    drag_started(handle)
        ``"x"``, ``"y"``, ``"z"`` (the frame's axes) or ``"view"``.
    rotating(axis, angle)
        Live: ``axis`` ``(3,) float64`` unit world axis through the centre, ``angle`` radians
        since the press, right-handed about ``axis`` (snapped while Ctrl is held).
    rotated(axis, angle)
        At the release, once per drag: the final axis and angle.
    cancelled()
        Esc, a right click, or no motion: nothing to apply.
    """

    rotating = Signal(object, float)
    rotated = Signal(object, float)

    def __init__(self, viewport: Viewport, *, radius: float = RING_RADIUS_PX) -> None:
        super().__init__(viewport)
        self.radius_px = float(radius)
        self.snap_degrees = SNAP_DEGREES
        self._colors = {**dict(zip(AXES, AXIS_COLORS)), "view": VIEW_COLOR}
        self._rings = {name: self.layer.add(flat_actor(line_poly(RING_SAMPLES), color))
                       for name, color in self._colors.items()}
        self._sector = self.layer.add(flat_actor(_fan_poly(SECTOR_SAMPLES), VIEW_COLOR,
                                                 opacity=SECTOR_OPACITY))
        self._spokes = self.layer.add(flat_actor(line_poly(3), VIEW_COLOR, line_width=2.0))
        #: the rings as drawn in the last frame, world polylines (picking uses these)
        self.arcs: dict[str, FloatArray] = {}
        self._turn: _Turn | None = None
        self._restyle()

    # -- state -----------------------------------------------------------------------------------
    def set_frame(self, centre: FloatArray | None, axes: FloatArray | None = None) -> None:
        """Put the gizmo on a joint (None hides it).

        Parameters
        ----------
        centre : (3,) float64 or None
            The joint's world position.
        axes : (3, 3) float64, optional
            The joint's local axes as columns in world coordinates (its world rotation
            matrix); the world's axes when omitted.  A drag under way keeps the axis it
            started with.
        """
        self._place(centre, axes)

    # -- geometry --------------------------------------------------------------------------------
    def ring(self, handle: str, camera: CameraState) -> FloatArray:
        """The visible part of a ring for ``camera``: ``(RING_SAMPLES, 3)`` world points."""
        assert self._centre is not None
        c = self._centre
        if handle == "view":
            return screen_circle(camera, c, self.radius_px * VIEW_RING_SCALE, RING_SAMPLES)
        r = self.radius_px * float(world_per_pixel(camera, c[None])[0])
        a = self._axes[:, AXES.index(handle)]
        u, s = _perpendicular(a, towards_eye(camera, c))  # u: the ring's point nearest the eye
        w = np.cross(a, u)
        half = np.pi if s <= BACK_CLIP else math.acos(-BACK_CLIP / s)
        t = np.linspace(-half, half, RING_SAMPLES)
        return c + r * (np.outer(np.cos(t), u) + np.outer(np.sin(t), w))

    def _update(self, camera: CameraState) -> None:
        if self._centre is None:
            return
        turn = self._turn if self._active is not None else None
        centre = self._centre
        if turn is not None:
            self._centre = turn.centre  # drawn where the drag started
        try:
            self.arcs = {name: self.ring(name, camera) for name in self._rings}
        finally:
            self._centre = centre
        for name, actor in self._rings.items():
            set_points(actor, self.arcs[name])
        if turn is not None:
            k = np.linspace(0.0, float(np.clip(turn.angle, -2 * np.pi, 2 * np.pi)),
                            SECTOR_SAMPLES)
            swept = turn.centre + Rotation.from_rotvec(np.outer(k, turn.axis)).apply(
                turn.grab - turn.centre)
            set_points(self._sector, np.vstack([turn.centre, swept]))
            set_points(self._spokes, np.stack([turn.grab, turn.centre, swept[-1]]))

    def _restyle(self) -> None:
        for name, actor in self._rings.items():
            on = self._active is None or self._active == name
            actor.SetVisibility(on)
            hot = name in (self._hover, self._active)
            base = self._colors[name]
            actor.prop.color = highlighted(base) if hot else base
            actor.prop.line_width = HIGHLIGHT_WIDTH if hot else LINE_WIDTH
        dragging = self._active is not None
        if dragging:
            color = self._colors[self._active]
            self._sector.prop.color = color
            self._spokes.prop.color = highlighted(color)
        self._sector.SetVisibility(dragging)
        self._spokes.SetVisibility(dragging)

    # -- drag ------------------------------------------------------------------------------------
    def _hit(self, pixel: FloatArray, camera: CameraState) -> str | None:
        if self._centre is None:
            return None
        names = list(self._rings)
        hit = pick_polyline([self.ring(n, camera) for n in names], camera, pixel,
                            radius=PICK_RADIUS)
        return None if hit is None else names[hit[0]]

    def _begin(self, handle: str, pixel: FloatArray, camera: CameraState) -> None:
        assert self._centre is not None
        c = self._centre.copy()
        c_px = camera.project(c[None])[0]
        v = towards_eye(camera, c)
        ring = self.ring(handle, camera)
        hit = pick_polyline([ring], camera, pixel, radius=np.inf)
        grab = _point_at_fraction(ring, hit[1]) if hit is not None else ring[0]
        if handle == "view":
            axis, sign, tangent = v, 1.0, None
        else:
            axis = self._axes[:, AXES.index(handle)].copy()
            along = float(axis @ v)
            sign = 1.0 if along >= 0 else -1.0
            tangent = None
            if abs(along) < EDGE_ON:
                # the ring's front point turns along axis x v: across the ring's screen line
                step = 1e-3 * float(np.linalg.norm(ring[0] - c))
                ends = camera.project(np.stack([c, c + step * _unit(np.cross(axis, v))]))
                d = ends[1] - ends[0]
                if np.all(np.isfinite(d)) and np.linalg.norm(d) > 0:
                    tangent = d / np.linalg.norm(d)
        radius_px = self.radius_px * (VIEW_RING_SCALE if handle == "view" else 1.0)
        self._turn = _Turn(handle, axis, c, c_px, pixel.copy(), grab, sign, tangent,
                           radius_px, _screen_angle(pixel, c_px))

    def _drag_to(self, pixel: FloatArray, snap: bool) -> None:
        turn = self._turn
        assert turn is not None
        if turn.tangent_px is not None:
            raw = float((pixel - turn.start_px) @ turn.tangent_px) / turn.radius_px
        else:
            if np.linalg.norm(pixel - turn.centre_px) >= 1.0:  # no angle at the centre
                a = _screen_angle(pixel, turn.centre_px)
                turn.swept += (a - turn.previous + np.pi) % (2 * np.pi) - np.pi
                turn.previous = a
            raw = turn.sign * turn.swept
        if snap and self.snap_degrees > 0:
            step = math.radians(self.snap_degrees)
            raw = round(raw / step) * step
        turn.angle = raw
        self.rotating.emit(turn.axis.copy(), turn.angle)

    def _finish(self) -> None:
        turn = self._turn
        assert turn is not None
        logger.debug("rotated %.2f° about %s", math.degrees(turn.angle), turn.handle)
        self.rotated.emit(turn.axis.copy(), turn.angle)


# --------------------------------------------------------------------------- move


@dataclass
class _Shift:
    """One move drag: the line or plane it moves along and where the press met it."""

    handle: str
    centre: FloatArray
    direction: FloatArray  # the axis (arrow) or the plane's normal (square, dot)
    start: float | FloatArray  # the axis parameter, or the plane point, under the press
    translation: FloatArray


def _axis_parameter(camera: CameraState, pixel: FloatArray, point: FloatArray,
                    axis: FloatArray) -> float | None:
    """Where on the line ``point + s * axis`` (unit axis) the ray through ``pixel`` passes
    nearest: ``s``, or None when the ray runs along the line."""
    origins, dirs = camera.rays(pixel[None])
    d = dirs[0]
    w0 = point - origins[0]
    b = float(axis @ d)
    denom = 1.0 - b * b
    if denom < 1e-9:
        return None
    return (b * float(d @ w0) - float(axis @ w0)) / denom


class MoveGizmo(_Gizmo):
    """Three axis arrows, a ground-plane square and a view-plane dot on the root; a drag gives
    a translation.

    Parameters
    ----------
    viewport : Viewport
        Its orientation's up axis is the ground plane's normal (unless :meth:`set_frame` gives
        one).
    length : float
        The arrows' length in pixels.

    Signals
    -------
    drag_started(handle)
        ``"x"``, ``"y"``, ``"z"`` (an arrow), ``"plane"`` (the ground square) or ``"view"``
        (the dot).
    moving(translation)
        Live: ``(3,) float64`` world vector since the press (snapped while Ctrl is held and
        :attr:`snap_step` is positive; the dot does not snap).
    moved(translation)
        At the release, once per drag.
    cancelled()
        Esc, a right click, or no motion.
    """

    moving = Signal(object)
    moved = Signal(object)

    def __init__(self, viewport: Viewport, *, length: float = ARROW_LENGTH_PX) -> None:
        super().__init__(viewport)
        self.length_px = float(length)
        #: Ctrl snaps the distance along an arrow, and both ground coordinates, to this step
        self.snap_step = 0.0
        self._up: FloatArray | None = None
        cone = pv.Cone(center=(0.5, 0.0, 0.0), direction=(1.0, 0.0, 0.0), height=1.0,
                       radius=1.0, resolution=20, capping=True).triangulate()
        self._cone_unit = np.asarray(cone.points, dtype=np.float64)  # tip at +x, base at 0
        self._colors = dict(zip(AXES, AXIS_COLORS))
        self._shafts = {n: self.layer.add(flat_actor(line_poly(2), c))
                        for n, c in self._colors.items()}
        self._cones = {n: self.layer.add(flat_actor(cone.copy(), c))
                       for n, c in self._colors.items()}
        square = pv.PolyData(np.zeros((4, 3), dtype=np.float32), faces=[4, 0, 1, 2, 3])
        self._plane = self.layer.add(flat_actor(square, VIEW_COLOR, opacity=PLANE_OPACITY))
        self._plane_edge = self.layer.add(flat_actor(line_poly(4, closed=True), VIEW_COLOR,
                                                     line_width=2.0))
        self._guide = self.layer.add(flat_actor(line_poly(2), VIEW_COLOR, line_width=1.5))
        self._dot = self.layer.add(flat_actor(pv.PolyData(np.zeros((1, 3), np.float32)),
                                              VIEW_COLOR))
        self._dot.prop.point_size = CENTRE_DOT_PX
        self._dot.prop.render_points_as_spheres = True
        #: what was drawn in the last frame: arrow segments (world) and the square's corners
        self.arrows: dict[str, FloatArray] = {}
        self.square: FloatArray | None = None
        self._hidden: set[str] = set()
        self._shift: _Shift | None = None
        self._restyle()

    # -- state -----------------------------------------------------------------------------------
    def ground_normal(self) -> FloatArray:
        return self._up.copy() if self._up is not None else \
            self.viewport.orientation.up_vector.astype(np.float64)

    def set_frame(self, centre: FloatArray | None, axes: FloatArray | None = None,
                  up: FloatArray | None = None) -> None:
        """Put the gizmo on the root (None hides it).

        Parameters
        ----------
        centre : (3,) float64 or None
            The root's world position.
        axes : (3, 3) float64, optional
            The arrows' directions as columns (the world's axes when omitted).
        up : (3,) float64, optional
            The ground plane's normal (the viewport's up axis when omitted).
        """
        self._up = None if up is None else _unit(np.asarray(up, dtype=np.float64))
        self._place(centre, axes)

    def _ground_axes(self) -> tuple[FloatArray, FloatArray, int]:
        """Two unit axes spanning the ground plane, and the index of the frame axis nearest up."""
        up = self.ground_normal()
        k = int(np.argmax(np.abs(self._axes.T @ up)))
        a, b = (self._axes[:, i] for i in range(3) if i != k)
        a = _unit(a - (a @ up) * up)
        b = _unit(np.cross(up, a))
        return a, b, k

    # -- geometry --------------------------------------------------------------------------------
    def _layout(self, camera: CameraState, centre: FloatArray) -> None:
        """Arrows, the square and which of them face the eye too squarely to drag."""
        scale = self.length_px * float(world_per_pixel(camera, centre[None])[0])
        v = towards_eye(camera, centre)
        self._hidden = set()
        self.arrows = {}
        for i, name in enumerate(AXES):
            a = self._axes[:, i]
            self.arrows[name] = np.stack([centre + SHAFT_START * scale * a, centre + scale * a])
            if abs(float(a @ v)) > HIDE_ALONG_VIEW:
                self._hidden.add(name)
        ga, gb, _ = self._ground_axes()
        n, f = PLANE_NEAR * scale, PLANE_FAR * scale
        self.square = centre + np.stack([n * ga + n * gb, f * ga + n * gb, f * ga + f * gb,
                                         n * ga + f * gb])
        if abs(float(self.ground_normal() @ v)) < HIDE_PLANE_EDGE_ON:
            self._hidden.add("plane")
        self._scale = scale

    def _update(self, camera: CameraState) -> None:
        if self._centre is None:
            return
        shift = self._shift if self._active is not None else None
        centre = self._centre if shift is None else shift.centre + shift.translation
        self._layout(camera, centre)
        for i, name in enumerate(AXES):
            a = self._axes[:, i]
            set_points(self._shafts[name], self.arrows[name])
            u, _ = _perpendicular(a, np.roll(a, 1))
            w = np.cross(a, u)
            frame = np.column_stack([a * CONE_LENGTH, u * CONE_RADIUS, w * CONE_RADIUS])
            tip_base = centre + (1.0 - CONE_LENGTH) * self._scale * a
            set_points(self._cones[name], tip_base + self._scale * self._cone_unit @ frame.T)
        set_points(self._dot, centre[None])
        assert self.square is not None
        set_points(self._plane, self.square)
        set_points(self._plane_edge, self.square)
        if shift is not None and shift.handle in AXES:
            reach = GUIDE_REACH * self._scale
            set_points(self._guide, np.stack([shift.centre - reach * shift.direction,
                                              shift.centre + reach * shift.direction]))
        self._restyle_visibility()

    def _restyle(self) -> None:
        _, _, k = self._ground_axes()
        plane_color = AXIS_COLORS[k]  # Blender colours a plane handle by its normal's axis
        for name in (*AXES, "plane"):
            hot = name in (self._hover, self._active)
            if name == "plane":
                self._plane.prop.color = highlighted(plane_color) if hot else plane_color
                self._plane_edge.prop.color = highlighted(plane_color) if hot else plane_color
                self._plane_edge.prop.line_width = HIGHLIGHT_WIDTH if hot else 2.0
                continue
            base = self._colors[name]
            for actor in (self._shafts[name], self._cones[name]):
                actor.prop.color = highlighted(base) if hot else base
            self._shafts[name].prop.line_width = HIGHLIGHT_WIDTH if hot else LINE_WIDTH
        if self._active in self._colors:
            self._guide.prop.color = self._colors[self._active]
        hot = "view" in (self._hover, self._active)
        self._dot.prop.point_size = CENTRE_DOT_HOT_PX if hot else CENTRE_DOT_PX
        self._restyle_visibility()

    def _restyle_visibility(self) -> None:
        for name in (*AXES, "plane"):
            on = name not in self._hidden and self._active in (None, name)
            actors = (self._plane, self._plane_edge) if name == "plane" else \
                (self._shafts[name], self._cones[name])
            for actor in actors:
                actor.SetVisibility(on)
        self._guide.SetVisibility(self._active in self._colors)

    # -- drag ------------------------------------------------------------------------------------
    def _hit(self, pixel: FloatArray, camera: CameraState) -> str | None:
        if self._centre is None:
            return None
        self._layout(camera, self._centre)
        dot = camera.project(self._centre[None])[0]
        if np.linalg.norm(pixel - dot) <= PICK_RADIUS:
            return "view"
        names = [n for n in AXES if n not in self._hidden]
        hit = pick_polyline([self.arrows[n] for n in names], camera, pixel, radius=PICK_RADIUS)
        if hit is not None:
            return names[hit[0]]
        if "plane" not in self._hidden and self.square is not None:
            corners = camera.project(self.square)
            if np.all(np.isfinite(corners)):
                poly = QPolygonF([QPointF(float(x), float(y)) for x, y in corners])
                if poly.containsPoint(QPointF(float(pixel[0]), float(pixel[1])),
                                      Qt.FillRule.OddEvenFill):
                    return "plane"
        return None

    def _begin(self, handle: str, pixel: FloatArray, camera: CameraState) -> None:
        assert self._centre is not None
        c = self._centre.copy()
        start: float | FloatArray
        if handle in ("plane", "view"):
            direction = self.ground_normal() if handle == "plane" else camera.frame()[2]
            start = camera.unproject_to_plane(pixel[None], point=c, normal=direction)[0]
        else:
            direction = self._axes[:, AXES.index(handle)].copy()
            s = _axis_parameter(camera, pixel, c, direction)
            start = 0.0 if s is None else s
        self._shift = _Shift(handle, c, direction, start, np.zeros(3))

    def _drag_to(self, pixel: FloatArray, snap: bool) -> None:
        shift = self._shift
        assert shift is not None
        camera = self.viewport.camera_state()
        step = self.snap_step if snap else 0.0
        if shift.handle in ("plane", "view"):
            assert isinstance(shift.start, np.ndarray)
            p = camera.unproject_to_plane(pixel[None], point=shift.centre,
                                          normal=shift.direction)[0]
            if np.all(np.isfinite(p)):
                t = p - shift.start
                if step > 0 and shift.handle == "plane":
                    ga, gb, _ = self._ground_axes()
                    t = (round(float(t @ ga) / step) * ga + round(float(t @ gb) / step) * gb) \
                        * step
                shift.translation = t
        else:
            s = _axis_parameter(camera, pixel, shift.centre, shift.direction)
            if s is not None:
                d = s - float(shift.start)
                if step > 0:
                    d = round(d / step) * step
                shift.translation = d * shift.direction
        self.moving.emit(shift.translation.copy())

    def _finish(self) -> None:
        shift = self._shift
        assert shift is not None
        logger.debug("moved by %s along %s", shift.translation, shift.handle)
        self.moved.emit(shift.translation.copy())
