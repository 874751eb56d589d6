"""The rig stage in the window: extraction and binding through the background worker (success,
Cancel, failure), the skeleton in the viewport, picking and dragging nodes, skeleton edits, the
weight view, FK posing with the keyboard, and rigged glTF characters."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from PySide6.QtCore import QEvent, QPointF, Qt
from PySide6.QtGui import QMouseEvent
from PySide6.QtWidgets import QApplication
from scipy.spatial.transform import Rotation

from geometry.bones import limb_labels
from geometry.rig import forward_kinematics
from geometry.skeleton import NodeKind
from tests.gui.harness import activate, grab, settle
from widgets.skeleton_view import KIND_COLORS

SQUARE = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3\nf 1 3 4\n"


def _finish(qtbot, worker, timeout: int = 60000) -> str:
    assert worker is not None
    qtbot.waitUntil(lambda: worker.outcome is not None, timeout=timeout)
    settle(qtbot)
    return worker.outcome


def _extracted(window, qtbot):
    window.skeleton_controller.act_extract.trigger()
    worker = window.skeleton_controller.worker
    assert _finish(qtbot, worker) == "succeeded", worker.error
    return window.document.state.skeleton


def _bound(window, qtbot, method: str = "domain"):
    _extracted(window, qtbot)
    window.rig_panel.set_method(method)
    window.binding_controller.act_bind.trigger()
    worker = window.binding_controller.worker
    assert _finish(qtbot, worker) == "succeeded", worker.error
    return window.document.state.rig


def _mouse(widget, kind: QEvent.Type, x: float, y: float, *,
           buttons: Qt.MouseButton = Qt.MouseButton.LeftButton,
           modifiers: Qt.KeyboardModifier = Qt.KeyboardModifier.NoModifier) -> None:
    pos = QPointF(x, y)
    button = Qt.MouseButton.NoButton if kind == QEvent.Type.MouseMove else Qt.MouseButton.LeftButton
    ev = QMouseEvent(kind, pos, widget.mapToGlobal(pos), button, buttons, modifiers)
    QApplication.sendEvent(widget, ev)


def _click(window, x: float, y: float, **kw) -> None:
    plotter = window.viewport.plotter
    _mouse(plotter, QEvent.Type.MouseButtonPress, x, y, **kw)
    _mouse(plotter, QEvent.Type.MouseButtonRelease, x, y, buttons=Qt.MouseButton.NoButton, **kw)


def _projected(window, points: np.ndarray) -> np.ndarray:
    return window.viewport.camera_state().project(points)


def test_rig_menu_and_dock(window, qtbot) -> None:
    titles = [a.text().replace("&", "") for a in window.menuBar().actions()]
    assert titles.index("Mode") < titles.index("Rig") < titles.index("Help")
    items = {a.text().replace("&", "") for a in window.rig_menu.actions()}
    assert {"Extract Skeleton", "Bind Skin", "Import Rigged glTF…", "X-Ray", "Edit Skeleton",
            "Delete Node/Link", "Merge Nodes", "Split Link", "Set Root", "Weight View",
            "Show Rest Pose"} <= items
    # until the stage is used
    assert window.skeleton_controller.act_xray.isChecked() and not window.rig_panel.isVisible()
    # no rig yet: nothing to pose
    pc = window.posing_controller
    assert not pc.rotate_actions["Left"].isEnabled() and not pc.act_weights.isEnabled()
    window.rig_panel.extract_button.click()
    assert _finish(qtbot, window.skeleton_controller.worker) == "succeeded"
    assert window.rig_panel.isVisible() and window.document.state.skeleton is not None
    assert window.rig_panel.skeleton_label.text().startswith("Skeleton:")


def test_extraction_sets_a_skeleton_shown_by_kind_and_undo_removes_it(window, qtbot) -> None:
    before = window.document.state
    sk = _extracted(window, qtbot)
    mesh = before.mesh
    assert sk is not None and window.undo_stack.count() == 1
    assert window.undo_stack.undoText() == "Extract skeleton"
    assert sk.vertex_linkage.shape == (mesh.n_vertices,)
    kinds = np.bincount(sk.kinds, minlength=3)
    assert kinds[NodeKind.END] >= 5  # head, two hands, two feet
    view = window.skeleton_view
    nodes = view.actor("nodes")
    assert nodes is not None and nodes.mapper.dataset.n_points == sk.n_nodes
    rgb = np.asarray(nodes.mapper.dataset.point_data["rgb"])
    np.testing.assert_array_equal(rgb, [KIND_COLORS[int(k)] for k in sk.kinds])
    # X-ray: the mesh is translucent and the nodes show through it, in their kind's colour
    assert window.viewport.plotter.renderer.actors["mesh"].prop.opacity < 1.0
    img = grab(window.viewport)
    px = np.rint(_projected(window, sk.nodes)).astype(int)
    for i in np.flatnonzero(sk.kinds == NodeKind.END):
        x, y = px[i]
        r, g, b = img[y - 1:y + 2, x - 1:x + 2].reshape(-1, 3).astype(int).mean(axis=0)
        assert r > g + 60 and r > b + 60, (i, (r, g, b))
    # X-ray off: the skeleton is inside the body and the hidden nodes are no longer red
    window.skeleton_controller.act_xray.setChecked(False)
    assert window.viewport.plotter.renderer.actors["mesh"].prop.opacity == 1.0
    window.undo_stack.undo()
    assert window.document.state is before
    assert view.skeleton is None and view.actor("nodes") is None


def test_cancelled_extraction_changes_nothing_and_says_so(window, qtbot) -> None:
    before = window.document.state
    worker = window.skeleton_controller.extract_skeleton()
    worker.cancel()
    assert _finish(qtbot, worker) == "cancelled"
    assert window.document.state is before and window.undo_stack.count() == 0
    assert "cancelled" in window.statusBar().currentMessage()
    assert window.skeleton_view.actor("nodes") is None


def test_failed_extraction_of_a_flat_square_shows_why(make_window, qtbot, tmp_path: Path) -> None:
    w = make_window()
    path = tmp_path / "square.obj"
    path.write_text(SQUARE)
    assert w.open_file(path)
    before, count = w.document.state, w.undo_stack.count()
    with qtbot.waitSignal(w.error_shown, timeout=30000) as sig:
        worker = w.skeleton_controller.extract_skeleton()
    assert _finish(qtbot, worker) == "failed"
    assert sig.args[0] and sig.args[0] == worker.error
    assert "skeleton" in w.statusBar().currentMessage().lower()
    assert w.document.state is before and w.undo_stack.count() == count


def test_click_picks_a_node_and_a_drag_moves_it_in_the_view_plane(window, qtbot) -> None:
    sk = _extracted(window, qtbot)
    window.skeleton_controller.act_edit.setChecked(True)
    i = int(np.flatnonzero(sk.kinds == NodeKind.END)[0])
    x, y = _projected(window, sk.nodes[[i]])[0]
    _click(window, x, y)
    assert window.document.selection.nodes == (i,)
    plotter = window.viewport.plotter
    _mouse(plotter, QEvent.Type.MouseButtonPress, x, y)
    for k in range(1, 6):
        _mouse(plotter, QEvent.Type.MouseMove, x + 6 * k, y + 4 * k)
    _mouse(plotter, QEvent.Type.MouseButtonRelease, x + 30, y + 20,
           buttons=Qt.MouseButton.NoButton)
    moved = window.document.state.skeleton
    assert window.undo_stack.count() == 2  # extraction + one merged drag
    np.testing.assert_allclose(_projected(window, moved.nodes[[i]])[0], [x + 30, y + 20],
                               atol=0.5)
    _, _, forward = window.viewport.camera_state().frame()
    assert float((moved.nodes[i] - sk.nodes[i]) @ forward) == pytest.approx(0.0, abs=1e-9)
    assert np.linalg.norm(moved.nodes[i] - sk.nodes[i]) > 0.01
    others = np.arange(sk.n_nodes) != i
    np.testing.assert_array_equal(moved.nodes[others], sk.nodes[others])
    window.undo_stack.undo()
    assert window.document.state.skeleton is sk


def test_edits_from_clicks_and_actions_do_and_undo(window, qtbot) -> None:
    sk = _extracted(window, qtbot)
    window.skeleton_controller.act_edit.setChecked(True)
    stack = window.undo_stack
    ends = np.flatnonzero(sk.kinds == NodeKind.END)
    # delete an end node: its limb goes
    x, y = _projected(window, sk.nodes[[ends[0]]])[0]
    _click(window, x, y)
    window.skeleton_controller.act_delete.trigger()
    assert len(window.document.state.skeleton.linkages) == len(sk.linkages) - 1
    stack.undo()
    assert window.document.state.skeleton is sk
    # split a link clicked near its middle
    lk = max(range(len(sk.linkages)), key=lambda j: sk.linkages[j].length)
    pts = sk.linkages[lk].points
    mid = pts[len(pts) // 2]
    window.skeleton_controller.act_show.setChecked(True)
    x, y = _projected(window, mid[None])[0]
    assert window.skeleton_controller.pick(x, y) in ("link", "node")
    if window.document.selection.link is None:  # a node sits there: pick the link by hand
        window.skeleton_controller.select_nodes([], lk, 0.5)
    window.skeleton_controller.act_split.trigger()
    split = window.document.state.skeleton
    assert split.n_nodes == sk.n_nodes + 1 and len(split.linkages) == len(sk.linkages) + 1
    stack.undo()
    # merge two nodes with click + Shift+click
    a, b = int(ends[0]), int(ends[1])
    for n, mod in ((a, Qt.KeyboardModifier.NoModifier), (b, Qt.KeyboardModifier.ShiftModifier)):
        x, y = _projected(window, sk.nodes[[n]])[0]
        _click(window, x, y, modifiers=mod)
    assert window.document.selection.nodes == (a, b)
    window.skeleton_controller.act_merge.trigger()
    merged = window.document.state.skeleton
    assert merged.n_nodes == sk.n_nodes - 1
    np.testing.assert_allclose(merged.nodes[a - (b < a)], (sk.nodes[a] + sk.nodes[b]) / 2)
    stack.undo()
    # set the root
    window.skeleton_controller.select_nodes([a])
    window.skeleton_controller.act_root.trigger()
    assert window.document.state.skeleton.root == a
    stack.undo()
    assert window.document.state.skeleton is sk and stack.index() == 1


def test_bind_skin_gives_valid_weights_and_undoes(window, qtbot) -> None:
    rig = _bound(window, qtbot, method="heat")
    mesh = window.document.state.mesh
    w = rig.weights
    assert w.shape == (mesh.n_vertices, rig.n_joints)
    assert w.data.min() >= 0.0
    np.testing.assert_allclose(np.asarray(w.sum(axis=1)).ravel(), 1.0, atol=1e-9)
    assert np.diff(w.indptr).max() <= window.rig_panel.max_influences()
    assert window.undo_stack.undoText() == "Bind skin (heat)"
    assert window.rig_panel.bone_list.count() == rig.n_joints
    window.undo_stack.undo()
    assert window.document.state.rig is None
    assert window.rig_panel.bone_list.count() == 0


def test_binding_shows_the_dual_resolution_unless_another_method_was_chosen(window, qtbot):
    """The first binding turns the default LBS into the paper's dual resolution (prepared in
    the background, LBS meanwhile), one undo step with the binding; a method chosen after it
    (LBS too) stays through a re-binding."""
    from geometry.deform import Method

    _bound(window, qtbot)
    dc = window.deform_controller
    assert window.document.state.smoothing.method is Method.DUAL_RESOLUTION
    assert dc.panel.method.currentData() == "DUAL_RESOLUTION"
    qtbot.waitUntil(lambda: dc.ready and not dc.busy, timeout=60000)
    assert dc.prepared is not None and dc.prepared.coarse is not None
    window.undo_stack.undo()
    assert window.document.state.rig is None
    assert window.document.state.smoothing.method is Method.LBS
    window.undo_stack.redo()
    dc.panel.method.setCurrentIndex(dc.panel.method.findData("LBS"))
    assert window.document.state.smoothing.method is Method.LBS
    window.binding_controller.act_bind.trigger()
    assert _finish(qtbot, window.binding_controller.worker) == "succeeded"
    assert window.document.state.smoothing.method is Method.LBS


def test_bind_without_skeleton_says_why_and_changes_nothing(window, qtbot) -> None:
    before = window.document.state
    with qtbot.waitSignal(window.error_shown, timeout=5000) as sig:
        assert window.binding_controller.bind_skin() is None
    assert "Extract Skeleton" in sig.args[0]
    assert window.document.state is before and window.undo_stack.count() == 0


def _arm_root_joint(state, side: float) -> tuple[int, np.ndarray]:
    """The first joint of the limb that ends at the hand on ``side`` (+1: +x, -1: -x), and
    that hand's vertices."""
    sk, rig, mesh = state.skeleton, state.rig, state.mesh
    ends = np.flatnonzero(sk.kinds == NodeKind.END)
    hand = int(ends[np.argmax(side * sk.nodes[ends, 0])])
    link = next(j for j, lk in enumerate(sk.linkages) if hand in (lk.start, lk.end))
    joint = rig.index(f"{limb_labels(sk)[link]}_0")
    x = mesh.vertices[:, 0]
    extent = side * x.max() if side > 0 else side * x.min()
    verts = np.flatnonzero(side * x > 0.85 * extent)
    return joint, verts


