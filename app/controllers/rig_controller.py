"""The rig stage in the window: extract and edit the skeleton, bind the skin, pose bones by FK.

:class:`RigController` installs a *Rig* menu and the Rig dock (:class:`widgets.rig_panel.RigPanel`)
into a :class:`app.main_window.MainWindow`, draws the skeleton and bones with
:class:`widgets.skeleton_view.SkeletonView`, and turns clicks, drags, keys and panel intents into
the undo commands of :mod:`app.commands.rig_commands`.  Long stages (extraction, binding) run in a
:class:`app.controllers.worker.Worker` behind a progress dialog with Cancel; only their success
pushes a command, so a failed or cancelled run leaves the document as it was.

Mouse (navigate mode; sketch mode keeps the mouse for strokes):

- a click (press and release within a few pixels) picks the nearest skeleton node or link, or,
  with a rig, the nearest bone; in the weight view a click on the mesh lists that vertex's
  influences; Shift+click adds a second node (for *Merge Nodes*);
- with *Edit Skeleton* on, a press on a node drags it in the view plane (one undo step per drag);
- any other drag orbits the camera as usual.

What is selected (joints, nodes, a link, the probed vertex) and how the rig is shown (skeleton,
edit mode, weights, rest pose, X-ray) live in the document
(:class:`app.document.document.Selection`, :class:`app.document.document.ViewOptions`): clicks
and toggles set them, and the skeleton view, the Rig dock and the menu's check marks follow
``selection_changed`` and ``view_options_changed``.

The skin follows the pose through the window's :class:`app.skin_model.SkinModel`; the bones, the
weights and the probed vertex's marker are drawn at the pose it shows on its ``skin_changed``.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from PySide6.QtCore import QEvent, QObject, QPointF, QSignalBlocker, Qt
from PySide6.QtGui import QAction, QKeySequence, QMouseEvent
from PySide6.QtWidgets import QApplication, QFileDialog, QMenu

from app.commands.rig_commands import (
    BindSkinCommand,
    DeleteLinkCommand,
    DeleteNodeCommand,
    ExtractSkeletonCommand,
    ImportRigCommand,
    MergeNodesCommand,
    MoveNodeCommand,
    ResetPoseCommand,
    RotateBoneCommand,
    SetRootCommand,
    SplitLinkCommand,
    new_drag_id,
)
from app.controllers.worker import Worker, run_with_progress
from geometry.binding import bind_skin_result
from geometry.bones import rig_from_skeleton
from geometry.errors import DualPoseError
from geometry.io.gltf_skin import gltf_has_skin, read_gltf_rig
from geometry.rig import (
    Rig,
    forward_kinematics,
    local_euler_degrees,
    quat_from_euler_degrees,
    rotated_local,
)
from geometry.skeleton import NodeKind, Skeleton, extract_skeleton
from geometry.types import FloatArray
from widgets.rig_panel import RigPanel
from widgets.skeleton_view import SkeletonView, pick_point, pick_polyline, pick_vertex

if TYPE_CHECKING:
    from app.main_window import MainWindow

logger = logging.getLogger(__name__)

#: one key press turns the selected bone by this much
ROTATION_STEP_DEG = 5.0
#: a press and release closer than this (pixels) is a click
CLICK_TOLERANCE = 4.0
GLTF_FILTER = "Rigged glTF (*.glb *.gltf);;All files (*)"
ROTATE_HINT = ("←/→ turn about the view's up axis, ↑/↓ about its right axis, "
               f"PgUp/PgDn roll ({ROTATION_STEP_DEG:g}° a step)")


def skeleton_summary(skeleton: Skeleton | None) -> str:
    if skeleton is None:
        return "No skeleton"
    counts = np.bincount(skeleton.kinds, minlength=3)
    return (
        f"Skeleton: {skeleton.n_nodes} nodes ({counts[NodeKind.END]} end, "
        f"{counts[NodeKind.JOINT]} joint, {counts[NodeKind.CONNECTION]} connection), "
        f"{len(skeleton.linkages)} links, root node {skeleton.root}"
    )


class RigController(QObject):
    """Rig menu, Rig dock, skeleton view, picking, posing.  Construct once per main window.

    Parameters
    ----------
    window : MainWindow
        Provides ``document``, ``undo_stack``, ``viewport``, ``show_error`` and the menu bar.
    """

    def __init__(self, window: MainWindow) -> None:
        super().__init__(window)
        self.window = window
        self.document = window.document
        self.undo_stack = window.undo_stack
        self.viewport = window.viewport
        self.skin = window.skin_model
        self.view = SkeletonView(self.viewport)
        self.panel = RigPanel(window)
        window.addDockWidget(Qt.DockWidgetArea.RightDockWidgetArea, self.panel)
        # hidden until the rig stage is used (a restored layout may show it), so a window that
        # only views a mesh keeps its whole width for the 3D view
        self.panel.hide()
        self.panel.observe(self.document)
        self.worker: Worker | None = None
        self._press: QPointF | None = None
        self._drag: tuple[int, int, FloatArray, FloatArray] | None = None
        self._make_actions()
        self._make_menu()
        self._connect()
        self._on_mesh_changed()

    # -- construction ----------------------------------------------------------------------------
    def _action(
        self, text: str, slot: Callable[..., Any], shortcut: str | None = None,
        *, checkable: bool = False, checked: bool = False, view_shortcut: bool = True,
    ) -> QAction:
        act = QAction(text, self.window, checkable=checkable)
        if checkable:
            act.setChecked(checked)
            act.toggled.connect(slot)
        else:
            act.triggered.connect(lambda _checked=False: slot())
        if shortcut:
            act.setShortcut(QKeySequence(shortcut))
            if view_shortcut:
                # keys that mean something else in the dock's lists and spin boxes only act
                # while the 3D view has the focus
                act.setShortcutContext(Qt.ShortcutContext.WidgetWithChildrenShortcut)
                self.viewport.addAction(act)
        return act

    def _make_actions(self) -> None:
        a = self._action
        self.act_extract = a("&Extract Skeleton", self.extract_skeleton, "Ctrl+Shift+K",
                             view_shortcut=False)
        self.act_bind = a("&Bind Skin", self.bind_skin, "Ctrl+Shift+B", view_shortcut=False)
        self.act_import = a("&Import Rigged glTF…", self.import_dialog)
        vo = self.document.view_options
        self.act_show = a("Show &Skeleton", lambda on: self._set_option("show_skeleton", on), "K",
                          checkable=True, checked=vo.show_skeleton)
        self.act_xray = a("&X-Ray", self.set_xray, "X", checkable=True, checked=vo.xray)
        self.act_edit = a("Ed&it Skeleton", self._on_edit_toggled, "E", checkable=True,
                          checked=vo.edit_skeleton)
        self.act_edit.setToolTip("Drag skeleton nodes in the view plane; click picks nodes/links")
        self.act_delete = a("&Delete Node/Link", self.delete_selected, "Delete")
        self.act_merge = a("&Merge Nodes", self.merge_selected, "M")
        self.act_split = a("S&plit Link", self.split_selected, "J")
        self.act_root = a("Set &Root", self.set_root_selected, "R")
        self.act_weights = a("&Weight View", self.set_weight_view, "W", checkable=True,
                             checked=vo.weights)
        self.act_rest = a("Show Rest P&ose", self.set_show_rest, "P", checkable=True,
                          checked=vo.rest_pose)
        self.act_reset_pose = a("Reset Pose", self.reset_pose)
        self.rotate_actions: dict[str, QAction] = {}
        for key, (label, axis, sign) in {
            "Left": ("Turn Left", "up", -1.0),
            "Right": ("Turn Right", "up", 1.0),
            "Up": ("Tilt Up", "right", -1.0),
            "Down": ("Tilt Down", "right", 1.0),
            "PgUp": ("Roll Left", "forward", -1.0),
            "PgDown": ("Roll Right", "forward", 1.0),
        }.items():
            self.rotate_actions[key] = a(
                label, lambda axis=axis, sign=sign: self.rotate_selected(axis, sign), key
            )

    def _make_menu(self) -> None:
        menu = QMenu("&Rig", self.window)
        for act in (self.act_extract, self.act_bind, self.act_import):
            menu.addAction(act)
        menu.addSeparator()
        for act in (self.act_show, self.act_xray, self.act_weights, self.act_rest):
            menu.addAction(act)
        menu.addSeparator()
        menu.addAction(self.act_edit)
        for act in (self.act_delete, self.act_merge, self.act_split, self.act_root):
            menu.addAction(act)
        menu.addSeparator()
        rot = menu.addMenu("Rotate Selected &Bone")
        for act in self.rotate_actions.values():
            rot.addAction(act)
        menu.addAction(self.act_reset_pose)
        menu.addSeparator()
        menu.addAction(self.panel.toggleViewAction())
        self.menu = menu
        mb = self.window.menuBar()
        help_action = next(
            (x for x in mb.actions() if x.text().replace("&", "") == "Help"), None
        )
        if help_action is None:
            mb.addMenu(menu)
        else:
            mb.insertMenu(help_action, menu)

    def _connect(self) -> None:
        d = self.document
        d.mesh_changed.connect(self._on_mesh_changed)
        d.skeleton_changed.connect(self._on_skeleton_changed)
        d.rig_changed.connect(self._on_rig_changed)
        self.skin.skin_changed.connect(self._on_skin_changed)
        d.selection_changed.connect(self._on_selection_changed)
        d.view_options_changed.connect(self._on_view_options_changed)
        p = self.panel
        p.extract_requested.connect(self.extract_skeleton)
        p.bind_requested.connect(self.bind_skin)
        p.reset_pose_requested.connect(self.reset_pose)
        p.bone_selected.connect(self._on_list_bone)
        p.weight_view_toggled.connect(self.set_weight_view)
        p.rest_pose_toggled.connect(self.set_show_rest)
        p.rotation_edited.connect(self._on_rotation_edited)
        p.rotation_entered.connect(
            lambda j, x, y, z: self._on_rotation_edited(j, x, y, z, merge=False))
        self.viewport.plotter.installEventFilter(self)
        self.window.installEventFilter(self)
        self.window.file_opened.connect(self._on_file_opened)

    # -- helpers ---------------------------------------------------------------------------------
    def status(self, message: str, ms: int = 6000) -> None:
        self.window.statusBar().showMessage(message, ms)

    def _busy(self) -> bool:
        if self.worker is not None and self.worker.running:
            self.status("Still working on the previous rig step…")
            return True
        return False

    # -- extraction ------------------------------------------------------------------------------
    def extract_skeleton(self) -> Worker | None:
        """Rig > Extract Skeleton in the background; one undo step when it succeeds."""
        mesh = self.document.state.mesh
        if mesh is None:
            self.window.show_error("Cannot extract a skeleton", "Open a mesh first (File > Open).")
            return None
        if self._busy():
            return None
        self.status("Extracting the skeleton…", 0)

        def done(skeleton: Skeleton) -> None:
            if self.document.state.mesh is not mesh:
                self.status("The mesh changed during extraction; the skeleton was dropped")
                return
            self.undo_stack.push(ExtractSkeletonCommand(self.document, skeleton))
            self.panel.show()
            notes = "; ".join(skeleton.notes)
            self.status(skeleton_summary(skeleton) + (f" — {notes}" if notes else ""), 10000)

        self.worker = run_with_progress(
            self.window,
            "Extracting skeleton",
            lambda progress: extract_skeleton(mesh, progress=progress),
            on_success=done,
            on_error=lambda msg: self._failed("Cannot extract a skeleton", msg),
        )
        self.worker.cancelled.connect(
            lambda: self.status("Skeleton extraction cancelled; nothing was changed")
        )
        return self.worker

    def _failed(self, title: str, message: str) -> None:
        self.status(f"{title}: {message}", 10000)
        self.window.show_error(title, message)

    # -- binding ---------------------------------------------------------------------------------
    def bind_skin(self) -> Worker | None:
        """Rig > Bind Skin: bones from the skeleton (or the loaded rig's joints), then weights."""
        s = self.document.state
        if s.mesh is None:
            self.window.show_error("Cannot bind the skin", "Open a mesh first (File > Open).")
            return None
        if s.skeleton is None and s.rig is None:
            self._failed(
                "Cannot bind the skin",
                "There is no skeleton to bind to: run Rig > Extract Skeleton first "
                "(or import a rigged glTF).",
            )
            return None
        if self._busy():
            return None
        mesh, skeleton, old_rig, orientation = s.mesh, s.skeleton, s.rig, s.orientation
        method = self.panel.method()
        bones = self.panel.bones_per_limb()
        k = self.panel.max_influences()

        def job(progress: Callable[[float, str], None]) -> tuple[Rig, tuple[str, ...]]:
            if skeleton is not None:
                # named by the document's orientation now; later corrections keep the names
                rig = rig_from_skeleton(skeleton, bones_per_linkage=bones,
                                        orientation=orientation)
            else:
                assert old_rig is not None
                rig = old_rig.with_weights(None)
            result = bind_skin_result(mesh, rig, method=method, max_influences=k,
                                      progress=progress)
            return rig.with_weights(result.weights), result.notes

        def done(out: tuple[Rig, tuple[str, ...]]) -> None:
            rig, notes = out
            now = self.document.state
            if now.mesh is not mesh or now.skeleton is not skeleton:
                self.status("The mesh or skeleton changed during binding; the result was dropped")
                return
            self.undo_stack.push(BindSkinCommand(self.document, rig, f"Bind skin ({method})"))
            self.panel.show()
            msg = f"Bound {mesh.n_vertices:,} vertices to {rig.n_joints} joints ({method})"
            if notes:
                msg += " — " + "; ".join(notes)
            self.panel.set_skeleton_text(skeleton_summary(skeleton) + "\n" + msg)
            self.status(msg, 10000)

        self.status(f"Binding the skin ({method})…", 0)
        self.worker = run_with_progress(
            self.window, "Binding skin", job, on_success=done,
            on_error=lambda msg: self._failed("Cannot bind the skin", msg),
        )
        self.worker.cancelled.connect(
            lambda: self.status("Skin binding cancelled; nothing was changed")
        )
        return self.worker

    # -- rigged glTF -----------------------------------------------------------------------------
    def import_dialog(self) -> None:
        path, _ = QFileDialog.getOpenFileName(self.window, "Import rigged glTF", "", GLTF_FILTER)
        if path:
            self.import_rigged(path)

    def import_rigged(self, path: str | Path) -> bool:
        """Load a rigged glTF with its own skeleton and weights (one undo step)."""
        path = Path(path)
        QApplication.setOverrideCursor(Qt.CursorShape.WaitCursor)
        try:
            mesh, rig = read_gltf_rig(path)
        except DualPoseError as exc:
            self._failed("Cannot import the rig", str(exc))
            return False
        finally:
            QApplication.restoreOverrideCursor()
        self.undo_stack.push(ImportRigCommand(self.document, path.resolve(), mesh, rig))
        self.panel.show()
        self.status(f"Loaded {path.name} with its own rig: {rig.n_joints} joints, "
                    f"{mesh.n_vertices:,} weighted vertices", 10000)
        return True

    def _on_file_opened(self, path: str) -> None:
        # the shell's File > Open reads meshes only; a skinned glTF also brings its own rig
        p = Path(path)
        if p.suffix.lower() not in (".glb", ".gltf"):
            return
        try:
            skinned = gltf_has_skin(p)
        except DualPoseError:
            return
        if skinned:
            self.import_rigged(p)

    # -- document -> view ------------------------------------------------------------------------
    def _skeleton_shown(self) -> bool:
        s = self.document.state
        vo = self.document.view_options
        return vo.show_skeleton and (s.rig is None or vo.edit_skeleton)

    def _bones_shown(self) -> bool:
        s = self.document.state
        vo = self.document.view_options
        return vo.show_skeleton and not (vo.edit_skeleton and s.skeleton is not None)

    def _on_mesh_changed(self) -> None:
        self._show_influences_text()
        self._on_skeleton_changed()
        self._on_rig_changed()

    def _on_skeleton_changed(self) -> None:
        sk = self.document.state.skeleton
        self.panel.set_skeleton_text(skeleton_summary(sk))
        self.panel.skeleton_label.setToolTip("\n".join(sk.notes) if sk is not None else "")
        self._draw_skeleton()

    def _draw_skeleton(self, render: bool = True) -> None:
        s = self.document.state
        self.view.set_skeleton(
            s.skeleton, selected_nodes=list(self.document.selection.nodes),
            selected_link=self.document.selection.link, render=False,
        )
        self.view.set_visible(skeleton=self._skeleton_shown(), bones=self._bones_shown(),
                              render=False)
        self.view.refresh_mesh(render=False)  # X-ray opacity depends on what is shown
        if render:
            self.viewport.render()

    def _on_rig_changed(self) -> None:
        rig = self.document.state.rig
        for act in (self.act_weights, self.act_rest, self.act_reset_pose,
                    *self.rotate_actions.values()):
            act.setEnabled(rig is not None)
        self._draw_skeleton(render=False)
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
        self.view.set_visible(skeleton=self._skeleton_shown(), bones=self._bones_shown(),
                              render=False)
        self._sync_sliders()
        self._update_weights(render=False)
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

    def _update_weights(self, render: bool = True) -> None:
        s = self.document.state
        rig, joint = s.rig, self.document.selection.active_joint
        if not self.document.view_options.weights or rig is None or rig.weights is None:
            self.view.set_weights(None, render=render)
            return
        n = rig.weights.shape[0]
        if joint is None:
            values = np.zeros(n)
        else:
            values = np.asarray(rig.weights[:, [joint]].toarray()).ravel()
        self.view.set_weights(values, render=render)

    # -- view options --------------------------------------------------------------------------
    def _set_option(self, name: str, on: bool) -> None:
        self.document.set_view_options(**{name: bool(on)})

    def set_xray(self, on: bool) -> None:
        self._set_option("xray", on)

    def _on_edit_toggled(self, on: bool) -> None:
        self._set_option("edit_skeleton", on)
        if on:
            self.status("Edit skeleton: drag a node to move it; click picks a node or link "
                        "(Shift+click a second node); Delete, M merge, J split, R root", 10000)

    def set_weight_view(self, on: bool) -> None:
        self._set_option("weights", on)
        if on:
            self.status("Weight view: pick a bone (list or click); click the mesh for a "
                        "vertex's influences")

    def set_show_rest(self, on: bool) -> None:
        self._set_option("rest_pose", on)

    def _on_view_options_changed(self) -> None:
        """The menu's check marks, the dock's boxes and the 3D view follow the view options."""
        vo = self.document.view_options
        for act, on in ((self.act_show, vo.show_skeleton), (self.act_xray, vo.xray),
                        (self.act_edit, vo.edit_skeleton), (self.act_weights, vo.weights),
                        (self.act_rest, vo.rest_pose)):
            with QSignalBlocker(act):
                act.setChecked(on)
        for box, on in ((self.panel.weight_check, vo.weights), (self.panel.rest_check,
                                                                 vo.rest_pose)):
            with QSignalBlocker(box):
                box.setChecked(on)
        if self.view.xray != vo.xray:
            self.view.set_xray(vo.xray)
        self._draw_skeleton(render=False)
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
            self.status(f"Bone {rig.names[joint]}: {ROTATE_HINT}", 10000)

    def _on_list_bone(self, row: int) -> None:
        self.select_joint(row if row >= 0 else None)
        # the arrow keys turn the bone now, rather than walk the list
        self.viewport.setFocus(Qt.FocusReason.OtherFocusReason)

    def select_nodes(self, nodes: list[int], link: int | None = None, param: float = 0.5) -> None:
        self.document.select(nodes=tuple(int(i) for i in nodes)[-2:], link=link,
                             link_param=float(param))

    def _on_selection_changed(self) -> None:
        """The skeleton's and the bones' highlight, the weights, the angles and the probed
        vertex's influences follow the selection."""
        self._show_influences_text()
        self._draw_skeleton(render=False)
        self._draw_bones(render=True)

    def pick(self, x: float, y: float, *, add: bool = False) -> str:
        """What a click at widget pixel ``(x, y)`` selects: ``"node"``, ``"link"``, ``"bone"``,
        ``"vertex"`` or ``""``."""
        s = self.document.state
        cam = self.viewport.camera_state()
        px = (float(x), float(y))
        sk = s.skeleton
        if sk is not None and self._skeleton_shown():
            node = pick_point(sk.nodes, cam, px)
            if node is not None:
                selected = list(self.document.selection.nodes)
                nodes = [*selected, node] if add and node not in selected else [node]
                self.select_nodes(nodes)
                kind = NodeKind(int(sk.kinds[node])).name.lower()
                self.status(f"Node {node} ({kind}) selected"
                            + (" — M merges the two selected nodes" if len(nodes) > 1 else ""))
                return "node"
            hit = pick_polyline([lk.points for lk in sk.linkages], cam, px)
            if hit is not None:
                self.select_nodes([], hit[0], hit[1])
                self.status(f"Link {hit[0]} selected (J splits it here, Delete removes it)")
                return "link"
        rig = s.rig
        if rig is not None and self._bones_shown() and self.view.bone_segments is not None:
            hit = pick_polyline(list(self.view.bone_segments), cam, px)
            if hit is not None:
                child = np.flatnonzero(rig.parents >= 0)[hit[0]]
                self.select_joint(int(rig.parents[child]))
                return "bone"
        if rig is not None and self.document.view_options.weights and \
                self.skin.points is not None:
            v = pick_vertex(self.skin.points, cam, px)
            if v is not None:
                self.show_influences(v)
                return "vertex"
        if self.document.selection.nodes or self.document.selection.link is not None:
            self.select_nodes([])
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
        self.status(self._influences_text(int(vertex)))

    # -- skeleton edits --------------------------------------------------------------------------
    def _push(self, make: Callable[[], Any]) -> bool:
        try:
            cmd = make()
        except DualPoseError as exc:
            self.status(str(exc), 8000)
            return False
        self.undo_stack.push(cmd)
        return True

    def delete_selected(self) -> bool:
        sel = self.document.selection
        if sel.link is not None:
            link = sel.link
            ok = self._push(lambda: DeleteLinkCommand(self.document, link))
        elif sel.nodes:
            node = sel.nodes[-1]
            ok = self._push(lambda: DeleteNodeCommand(self.document, node))
        else:
            self.status("Select a node or link first (click it with Edit Skeleton on)")
            return False
        if ok:
            self.select_nodes([])
        return ok

    def merge_selected(self) -> bool:
        nodes = self.document.selection.nodes
        if len(nodes) != 2:
            self.status("Merge needs two nodes: click one, Shift+click the other")
            return False
        a, b = nodes
        ok = self._push(lambda: MergeNodesCommand(self.document, a, b))
        if ok:
            # nodes after the removed one move down by one
            self.select_nodes([a - 1 if b < a else a])
        return ok

    def split_selected(self) -> bool:
        sel = self.document.selection
        if sel.link is None:
            self.status("Select a link first to split it with a new joint")
            return False
        link, t = sel.link, float(np.clip(sel.link_param, 0.05, 0.95))
        ok = self._push(lambda: SplitLinkCommand(self.document, link, t))
        if ok:
            sk = self.document.state.skeleton
            self.select_nodes([] if sk is None else [sk.n_nodes - 1])
        return ok

    def set_root_selected(self) -> bool:
        nodes = self.document.selection.nodes
        if not nodes:
            self.status("Select the node to make the root")
            return False
        node = nodes[-1]
        return self._push(lambda: SetRootCommand(self.document, node))

    # -- FK posing -------------------------------------------------------------------------------
    def rotate_selected(self, axis: str, sign: float, degrees: float = ROTATION_STEP_DEG) -> bool:
        """Turn the selected bone about the view's ``"up"``, ``"right"`` or ``"forward"`` axis."""
        s = self.document.state
        rig, j = s.rig, self.document.selection.active_joint
        if rig is None or j is None:
            self.status("Select a bone first (in the Rig dock or by clicking it)")
            return False
        right, up, forward = self.viewport.camera_state().frame()
        world_axis = {"up": up, "right": right, "forward": forward}[axis]
        pose = self.skin.current_pose()
        assert pose is not None
        q = rotated_local(rig, pose, j, world_axis, sign * degrees)
        if self.document.view_options.rest_pose:
            self.set_show_rest(False)
        return self._push(lambda: RotateBoneCommand(self.document, j, q))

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
        self._push(lambda: RotateBoneCommand(self.document, joint, q, merge=merge))

    def reset_pose(self) -> bool:
        if self.document.state.rig is None:
            return False
        return self._push(lambda: ResetPoseCommand(self.document))

    # -- mouse -----------------------------------------------------------------------------------
    def eventFilter(self, obj: QObject, event: QEvent) -> bool:
        et = event.type()
        if obj is self.window:
            if et == QEvent.Type.Close and self.worker is not None and self.worker.running:
                self.worker.cancel()
                self.worker.wait(30.0)
            return False
        if obj is not self.viewport.plotter or self.viewport.sketch_mode:
            return False
        if et == QEvent.Type.MouseButtonPress:
            return self._mouse_press(event)  # type: ignore[arg-type]
        if et == QEvent.Type.MouseMove and self._drag is not None:
            self._drag_to(event.position())  # type: ignore[attr-defined]
            return True
        if et == QEvent.Type.MouseButtonRelease:
            return self._mouse_release(event)  # type: ignore[arg-type]
        return False

    def _mouse_press(self, event: QMouseEvent) -> bool:
        if event.button() != Qt.MouseButton.LeftButton:
            return False
        pos = event.position()
        self._press = QPointF(pos)
        sk = self.document.state.skeleton
        if self.document.view_options.edit_skeleton and sk is not None \
                and self._skeleton_shown():
            cam = self.viewport.camera_state()
            node = pick_point(sk.nodes, cam, (pos.x(), pos.y()))
            if node is not None and event.modifiers() & Qt.KeyboardModifier.ShiftModifier:
                self._press = None  # Shift+click adds the node to the selection (for Merge)
                self.pick(pos.x(), pos.y(), add=True)
                return True
            if node is not None:
                self.start_drag(node)
                return True
        return False

    def _mouse_release(self, event: QMouseEvent) -> bool:
        if event.button() != Qt.MouseButton.LeftButton:
            return False
        if self._drag is not None:
            self.end_drag()
            self._press = None
            return True
        press, self._press = self._press, None
        pos = event.position()
        if press is not None and (pos - press).manhattanLength() <= CLICK_TOLERANCE:
            add = bool(event.modifiers() & Qt.KeyboardModifier.ShiftModifier)
            self.pick(pos.x(), pos.y(), add=add)
        return False

    def start_drag(self, node: int) -> None:
        """Begin moving ``node`` in the plane through it parallel to the screen."""
        sk = self.document.state.skeleton
        assert sk is not None
        _, _, forward = self.viewport.camera_state().frame()
        self._drag = (int(node), new_drag_id(), sk.nodes[node].copy(), forward)
        self.select_nodes([int(node)])

    def _drag_to(self, pos: QPointF) -> None:
        self.drag_to(pos.x(), pos.y())

    def drag_to(self, x: float, y: float) -> None:
        if self._drag is None:
            return
        node, drag_id, origin, normal = self._drag
        cam = self.viewport.camera_state()
        p = cam.unproject_to_plane(np.array([[x, y]]), point=origin, normal=normal)[0]
        if np.all(np.isfinite(p)):
            self._push(lambda: MoveNodeCommand(self.document, node, p, drag_id=drag_id))

    def end_drag(self) -> None:
        if self._drag is not None:
            node = self._drag[0]
            self._drag = None
            self.status(f"Moved node {node}")

