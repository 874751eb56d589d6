"""Posing by FK: the rig's bones, the selected joint, its rotation, the weight view.

:class:`PosingController` draws the bones, the weight colours and the probed vertex's marker at
the pose the window's :class:`app.skin_model.SkinModel` shows (on its ``skin_changed``), picks a
bone or, in the weight view, a vertex with a click, and turns the arrow keys, the Rig dock's
angle sliders and *Reset Pose* into the undo commands of :mod:`app.commands.rig_commands`.

The selected joints and the probed vertex are the document's
(:class:`app.document.document.Selection`); *Weight View* and *Show Rest Pose* are view options
(:class:`app.document.document.ViewOptions`).  Any view of the selection (the bone list, a graph
editor) follows ``Document.selection_changed`` as this one does.
"""

from __future__ import annotations

import logging

import numpy as np
from PySide6.QtCore import QEvent, QObject, QPointF, QSignalBlocker, Qt
from PySide6.QtGui import QAction

from app.commands.rig_commands import ResetPoseCommand, RotateBoneCommand
from app.controllers.context import Controller, ControllerContext, is_click, view_action
from geometry.picking import pick_point, pick_polyline, pick_vertex
from geometry.rig import (
    forward_kinematics,
    local_euler_degrees,
    quat_from_euler_degrees,
    rotated_local,
)
from widgets.rig_panel import RigPanel
from widgets.skeleton_view import SkeletonView

logger = logging.getLogger(__name__)

#: one key press turns the selected bone by this much
ROTATION_STEP_DEG = 5.0
ROTATE_HINT = ("←/→ turn about the view's up axis, ↑/↓ about its right axis, "
               f"PgUp/PgDn roll ({ROTATION_STEP_DEG:g}° a step)")