def test_keyboard_fk_moves_one_hand_and_not_the_other(window, qtbot) -> None:
    _bound(window, qtbot)
    # the rigid turn below is LBS's: choose it over the dual resolution a binding shows
    dc = window.deform_controller
    dc.panel.method.setCurrentIndex(dc.panel.method.findData("LBS"))
    qtbot.waitUntil(lambda: not dc.busy, timeout=60000)
    state = window.document.state
    joint, right_hand = _arm_root_joint(state, +1.0)
    _, left_hand = _arm_root_joint(state, -1.0)
    rest = state.mesh.vertices
    window.posing_controller.select_joint(joint)
    assert "PgUp/PgDn" in window.statusBar().currentMessage()
    count = window.undo_stack.count()
    activate(qtbot, window)
    window.viewport.setFocus()
    settle(qtbot)
    for _ in range(6):  # 30 degrees about the view's up axis
        qtbot.keyClick(QApplication.focusWidget(), Qt.Key.Key_Right)
    settle(qtbot)
    assert window.undo_stack.count() == count + 1  # the six turns merged
    shown = np.asarray(window.viewport.mesh_data.points, dtype=np.float64)
    np.testing.assert_allclose(shown, window.skin_model.points, atol=1e-5)
    # vertices weighted only to the joint's subtree turn rigidly about the joint
    rig = state.rig
    subtree = np.zeros(rig.n_joints, dtype=bool)
    subtree[joint] = True
    for j in range(rig.n_joints):
        if rig.parents[j] >= 0 and subtree[rig.parents[j]]:
            subtree[j] = True
    w = rig.weights
    outside = np.asarray(w[:, np.flatnonzero(~subtree)].sum(axis=1)).ravel()
    rigid = np.intersect1d(right_hand, np.flatnonzero(outside == 0))
    assert rigid.size > 0.9 * right_hand.size
    _, up, _ = window.viewport.camera_state().frame()
    turn = Rotation.from_rotvec(np.radians(30.0) * up).as_matrix()
    centre = rig.positions[joint]
    np.testing.assert_allclose(shown[rigid], (rest[rigid] - centre) @ turn.T + centre, atol=1e-5)
    moved = np.linalg.norm(shown - rest, axis=1)
    assert moved[right_hand].mean() > 0.05 * state.mesh.bbox_diagonal
    # the drawn bones are at the posed joints (moved in place, key after key)
    posed = forward_kinematics(rig, window.document.state.pose)[:, :3, 3]
    drawn = np.asarray(window.skeleton_view.actor("bones").mapper.dataset.points).reshape(-1, 2, 3)
    np.testing.assert_allclose(drawn[:, 1], posed[rig.parents >= 0], atol=1e-5)
    np.testing.assert_allclose(drawn[:, 0], posed[rig.parents[rig.parents >= 0]], atol=1e-5)
    assert moved[left_hand].max() < 1e-5
    # the bone list and sliders follow, and the rest-pose toggle shows the rest pose
    assert window.rig_panel.bone_list.currentRow() == joint
    assert any(s.value() != 0 for s in window.rig_panel.rotation_sliders)
    window.posing_controller.act_rest.setChecked(True)
    np.testing.assert_allclose(window.viewport.mesh_data.points, rest, atol=1e-5)
    window.posing_controller.act_rest.setChecked(False)
    window.undo_stack.undo()
    np.testing.assert_allclose(window.viewport.mesh_data.points, rest, atol=1e-5)


