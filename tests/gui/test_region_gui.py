"""Smoothing region and reference curves through the real window (GUI and bad input).

The character is Quaternius' T-rex with its artist rig (shared data, CC0; the trex fixture of
test_deform_gui): 3.5k vertices, so every precompute takes a fraction of a second.
"""

from __future__ import annotations

import numpy as np
import pytest
from PySide6.QtCore import QPoint, Qt

from app.commands.base import DocumentCommand
from app.commands.deform_commands import SelectRegionCommand
from geometry.camera import CameraState
from geometry.polyline import resample_polyline
from geometry.reference import limb_assignment, rig_limbs
from geometry.rig import skinning_matrices
from geometry.skinning import lbs_precompute, lbs_solve
from geometry.smoothing import region_falloff
from tests.gui.harness import settle
from tests.gui.test_deform_gui import bent_pose, choose, shown

LEFT = Qt.MouseButton.LeftButton


def draw(qtbot, widget, points, modifier=Qt.KeyboardModifier.NoModifier) -> None:
    pts = [QPoint(round(float(x)), round(float(y))) for x, y in points]
    qtbot.mousePress(widget, LEFT, modifier, pts[0])
    for p in pts[1:]:
        qtbot.mouseMove(widget, p)
    qtbot.mouseRelease(widget, LEFT, modifier, pts[-1])


def expected_selection(w, lasso: np.ndarray) -> set[int]:
    """Front-facing displayed vertices whose projection is inside the convex lasso."""
    poly = w.viewport.mesh_data
    v = np.asarray(poly.points, dtype=np.float64)
    n = np.asarray(poly.point_data["Normals"], dtype=np.float64)
    cam = w.viewport.camera_state()
    px = cam.project(v)
    x, y = px[:, 0], px[:, 1]
    inside = np.ones(len(v), dtype=bool)
    for a, b in zip(lasso, np.roll(lasso, -1, axis=0)):  # clockwise on screen (y down)
        inside &= (b[0] - a[0]) * (y - a[1]) - (b[1] - a[1]) * (x - a[0]) > 0
    facing = np.einsum("ij,ij->i", n, np.asarray(cam.position) - v) > 0
    return set(np.flatnonzero(inside & facing).tolist())


def test_a_lasso_selects_what_lies_inside_it_and_each_stroke_undoes(trex, qtbot):
    w, dc = trex, trex.deform_controller
    rc = w.region_controller
    dc.panel.show()
    settle(qtbot)
    qtbot.mouseClick(dc.panel.select_tool, LEFT)
    assert rc.active and rc.capture.isVisible()
    count = w.undo_stack.count()
    cx, cy = w.viewport.plotter.width() // 2, w.viewport.plotter.height() // 2
    lasso = np.array([[cx - 60, cy - 50], [cx + 10, cy - 60], [cx + 20, cy + 40],
                      [cx - 50, cy + 30]], dtype=float)  # whole pixels, as the mouse moves
    before_img = w.viewport.screenshot().astype(int)
    draw(qtbot, rc.capture, lasso)
    expect = expected_selection(w, lasso)
    sm = w.document.state.smoothing
    assert len(expect) > 20
    assert set(sm.selection) == expect and sm.region == "SELECTION"
    assert w.undo_stack.count() == count + 1
    # the selection shows as vertex colours of the mesh (the region tint at full weight)
    from widgets.region_select import REGION_COLOR

    colors = rc.colors.colors()
    sel = np.asarray(sm.selection)
    assert colors is not None
    assert np.all(colors[sel] == np.round(255 * np.asarray(REGION_COLOR)))
    weights = region_falloff(w.document.state.mesh.faces, w.document.state.mesh.n_vertices, sel)
    assert np.all(colors[weights == 0] == colors[weights == 0][0])  # the untinted clay
    # and on the screen: the lasso's inside turns red, a corner of the view stays as it was
    after_img = w.viewport.screenshot().astype(int)
    x0, y0 = lasso.min(axis=0).astype(int) + 15
    x1, y1 = lasso.max(axis=0).astype(int) - 15
    redness = [float((img[y0:y1, x0:x1, 0] - img[y0:y1, x0:x1, 1]).mean())
               for img in (before_img, after_img)]
    assert redness[1] > redness[0] + 20
    np.testing.assert_array_equal(after_img[:20, -20:], before_img[:20, -20:])
    # Shift adds a second lasso, Ctrl removes a third
    second = lasso + np.array([90.0, 0.0])
    draw(qtbot, rc.capture, second, Qt.KeyboardModifier.ShiftModifier)
    added = expect | expected_selection(w, second)
    assert set(w.document.state.smoothing.selection) == added
    third = lasso + np.array([45.0, 0.0])
    draw(qtbot, rc.capture, third, Qt.KeyboardModifier.ControlModifier)
    assert set(w.document.state.smoothing.selection) == added - expected_selection(w, third)
    assert w.undo_stack.count() == count + 3
    w.undo_stack.undo()
    assert set(w.document.state.smoothing.selection) == added
    w.undo_stack.undo()
    w.undo_stack.undo()
    assert w.document.state.smoothing.selection == () and \
        w.document.state.smoothing.region == "EVERYWHERE"
    # a lasso around empty space selects nothing: a message, nothing changed
    state = w.document.state
    draw(qtbot, rc.capture, [(5, 5), (40, 5), (40, 30), (5, 30)])
    assert w.document.state is state
    assert "holds no vertex" in rc.last_message and "holds no vertex" in dc.panel.message.text()
    # the Mode menu's action is the same tool
    assert dc.act_select_region.isChecked()
    menus = {a.text().replace("&", ""): a.menu() for a in w.menuBar().actions() if a.menu()}
    assert dc.act_select_region in menus["Mode"].actions()
    assert dc.act_clear_references in menus["Mode"].actions()
    dc.act_select_region.trigger()
    assert not rc.active and not rc.capture.isVisible() and not dc.panel.select_tool.isChecked()