class PosingController(Controller):
    """Bones, joint selection, FK rotation, weight view and rest pose.  One per main window.

    Parameters
    ----------
    ctx : ControllerContext
    panel : RigPanel
        The Rig dock: bone list, weight and rest-pose boxes, angles, *Reset Pose*.
    view : SkeletonView
        Where the bones, weights and marker are drawn.
    """

    def __init__(self, ctx: ControllerContext, panel: RigPanel, view: SkeletonView) -> None:
        super().__init__(ctx)
        self.panel = panel
        self.view = view
        self._press: QPointF | None = None
        self._make_actions()
        d = self.document
        d.mesh_changed.connect(self._show_influences_text)
        d.rig_changed.connect(self._on_rig_changed)
        d.selection_changed.connect(self._on_selection_changed)
        d.view_options_changed.connect(self._on_view_options_changed)
        self.skin.skin_changed.connect(self._on_skin_changed)
        p = panel
        p.reset_pose_requested.connect(self.reset_pose)
        p.bone_selected.connect(self._on_list_bone)
        p.weight_view_toggled.connect(self.set_weight_view)
        p.rest_pose_toggled.connect(self.set_show_rest)
        p.rotation_edited.connect(self._on_rotation_edited)
        p.rotation_entered.connect(
            lambda j, x, y, z: self._on_rotation_edited(j, x, y, z, merge=False))
        self.viewport.plotter.installEventFilter(self)
        self._on_rig_changed()

    def _make_actions(self) -> None:
        vo = self.document.view_options
        c = self.ctx
        self.act_weights = view_action(c, "&Weight View", self.set_weight_view, "W",
                                       checkable=True, checked=vo.weights)
        self.act_rest = view_action(c, "Show Rest P&ose", self.set_show_rest, "P",
                                    checkable=True, checked=vo.rest_pose)
        self.act_reset_pose = view_action(c, "Reset Pose", self.reset_pose)
        self.rotate_actions: dict[str, QAction] = {}
        for key, (label, axis, sign) in {
            "Left": ("Turn Left", "up", -1.0),
            "Right": ("Turn Right", "up", 1.0),
            "Up": ("Tilt Up", "right", -1.0),
            "Down": ("Tilt Down", "right", 1.0),
            "PgUp": ("Roll Left", "forward", -1.0),
            "PgDown": ("Roll Right", "forward", 1.0),
        }.items():
            self.rotate_actions[key] = view_action(
                c, label, lambda axis=axis, sign=sign: self.rotate_selected(axis, sign), key
            )
        #: the Rig menu's view toggles
        self.view_actions = (self.act_weights, self.act_rest)

    # -- document -> view ------------------------------------------------------------------------
    def _on_rig_changed(self) -> None:
        rig = self.document.state.rig
        for act in (self.act_weights, self.act_rest, self.act_reset_pose,
                    *self.rotate_actions.values()):
            act.setEnabled(rig is not None)
        self._draw_bones(render=True)

    def _draw_bones(self, *, render: bool) -> None:
        """Bones, weights, sliders and the probed vertex's marker at the skin's shown pose."""
        s = self.document.state
        rig, pose, points = s.rig, self.skin.pose, self.skin.points
        if rig is not None and pose is not None and points is not None:
            frames = forward_kinematics(rig, pose)
            self.view.set_bones(frames[:, :3, 3], rig.parents,
                                selected=self.document.selection.active_joint, render=False)
        else:
            self.view.set_bones(None, None, render=False)
        self.view.set_visible(bones=self.document.view_options.bones_shown(s), render=False)
        self.view.refresh_mesh(render=False)  # X-ray opacity depends on what is shown
        self._sync_sliders()
        self._update_weights()
        picked = self.document.selection.vertices
        v = picked[0] if picked else None
        probe = points is not None and v is not None and v < len(points) and \
            self.document.view_options.weights
        self.view.set_marker(points[v] if probe else None, render=False)
        if render:
            self.viewport.render()

    def _on_skin_changed(self) -> None:
        # the viewport's mesh view renders after this (widgets.viewport.Viewport.show_skin)
        self._draw_bones(render=False)

    def _sync_sliders(self) -> None:
        pose = self.skin.current_pose()
        j = self.document.selection.active_joint
        if pose is None or j is None:
            self.panel.set_rotation(None)
            return
        self.panel.set_rotation(local_euler_degrees(pose.rotations[j]))

    def _update_weights(self) -> None:
        rig, joint = self.document.state.rig, self.document.selection.active_joint
        if not self.document.view_options.weights or rig is None or rig.weights is None:
            self.view.set_weights(None, render=False)
            return
        if joint is None:
            values = np.zeros(rig.weights.shape[0])
        else:
            values = np.asarray(rig.weights[:, [joint]].toarray()).ravel()
        self.view.set_weights(values, render=False)

    # -- view options ----------------------------------------------------------------------------
    def set_weight_view(self, on: bool) -> None:
        self.document.set_view_options(weights=bool(on))
        if on:
            self.ctx.status("Weight view: pick a bone (list or click); click the mesh for a "
                            "vertex's influences")

    def set_show_rest(self, on: bool) -> None:
        self.document.set_view_options(rest_pose=bool(on))

    def _on_view_options_changed(self) -> None:
        """The menu's check marks, the dock's boxes and the bones follow the view options."""
        vo = self.document.view_options
        for act, on in ((self.act_weights, vo.weights), (self.act_rest, vo.rest_pose)):
            with QSignalBlocker(act):
                act.setChecked(on)
        for box, on in ((self.panel.weight_check, vo.weights),
                        (self.panel.rest_check, vo.rest_pose)):
            with QSignalBlocker(box):
                box.setChecked(on)
        self._draw_bones(render=True)

    # -- selection -------------------------------------------------------------------------------
    def select_joint(self, joint: int | None) -> None:
        """Make ``joint`` the selection (``None``: no joint)."""
        rig = self.document.state.rig
        if rig is None or joint is None or not 0 <= joint < rig.n_joints:
            joint = None
        self.document.select(joints=() if joint is None else (int(joint),))
        if joint is not None:
            assert rig is not None
            self.ctx.status(f"Bone {rig.names[joint]}: {ROTATE_HINT}", 10000)

    def _on_list_bone(self, row: int) -> None:
        self.select_joint(row if row >= 0 else None)
        # the arrow keys turn the bone now, rather than walk the list
        self.viewport.setFocus(Qt.FocusReason.OtherFocusReason)

    def _on_selection_changed(self) -> None:
        """The bones' highlight, the weights, the angles and the probed vertex's influences
        follow the selection."""
        self._show_influences_text()
        self._draw_bones(render=True)

    def _on_skeleton_spot(self, px: tuple[float, float]) -> bool:
        """A node or link of the shown skeleton is under ``px`` (that click is the skeleton's)."""
        s = self.document.state
        sk = s.skeleton
        if sk is None or not self.document.view_options.skeleton_shown(s):
            return False
        cam = self.viewport.camera_state()
        return pick_point(sk.nodes, cam, px) is not None or \
            pick_polyline([lk.points for lk in sk.linkages], cam, px) is not None

    def pick(self, x: float, y: float) -> str:
        """What a click at widget pixel ``(x, y)`` selects: ``"bone"``, ``"vertex"`` (in the
        weight view) or ``""`` (also where the shown skeleton takes the click)."""
        s = self.document.state
        rig = s.rig
        px = (float(x), float(y))
        if rig is None or self._on_skeleton_spot(px):
            return ""
        cam = self.viewport.camera_state()
        if self.document.view_options.bones_shown(s) and self.view.bone_segments is not None:
            hit = pick_polyline(list(self.view.bone_segments), cam, px)
            if hit is not None:
                child = np.flatnonzero(rig.parents >= 0)[hit[0]]
                self.select_joint(int(rig.parents[child]))
                return "bone"
        if self.document.view_options.weights and self.skin.points is not None:
            v = pick_vertex(self.skin.points, cam, px)
            if v is not None:
                self.show_influences(v)
                return "vertex"
        return ""

    def influences(self, vertex: int) -> list[tuple[str, float]]:
        rig = self.document.state.rig
        if rig is None or rig.weights is None:
            return []
        w = rig.weights
        lo, hi = w.indptr[vertex], w.indptr[vertex + 1]
        pairs = sorted(zip(w.indices[lo:hi], w.data[lo:hi], strict=True), key=lambda t: -t[1])
        return [(rig.names[int(j)], float(x)) for j, x in pairs if x > 0]

    def _influences_text(self, vertex: int) -> str:
        infl = self.influences(vertex)
        return f"Vertex {vertex}: " + (
            ", ".join(f"{n} {w:.3f}" for n, w in infl) if infl else "no weights"
        )

    def _show_influences_text(self) -> None:
        picked = self.document.selection.vertices
        self.panel.set_influences(self._influences_text(picked[0]) if picked else "")

    def show_influences(self, vertex: int) -> None:
        """Probe ``vertex``: its influences in the dock and the status bar, a marker on it."""
        self.document.select(vertices=(int(vertex),))
        self.ctx.status(self._influences_text(int(vertex)))

    # -- FK posing -------------------------------------------------------------------------------
    def rotate_selected(self, axis: str, sign: float, degrees: float = ROTATION_STEP_DEG) -> bool:
        """Turn the selected bone about the view's ``"up"``, ``"right"`` or ``"forward"`` axis."""
        rig, j = self.document.state.rig, self.document.selection.active_joint
        if rig is None or j is None:
            self.ctx.status("Select a bone first (in the Rig dock or by clicking it)")
            return False
        right, up, forward = self.viewport.camera_state().frame()
        world_axis = {"up": up, "right": right, "forward": forward}[axis]
        pose = self.skin.current_pose()
        assert pose is not None
        q = rotated_local(rig, pose, j, world_axis, sign * degrees)
        if self.document.view_options.rest_pose:
            self.set_show_rest(False)
        return self.ctx.push(lambda: RotateBoneCommand(self.document, j, q))

    def _on_rotation_edited(
        self, joint: int, x: float, y: float, z: float, *, merge: bool = True
    ) -> None:
        """The dock's angles: a slider drag merges into one undo step, a typed angle does not."""
        rig = self.document.state.rig
        if rig is None or not 0 <= joint < rig.n_joints:
            return
        if self.document.selection.active_joint != joint:
            self.select_joint(joint)
        q = quat_from_euler_degrees(np.array([x, y, z]))
        self.ctx.push(lambda: RotateBoneCommand(self.document, joint, q, merge=merge))

    def reset_pose(self) -> bool:
        if self.document.state.rig is None:
            return False
        return self.ctx.push(lambda: ResetPoseCommand(self.document))

    # -- mouse -----------------------------------------------------------------------------------
    def eventFilter(self, obj: QObject, event: QEvent) -> bool:
        if obj is not self.viewport.plotter or self.viewport.sketch_mode:
            return False
        et = event.type()
        if et not in (QEvent.Type.MouseButtonPress, QEvent.Type.MouseButtonRelease) or \
                event.button() != Qt.MouseButton.LeftButton:  # type: ignore[attr-defined]
            return False
        pos = event.position()  # type: ignore[attr-defined]
        if et == QEvent.Type.MouseButtonPress:
            self._press = QPointF(pos)
            return False
        press, self._press = self._press, None
        if is_click(press, pos):
            self.pick(pos.x(), pos.y())
        return False
