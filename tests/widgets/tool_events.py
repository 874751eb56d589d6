"""Mouse drags on a viewport's render widget and a recorder of a tool's signals."""

from __future__ import annotations

from collections.abc import Iterable, Sequence

from PySide6.QtCore import QObject, QPoint, Qt
from PySide6.QtWidgets import QWidget
from pytestqt.qtbot import QtBot

LEFT = Qt.MouseButton.LeftButton
CTRL = Qt.KeyboardModifier.ControlModifier
NONE = Qt.KeyboardModifier.NoModifier


class Recorder:
    """Collects a tool's signals."""

    def __init__(self, tool: QObject, *names: str) -> None:
        self.calls: dict[str, list] = {n: [] for n in ("drag_started", "cancelled", *names)}
        for n in self.calls:
            getattr(tool, n).connect(lambda *a, n=n: self.calls[n].append(a))

    def __getitem__(self, name: str) -> list:
        return self.calls[name]


def drag(qtbot: QtBot, widget: QWidget, pixels: Iterable[Sequence[float]], *,
         release_modifier: Qt.KeyboardModifier = NONE, release: bool = True) -> None:
    """Press at the first pixel, move through the others, release at the last."""
    pts = [QPoint(round(x), round(y)) for x, y in pixels]
    qtbot.mousePress(widget, LEFT, NONE, pts[0])
    for p in pts[1:]:
        qtbot.mouseMove(widget, p)
    if release:
        qtbot.mouseRelease(widget, LEFT, release_modifier, pts[-1])