def select_near(w, joint: str, radius_factor: float = 0.6) -> np.ndarray:
    s = w.document.state
    pos = s.rig.positions
    j = s.rig.index(joint)
    bone = np.linalg.norm(pos[j] - pos[s.rig.parents[j]])
    near = np.linalg.norm(s.mesh.vertices - pos[j], axis=1) < radius_factor * bone
    return np.flatnonzero(near)


def test_smoothing_only_in_the_region_leaves_the_rest_exactly_lbs(trex, qtbot):
    w, dc = trex, trex.deform_controller
    s = w.document.state
    choose(w, qtbot, "DUAL_RESOLUTION")
    sel = select_near(w, "Back_Leg_Lower_L")
    w.undo_stack.push(SelectRegionCommand(w.document, tuple(sel.tolist()), "select"))
    qtbot.waitUntil(lambda: dc.ready and not dc.busy, timeout=20000)
    pose = bent_pose(s.rig)
    w.undo_stack.push(DocumentCommand(w.document, "pose", pose=pose))
    settle(qtbot)
    lbs = lbs_solve(lbs_precompute(s.mesh.vertices, s.rig.weights), skinning_matrices(s.rig, pose))
    out = shown(w)
    weights = region_falloff(s.mesh.faces, s.mesh.n_vertices, sel, rings=s.smoothing.falloff)
    outside = weights == 0
    assert outside.sum() > s.mesh.n_vertices // 2
    np.testing.assert_array_equal(out[outside], lbs[outside].astype(np.float32))
    moved = np.linalg.norm(out[sel] - lbs[sel], axis=1)
    assert moved.max() > 5e-3 * s.mesh.bbox_diagonal
    # Everywhere again: the vertices outside that region move too
    dc.panel.region.setCurrentIndex(dc.panel.region.findData("EVERYWHERE"))
    qtbot.waitUntil(lambda: dc.ready and not dc.busy, timeout=20000)
    settle(qtbot)
    everywhere = shown(w)
    assert np.abs(everywhere[outside] - lbs[outside]).max() > 1e-3 * s.mesh.bbox_diagonal


def test_a_region_with_no_vertex_gives_a_message_and_changes_nothing(trex, qtbot):
    w, dc = trex, trex.deform_controller
    before, count = w.document.state, w.undo_stack.count()
    dc.panel.region.setCurrentIndex(dc.panel.region.findData("SELECTION"))  # nothing selected
    assert w.document.state is before and w.undo_stack.count() == count
    assert "holds no vertex" in dc.panel.message.text()
    assert dc.panel.region.currentData() == "EVERYWHERE"  # the dock shows the document
    # removing every selected vertex with Ctrl would empty the region: refused too
    rc = w.region_controller
    rc.set_tool(True)
    cx, cy = w.viewport.plotter.width() / 2, w.viewport.plotter.height() / 2
    lasso = [(cx - 40, cy - 40), (cx + 40, cy - 40), (cx + 40, cy + 40), (cx - 40, cy + 40)]
    draw(qtbot, rc.capture, lasso)
    assert w.document.state.smoothing.selection
    state = w.document.state
    draw(qtbot, rc.capture, lasso, Qt.KeyboardModifier.ControlModifier)
    assert w.document.state is state
    assert "would leave no vertex" in dc.panel.message.text()


