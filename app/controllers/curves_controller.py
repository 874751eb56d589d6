"""The animation editors in the window: the Graph Editor and Dope Sheet docks and the action
selector.

:class:`CurvesController` shows the active action's per-joint timing curves
(:mod:`geometry.fcurve`) in a :class:`widgets.graph_editor.GraphEditor` (the selected joints',
or every keyed joint's when none is selected, with their Euler angles and the root translation
as read-only guides) and in a :class:`widgets.dope_sheet.DopeSheet` (a row per keyed joint under
the summary), and the actions in a :class:`widgets.action_bar.ActionBar` over the dope sheet
(as Blender's Action Editor has its selector).  A finished gesture is one undo command
(:mod:`app.commands.curve_commands`, the fields from :mod:`app.core.curve_edits`); a drag shows
its in-between at the current frame live, as navigation (no undo step).  Playback, the trail,
render and export read the curves through :func:`app.core.playback.sample_action`.

Trajectories: with the motion trail on and a joint selected, a press on a trail point drags it
(an :class:`widgets.ik_handle.IKHandle` over the trail's points) and the release keys the pose
that reaches it at that frame; *Animation > Draw Root Path* takes the next stroke, drawn on the
ground, as the root's path over the frame range (:func:`app.core.curve_edits.root_path_edit`).
Each is one undo step.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
from PySide6.QtCore import QSignalBlocker, QSize, Qt
from PySide6.QtGui import QAction
from PySide6.QtWidgets import (
    QDockWidget,
    QFrame,
    QInputDialog,
    QScrollArea,
    QVBoxLayout,
    QWidget,
)

from app.commands.action_commands import (
    DeleteActionCommand,
    DuplicateActionCommand,
    NewActionCommand,
    RenameActionCommand,
    SwitchActionCommand,
)
from app.commands.curve_commands import AnimationEditCommand
from app.controllers.context import Controller, ControllerContext, view_action
from app.core import curve_edits
from app.core.playback import sample_action, usable_keys
from app.document.actions import action_names
from geometry.camera import CameraState
from geometry.errors import DualPoseError
from geometry.fcurve import FCurve, euler_degrees
from geometry.rig import Pose
from geometry.types import FloatArray
from widgets.action_bar import ActionBar
from widgets.dope_sheet import DopeSheet
from widgets.graph_editor import GraphEditor
from widgets.ik_handle import IKHandle
from widgets.region_select import ToolCapture

logger = logging.getLogger(__name__)

#: the Euler angles' axis names (geometry.rig.EULER_ORDER) and the root translation's
AXES = ("X", "Y", "Z")


class _Body(QWidget):
    """A dock's contents that ask for little height: tabbed with the timeline, the bottom dock
    area keeps the timeline's height and the 3D view the rest (a drag of the splitter gives the
    editors more)."""

    def sizeHint(self) -> QSize:
        return QSize(480, 90)

    def minimumSizeHint(self) -> QSize:
        return QSize(200, 60)


class CurvesController(Controller):
    """The Graph Editor and Dope Sheet docks, tabified beside the timeline dock.

    Parameters
    ----------
    ctx : ControllerContext
    beside : QDockWidget
        The dock the two docks are tabbed with (the timeline's).
    """

    def __init__(self, ctx: ControllerContext, beside: QDockWidget) -> None:
        super().__init__(ctx)
        self.graph = GraphEditor()
        self.graph.setMinimumSize(200, 60)
        self.graph_dock = self._dock("Graph Editor", "GraphEditorDock", self.graph, beside)
        self.sheet = DopeSheet()
        self.action_bar = ActionBar()
        rows = QScrollArea()  # a rig's rows scroll instead of taking the window's height
        rows.setWidgetResizable(True)
        rows.setWidget(self.sheet)
        rows.setFrameShape(QFrame.Shape.NoFrame)
        body = _Body()
        lay = QVBoxLayout(body)
        lay.setContentsMargins(0, 0, 0, 0)
        lay.setSpacing(0)
        lay.addWidget(self.action_bar)
        lay.addWidget(rows, 1)
        self.sheet_dock = self._dock("Dope Sheet", "DopeSheetDock", body, beside)
        self.rename_dialog: QInputDialog | None = None
        #: graph channel name -> joint; the dope sheet's rows -> joint
        self._channels: dict[str, int] = {}
        self._rows: dict[str, int] = {}
        self._shown_key: tuple[Any, ...] | None = None
        self._previewing = False
        self._pose_before: Pose | None = None
        self.view_actions = (self.graph_dock.toggleViewAction(),
                             self.sheet_dock.toggleViewAction())
        self.graph.edited.connect(self._on_graph_edited)
        self.graph.previewed.connect(self._on_graph_previewed)
        self.sheet.edited.connect(self._on_sheet_edited)
        self.sheet.previewed.connect(self._on_sheet_previewed)
        ab = self.action_bar
        ab.switch_requested.connect(self.switch_action)
        ab.new_requested.connect(lambda: self.ctx.push(lambda: NewActionCommand(self.document)))
        ab.duplicate_requested.connect(
            lambda: self.ctx.push(lambda: DuplicateActionCommand(self.document)))
        ab.rename_requested.connect(self.ask_rename)
        ab.delete_requested.connect(lambda: self.ctx.push(
            lambda: DeleteActionCommand(self.document, self.document.state.actions.active)))
        #: the motion trail of a joint, ``(F, 3)`` over the frame range (the window gives the
        #: animation controller's, which draws it)
        self.trail_provider: Callable[[int], FloatArray | None] | None = None
        self.trail_handle = IKHandle(self.viewport)
        self.trail_handle.set_joints(None)
        self.trail_handle.target_released.connect(self._on_trail_released)
        self._trail_key: tuple[Any, ...] | None = None
        vp = self.viewport
        self.path_capture = ToolCapture(vp.camera_state, vp.plotter, vp.strokes, shape="line")
        self.path_capture.stroke_finished.connect(self._on_path_stroke)
        self.path_capture.stroke_cancelled.connect(lambda: self.set_root_path_tool(False))
        self.act_root_path = view_action(ctx, "Draw &Root Path", self.set_root_path_tool,
                                         checkable=True)
        self.act_root_path.setToolTip("Draw the root's path on the ground: the clip walks it "
                                      "over the frame range (a key per frame)")
        self.act_face_path = QAction("Root Path &Faces Along It", ctx.parent, checkable=True)
        self.act_face_path.setChecked(True)
        self.act_face_path.setToolTip("The character turns to face along the drawn path")
        self.edit_actions = (self.act_root_path, self.act_face_path)
        d = self.document
        for signal in (d.keys_changed, d.rig_changed, d.selection_changed, d.timeline_changed):
            signal.connect(self.refresh)
        for signal in (d.keys_changed, d.rig_changed, d.selection_changed, d.timeline_changed,
                       d.view_options_changed):
            signal.connect(self.refresh_trail)
        for dock in (self.graph_dock, self.sheet_dock):
            dock.visibilityChanged.connect(lambda _v: self.refresh())
        self.refresh()
        self.refresh_trail()

    def _dock(self, title: str, name: str, widget: QWidget, beside: QDockWidget) -> QDockWidget:
        dock = QDockWidget(title, self.ctx.parent)
        dock.setObjectName(name)  # saveState() needs it
        if not isinstance(widget, _Body):
            body = _Body()
            lay = QVBoxLayout(body)
            lay.setContentsMargins(0, 0, 0, 0)
            lay.addWidget(widget)
            widget = body
        dock.setWidget(widget)
        dock.setAllowedAreas(Qt.DockWidgetArea.BottomDockWidgetArea
                             | Qt.DockWidgetArea.TopDockWidgetArea)
        self.ctx.host.addDockWidget(Qt.DockWidgetArea.BottomDockWidgetArea, dock)
        self.ctx.host.tabifyDockWidget(beside, dock)
        # closed until asked for (Animation menu; a restored layout may show it), so that the
        # default window is the timeline's alone, without a tab bar under it
        dock.hide()
        return dock

    # -- what is shown ---------------------------------------------------------------------------
    def shown_joints(self) -> tuple[int, ...]:
        """The joints the graph editor shows: the selected ones, else every keyed joint."""
        s = self.document.state
        keyed = curve_edits.keyed_joints(s)
        if not keyed:
            return ()
        picked = tuple(j for j in self.document.selection.joints if j < s.rig.n_joints)
        return picked or keyed

    def refresh(self) -> None:
        """Show the document's action (the curves are rebuilt only when they changed)."""
        s = self.document.state
        t = s.timeline
        self.action_bar.set_actions(action_names(s), s.actions.active)
        self.graph.set_current_frame(t.current)
        self.sheet.set_current_frame(t.current)
        key = (s.keys, s.timing, s.rig, t.start, t.end, self.document.selection.joints,
               self.graph_dock.isVisible(), self.sheet_dock.isVisible())
        if key == self._shown_key:
            return
        self._shown_key = key
        self.sheet.set_range(t.start, t.end)
        timing = curve_edits.joint_timing(s)
        names = () if s.rig is None else s.rig.names
        self._rows = {names[j]: j for j in curve_edits.keyed_joints(s)}
        self.sheet.set_rows({n: timing[j] for n, j in self._rows.items()})
        joints = self.shown_joints()
        self._channels = {names[j]: j for j in joints}
        self.graph.set_curves({n: timing[j] for n, j in self._channels.items()})
        self.graph.set_guides(self._guides(joints) if self.graph_dock.isVisible() else {})

    def _guides(self, joints: tuple[int, ...]) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """Euler angles (and bone stretch, where a bone is stretched) of the shown joints and
        the root translation over the range, each normalized (as Blender's Graph Editor
        *Normalize* does) onto the timing curves' value range ``0 .. keys - 1``: degrees and
        metres drawn on the timing axis would run off it.
        The names say the guide's own range, e.g. ``"upperarm_l X° (-12..85)"``."""
        s = self.document.state
        keys = usable_keys(s)
        if not keys or not joints:
            return {}
        t = s.timeline
        frames = np.arange(t.start, t.end + 1, dtype=np.float64)
        poses = sample_action(keys, s.timing, frames)
        out: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        top = float(max(len(keys) - 1, 1))

        def guide(name: str, values: np.ndarray, unit: str) -> None:
            lo, hi = float(values.min()), float(values.max())
            span = hi - lo
            y = np.full_like(values, top / 2) if span <= 1e-9 else (values - lo) / span * top
            out[f"{name} ({lo:.3g}..{hi:.3g}{unit})"] = (frames, y)

        for j in joints:
            deg = euler_degrees(np.array([p.rotations[j] for p in poses]))
            for a, axis in enumerate(AXES):
                guide(f"{s.rig.names[j]} {axis}°", deg[:, a], "°")
            stretch = np.array([p.stretch[j] for p in poses])
            if np.ptp(stretch) > 1e-9 or abs(stretch[0] - 1.0) > 1e-9:  # a stretched bone
                guide(f"{s.rig.names[j]} stretch", stretch, "×")
        tr = np.array([p.translation for p in poses])
        for a, axis in enumerate(AXES):
            guide(f"Root {axis}", tr[:, a], "")
        return out

    # -- gestures --------------------------------------------------------------------------------
    def _joint_curves(self, curves: Mapping[str, FCurve], names: Mapping[str, int]
                      ) -> dict[int, FCurve]:
        return {names[n]: c for n, c in curves.items() if n in names}

    def _preview(self, fields: dict[str, Any]) -> None:
        """A gesture's in-between at the current frame, shown as navigation."""
        if not self._previewing:
            self._previewing = True
            self._pose_before = self.document.state.pose
        self.document.apply(pose=fields["pose"])

    def _push(self, text: str, make: Any) -> bool:
        try:
            fields = make()
        except DualPoseError as exc:
            self.ctx.status(f"{text} not applied: {exc}", 8000)
            self._undo_preview()
            self._shown_key = None
            self.refresh()
            return False
        self._undo_preview()  # the command's undo puts back the pose from before the drag
        self.undo_stack.push(AnimationEditCommand(self.document, text, fields))
        return True

    def _undo_preview(self) -> None:
        """The pose from before a previewed drag back."""
        if self._previewing:
            self._previewing = False
            self.document.apply(pose=self._pose_before)

    def _on_graph_previewed(self, curves: dict[str, FCurve]) -> None:
        try:
            fields = curve_edits.timing_edit(self.document.state,
                                             self._joint_curves(curves, self._channels))
        except DualPoseError:
            return
        self._preview(fields)

    def _on_graph_edited(self, curves: dict[str, FCurve]) -> None:
        changed = self._joint_curves(curves, self._channels)
        self._push("Edit timing curves",
                   lambda: curve_edits.timing_edit(self.document.state, changed))

    def _on_sheet_previewed(self, curves: dict[str, FCurve]) -> None:
        try:
            fields = curve_edits.rows_edit(self.document.state, tuple(self._rows.values()),
                                           self._joint_curves(curves, self._rows))
        except DualPoseError:
            return
        self._preview(fields)

    def _on_sheet_edited(self, curves: dict[str, FCurve]) -> None:
        changed = self._joint_curves(curves, self._rows)
        self._push("Edit keys in the dope sheet", lambda: curve_edits.rows_edit(
            self.document.state, tuple(self._rows.values()), changed))

    # -- actions ---------------------------------------------------------------------------------
    def switch_action(self, name: str) -> bool:
        if name == self.document.state.actions.active:
            return False
        return self.ctx.push(lambda: SwitchActionCommand(self.document, name))

    def ask_rename(self) -> QInputDialog:
        """A window-modal dialog asking the active action's new name (one undo step on OK)."""
        old = self.document.state.actions.active
        dlg = QInputDialog(self.ctx.parent)
        dlg.setWindowTitle("Rename action")
        dlg.setLabelText(f"New name of the action {old!r}:")
        dlg.setTextValue(old)
        dlg.setWindowModality(Qt.WindowModality.WindowModal)
        dlg.setAttribute(Qt.WidgetAttribute.WA_DeleteOnClose)
        dlg.textValueSelected.connect(lambda text: self.rename_action(old, text))
        dlg.finished.connect(self._forget_rename_dialog)
        self.rename_dialog = dlg
        dlg.open()
        return dlg

    def _forget_rename_dialog(self) -> None:
        self.rename_dialog = None

    def rename_action(self, old: str, new: str) -> bool:
        if new.strip() == old:
            return False
        return self.ctx.push(lambda: RenameActionCommand(self.document, old, new))

    # -- trajectories ----------------------------------------------------------------------------
    def refresh_trail(self) -> None:
        """The trail's points take presses while the motion trail shows a joint's."""
        s = self.document.state
        joint = self.document.selection.active_joint
        on = (self.document.view_options.motion_trail and joint is not None
              and self.trail_provider is not None and bool(usable_keys(s)))
        key = (on, s.keys, s.timing, s.rig, s.timeline.start, s.timeline.end, joint)
        if key == self._trail_key:
            return
        self._trail_key = key
        trail = self.trail_provider(joint) if on and self.trail_provider is not None \
            and joint is not None else None
        self.trail_handle.set_joints(trail)

    def _on_trail_released(self, index: int, target: FloatArray) -> None:
        joint = self.document.selection.active_joint
        if joint is None:
            return
        frame = self.document.state.timeline.start + int(index)
        if self._push(f"Drag the trail at frame {frame}", lambda: curve_edits.trail_edit(
                self.document.state, joint, frame, target)):
            self.ctx.status(f"Keyed frame {frame}: the joint reaches the dragged point")

    def set_root_path_tool(self, on: bool) -> None:
        """Animation > Draw Root Path: the next stroke in the 3D view is the root's path."""
        on = bool(on) and self.document.state.rig is not None
        with QSignalBlocker(self.act_root_path):
            self.act_root_path.setChecked(on)
        self.path_capture.set_active(on)
        if on:
            self.ctx.status("Draw the root's path on the ground (Esc cancels)", 0)
        elif self.document.state.rig is None:
            self.ctx.status("Bind a rig first (Rig menu): the root path moves its root")

    def _on_path_stroke(self, points: np.ndarray, camera: CameraState) -> None:
        self.set_root_path_tool(False)
        px = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        up, height = curve_edits.ground_of(self.document.state)
        ground = camera.unproject_to_plane(px, point=up * height, normal=up)
        ground = ground[np.all(np.isfinite(ground), axis=1)]
        face = self.act_face_path.isChecked()
        if self._push("Draw root path", lambda: curve_edits.root_path_edit(
                self.document.state, ground, face_path=face)):
            self.ctx.status("The clip walks the drawn path (Ctrl+Z undoes it)")