def test_weight_view_colours_a_bone_and_lists_a_clicked_vertex(window, qtbot) -> None:
    rig = _bound(window, qtbot)
    joint = int(np.argmax(np.asarray(rig.weights.sum(axis=0)).ravel()))
    window.rig_panel.bone_list.setCurrentRow(joint)
    assert window.document.selection.active_joint == joint
    window.rig_panel.weight_check.setChecked(True)
    assert window.posing_controller.act_weights.isChecked()
    shown = window.skeleton_view.weights_shown
    np.testing.assert_allclose(shown, rig.weights[:, [joint]].toarray().ravel(), atol=1e-6)
    assert window.viewport.plotter.renderer.actors["mesh"].mapper.GetScalarVisibility()
    # click the mesh away from the bones: the front-most vertex under the cursor is picked
    cam = window.viewport.camera_state()
    verts = window.document.state.mesh.vertices
    px = cam.project(verts)
    seg = cam.project(window.skeleton_view.bone_segments.reshape(-1, 3)).reshape(-1, 2, 2)
    a, b = seg[:, 0], seg[:, 1]
    cand = np.flatnonzero(rig.weights[:, [joint]].toarray().ravel() > 0.5)
    far = [int(v) for v in cand
           if np.min(np.linalg.norm(np.clip(np.einsum("ij,ij->i", px[v] - a, b - a)
                                            / np.maximum(np.einsum("ij,ij->i", b - a, b - a),
                                                         1e-12), 0, 1)[:, None] * (b - a)
                                    + a - px[v], axis=1)) > 12]
    assert far
    x, y = px[far[0]]
    assert window.posing_controller.pick(x, y) == "vertex"
    picked = window.document.selection.vertices[0]
    assert np.linalg.norm(px[picked] - [x, y]) <= 6.0
    _, _, forward = cam.frame()
    near = np.linalg.norm(px - [x, y], axis=1) <= 6.0
    depth = (verts - np.asarray(cam.position)) @ forward
    assert depth[picked] <= depth[near].min() + 0.02 * abs(depth[near].min())
    infl = window.posing_controller.influences(window.document.selection.vertices[0])
    assert 1 <= len(infl) <= 4 and sum(w for _, w in infl) == pytest.approx(1.0)
    assert infl[0][0] in window.rig_panel.influence_label.text()
    marker = window.skeleton_view.actor("marker")
    np.testing.assert_allclose(marker.mapper.dataset.points[0], verts[picked], atol=1e-6)
    window.posing_controller.act_weights.setChecked(False)
    assert not window.viewport.plotter.renderer.actors["mesh"].mapper.GetScalarVisibility()


