"""A drawing tool of the Deformation dock: a capture over the viewport, switched on and off.

The Select Region and Reference Curve tools (:mod:`app.controllers.region_controller`,
:mod:`app.controllers.reference_controller`) take the mouse through a
:class:`widgets.region_select.ToolCapture` while they are on; one at a time, and the dock's
button follows the state.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from PySide6.QtCore import QObject

from geometry.camera import CameraState
from widgets.region_select import ToolCapture

if TYPE_CHECKING:
    from app.controllers.deform_controller import DeformController


class DockTool(QObject):
    """One tool of the Deformation dock.

    Subclasses set the class attributes and :meth:`_on_stroke`; :meth:`refusal`,
    :meth:`_switch_on` and :meth:`_toggled` are their hooks.

    Parameters
    ----------
    deform : DeformController
        Gives the window, document, viewport and panel, and pushes the commands.
    """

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

    def __init__(self, deform: DeformController) -> None:
        super().__init__(deform)
        self.deform = deform
        self.window = deform.window
        self.document = deform.document
        self.viewport = deform.viewport
        vp = self.viewport
        self.capture = ToolCapture(vp.camera_state, vp.plotter, vp.strokes, shape=self.SHAPE)
        self.active = False
        self.last_message = ""
        self.capture.stroke_finished.connect(self._on_stroke)
        self.capture.stroke_clicked.connect(lambda _x, _y: self.status(self.CLICK_HINT))

    def status(self, message: str) -> None:
        self.last_message = message
        self.deform.status(message, self.STATUS_MS)

    def refusal(self) -> str | None:
        """Why the tool cannot go on now (None: it can)."""
        return None

    def _switch_on(self) -> None:
        """Just before the capture takes the mouse (e.g. the other tool goes off)."""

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
            self.deform.panel.set_tool_checked(self.NAME, on)
            return
        self.active = on
        if on:
            self._switch_on()
        self.capture.set_active(on)
        self.deform.panel.set_tool_checked(self.NAME, on)
        self._toggled()
        if on:
            self.status(self.START_HINT)

    def _on_stroke(self, points: np.ndarray, camera: CameraState) -> None:
        raise NotImplementedError
