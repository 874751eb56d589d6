"""Two views of one selection: the Rig dock's bone list and the viewport's bone highlight.

Neither view knows the other: the list (widgets/bone_list.py) and the skeleton view's highlight
(drawn by app/controllers/posing_controller.py) each follow ``Document.selection_changed``; a click
in either only asks the document to select.
"""

from __future__ import annotations

import numpy as np
from PySide6.QtCore import QPoint, Qt

from geometry.rig import forward_kinematics
from tests.gui.harness import grab, settle
from tests.gui.test_rig_gui import _bound, _projected


def _magenta(pixels: np.ndarray) -> np.ndarray:
    """The highlight's colour (widgets/skeleton_view.py SELECTED_COLOR, 1.0 0.2 0.9) on screen."""
    p = pixels.astype(int)
    return (p[..., 0] > 200) & (p[..., 2] > 160) & (p[..., 1] < 120)


def _highlighted_near(window, xy: np.ndarray, radius: int = 3) -> bool:
    img = grab(window.viewport)
    x, y = (round(float(v)) for v in xy)
    return bool(_magenta(img[y - radius:y + radius + 1, x - radius:x + radius + 1]).any())


def _segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    t = np.clip(np.dot(p - a, b - a) / max(np.dot(b - a, b - a), 1e-12), 0.0, 1.0)
    return float(np.linalg.norm(a + t * (b - a) - p))


def _lone_bone(window, rig) -> tuple[int, np.ndarray]:
    """A joint with one child whose bone's middle is farthest on screen from every other bone."""
    pos = forward_kinematics(rig, window.document.state.pose)[:, :3, 3]
    px = _projected(window, pos)
    kids = {j: np.flatnonzero(rig.parents == j) for j in range(rig.n_joints)}
    best, best_gap, best_mid = -1, -1.0, np.zeros(2)
    others = [(int(rig.parents[c]), c) for c in range(rig.n_joints) if rig.parents[c] >= 0]
    for j, cs in kids.items():
        if len(cs) != 1:
            continue
        mid = 0.5 * (px[j] + px[cs[0]])
        gap = min((_segment_distance(mid, px[a], px[b]) for a, b in others if b != cs[0]),
                  default=1e9)
        if gap > best_gap:
            best, best_gap, best_mid = j, gap, mid
    assert best_gap > 8.0, best_gap
    return best, best_mid


def test_bone_list_and_viewport_follow_one_selection(window, qtbot) -> None:
    rig = _bound(window, qtbot)
    window.rig_panel.show()
    settle(qtbot)
    steps = window.undo_stack.count()
    joint, mid = _lone_bone(window, rig)
    assert window.document.selection.active_joint is None
    assert not _highlighted_near(window, mid)

    # 1. a click on the joint's row in the Rig dock: the viewport highlights its bone
    lst = window.rig_panel.bone_list
    lst.scrollToItem(lst.item(joint))
    rect = lst.visualItemRect(lst.item(joint))
    qtbot.mouseClick(lst.viewport(), Qt.MouseButton.LeftButton, pos=rect.center())
    settle(qtbot)
    assert window.document.selection.active_joint == joint
    pos = forward_kinematics(rig, window.document.state.pose)[:, :3, 3]
    child = int(np.flatnonzero(rig.parents == joint)[0])
    drawn = np.asarray(window.skeleton_view.actor("sel_bone").mapper.dataset.points)
    np.testing.assert_allclose(drawn, pos[[joint, child]], atol=1e-5)
    assert _highlighted_near(window, mid)

    # 2. another row, then a click on the first bone in the viewport: the list's row follows
    other = 0 if joint != 0 else 1
    rect = lst.visualItemRect(lst.item(other))
    qtbot.mouseClick(lst.viewport(), Qt.MouseButton.LeftButton, pos=rect.center())
    settle(qtbot)
    assert lst.currentRow() == other and not _highlighted_near(window, mid)
    x, y = (round(float(v)) for v in mid)
    qtbot.mouseClick(window.viewport.plotter, Qt.MouseButton.LeftButton, pos=QPoint(x, y))
    settle(qtbot)
    assert window.document.selection.active_joint == joint
    assert lst.currentRow() == joint and lst.currentItem().text() == rig.names[joint]
    assert _highlighted_near(window, mid)

    # 3. selecting is navigation: no undo step
    window.posing_controller.select_joint(None)
    assert lst.currentRow() == -1 and not _highlighted_near(window, mid)
    assert window.undo_stack.count() == steps