def test_rigged_gltf_opens_with_its_own_rig_and_poses(make_window, qtbot, shared_data) -> None:
    import pygltflib

    path = shared_data / "gltf" / "m2m_fox.glb"
    n_skin = len(pygltflib.GLTF2().load(str(path)).skins[0].joints)
    w = make_window()
    with qtbot.waitSignal(w.file_opened, timeout=20000):
        assert w.open_file(path)
    settle(qtbot)
    state = w.document.state
    assert state.rig is not None and state.rig.n_joints == n_skin == 49
    assert state.rig.weights.shape[0] == state.mesh.n_vertices
    assert w.undo_stack.undoText() == "Open m2m_fox.glb" and w.undo_stack.isClean()  # one step
    joint = state.rig.index("Tail_Base")
    w.posing_controller.select_joint(joint)
    w.posing_controller.rotate_selected("up", 1.0, 30.0)
    moved = np.linalg.norm(
        np.asarray(w.viewport.mesh_data.points, dtype=np.float64) - state.mesh.vertices, axis=1
    )
    tail = np.asarray(state.rig.weights[:, [joint]].toarray()).ravel() > 0.5
    head = np.asarray(state.rig.weights[:, [state.rig.index("Head")]].toarray()).ravel() > 0.5
    assert tail.any() and head.any()
    assert moved[tail].max() > 0.01 * state.mesh.bbox_diagonal
    assert moved[head].max() < 1e-6
    # and the same through Rig > Import Rigged glTF (the dialog-free path)
    assert w.binding_controller.import_rigged(path)
    imported = w.document.state.rig
    assert imported.n_joints == 49 and w.document.state.pose.equals(
        type(state.pose).identity(49))
    # Bind Skin with no extracted skeleton re-binds the file's own joints with our binding
    w.binding_controller.act_bind.trigger()
    worker = w.binding_controller.worker
    assert _finish(qtbot, worker) == "succeeded", worker.error
    rebound = w.document.state.rig
    assert rebound.names == imported.names
    np.testing.assert_array_equal(rebound.rest_frames, imported.rest_frames)
    assert (rebound.weights != imported.weights).nnz > 0
    np.testing.assert_allclose(np.asarray(rebound.weights.sum(axis=1)).ravel(), 1.0, atol=1e-9)