def side_camera(w) -> CameraState:
    """Looking at the T-rex from its left side (the tail runs across the screen)."""
    v = w.document.state.mesh.vertices
    c = (v.min(axis=0) + v.max(axis=0)) / 2
    d = float(np.linalg.norm(v.max(axis=0) - v.min(axis=0)))
    cam = w.viewport.camera_state()
    return CameraState((c[0] + 2.2 * d, c[1], c[2]), tuple(c), (0.0, 1.0, 0.0), 30.0,
                       cam.width, cam.height)


def tail(w):
    rig = w.document.state.rig
    limbs = rig_limbs(rig)
    k = next(i for i, c in enumerate(limbs) if rig.names[c[0]] == "Tail_Base")
    return k, [rig.positions[c] for c in limbs]


def tail_radius(points: np.ndarray, line: np.ndarray, mask: np.ndarray) -> float:
    return float(limb_assignment(points[mask], [line])[1].mean())


def test_a_reference_curve_at_1_3x_the_radius_widens_the_limb_to_it(trex, qtbot):
    w, dc = trex, trex.deform_controller
    s = w.document.state
    choose(w, qtbot, "DUAL_RESOLUTION")
    w.viewport.set_camera_state(side_camera(w))
    settle(qtbot)
    k, lines = tail(w)
    line = lines[k]
    which, _, par = limb_assignment(s.mesh.vertices, lines)
    mask = (which == k) & (par > 0.3) & (par < 0.6)
    r0 = tail_radius(shown(w), line, mask)
    # the curve: the tail's skeleton curve on screen, shifted up by 1.3 radii (in pixels)
    cam = w.viewport.camera_state()
    forward = cam.frame()[2]
    dense = resample_polyline(line, 60)[18:36]
    depth = float(np.mean((dense - np.asarray(cam.position)) @ forward))
    px_per_unit = cam.height / (2 * depth * np.tan(np.radians(cam.view_angle) / 2))
    stroke = cam.project(dense) - np.array([0.0, 1.3 * r0 * px_per_unit])
    rf = w.reference_controller
    dc.panel.show()
    settle(qtbot)
    w.viewport.set_camera_state(side_camera(w))  # the dock took some of the view's width
    cam = w.viewport.camera_state()
    px_per_unit = cam.height / (2 * depth * np.tan(np.radians(cam.view_angle) / 2))
    stroke = cam.project(dense) - np.array([0.0, 1.3 * r0 * px_per_unit])
    qtbot.mouseClick(dc.panel.reference_tool, LEFT)
    assert rf.active and w.mode.value == "sketch"
    count = w.undo_stack.count()
    draw(qtbot, rf.capture, stroke)
    refs = w.document.state.smoothing.references
    assert len(refs) == 1 and w.undo_stack.count() == count + 1
    assert s.rig.names[refs[0].limb[0]] == "Tail_Base"
    assert np.mean(refs[0].radii) == pytest.approx(1.3 * r0, rel=0.1)
    qtbot.waitUntil(lambda: dc.ready and not dc.busy, timeout=20000)
    settle(qtbot)
    r1 = tail_radius(shown(w), line, mask)
    assert (r1 - r0) / (0.3 * r0) > 0.6  # most of the way from 1.0 to 1.3 radii
    # the curve is drawn over the view where it was drawn
    lines_px = rf.screen_lines()
    assert len(lines_px) == 1 and len(rf.overlay.lines) == 1
    d = np.linalg.norm(lines_px[0][:, None] - stroke[None], axis=2).min(axis=1)
    assert np.median(d) < 3.0
    # undo: the plain radius; Clear (one more step) after a redo
    w.undo_stack.undo()
    qtbot.waitUntil(lambda: dc.ready and not dc.busy, timeout=20000)
    settle(qtbot)
    assert tail_radius(shown(w), line, mask) == pytest.approx(r0, rel=1e-4)
    w.undo_stack.redo()
    settle(qtbot)
    qtbot.mouseClick(dc.panel.clear_references, LEFT)
    assert w.document.state.smoothing.references == ()
    assert w.undo_stack.count() == count + 2
    assert rf.overlay.lines == []


def test_a_reference_curve_far_from_every_limb_changes_nothing(trex, qtbot):
    w, dc = trex, trex.deform_controller
    w.viewport.set_camera_state(side_camera(w))
    rf = w.reference_controller
    rf.set_tool(True)
    state, count = w.document.state, w.undo_stack.count()
    draw(qtbot, rf.capture, [(8, 8), (40, 10), (80, 12)])  # an empty corner of the view
    assert w.document.state is state and w.undo_stack.count() == count
    assert "far from" in rf.last_message and "No reference curve" in dc.panel.message.text()
    assert "far from" in w.statusBar().currentMessage()


