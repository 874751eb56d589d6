"""Skeleton editing: extract the skeleton, pick and drag its nodes, delete, merge, split, root.

:class:`SkeletonController` draws the skeleton (nodes coloured by kind, links, the selected
nodes and link) into the window's :class:`widgets.skeleton_view.SkeletonView` and turns clicks,
drags, keys and the Rig dock's *Extract Skeleton* into the undo commands of
:mod:`app.commands.rig_commands`.  Extraction runs in a :class:`app.controllers.worker.Worker`
behind a progress dialog with Cancel; only its success pushes a command.

Mouse (navigate mode; sketch mode keeps the mouse for strokes), while the skeleton is shown:

- a click (press and release within a few pixels) picks the nearest node or link;
  Shift+click adds a second node (for *Merge Nodes*);
- with *Edit Skeleton* on, a press on a node drags it in the view plane (one undo step per drag);
- any other drag orbits the camera as usual.

The selected nodes and link are the document's (:class:`app.document.document.Selection`), and
so are *Show Skeleton*, *X-Ray* and *Edit Skeleton* (:class:`app.document.document.ViewOptions`).
"""

from __future__ import annotations

import logging

import numpy as np
from PySide6.QtCore import QEvent, QObject, QPointF, QSignalBlocker, Qt
from PySide6.QtGui import QMouseEvent

from app.commands.rig_commands import (
    DeleteLinkCommand,
    DeleteNodeCommand,
    ExtractSkeletonCommand,
    MergeNodesCommand,
    MoveNodeCommand,
    SetRootCommand,
    SplitLinkCommand,
    new_drag_id,
)
from app.controllers.context import Controller, ControllerContext, is_click, view_action
from app.controllers.worker import Worker, run_with_progress
from geometry.picking import pick_point, pick_polyline
from geometry.skeleton import NodeKind, Skeleton, extract_skeleton
from geometry.types import FloatArray
from widgets.rig_panel import RigPanel, skeleton_summary
from widgets.skeleton_view import SkeletonView

logger = logging.getLogger(__name__)