def test_cancelled_binding_changes_nothing(window, qtbot) -> None:
    _extracted(window, qtbot)
    before = window.document.state
    worker = window.binding_controller.bind_skin()
    worker.cancel()
    assert _finish(qtbot, worker) == "cancelled"
    assert window.document.state is before and window.document.state.rig is None
    assert "cancelled" in window.statusBar().currentMessage()


def test_binding_a_skeleton_outside_the_mesh_says_why(window, qtbot) -> None:
    from app.commands.rig_commands import SetSkeletonCommand
    from geometry.skeleton import Linkage, Skeleton

    sk = _extracted(window, qtbot)
    shift = np.array([0.0, 0.0, 10.0 * window.document.state.mesh.bbox_diagonal])
    away = Skeleton(sk.nodes + shift, sk.kinds,
                    tuple(Linkage(lk.start, lk.end, lk.points + shift) for lk in sk.linkages),
                    sk.root, sk.vertex_linkage, sk.vertex_param)
    window.undo_stack.push(SetSkeletonCommand(window.document, away, "Move skeleton away"))
    before, count = window.document.state, window.undo_stack.count()
    with qtbot.waitSignal(window.error_shown, timeout=30000) as sig:
        worker = window.binding_controller.bind_skin()
    assert _finish(qtbot, worker) == "failed"
    assert "outside the mesh" in sig.args[0]
    assert window.document.state is before and window.undo_stack.count() == count


