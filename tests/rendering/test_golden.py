"""Golden-image regression of the main window, and a pixel probe that a stroke is visible.

Baselines are made on this project's CI machine (Mesa llvmpipe under Xvfb).  To remake them after
an intended change of the picture: ``DUALPOSE_UPDATE_BASELINES=1 ./dev.sh test tests/rendering``,
look at the PNGs, and commit them.
"""

from __future__ import annotations

import itertools
import os
from pathlib import Path

import numpy as np
import pytest
import pyvista as pv
from PySide6.QtCore import QPoint, Qt

from app.main_window import Mode
from tests.gui.harness import grab, settle
from widgets.stroke_capture import STROKE_COLOR

BASELINE = Path(__file__).parent / "baseline"
UPDATE = os.environ.get("DUALPOSE_UPDATE_BASELINES") == "1"
#: pyvista.compare_images error allowed against the baseline.  Its default (500) misses a 3-px
#: stroke (~110); identical renders score 0 here.
THRESHOLD = 30.0


def _write_png(path: Path, img: np.ndarray) -> None:
    from PySide6.QtGui import QImage

    h, w, _ = img.shape
    q = QImage(np.ascontiguousarray(img).data, w, h, 3 * w, QImage.Format.Format_RGB888)
    assert q.save(str(path), "PNG")



def _read_png(path: Path) -> np.ndarray:
    from PySide6.QtGui import QImage

    q = QImage(str(path)).convertToFormat(QImage.Format.Format_RGB888)
    w, h = q.width(), q.height()
    buf = np.frombuffer(q.constBits(), dtype=np.uint8, count=q.bytesPerLine() * h)
    return buf.reshape(h, q.bytesPerLine())[:, : 3 * w].reshape(h, w, 3).copy()


def _error(img: np.ndarray, baseline: np.ndarray) -> float:
    if img.shape != baseline.shape:
        pytest.fail(f"image is {img.shape}, baseline {baseline.shape}", pytrace=False)
    return float(pv.compare_images(img, baseline))


def _without_bars(window, img: np.ndarray) -> np.ndarray:
    # The status bar's text is the validation report's summary and the menu bar grows a menu per
    # stage: both are tested where they are made.  The rest of the window is compared.
    return img[window.menuBar().height() : window.statusBar().y()]


def _compare(name: str, img: np.ndarray) -> float:
    path = BASELINE / name
    if UPDATE or not path.exists():
        if not UPDATE:
            pytest.fail(
                f"no baseline {path}: run with DUALPOSE_UPDATE_BASELINES=1 to make it, "
                "look at it, and commit it",
                pytrace=False,
            )
        BASELINE.mkdir(exist_ok=True)
        _write_png(path, img)
    return _error(img, _read_png(path))


def test_main_window_matches_the_baseline(window, qtbot) -> None:
    assert (window.width(), window.height()) == (800, 600)
    img = _without_bars(window, grab(window))
    error = _compare("main_window_demo.png", img)
    assert error <= THRESHOLD, f"main window differs from the baseline: error {error:.1f}"


def test_baseline_comparison_detects_a_small_change(window, qtbot) -> None:
    # The same comparison must fail when the grid is switched off: the threshold is tight.
    window.viewport.set_grid_visible(False)
    settle(qtbot)
    img = _without_bars(window, grab(window))
    error = _error(img, _read_png(BASELINE / "main_window_demo.png"))
    assert error > THRESHOLD, f"grid switched off scored only {error:.1f}"


def _stroke_path() -> list[tuple[int, int]]:
    t = np.linspace(0.0, 1.0, 30)
    return [(int(90 + 300 * s), int(120 + 180 * s * s)) for s in t]


def _is_stroke_colour(px: np.ndarray) -> np.ndarray:
    ref = np.array([STROKE_COLOR.red(), STROKE_COLOR.green(), STROKE_COLOR.blue()])
    return np.all(np.abs(px.astype(int) - ref) <= 40, axis=-1)


def _probe(img: np.ndarray, points: np.ndarray) -> float:
    """Fraction of the stroke's points whose pixel has the stroke's colour."""
    xy = np.round(points).astype(int)
    return float(_is_stroke_colour(img[xy[:, 1], xy[:, 0]]).mean())


def test_a_captured_stroke_is_visible(window, qtbot) -> None:
    window.set_mode(Mode.SKETCH)
    overlay = window.viewport.strokes
    path = _stroke_path()
    before = grab(window.viewport)
    assert _probe(before, np.array(path, float)) < 0.1  # the probe can fail: no stroke yet
    with qtbot.waitSignal(overlay.stroke_finished) as sig:
        qtbot.mousePress(overlay, Qt.MouseButton.LeftButton, pos=QPoint(*path[0]))
        for p in path[1:]:
            qtbot.mouseMove(overlay, pos=QPoint(*p))
        qtbot.mouseRelease(overlay, Qt.MouseButton.LeftButton, pos=QPoint(*path[-1]))
    settle(qtbot)
    points = sig.args[0]
    after = grab(window.viewport)
    # every point of the stroke, and the middle of each segment, shows the stroke colour
    mids = (points[1:] + points[:-1]) / 2.0
    assert _probe(after, points) >= 0.95
    assert _probe(after, mids) >= 0.95
    # ... and only near the stroke: far from it, the picture is unchanged
    changed = np.any(after != before, axis=2)
    ys, xs = np.nonzero(changed)
    dense = np.concatenate(
        [np.linspace(a, b, 20, endpoint=False) for a, b in itertools.pairwise(points)]
    )
    d = np.min(np.hypot(xs[:, None] - dense[None, :, 0], ys[:, None] - dense[None, :, 1]), axis=1)
    assert d.max() <= 4.0
    # the whole-image comparison at our threshold sees it too (the default 500 would not)
    assert float(pv.compare_images(after, before)) > THRESHOLD
    # Esc removes it again
    qtbot.keyClick(overlay, Qt.Key.Key_Escape)
    settle(qtbot)
    assert _probe(grab(window.viewport), points) < 0.1
