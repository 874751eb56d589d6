"""Strokes from the viewport: for now recorded and reported (what they do comes with posing)."""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from geometry.camera import CameraState
from widgets.stroke_capture import StrokeCapture

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class Stroke:
    """A captured stroke: ``(k, 2)`` pixels and the camera they were drawn with."""

    points: np.ndarray
    camera: CameraState


class SketchController:
    """Receives ``stroke_finished``/``stroke_cancelled`` intents from a :class:`StrokeCapture`."""

    def __init__(
        self, capture: StrokeCapture, *, status: Callable[[str], None] | None = None
    ) -> None:
        self.capture = capture
        self.strokes: list[Stroke] = []
        self._status = status or (lambda _msg: None)
        capture.stroke_finished.connect(self._on_finished)
        capture.stroke_cancelled.connect(self._on_cancelled)

    @property
    def last_stroke(self) -> Stroke | None:
        return self.strokes[-1] if self.strokes else None

    def _on_finished(self, points: np.ndarray, camera: CameraState) -> None:
        self.strokes.append(Stroke(points, camera))
        length = float(np.linalg.norm(np.diff(points, axis=0), axis=1).sum())
        self._status(f"Stroke captured: {len(points)} points, {length:.0f} px")

    def _on_cancelled(self) -> None:
        self._status("Stroke cancelled")
