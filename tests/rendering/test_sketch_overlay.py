"""Golden image of the sketch overlay: a stroke being drawn on the left arm with its predicted limb,
over the shadow left by the stroke that raised the right arm (the posed mannequin underneath),
with pixel probes at projected points.

To remake the baseline after an intended change of the picture:
``DUALPOSE_UPDATE_BASELINES=1 ./dev.sh test tests/rendering/test_sketch_overlay.py``, look at
the PNG, and commit it.
"""

from __future__ import annotations

import numpy as np
import pyvista as pv
from PySide6.QtGui import QColor

from tests.gui.harness import grab, settle
from tests.gui.test_sketch_posing import (  # noqa: F401 - the fixture
    ARM,
    draw,
    human,
    in_plane_target,
    joints,
    look,
    screen_path,
)
from tests.rendering.test_golden import THRESHOLD, _compare
from widgets.sketch_overlay import PREDICTED_COLOR, SHADOW_COLOR
from widgets.stroke_capture import STROKE_COLOR

RIGHT_ARM = tuple(n.replace("_l", "_r") for n in ARM)


def _near_colour(img: np.ndarray, points: np.ndarray, colour: QColor, *, reach: int = 2) -> float:
    """Fraction of points with a pixel of ``colour`` (within 40 per channel) at most ``reach``
    pixels away (the predicted limb and the shadow are dashed)."""
    ref = np.array([colour.red(), colour.green(), colour.blue()])
    h, w, _ = img.shape
    hits = []
    for x, y in np.round(points).astype(int):
        ys = slice(max(y - reach, 0), min(y + reach + 1, h))
        xs = slice(max(x - reach, 0), min(x + reach + 1, w))
        patch = img[ys, xs].reshape(-1, 3).astype(int)
        hits.append(bool(np.any(np.all(np.abs(patch - ref) <= 40, axis=1))))
    return float(np.mean(hits))


def _dense(px: np.ndarray, n: int = 40) -> np.ndarray:
    t = np.linspace(0.0, 1.0, n)
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(px, axis=0), axis=1))])
    return np.column_stack([np.interp(t * s[-1], s, px[:, k]) for k in range(2)])


def test_sketch_overlay_matches_the_baseline(human, qtbot) -> None:  # noqa: F811
    cam = look(human, elevation=35.0, azimuth=-20.0, height=0.9, distance=5.0)
    overlay = human.viewport.strokes
    sc = human.sketch_controller
    # the right arm reaching out and forwards, drawn and released: its shadow stays
    right = joints(human, RIGHT_ARM)
    draw(qtbot, overlay, screen_path(cam, in_plane_target(human, right, [200.0, 250.0])))
    shadow = sc.shadow_pixels
    assert shadow is not None, sc.last_message
    # the left arm: the first 40% of a raised-arm stroke, not released
    left = joints(human, ARM)
    path = screen_path(cam, in_plane_target(human, left, [60.0, 120.0]))
    drawn = path[: 2 * len(path) // 5]
    draw(qtbot, overlay, drawn, release=False)
    settle(qtbot)
    predicted = sc.guides.line("predicted")
    assert predicted is not None and sc.guides.line("shadow") is not None
    img = grab(human.viewport)
    # probes at the projected points of each part (the prediction past the stroke's end)
    stroke = np.array(drawn, float)
    ahead = _dense(predicted[1:])  # elbow to hand: past the stroke's end, nothing over it
    assert _near_colour(img, _dense(stroke), STROKE_COLOR, reach=1) >= 0.95
    assert _near_colour(img, ahead, PREDICTED_COLOR) >= 0.6  # a dashed line
    assert _near_colour(img, predicted[-1:], PREDICTED_COLOR, reach=1) == 1.0  # the end point
    assert _near_colour(img, _dense(shadow), SHADOW_COLOR) >= 0.6
    error = _compare("sketch_overlay.png", img)
    assert error <= THRESHOLD, f"sketch overlay differs from the baseline: error {error:.1f}"
    # the same picture without the stroke fails the comparison at this threshold
    overlay.cancel()
    overlay.clear()
    settle(qtbot)
    without = grab(human.viewport)
    assert _near_colour(without, _dense(stroke), STROKE_COLOR, reach=1) < 0.1
    assert _near_colour(without, ahead, PREDICTED_COLOR) < 0.1
    assert float(pv.compare_images(without, img)) > THRESHOLD
