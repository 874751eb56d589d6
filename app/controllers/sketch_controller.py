"""Sketch posing in the window: hover a limb, draw its new curve, then draw its shadow for depth.

:class:`SketchController` listens to the viewport's :class:`widgets.stroke_capture.StrokeCapture`
in sketch mode and turns strokes into :class:`app.commands.sketch_commands.SketchPoseCommand`
(the arithmetic from pixels to a pose is :mod:`geometry.posing`'s):

1. hovering highlights the limb (a run of the current pose's joints, :func:`limb_chains`) under
   the cursor and snaps to the nearest point on it;
2. pressing there picks the limb and the joint it pivots at: the last joint at or above the
   press that is not an automatic sub-joint (:func:`geometry.sketch.stroke_pivot`; so a stroke
   from anywhere on an extracted thigh pivots at the hip), or with Shift held at the press the
   limb's joint nearest it; the status bar names the pivot;
3. dragging draws on the plane through the start joint parallel to the view plane; the
   predicted limb (:func:`geometry.posing.predict_limb`) and its end point are drawn live;
   a stroke running on past the limb's tip continues into a child limb (whole-chain strokes);
4. release lays the chain along the stroke and pushes one undo command; the skin follows through
   the rig stage's ``pose_changed`` handler (the Deformation dock's method once it is ready,
   LBS meanwhile).  Bone lengths are kept, or with the Stretch
   Limbs toggle the bones take the stroke's arc length (:attr:`geometry.rig.Pose.stretch`);
   Reset Stretch gives them back their rest lengths;
5. the limb's shadow on the ground appears; a stroke starting near it sets the depth
   (:func:`geometry.posing.shadow_depth_curve`) and merges into the same undo command.

Esc cancels a stroke (and hides the shadow).  A stroke that starts on no limb, a click, a stroke
that doubles back, or one that leaves the view says why in the status bar and changes nothing.

References
----------
Chen, Wu, Lin, Su (2009), section III-B and Fig. 2.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from PySide6.QtCore import QEvent, QObject, QPoint, Qt
from PySide6.QtGui import QAction, QCursor, QKeyEvent, QUndoCommand, QUndoStack

from app.commands.pose_commands import constrained
from app.commands.sketch_commands import ResetStretchCommand, SketchPoseCommand, new_stroke_id
from app.core.curve_edits import ground_of
from app.document.document import Document
from geometry.bones import node_joints
from geometry.camera import CameraState
from geometry.errors import DualPoseError
from geometry.polyline import polyline_length
from geometry.posing import (
    chain_length,
    chain_pose,
    joint_positions,
    predict_limb,
    release_pose,
    shadow_depth,
    stroke_curve,
    stroke_polyline,
)
from geometry.rig import Pose, Rig
from geometry.sketch import (
    ScreenPick,
    check_stroke,
    fit_chain_to_curve,
    limb_chains,
    pick_on_screen,
    project_to_ground,
    stroke_pivot,
)
from geometry.types import FloatArray
from widgets.sketch_overlay import NavigationPopup, SketchGuides
from widgets.stroke_capture import StrokeCapture

if TYPE_CHECKING:
    from widgets.viewport import Viewport

logger = logging.getLogger(__name__)

#: pixels from a limb (or the shadow) within which the cursor snaps to it
PICK_RADIUS = 14.0
#: recent strokes kept for inspection (:attr:`SketchController.strokes`)
MAX_KEPT_STROKES = 64
#: held at the press, a stroke pivots at the limb's joint nearest the press (any sub-joint)
SUB_JOINT_MODIFIER = Qt.KeyboardModifier.ShiftModifier
#: a press this many pixels before a joint (on screen, along the limb) pivots at that joint
PIVOT_SNAP_PX = PICK_RADIUS / 2


@dataclass(frozen=True)
class Stroke:
    """A captured stroke: ``(k, 2)`` pixels and the camera they were drawn with."""

    points: np.ndarray
    camera: CameraState


def stretch_verb(rig: Rig, before: Pose, after: Pose, chain: np.ndarray) -> str | None:
    """``"Stretched ... by 1.25x"``-style words for a chain's change of length, or None.

    Returns a format string with one ``{}`` for the limb's name (None when the length changed
    by less than half a percent).
    """
    old = chain_length(rig, before, chain)
    ratio = chain_length(rig, after, chain) / old if old > 0 else 1.0
    if abs(ratio - 1.0) < 5e-3:
        return None
    return f"{'Stretched' if ratio > 1 else 'Shortened'} {{}} by {ratio:.2f}x"


@dataclass
class _Drag:
    """The stroke being drawn."""

    depth: bool
    camera: CameraState
    chain: np.ndarray  # joints of the picked limb from the start joint (view strokes)
    plane_point: FloatArray
    plane_normal: FloatArray


@dataclass
class _Shadow:
    """The last view-plane stroke, waiting for its ground stroke."""

    stroke_id: int
    chain: np.ndarray
    view_curve: FloatArray  # (p, 3), starts at the chain's start joint
    camera: CameraState
    pose: Pose  # the pose that stroke (and any depth stroke since) made
    pixels: np.ndarray  # the shadow on screen


class SketchController(QObject):
    """Receives the stroke overlay's intents; with a document and undo stack, poses the rig.

    Parameters
    ----------
    capture : StrokeCapture
        The viewport's stroke overlay.
    status : callable, optional
        Shows a status-bar message.
    document, undo_stack : optional
        Where poses go.  Without them strokes are only recorded (:attr:`strokes`).
    viewport : Viewport, optional
        Gives the up axis (ground plane) and takes the navigation pop-up's camera moves.
    """

    def __init__(
        self,
        capture: StrokeCapture,
        *,
        status: Callable[[str], None] | None = None,
        document: Document | None = None,
        undo_stack: QUndoStack | None = None,
        viewport: Viewport | None = None,
    ) -> None:
        super().__init__(capture)
        self.capture = capture
        self.strokes: list[Stroke] = []
        self._status = status or (lambda _msg: None)
        self.document = document
        self.undo_stack = undo_stack
        self.viewport = viewport
        self.guides = SketchGuides(capture)
        self.navigation = NavigationPopup(capture)
        self.navigation.move(8, 8)
        self.navigation.setVisible(False)
        self.navigation.rotate_requested.connect(self.orbit)
        self.navigation.zoom_requested.connect(self.zoom)
        self.act_stretch = QAction("S&tretch Limbs", capture, checkable=True)
        self.act_stretch.setToolTip(
            "Sketch: spread the limb over the whole stroke instead of keeping it to its length"
        )
        self.act_reset_stretch = QAction("&Reset Stretch", capture)
        self.act_reset_stretch.setToolTip(
            "Give the selected bone's limb (or, with none selected, every bone) its rest length"
        )
        self.act_reset_stretch.triggered.connect(lambda: self.reset_stretch())
        self.last_message = ""
        self._depth_note = ""  # why the last depth stroke's shadow gave no depth, if it did not
        #: after a view stroke, put the pointer on the limb's shadow (the paper's step to depth)
        self.cursor_to_shadow = True
        self._drag: _Drag | None = None
        self._pushing = False
        self._shadow: _Shadow | None = None
        self._hover: ScreenPick | None = None
        self._limbs_key: object = None
        self._limbs: tuple[np.ndarray, ...] = ()
        self._pos_key: tuple[object, object] | None = None
        self._pivots_key: tuple[object, object] | None = None
        self._pivot_mask = np.zeros(0, dtype=bool)
        self._pos: FloatArray | None = None
        capture.setMouseTracking(True)
        capture.installEventFilter(self)
        capture.stroke_started.connect(self._on_started)
        capture.stroke_moved.connect(self._on_moved)
        capture.stroke_finished.connect(self._on_finished)
        capture.stroke_cancelled.connect(self._on_cancelled)
        capture.stroke_clicked.connect(self._on_clicked)
        capture.hover_moved.connect(self._on_hover)
        if viewport is not None:
            viewport.camera_changed.connect(self._on_camera_changed)
        if document is not None:
            document.pose_changed.connect(self._on_pose_changed)
            document.rig_changed.connect(self.reset)
            document.mesh_changed.connect(self.reset)

    # -- public state ----------------------------------------------------------------------------
    @property
    def last_stroke(self) -> Stroke | None:
        return self.strokes[-1] if self.strokes else None

    @property
    def stretch(self) -> bool:
        return self.act_stretch.isChecked()

    @property
    def shadow_pixels(self) -> np.ndarray | None:
        """The limb's shadow on screen while a depth stroke may follow, else None."""
        return None if self._shadow is None else self._shadow.pixels

    @property
    def limbs(self) -> tuple[np.ndarray, ...]:
        """Joint chains of the rig's limbs (:func:`geometry.sketch.limb_chains`)."""
        rig = self._rig()
        if rig is None:
            return ()
        if self._limbs_key is not rig:
            self._limbs_key, self._limbs = rig, limb_chains(rig.parents)
        return self._limbs

    def _pivots(self) -> np.ndarray:
        """``(J,)`` bool: joints a stroke pivots at without Shift.

        A rig bound to the document's skeleton pivots at the joints on its nodes (extracted, or
        added with Split Link); the joints Bind Skin sampled between them are sub-joints
        (:func:`geometry.bones.node_joints`).  An imported rig's joints are all the artist's.
        """
        s = self.document.state if self.document is not None else None
        rig = None if s is None else s.rig
        if rig is None:
            return np.zeros(0, dtype=bool)
        key = self._pivots_key
        if key is None or key[0] is not rig or key[1] is not s.skeleton:
            self._pivots_key = (rig, s.skeleton)
            self._pivot_mask = (np.ones(rig.n_joints, dtype=bool) if s.skeleton is None
                                else node_joints(rig, s.skeleton))
        return self._pivot_mask

    def status(self, message: str) -> None:
        self.last_message = message
        self._status(message)

    def reset(self) -> None:
        """Forget the shadow and the guides (new rig or mesh, Esc)."""
        self._drag = None
        self._shadow = None
        self._hover = None
        self.guides.clear()
        self.capture.clear()

    def set_active(self, active: bool) -> None:
        """Sketch mode entered or left: the navigation pop-up shows only in sketch mode."""
        self.navigation.setVisible(bool(active) and self.document is not None)
        if not active:
            self.reset()

    # -- document helpers ------------------------------------------------------------------------
    def _rig(self) -> Rig | None:
        return None if self.document is None else self.document.state.rig

    def _pose(self) -> Pose | None:
        s = self.document.state if self.document is not None else None
        if s is None or s.rig is None:
            return None
        if s.pose is None or s.pose.rotations.shape[0] != s.rig.n_joints:
            return Pose.identity(s.rig.n_joints)
        return s.pose

    def _positions(self) -> FloatArray | None:
        rig, pose = self._rig(), self._pose()
        if rig is None or pose is None:
            return None
        if self._pos_key is None or self._pos_key[0] is not rig or self._pos_key[1] is not pose:
            self._pos_key, self._pos = (rig, pose), joint_positions(rig, pose)
        return self._pos

    def _ground(self) -> tuple[FloatArray, float]:
        """Up vector and height of the ground plane (the grid under the rest mesh, along the
        document's orientation)."""
        if self.document is None:
            return np.array([0.0, 1.0, 0.0]), 0.0
        return ground_of(self.document.state)

    def _camera(self) -> CameraState:
        if self.viewport is not None:
            return self.viewport.camera_state()
        return self.capture._camera_provider()

    def _limb_pixels(self, camera: CameraState) -> list[np.ndarray]:
        pos = self._positions()
        if pos is None:
            return []
        return [camera.project(pos[limb]) for limb in self.limbs]

    def _ready(self) -> bool:
        if self.document is None or self.undo_stack is None:
            return False
        if self._rig() is None:
            self.status(
                "Sketching poses a rig: bind the skin (Rig > Bind Skin) or import a rigged "
                "character first."
            )
            return False
        return True

    # -- hover -----------------------------------------------------------------------------------
    def _on_hover(self, x: float, y: float) -> None:
        if self.document is None or self._rig() is None or self._drag is not None:
            return
        camera = self._camera()
        p = np.array([x, y])
        if self._near_shadow(p):
            self._hover = None
            self.guides.clear("highlight")
            self.guides.set_markers(snap=self._snap_to(self._shadow.pixels, p))
            return
        lines = self._limb_pixels(camera)
        pick = pick_on_screen(lines, p, radius=PICK_RADIUS)
        self._hover = pick
        if pick is None:
            self.guides.clear("highlight")
            self.guides.set_markers()
        else:
            self.guides.set_line("highlight", lines[pick.index])
            self.guides.set_markers(snap=pick.point)

    def _near_shadow(self, p: np.ndarray) -> bool:
        if self._shadow is None:
            return False
        pick = pick_on_screen([self._shadow.pixels], p, radius=PICK_RADIUS)
        return pick is not None

    @staticmethod
    def _snap_to(line: np.ndarray, p: np.ndarray) -> np.ndarray | None:
        pick = pick_on_screen([line], p, radius=np.inf)
        return None if pick is None else pick.point

    # -- strokes ---------------------------------------------------------------------------------
    def _on_started(self) -> None:
        self._drag = None
        if not self._ready():
            return
        pts = self.capture.current_points()
        if len(pts) == 0:
            return
        p = pts[0]
        camera = self._camera()
        _, _, forward = camera.frame()
        if self._near_shadow(p):
            up, height = self._ground()
            self._drag = _Drag(True, camera, self._shadow.chain, up * height, up)
            self.guides.clear("highlight")
            return
        lines = self._limb_pixels(camera)
        pick = pick_on_screen(lines, p, radius=PICK_RADIUS)
        if pick is None:
            self.status("No limb here: start the stroke on a limb (it lights up under the cursor).")
            self.guides.clear()
            return
        limb = self.limbs[pick.index]
        rig = self._rig()
        assert rig is not None
        if self.capture.press_modifiers() & SUB_JOINT_MODIFIER:
            start = min(pick.nearest_vertex, len(limb) - 2)
            how = ", the joint nearest the press (Shift held)."
        else:
            start = stroke_pivot(lines[pick.index], pick, self._pivots()[limb],
                                 snap=PIVOT_SNAP_PX)
            how = "; hold Shift as you press to pivot at the joint nearest the press."
        chain = limb[start:]
        pos = self._positions()
        assert pos is not None
        self._drag = _Drag(False, camera, chain, pos[chain[0]].copy(), forward)
        self.status(f"Pivot: {rig.names[int(chain[0])]}{how}")
        self.guides.set_line("highlight", lines[pick.index])
        # the last limb's shadow stays until this stroke poses (a rejected one leaves it usable)
        self.guides.set_markers(snap=camera.project(pos[chain[0]])[0])

    def _on_moved(self, pixels: np.ndarray) -> None:
        drag = self._drag
        if drag is None or len(pixels) < 2:
            return
        try:
            chain3d = self._preview(drag, pixels)
        except DualPoseError:
            return
        if chain3d is None:
            return
        if drag.depth:
            # depth slides joints along their viewing rays, so the limb's image stays on the
            # first stroke: what changes, and what to preview, is its shadow
            up, height = self._ground()
            chain3d = project_to_ground(chain3d, up=up, height=height)
        px = drag.camera.project(chain3d)
        self.guides.set_line("predicted", px)
        self.guides.set_markers(snap=self.guides.snap_point, end=px[-1])

    def preview_chain(self, pixels: np.ndarray) -> FloatArray | None:
        """The predicted chain (world positions) for a partial stroke, or None (no stroke)."""
        return None if self._drag is None else self._preview(self._drag, pixels)

    def _preview(self, drag: _Drag, pixels: np.ndarray) -> FloatArray | None:
        rig, pos = self._rig(), self._positions()
        if rig is None or pos is None:
            return None
        if drag.depth:
            curve = self._depth_curve(drag, pixels)
            if curve is None:
                return None
            return fit_chain_to_curve(
                joint_positions(rig, self._shadow.pose)[self._shadow.chain], curve,
                stretch=self.stretch,
            )
        curve = stroke_curve(pixels, drag.camera, point=drag.plane_point, normal=drag.plane_normal)
        if len(curve) < 2:
            return None
        return predict_limb(rig, pos, self.limbs, drag.chain, curve, normal=drag.plane_normal,
                            stretch=self.stretch)

    def _on_finished(self, points: np.ndarray, camera: CameraState) -> None:
        self.strokes.append(Stroke(points, camera))
        del self.strokes[:-MAX_KEPT_STROKES]
        drag, self._drag = self._drag, None
        self.guides.clear("predicted", "highlight")  # the limb lit at the press has moved
        self.guides.set_markers()
        if self.document is None or self.undo_stack is None:
            length = polyline_length(points)
            self.status(f"Stroke captured: {len(points)} points, {length:.0f} px")
            return
        if drag is None:
            if self._rig() is not None:
                self.status(
                    "No limb here: start the stroke on a limb (it lights up under the cursor); "
                    "the pose is unchanged."
                )
            self._restore_shadow()
            return
        check = check_stroke(points)
        if not check.ok:
            self.status(check.reason + " The pose is unchanged.")
            self._restore_shadow()
            return
        w, h = camera.width, camera.height
        inside = (points[:, 0] >= 0) & (points[:, 0] < w) & (points[:, 1] >= 0) & (
            points[:, 1] < h)
        if not inside.all():
            self.status("The stroke left the view: keep it inside the window. The pose is "
                        "unchanged.")
            self._restore_shadow()
            return
        try:
            if drag.depth:
                self._finish_depth(drag, points)
            else:
                self._finish_view(drag, points)
        except DualPoseError as exc:
            self.status(f"Cannot pose from this stroke: {exc}")
            self._restore_shadow()

    def _finish_view(self, drag: _Drag, points: np.ndarray) -> None:
        rig, pose, pos = self._rig(), self._pose(), self._positions()
        assert rig is not None and pose is not None and pos is not None
        curve = stroke_polyline(points, drag.camera, point=drag.plane_point,
                                normal=drag.plane_normal)
        if len(curve) < 2:
            self.status("The stroke does not meet the drawing plane; the pose is unchanged.")
            return
        new_pose, chain = release_pose(rig, pose, pos, self.limbs, drag.chain, curve,
                                       normal=drag.plane_normal, stretch=self.stretch)
        # X-Mirror and pins (Pose menu), as every pose edit
        new_pose = constrained(self.document, pose, new_pose, stretch=self.stretch)
        curve = curve - curve[0] + pos[chain[0]]
        stroke_id = new_stroke_id()
        name = rig.names[int(chain[0])]
        if len(chain) > len(drag.chain):
            name = f"{name}–{rig.names[int(chain[-1])]}"
        cmd = SketchPoseCommand(self.document, new_pose, limb=name, stroke_id=stroke_id)
        self._shadow = None
        self._push(cmd)
        self._set_shadow(_Shadow(stroke_id, chain, curve, drag.camera, new_pose, np.zeros((0, 2))))
        self._move_cursor_to_shadow()
        verb = stretch_verb(rig, pose, new_pose, chain) if self.stretch else None
        self.status(
            f"{(verb or 'Posed {}').format(name)} ({len(chain) - 1} bones). Draw along its "
            "shadow on the ground to set its depth, or Ctrl+Z to undo."
        )

    def _depth_curve(
        self, drag: _Drag, pixels: np.ndarray, *, nurbs: bool = False
    ) -> FloatArray | None:
        shadow = self._shadow
        rig = self._rig()
        if shadow is None or rig is None:
            return None
        ground = (stroke_polyline if nurbs else stroke_curve)(
            pixels, drag.camera, point=drag.plane_point, normal=drag.plane_normal)
        if len(ground) < 2:
            return None
        up, height = self._ground()
        depth = shadow_depth(shadow.view_curve, shadow.camera, ground,
                             joint_positions(rig, shadow.pose)[shadow.chain], up=up, height=height,
                             quick=not nurbs)
        self._depth_note = depth.message
        return depth.positions

    def _finish_depth(self, drag: _Drag, points: np.ndarray) -> None:
        shadow = self._shadow
        rig = self._rig()
        assert shadow is not None and rig is not None
        curve = self._depth_curve(drag, points, nurbs=True)
        if curve is None:
            self.status("The stroke misses the ground plane; the pose is unchanged.")
            self._restore_shadow()
            return
        new_pose, _ = chain_pose(rig, shadow.pose, shadow.chain, curve, stretch=self.stretch)
        new_pose = constrained(self.document, shadow.pose, new_pose, stretch=self.stretch)
        cmd = SketchPoseCommand(
            self.document, new_pose, limb=rig.names[int(shadow.chain[0])],
            stroke_id=shadow.stroke_id, depth=True,
        )
        before = shadow.pose
        self._shadow = None
        self._push(cmd)
        shadow.pose = new_pose
        self._set_shadow(shadow)
        name = rig.names[int(shadow.chain[0])]
        verb = stretch_verb(rig, before, new_pose, shadow.chain) if self.stretch else None
        self.status(f"Set the depth of {name}" + (f"; {verb.format('it')}." if verb else ".")
                    + (f" {self._depth_note}" if self._depth_note else ""))

    def stretch_of(self, joint: int) -> float | None:
        """The current pose's length factor of the bone ending at ``joint`` (None: no rig)."""
        pose = self._pose()
        if pose is None or not 0 <= joint < pose.stretch.shape[0]:
            return None
        return float(pose.stretch[joint])

    def reset_stretch(self, joint: int | None = None) -> bool:
        """Rest lengths for the limb holding ``joint`` (default: the selected one, else all).

        One undo command; returns whether anything changed (the status bar says why not).
        """
        rig = self._rig()
        if rig is None or self.document is None or self.undo_stack is None:
            self.status("There is no rig to reset: bind the skin (Rig > Bind Skin) first.")
            return False
        if joint is None:
            joint = self.document.selection.active_joint
        joints, limb = None, ""
        if joint is not None and 0 <= joint < rig.n_joints:
            for lb in self.limbs:
                if joint in lb:
                    # the bone into a limb's first joint belongs to its parent limb
                    joints, limb = lb[1:], rig.names[int(lb[0])]
                    break
        try:
            cmd = ResetStretchCommand(self.document, joints, limb=limb)
        except DualPoseError as exc:
            self.status(f"{str(exc)[0].upper()}{str(exc)[1:]}.")
            return False
        self.undo_stack.push(cmd)
        self.status(f"{cmd.text()}: the bones have their rest lengths again (Ctrl+Z to undo).")
        return True

    def _set_shadow(self, shadow: _Shadow) -> None:
        rig = self._rig()
        assert rig is not None
        up, height = self._ground()
        chain3d = joint_positions(rig, shadow.pose)[shadow.chain]
        ground = project_to_ground(chain3d, up=up, height=height)
        shadow.pixels = self._camera().project(ground)
        self._shadow = shadow
        self.guides.set_line("shadow", shadow.pixels)

    def _move_cursor_to_shadow(self) -> None:
        shadow = self._shadow
        if not self.cursor_to_shadow or shadow is None or len(shadow.pixels) == 0:
            return
        x, y = shadow.pixels[0]
        if not (0 <= x < self.capture.width() and 0 <= y < self.capture.height()):
            return  # off screen: leave the pointer where the stroke ended
        QCursor.setPos(self.capture.mapToGlobal(QPoint(round(float(x)), round(float(y)))))

    def _restore_shadow(self) -> None:
        if self._shadow is not None:
            self.guides.set_line("shadow", self._shadow.pixels)

    def _on_clicked(self, _x: float, _y: float) -> None:
        self._drag = None
        self.guides.clear("predicted")
        if self.document is not None and self._rig() is not None:
            self.status(check_stroke(np.zeros((1, 2))).reason + " The pose is unchanged.")

    def _on_cancelled(self) -> None:
        self._drag = None
        self.guides.clear("predicted")
        self.guides.set_markers()
        self.status("Stroke cancelled; the pose is unchanged.")

    def _on_pose_changed(self) -> None:
        # an undo, a key-pose or an FK edit: the shadow and the stroke's trace on screen no
        # longer belong to the pose
        if self._pushing or self.document is None:
            return
        if self._shadow is not None and self.document.state.pose is self._shadow.pose:
            return
        self._shadow = None
        self.guides.clear("shadow")
        self.capture.clear()

    def _push(self, cmd: QUndoCommand) -> None:
        """Push a stroke's own command: its trace stays on screen."""
        assert self.undo_stack is not None
        self._pushing = True
        try:
            self.undo_stack.push(cmd)
        finally:
            self._pushing = False

    def eventFilter(self, obj: QObject, event: QEvent) -> bool:
        if (
            obj is self.capture
            and event.type() == QEvent.Type.KeyPress
            and isinstance(event, QKeyEvent)
            and event.key() == Qt.Key.Key_Escape
            and self._drag is None
        ):
            self.reset()
        return False

    # -- navigation pop-up -----------------------------------------------------------------------
    def orbit(self, azimuth: float, elevation: float) -> None:
        """Orbit the viewport's camera (degrees) about the focal point."""
        if self.viewport is None:
            return
        cam = self.viewport.plotter.camera
        cam.Azimuth(float(azimuth))
        cam.Elevation(float(elevation))
        cam.OrthogonalizeViewUp()
        self._after_camera_move()

    def zoom(self, factor: float) -> None:
        """Dolly the viewport's camera towards the focal point (``factor`` > 1 zooms in)."""
        if self.viewport is None:
            return
        self.viewport.plotter.camera.Dolly(float(factor))
        self._after_camera_move()

    def _after_camera_move(self) -> None:
        assert self.viewport is not None
        self.viewport.plotter.renderer.ResetCameraClippingRange()
        self.viewport.render()
        self.viewport.camera_changed.emit()  # -> _on_camera_changed

    def _on_camera_changed(self) -> None:
        # guides are screen pixels: the shadow is projected anew, the rest waits for the pointer
        if self._shadow is not None and self._rig() is not None:
            self._set_shadow(self._shadow)
        self.guides.clear("highlight", "predicted")
        self.guides.set_markers()