def test_a_coarse_size_too_small_for_the_limbs_keeps_the_previous_coarse_mesh(trex, qtbot,
                                                                             monkeypatch):
    import app.core.pipeline as pipeline

    w, dc = trex, trex.deform_controller
    choose(w, qtbot, "DUAL_RESOLUTION")
    coarse, before = dc.prepared.coarse, w.document.state.smoothing
    count = w.undo_stack.count()
    monkeypatch.setattr(pipeline, "MIN_COARSE_FACES", 20)  # let the dock ask for a tiny mesh
    messages: list[str] = []
    w.error_shown.connect(messages.append)
    dc.panel.coarse.setValue(0.5)  # 35 faces: the limbs cannot survive
    qtbot.waitUntil(lambda: bool(messages), timeout=20000)
    qtbot.waitUntil(lambda: not dc.busy, timeout=20000)
    assert "too small to keep the limbs" in messages[0]
    assert "previous coarse mesh is kept" in dc.panel.message.text()
    assert w.document.state.smoothing is before and w.undo_stack.count() == count
    assert dc.panel.coarse.value() == pytest.approx(100 * before.coarse_fraction)
    assert dc.ready and dc.prepared.coarse is coarse
    assert dc.wireframe.mesh_data.n_cells == coarse.n_faces
    w.error_box.close()
    # a size that keeps the limbs applies, as one undo step
    dc.panel.coarse.setValue(45.0)
    qtbot.waitUntil(lambda: dc.ready and not dc.busy and dc.prepared.coarse is not coarse,
                    timeout=20000)
    assert w.document.state.smoothing.coarse_fraction == pytest.approx(0.45)
    assert w.undo_stack.count() == count + 1
    assert dc.wireframe.mesh_data.n_cells == dc.prepared.coarse.n_faces


def test_region_and_reference_curves_survive_a_project_round_trip(trex, qtbot, tmp_path):
    w, dc = trex, trex.deform_controller
    choose(w, qtbot, "DUAL_RESOLUTION")
    sel = select_near(w, "Back_Leg_Lower_L")
    w.undo_stack.push(SelectRegionCommand(w.document, tuple(sel.tolist()), "select"))
    dc.panel.falloff.setValue(5)
    w.viewport.set_camera_state(side_camera(w))
    settle(qtbot)
    k, lines = tail(w)
    cam = w.viewport.camera_state()
    stroke = cam.project(resample_polyline(lines[k], 60)[18:36]) - np.array([0.0, 12.0])
    w.reference_controller.set_tool(True)
    draw(qtbot, w.reference_controller.capture, stroke)
    qtbot.waitUntil(lambda: dc.ready and not dc.busy, timeout=20000)
    sm = w.document.state.smoothing
    assert sm.region == "SELECTION" and sm.falloff == 5 and len(sm.references) == 1
    path = tmp_path / "trex.dualpose"
    assert w.project_controller.save_to(path)
    assert w.project_controller.open_project(path, ask=False)
    qtbot.waitUntil(lambda: dc.ready and not dc.busy, timeout=20000)
    back = w.document.state.smoothing
    assert back == sm
    assert dc.panel.region.currentData() == "SELECTION" and dc.panel.falloff.value() == 5
    assert "1 reference curve" in dc.panel.region_label.text()
    assert len(w.reference_controller.overlay.lines) == 1


def test_the_joints_region_smooths_around_the_joints_only(trex, qtbot):
    from geometry.region import region_weights

    w, dc = trex, trex.deform_controller
    s = w.document.state
    choose(w, qtbot, "TAUBIN_FULL")
    count = w.undo_stack.count()
    dc.panel.region.setCurrentIndex(dc.panel.region.findData("JOINTS"))
    assert w.document.state.smoothing.region == "JOINTS" and w.undo_stack.count() == count + 1
    qtbot.waitUntil(lambda: dc.ready and not dc.busy, timeout=20000)
    pose = bent_pose(s.rig)
    w.undo_stack.push(DocumentCommand(w.document, "pose", pose=pose))
    settle(qtbot)
    lbs = lbs_solve(lbs_precompute(s.mesh.vertices, s.rig.weights), skinning_matrices(s.rig, pose))
    weights = region_weights("JOINTS", s.mesh.faces, s.mesh.vertices, rig=s.rig,
                             falloff=s.smoothing.falloff)
    out = shown(w)
    outside, core = weights == 0, weights == 1
    assert 0 < core.sum() and outside.sum() > 0
    np.testing.assert_array_equal(out[outside], lbs[outside].astype(np.float32))
    assert np.abs(out[core] - lbs[core]).max() > 1e-3 * s.mesh.bbox_diagonal
    # the region is tinted on the mesh: full colour on the core, none outside the fall-off
    colors = w.region_controller.colors.colors()
    assert colors is not None and len({tuple(c) for c in colors[core]}) == 1
    assert not np.array_equal(colors[core][0], colors[outside][0])
