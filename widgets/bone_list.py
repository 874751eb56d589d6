"""A list of the rig's joints that shows the document's joint selection.

The list observes a model the application gives it (:meth:`BoneList.observe`: anything with a
``state.rig``, a ``selection`` with ``active_joint`` and the psygnal signals ``rig_changed`` and
``selection_changed``, as :class:`app.document.document.Document` has); a click only emits the
intent :attr:`BoneList.joint_picked`, and the current row changes when the selection does.  So
the list knows no other view: the viewport's highlight and this row both follow the selection.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from typing import Any, Protocol

from PySide6.QtCore import QSignalBlocker, Signal
from PySide6.QtWidgets import QListWidget, QWidget

logger = logging.getLogger(__name__)


class SelectionModel(Protocol):
    """What :meth:`BoneList.observe` reads: ``state.rig.names``, ``selection.active_joint``."""

    rig_changed: Any
    selection_changed: Any

    @property
    def state(self) -> Any: ...

    @property
    def selection(self) -> Any: ...


class BoneList(QListWidget):
    """The joints by name; the current row is the selection's active joint.

    Signals
    -------
    joint_picked(int)
        The user made this row current (``-1``: none).
    """

    joint_picked = Signal(int)

    def __init__(self, parent: QWidget | None = None) -> None:
        super().__init__(parent)
        self._model: SelectionModel | None = None
        self.currentRowChanged.connect(self.joint_picked)

    def observe(self, model: SelectionModel) -> None:
        """Show ``model``'s joints and follow its selection from now on."""
        self._model = model
        model.rig_changed.connect(self._on_rig_changed)
        model.selection_changed.connect(self._on_selection_changed)
        self._on_rig_changed()

    def set_names(self, names: Sequence[str]) -> None:
        """Show these joints, none current (no signal)."""
        with QSignalBlocker(self):
            self.clear()
            self.addItems(list(names))

    def show_joint(self, joint: int | None) -> None:
        """Make ``joint``'s row current (no signal)."""
        with QSignalBlocker(self):
            self.setCurrentRow(-1 if joint is None else int(joint))

    def _on_rig_changed(self) -> None:
        assert self._model is not None
        rig = self._model.state.rig
        names = () if rig is None else tuple(rig.names)
        if names != tuple(self.item(i).text() for i in range(self.count())):
            self.set_names(names)
        self._on_selection_changed()

    def _on_selection_changed(self) -> None:
        assert self._model is not None
        self.show_joint(self._model.selection.active_joint)
