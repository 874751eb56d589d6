"""View > Up Axis and View > Facing: show the character's orientation and correct it.

The orientation is detected once when a mesh is opened (:mod:`geometry.orientation`) and lives
in the document; this controller shows it in the status bar, keeps the two submenus' checks in
step with it, and turns a choice into a :class:`app.commands.orientation.SetOrientationCommand`.
The viewport follows the document (ground grid, Home view).
"""

from __future__ import annotations

from PySide6.QtGui import QAction, QActionGroup
from PySide6.QtWidgets import QLabel, QMenu

from app.commands.orientation import SetOrientationCommand
from app.controllers.context import ControllerContext
from geometry.orientation import AXIS_NAMES, Orientation, detect_orientation, facings


class OrientationController:
    """Owns the Up Axis and Facing submenus and the status-bar label of the orientation."""

    def __init__(self, ctx: ControllerContext) -> None:
        self.ctx = ctx
        window = ctx.parent
        self.document = ctx.document
        self.undo_stack = ctx.undo_stack
        self.up_menu = QMenu("&Up Axis", window)
        self.facing_menu = QMenu("&Facing", window)
        self.up_group = QActionGroup(window)
        self.facing_group = QActionGroup(window)
        self.up_actions: dict[str, QAction] = {}
        for axis in AXIS_NAMES:
            act = QAction(axis.upper(), window, checkable=True)
            act.setToolTip(f"The character stands along {axis.upper()}")
            act.triggered.connect(lambda _checked=False, a=axis: self.set_up(a))
            self.up_group.addAction(act)
            self.up_menu.addAction(act)
            self.up_actions[axis] = act
        # rebuilt for each up axis: the four directions perpendicular to it
        self.facing_actions: dict[str, QAction] = {}
        self.label = QLabel(window)
        self.label.setToolTip("The character's up axis and facing (View > Up Axis, "
                              "View > Facing to correct them)")
        ctx.host.statusBar().addPermanentWidget(self.label)
        self.document.orientation_changed.connect(self.refresh)
        self.document.mesh_changed.connect(self.refresh)
        self.refresh()

    def set_up(self, up: str) -> bool:
        """Stand the character along ``up`` (one undo step); its facing stays if it still
        fits, else it is detected again for the new up.  False if nothing changed."""
        now = self.document.state.orientation
        if up == now.up:
            return False
        mesh = self.document.state.mesh
        if now.forward in facings(up) or mesh is None:
            new = now.with_up(up)
        else:
            new = detect_orientation(mesh.vertices, mesh.faces, up=up)
        self.undo_stack.push(SetOrientationCommand(self.document, new,
                                                   f"Up axis {up.upper()}"))
        return True

    def set_facing(self, forward: str) -> bool:
        """Turn the character to face ``forward`` (one undo step).  False if unchanged."""
        now = self.document.state.orientation
        if forward == now.forward:
            return False
        self.undo_stack.push(SetOrientationCommand(
            self.document, Orientation(now.up, forward), f"Facing {forward.upper()}"))
        return True

    def refresh(self) -> None:
        """Checks, the Facing submenu and the label after the document's orientation."""
        o = self.document.state.orientation
        has_mesh = self.document.state.mesh is not None
        self.up_actions[o.up].setChecked(True)
        if list(self.facing_actions) != list(facings(o.up)):
            for act in self.facing_actions.values():
                self.facing_group.removeAction(act)
                self.facing_menu.removeAction(act)
                act.deleteLater()
            self.facing_actions = {}
            for axis in facings(o.up):
                act = QAction(axis.upper(), self.ctx.parent, checkable=True)
                act.setToolTip(f"The character faces {axis.upper()}")
                act.triggered.connect(lambda _checked=False, a=axis: self.set_facing(a))
                self.facing_group.addAction(act)
                self.facing_menu.addAction(act)
                self.facing_actions[axis] = act
        self.facing_actions[o.forward].setChecked(True)
        self.up_menu.setEnabled(has_mesh)
        self.facing_menu.setEnabled(has_mesh)
        self.label.setText(o.label() if has_mesh else "")