class SkeletonController(Controller):
    """Extract Skeleton, the skeleton edits and their mouse.  One per main window.

    Parameters
    ----------
    ctx : ControllerContext
    panel : RigPanel
        The Rig dock (its *Extract Skeleton* button and skeleton line).
    view : SkeletonView
        Where the skeleton is drawn.
    """

    def __init__(self, ctx: ControllerContext, panel: RigPanel, view: SkeletonView) -> None:
        super().__init__(ctx)
        self.panel = panel
        self.view = view
        self.worker: Worker | None = None
        self._press: QPointF | None = None
        self._drag: tuple[int, int, FloatArray, FloatArray] | None = None
        self._make_actions()
        d = self.document
        d.skeleton_changed.connect(self._on_skeleton_changed)
        d.rig_changed.connect(self._draw_skeleton)
        d.selection_changed.connect(self._draw_skeleton)
        d.view_options_changed.connect(self._on_view_options_changed)
        panel.extract_requested.connect(self.extract_skeleton)
        self.viewport.plotter.installEventFilter(self)
        ctx.host.installEventFilter(self)
        self._on_skeleton_changed()

    def _make_actions(self) -> None:
        vo = self.document.view_options
        a = self.ctx
        self.act_extract = view_action(a, "&Extract Skeleton", self.extract_skeleton,
                                       "Ctrl+Shift+K", view_shortcut=False)
        self.act_show = view_action(
            a, "Show &Skeleton", lambda on: self.document.set_view_options(show_skeleton=on),
            "K", checkable=True, checked=vo.show_skeleton)
        self.act_xray = view_action(a, "&X-Ray", self.set_xray, "X", checkable=True,
                                    checked=vo.xray)
        self.act_edit = view_action(a, "Ed&it Skeleton", self._on_edit_toggled, "E",
                                    checkable=True, checked=vo.edit_skeleton)
        self.act_edit.setToolTip("Drag skeleton nodes in the view plane; click picks nodes/links")
        self.act_delete = view_action(a, "&Delete Node/Link", self.delete_selected, "Delete")
        self.act_merge = view_action(a, "&Merge Nodes", self.merge_selected, "M")
        self.act_split = view_action(a, "S&plit Link", self.split_selected, "J")
        self.act_root = view_action(a, "Set &Root", self.set_root_selected, "R")
        #: the Rig menu's view toggles and edits, in its order
        self.view_actions = (self.act_show, self.act_xray)
        self.edit_actions = (self.act_edit, self.act_delete, self.act_merge, self.act_split,
                             self.act_root)

    # -- extraction ------------------------------------------------------------------------------
    def extract_skeleton(self) -> Worker | None:
        """Rig > Extract Skeleton in the background; one undo step when it succeeds."""
        mesh = self.document.state.mesh
        if mesh is None:
            self.ctx.show_error("Cannot extract a skeleton", "Open a mesh first (File > Open).")
            return None
        if self.worker is not None and self.worker.running:
            self.ctx.status("Still extracting the skeleton…")
            return None
        self.ctx.status("Extracting the skeleton…", 0)

        def done(skeleton: Skeleton) -> None:
            if self.document.state.mesh is not mesh:
                self.ctx.status("The mesh changed during extraction; the skeleton was dropped")
                return
            self.undo_stack.push(ExtractSkeletonCommand(self.document, skeleton))
            self.panel.show()
            notes = "; ".join(skeleton.notes)
            self.ctx.status(skeleton_summary(skeleton) + (f" — {notes}" if notes else ""), 10000)

        self.worker = run_with_progress(
            self.ctx.parent,
            "Extracting skeleton",
            lambda progress: extract_skeleton(mesh, progress=progress),
            on_success=done,
            on_error=lambda msg: self._failed("Cannot extract a skeleton", msg),
        )
        self.worker.cancelled.connect(
            lambda: self.ctx.status("Skeleton extraction cancelled; nothing was changed")
        )
        return self.worker

    def _failed(self, title: str, message: str) -> None:
        self.ctx.status(f"{title}: {message}", 10000)
        self.ctx.show_error(title, message)

    # -- document -> view ------------------------------------------------------------------------
    def _shown(self) -> bool:
        return self.document.view_options.skeleton_shown(self.document.state)

    def _on_skeleton_changed(self) -> None:
        sk = self.document.state.skeleton
        self.panel.set_skeleton_text(skeleton_summary(sk))
        self.panel.skeleton_label.setToolTip("\n".join(sk.notes) if sk is not None else "")
        self._draw_skeleton()

    def _draw_skeleton(self, render: bool = True) -> None:
        sel = self.document.selection
        self.view.set_skeleton(self.document.state.skeleton, selected_nodes=list(sel.nodes),
                               selected_link=sel.link, render=False)
        self.view.set_visible(skeleton=self._shown(), render=False)
        self.view.refresh_mesh(render=False)  # X-ray opacity depends on what is shown
        if render:
            self.viewport.render()

    # -- view options ----------------------------------------------------------------------------
    def set_xray(self, on: bool) -> None:
        self.document.set_view_options(xray=bool(on))

    def _on_edit_toggled(self, on: bool) -> None:
        self.document.set_view_options(edit_skeleton=bool(on))
        if on:
            self.ctx.status("Edit skeleton: drag a node to move it; click picks a node or link "
                            "(Shift+click a second node); Delete, M merge, J split, R root",
                            10000)

    def _on_view_options_changed(self) -> None:
        vo = self.document.view_options
        for act, on in ((self.act_show, vo.show_skeleton), (self.act_xray, vo.xray),
                        (self.act_edit, vo.edit_skeleton)):
            with QSignalBlocker(act):
                act.setChecked(on)
        if self.view.xray != vo.xray:
            self.view.set_xray(vo.xray)
        self._draw_skeleton()

    # -- selection -------------------------------------------------------------------------------
    def select_nodes(self, nodes: list[int], link: int | None = None, param: float = 0.5) -> None:
        self.document.select(nodes=tuple(int(i) for i in nodes)[-2:], link=link,
                             link_param=float(param))

    def pick(self, x: float, y: float, *, add: bool = False) -> str:
        """What a click at widget pixel ``(x, y)`` selects: ``"node"``, ``"link"`` or ``""``
        (a click beside the shown skeleton clears the node and link selection)."""
        sk = self.document.state.skeleton
        if sk is None or not self._shown():
            return ""
        cam = self.viewport.camera_state()
        px = (float(x), float(y))
        sel = self.document.selection
        node = pick_point(sk.nodes, cam, px)
        if node is not None:
            selected = list(sel.nodes)
            nodes = [*selected, node] if add and node not in selected else [node]
            self.select_nodes(nodes)
            kind = NodeKind(int(sk.kinds[node])).name.lower()
            self.ctx.status(f"Node {node} ({kind}) selected"
                            + (" — M merges the two selected nodes" if len(nodes) > 1 else ""))
            return "node"
        hit = pick_polyline([lk.points for lk in sk.linkages], cam, px)
        if hit is not None:
            self.select_nodes([], hit[0], hit[1])
            self.ctx.status(f"Link {hit[0]} selected (J splits it here, Delete removes it)")
            return "link"
        if sel.nodes or sel.link is not None:
            self.select_nodes([])
        return ""

    # -- edits -----------------------------------------------------------------------------------
    def delete_selected(self) -> bool:
        sel = self.document.selection
        if sel.link is not None:
            link = sel.link
            ok = self.ctx.push(lambda: DeleteLinkCommand(self.document, link))
        elif sel.nodes:
            node = sel.nodes[-1]
            ok = self.ctx.push(lambda: DeleteNodeCommand(self.document, node))
        else:
            self.ctx.status("Select a node or link first (click it with Edit Skeleton on)")
            return False
        if ok:
            self.select_nodes([])
        return ok

    def merge_selected(self) -> bool:
        nodes = self.document.selection.nodes
        if len(nodes) != 2:
            self.ctx.status("Merge needs two nodes: click one, Shift+click the other")
            return False
        a, b = nodes
        ok = self.ctx.push(lambda: MergeNodesCommand(self.document, a, b))
        if ok:
            # nodes after the removed one move down by one
            self.select_nodes([a - 1 if b < a else a])
        return ok

    def split_selected(self) -> bool:
        sel = self.document.selection
        if sel.link is None:
            self.ctx.status("Select a link first to split it with a new joint")
            return False
        link, t = sel.link, float(np.clip(sel.link_param, 0.05, 0.95))
        ok = self.ctx.push(lambda: SplitLinkCommand(self.document, link, t))
        if ok:
            sk = self.document.state.skeleton
            self.select_nodes([] if sk is None else [sk.n_nodes - 1])
        return ok

    def set_root_selected(self) -> bool:
        nodes = self.document.selection.nodes
        if not nodes:
            self.ctx.status("Select the node to make the root")
            return False
        node = nodes[-1]
        return self.ctx.push(lambda: SetRootCommand(self.document, node))

    # -- mouse -----------------------------------------------------------------------------------
    def eventFilter(self, obj: QObject, event: QEvent) -> bool:
        et = event.type()
        if obj is self.ctx.host:
            if et == QEvent.Type.Close and self.worker is not None and self.worker.running:
                self.worker.cancel()
                self.worker.wait(30.0)
            return False
        if obj is not self.viewport.plotter or self.viewport.sketch_mode:
            return False
        if et == QEvent.Type.MouseButtonPress:
            return self._mouse_press(event)  # type: ignore[arg-type]
        if et == QEvent.Type.MouseMove and self._drag is not None:
            pos = event.position()  # type: ignore[attr-defined]
            self.drag_to(pos.x(), pos.y())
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
        if self.document.view_options.edit_skeleton and sk is not None and self._shown():
            node = pick_point(sk.nodes, self.viewport.camera_state(), (pos.x(), pos.y()))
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
        if is_click(press, pos):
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

    def drag_to(self, x: float, y: float) -> None:
        if self._drag is None:
            return
        node, drag_id, origin, normal = self._drag
        cam = self.viewport.camera_state()
        p = cam.unproject_to_plane(np.array([[x, y]]), point=origin, normal=normal)[0]
        if np.all(np.isfinite(p)):
            self.ctx.push(lambda: MoveNodeCommand(self.document, node, p, drag_id=drag_id))

    def end_drag(self) -> None:
        if self._drag is not None:
            node = self._drag[0]
            self._drag = None
            self.ctx.status(f"Moved node {node}")