def test_binding_a_mesh_of_several_parts_says_what_was_done(make_window, qtbot,
                                                             shared_data) -> None:
    w = make_window()
    assert w.open_file(shared_data / "meshes" / "m2m_fox.obj")
    parts = int(w.document.state.report.n_components)
    assert parts > 1
    rig = _bound(w, qtbot)
    assert rig is not None and rig.weights.shape[0] == w.document.state.mesh.n_vertices
    # the Rig dock keeps the binding's note (the status bar moves on to the Deformation dock's
    # "Showing: dual resolution" once that is prepared)
    assert f"{parts} separate parts" in w.rig_panel.skeleton_label.text()


def test_panel_options_reach_the_binding_and_the_slider_gizmo_poses(window, qtbot) -> None:
    _extracted(window, qtbot)
    window.rig_panel.bones_spin.setValue(2)
    window.rig_panel.influences_spin.setValue(2)
    window.rig_panel.bind_button.click()
    worker = window.binding_controller.worker
    assert _finish(qtbot, worker) == "succeeded", worker.error
    state = window.document.state
    rig = state.rig
    labels = limb_labels(state.skeleton)
    for label in set(labels):
        runs = labels.count(label)  # linkages of one limb number their joints on
        chain = [n for n in rig.names if n.rsplit("_", 1)[0] == label and n != f"{label}_tip"]
        assert chain == [f"{label}_{k}" for k in range(2 * runs)]
    assert np.diff(rig.weights.indptr).max() <= 2
    # the sliders set the selected joint's local rotation; a slider drag is one undo step
    joint, _ = _arm_root_joint(state, +1.0)
    window.rig_panel.bone_list.setCurrentRow(joint)
    count = window.undo_stack.count()
    for v in (10, 20, 40):
        window.rig_panel.rotation_sliders[2].setValue(v)
    assert window.undo_stack.count() == count + 1
    q = window.document.state.pose.rotations[joint]
    np.testing.assert_allclose(Rotation.from_quat(q).as_euler("xyz", degrees=True), [0, 0, 40],
                               atol=1e-9)
    assert np.abs(window.skin_model.points - state.mesh.vertices).max() > 0.01
    window.rig_panel.reset_button.click()
    assert window.document.state.pose.equals(type(state.pose).identity(rig.n_joints))
    assert [s.value() for s in window.rig_panel.rotation_sliders] == [0, 0, 0]


def test_delete_key_in_the_view_deletes_the_selected_link(window, qtbot) -> None:
    sk = _extracted(window, qtbot)
    window.skeleton_controller.act_edit.setChecked(True)
    window.skeleton_controller.select_nodes([], 0, 0.5)
    activate(qtbot, window)
    window.viewport.setFocus()
    settle(qtbot)
    qtbot.keyClick(QApplication.focusWidget(), Qt.Key.Key_Delete)
    assert len(window.document.state.skeleton.linkages) == len(sk.linkages) - 1
    assert window.undo_stack.undoText() == "Delete link 0"
    qtbot.keyClick(QApplication.focusWidget(), Qt.Key.Key_Z, Qt.KeyboardModifier.ControlModifier)
    assert window.document.state.skeleton is sk
