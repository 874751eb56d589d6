"""A drawing tool of the Deformation dock: a capture over the viewport, switched on and off.

The Select Region and Reference Curve tools (:mod:`app.controllers.region_controller`,
:mod:`app.controllers.reference_controller`) take the mouse through a
:class:`widgets.region_select.ToolCapture` while they are on; one at a time, and the dock's
button follows the state.  Each emits ``switched_on`` as it goes on; the window turns the other
tool off then (the tools do not know each other).
"""

from __future__ import annotations

import numpy as np
from PySide6.QtCore import QObject, Signal
from PySide6.QtGui import QUndoCommand

from app.controllers.context import ControllerContext
from geometry.camera import CameraState
from widgets.deform_panel import DeformPanel
from widgets.region_select import ToolCapture


class DockTool(QObject):
    """One tool of the Deformation dock.

    Subclasses set the class attributes and :meth:`_on_stroke`; :meth:`refusal` and
    :meth:`_toggled` are their hooks.

    Parameters
    ----------
    ctx : ControllerContext
    panel : DeformPanel
        The Deformation dock: its tool button and message line.

    Signals
    -------
    switched_on()
        The tool is going on (before it takes the mouse).
    """

    switched_on = Signal()

    #: the dock's key of the tool's button
    NAME = ""
    #: the capture's stroke: "lasso", "brush" or "line"
    SHAPE = "line"
    #: what a click without a drag says
    CLICK_HINT = ""
    #: what turning the tool on says
    START_HINT = ""
    #: how long a status message stays, in ms
    STATUS_MS = 8000

    def __init__(self, ctx: ControllerContext, panel: DeformPanel) -> None:
        super().__init__(ctx.parent)
        self.ctx = ctx
        self.panel = panel
        self.document = ctx.document
        self.viewport = ctx.viewport
        vp = self.viewport
        self.capture = ToolCapture(vp.camera_state, vp.plotter, vp.strokes, shape=self.SHAPE)
        self.active = False
        self.last_message = ""
        self.capture.stroke_finished.connect(self._on_stroke)
        self.capture.stroke_clicked.connect(lambda _x, _y: self.status(self.CLICK_HINT))

    def status(self, message: str) -> None:
        self.last_message = message
        self.ctx.status(message, self.STATUS_MS)

    def push(self, cmd: QUndoCommand) -> None:
        """The tool's edit: one undo step; the dock's message line clears."""
        self.panel.set_message("")
        self.ctx.undo_stack.push(cmd)

    def refuse(self, message: str) -> None:
        """A refused edit: the message in the dock and the status bar."""
        self.panel.set_message(f"Not applied: {message}", error=True)
        self.ctx.status(f"Deformation settings not applied: {message}", 10000)

    def refusal(self) -> str | None:
        """Why the tool cannot go on now (None: it can)."""
        return None

    def _toggled(self) -> None:
        """After the tool went on or off."""

    def set_tool(self, on: bool) -> None:
        """Turn the tool on or off; the dock's button follows."""
        on = bool(on)
        if on:
            why = self.refusal()
            if why:
                self.status(why)
                on = False
        if on == self.active:
            self.panel.set_tool_checked(self.NAME, on)
            return
        self.active = on
        if on:
            self.switched_on.emit()
        self.capture.set_active(on)
        self.panel.set_tool_checked(self.NAME, on)
        self._toggled()
        if on:
            self.status(self.START_HINT)

    def _on_stroke(self, points: np.ndarray, camera: CameraState) -> None:
        raise NotImplementedError
