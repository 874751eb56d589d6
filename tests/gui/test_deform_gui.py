"""The Deformation dock through the real window: method switch, settings undo, refit, cancel.

The character is Quaternius' T-rex with its artist rig (shared data, CC0): 3.5k vertices, so a
dual-resolution precompute (simplification to 2000 faces included) takes a fraction of a second.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from app.commands.base import DocumentCommand
from app.commands.rig_commands import BindSkinCommand, RotateBoneCommand
from app.document.document import KeyPose
from geometry.deform import Method, deform_solve
from geometry.rig import Pose, skinning_matrices
from geometry.skinning import lbs_precompute, lbs_solve
from tests.gui.harness import settle

BENT = (("Back_Leg_Upper_L", "x", 70.0), ("Spine_4", "z", 40.0))


def bent_pose(rig) -> Pose:
    pose = Pose.identity(rig.n_joints)
    for name, axis, deg in BENT:
        pose = pose.with_rotation(rig.index(name), Rotation.from_euler(axis, deg,
                                                                        degrees=True).as_quat())
    return pose


def shown(w) -> np.ndarray:
    return np.asarray(w.viewport.mesh_data.points, dtype=np.float64)


def choose(w, qtbot, method: str) -> None:
    dc = w.deform_controller
    panel = dc.panel
    panel.method.setCurrentIndex(panel.method.findData(method))
    assert w.document.state.smoothing.method is Method[method]
    qtbot.waitUntil(lambda: dc.ready and not dc.busy, timeout=20000)
    settle(qtbot)


def test_dual_resolution_changes_the_bent_pose_and_keeps_the_rest_pose(trex, qtbot):
    w, dc = trex, trex.deform_controller
    s = w.document.state
    rest = s.mesh.vertices
    diag = s.mesh.bbox_diagonal
    choose(w, qtbot, "DUAL_RESOLUTION")
    # rest pose: the displacement map rebuilds the fine mesh (float32 display precision)
    assert dc.prepared is not None and dc.prepared.coarse is not None
    assert np.abs(shown(w) - rest).max() <= 1e-6 * diag + 1e-6 * np.abs(rest).max()
    assert dc.prepared.coarse.n_faces < s.mesh.n_faces
    # a bent pose: differs from LBS by a visible amount near the joints, not everywhere
    pose = bent_pose(s.rig)
    w.undo_stack.push(DocumentCommand(w.document, "pose", pose=pose))
    settle(qtbot)
    lbs = lbs_solve(lbs_precompute(rest, s.rig.weights), skinning_matrices(s.rig, pose))
    dual = shown(w)
    diff = np.linalg.norm(dual - lbs, axis=1)
    assert diff.max() > 5e-3 * diag
    assert np.median(diff) < 1e-3 * diag  # far from the bent joints the skin is LBS's
    normals = np.asarray(w.viewport.mesh_data.point_data["Normals"])
    assert np.allclose(np.linalg.norm(normals, axis=1), 1.0, atol=1e-3)
    # back to LBS: the displayed points are LBS's again
    choose(w, qtbot, "LBS")
    assert np.abs(shown(w) - lbs).max() < 1e-5 * diag + 1e-6 * np.abs(lbs).max()
    assert dc.solve_ms > 0.0


def test_invalid_taubin_steps_give_a_message_and_change_nothing(trex, qtbot):
    w, dc = trex, trex.deform_controller
    before = w.document.state.smoothing
    count = w.undo_stack.count()
    dc.panel.mu.setValue(-0.4)  # |μ| < λ: 1/0.5 + 1/(-0.4) = -0.5, no low-pass filter
    assert w.document.state.smoothing == before
    assert w.undo_stack.count() == count
    assert "pass band" in dc.panel.message.text()
    assert dc.panel.mu.value() == pytest.approx(before.mu, abs=1e-3)  # the panel shows the document
    # a good value afterwards clears the message and applies
    dc.panel.mu.setValue(-0.6)
    assert w.document.state.smoothing.mu == pytest.approx(-0.6)
    assert dc.panel.message.text() == ""


def test_settings_undo_redo_and_slider_drags_merge(trex, qtbot):
    w, dc = trex, trex.deform_controller
    p = dc.panel
    old = w.document.state.smoothing
    p.iterations.sliderPressed.emit()
    for v in (12, 14, 17):
        p.iterations.setValue(v)
    p.iterations.sliderReleased.emit()
    assert w.document.state.smoothing.iterations == 17
    assert w.undo_stack.count() == 1  # one drag, one undo step
    p.lam.setValue(0.4)
    assert w.undo_stack.count() == 2
    w.undo_stack.undo()
    assert w.document.state.smoothing.lam == pytest.approx(old.lam)
    assert p.lam.value() == pytest.approx(old.lam)
    w.undo_stack.undo()
    assert w.document.state.smoothing == old
    assert p.iterations.value() == old.iterations
    w.undo_stack.redo()
    assert w.document.state.smoothing.iterations == 17


def keyed(w, qtbot) -> None:
    rig = w.document.state.rig
    pose = bent_pose(rig)
    half = Pose.identity(rig.n_joints).with_rotation(
        rig.index("Back_Leg_Upper_L"), Rotation.from_euler("x", 35, degrees=True).as_quat())
    w.undo_stack.push(DocumentCommand(
        w.document, "keys", keys=((1, KeyPose(half)), (20, KeyPose(pose))), pose=pose))
    settle(qtbot)


def test_refit_gives_valid_weights_a_lower_residual_and_undoes(trex, qtbot):
    w, dc = trex, trex.deform_controller
    keyed(w, qtbot)
    choose(w, qtbot, "DUAL_RESOLUTION")
    old = w.document.state.rig
    worker = dc.refit_skin()
    assert worker is not None
    qtbot.waitUntil(lambda: worker.outcome is not None, timeout=30000)
    assert worker.outcome == "succeeded"
    r = dc.last_refit
    assert r.rms_after < r.rms_before
    new = w.document.state.rig
    assert new is not old
    wt = new.weights.toarray()
    assert wt.min() >= 0.0
    np.testing.assert_allclose(wt.sum(axis=1), 1.0, atol=1e-9)
    assert (wt > 0).sum(axis=1).max() <= 4
    assert np.abs(wt - old.weights.toarray()).max() > 1e-3
    assert "residual" in w.statusBar().currentMessage()
    w.undo_stack.undo()
    assert w.document.state.rig is old
    # the refit is also one more step a redo brings back
    w.undo_stack.redo()
    np.testing.assert_array_equal(w.document.state.rig.weights.toarray(), wt)
    qtbot.waitUntil(lambda: dc.ready and not dc.busy, timeout=20000)


def cancel_preparation(dc, qtbot) -> None:
    """Cancel the running preparation worker and check it ended cancelled."""
    prep = dc.worker
    assert prep is not None and prep.running
    prep.cancel()
    qtbot.waitUntil(lambda: prep.outcome is not None, timeout=20000)
    settle(qtbot)
    assert prep.outcome == "cancelled"


def test_cancel_leaves_the_document_unchanged(trex, qtbot):
    w, dc = trex, trex.deform_controller
    keyed(w, qtbot)
    choose(w, qtbot, "DUAL_RESOLUTION")
    state = w.document.state
    count = w.undo_stack.count()
    worker = dc.refit_skin()
    worker.cancel()
    qtbot.waitUntil(lambda: worker.outcome is not None, timeout=30000)
    assert worker.outcome == "cancelled"
    assert w.document.state is state
    assert w.undo_stack.count() == count
    w.undo_stack.push(RotateBoneCommand(w.document, state.rig.index("Spine_4"),
                                        Rotation.from_euler("z", 10, degrees=True).as_quat()))
    # a cancelled coarse-size trial: the settings and the prepared pipeline stay
    before = w.document.state.smoothing
    dc.panel.coarse.setValue(10.0)
    cancel_preparation(dc, qtbot)
    assert w.document.state.smoothing is before
    assert dc.ready and not dc.busy
    assert dc.panel.coarse.value() == pytest.approx(100 * before.coarse_fraction)
    # a cancelled precompute: LBS shows the pose, the settings stay as the user set them
    choose(w, qtbot, "LBS")
    dc.panel.coarse.setValue(10.0)  # no pipeline to try it on: applied as it is
    dc.panel.method.setCurrentIndex(dc.panel.method.findData("DUAL_RESOLUTION"))
    cancel_preparation(dc, qtbot)
    assert not dc.ready and not dc.busy
    s = w.document.state
    assert s.smoothing.coarse_fraction == pytest.approx(0.10)
    assert s.smoothing.method == Method.DUAL_RESOLUTION
    lbs = lbs_solve(lbs_precompute(s.mesh.vertices, s.rig.weights),
                    skinning_matrices(s.rig, s.pose))
    assert np.abs(shown(w) - lbs).max() < 1e-5 * s.mesh.bbox_diagonal + 1e-5


def test_quick_poses_draw_the_coarse_mesh_while_the_fine_one_is_too_slow(trex, qtbot):
    w, dc = trex, trex.deform_controller
    choose(w, qtbot, "DUAL_RESOLUTION")
    fine = w.viewport.plotter.actors["mesh"]
    coarse = w.viewport.plotter.actors[dc.wireframe.NAME]
    joint = w.document.state.rig.index("Spine_4")

    def turn(deg: float) -> None:
        w.undo_stack.push(RotateBoneCommand(w.document, joint, Rotation.from_euler(
            "z", deg, degrees=True).as_quat()))

    qtbot.wait(300)  # no motion before
    dc.fine_draw_ms = 0.5  # a fine mesh drawn in time: it stays
    turn(5.0)
    turn(10.0)
    assert not dc.showing_coarse and fine.GetVisibility()
    qtbot.waitUntil(lambda: not dc._still.isActive(), timeout=3000)
    qtbot.wait(300)
    dc.fine_draw_ms = 1000.0  # slower than a frame at the timeline's fps
    turn(15.0)
    assert not dc.showing_coarse  # one change is not motion yet
    turn(20.0)
    assert dc.showing_coarse
    assert not fine.GetVisibility() and coarse.GetVisibility()
    assert coarse.GetProperty().GetRepresentationAsString() == "Surface"
    # the coarse mesh follows the pose: it is the smoothed coarse mesh of the last solve
    pts = np.asarray(dc.wireframe.mesh_data.points)
    expect = deform_solve(dc.prepared.data, w.document.state.pose).coarse_vertices
    assert np.abs(pts - expect).max() < 1e-5 * w.document.state.mesh.bbox_diagonal + 1e-5
    qtbot.waitUntil(lambda: not dc.showing_coarse, timeout=3000)
    assert fine.GetVisibility() and not coarse.GetVisibility()
    assert coarse.GetProperty().GetRepresentationAsString() == "Wireframe"


def test_a_failed_precompute_shows_a_message_and_keeps_lbs(trex, qtbot, monkeypatch):
    import app.core.pipeline as pipeline
    from geometry.errors import GeometryError

    def broken(*_args, **_kwargs):
        raise GeometryError("target too small to keep the limbs: raise the coarse size")

    monkeypatch.setattr(pipeline, "simplify_with_skeleton", broken)
    w, dc = trex, trex.deform_controller
    pose = bent_pose(w.document.state.rig)
    w.undo_stack.push(DocumentCommand(w.document, "pose", pose=pose))
    messages: list[str] = []
    w.error_shown.connect(messages.append)
    state_rig = w.document.state.rig
    dc.panel.method.setCurrentIndex(dc.panel.method.findData("DUAL_RESOLUTION"))
    qtbot.waitUntil(lambda: bool(messages), timeout=20000)
    assert "too small to keep the limbs" in messages[0]
    assert "LBS" in dc.panel.message.text()
    assert not dc.ready and not dc.busy
    s = w.document.state
    assert s.rig is state_rig and s.smoothing.method == Method.DUAL_RESOLUTION
    lbs = lbs_solve(lbs_precompute(s.mesh.vertices, s.rig.weights), skinning_matrices(s.rig, pose))
    assert np.abs(shown(w) - lbs).max() < 1e-5 * s.mesh.bbox_diagonal + 1e-5
    w.error_box.close()


def test_a_camera_drag_draws_the_coarse_mesh_while_the_fine_one_is_too_slow(trex, qtbot):
    w, dc = trex, trex.deform_controller
    choose(w, qtbot, "DUAL_RESOLUTION")
    fine = w.viewport.plotter.actors["mesh"]
    iren = w.viewport.plotter.iren.interactor
    qtbot.wait(300)
    dc.fine_draw_ms = 0.5
    iren.InvokeEvent("StartInteractionEvent")
    assert not dc.showing_coarse and fine.GetVisibility()
    iren.InvokeEvent("EndInteractionEvent")
    qtbot.waitUntil(lambda: not dc._still.isActive(), timeout=3000)
    dc.fine_draw_ms = 1000.0
    iren.InvokeEvent("StartInteractionEvent")
    assert dc.showing_coarse and not fine.GetVisibility()
    qtbot.wait(400)  # longer than the still delay: a drag in progress keeps the coarse mesh
    assert dc.showing_coarse
    iren.InvokeEvent("EndInteractionEvent")
    qtbot.waitUntil(lambda: not dc.showing_coarse, timeout=3000)
    assert fine.GetVisibility()


def test_show_coarse_mesh_and_coarse_size(trex, qtbot):
    w, dc = trex, trex.deform_controller
    n_faces = w.document.state.mesh.n_faces
    choose(w, qtbot, "DUAL_RESOLUTION")
    dc.panel.show_coarse.setChecked(True)
    actor = w.viewport.plotter.actors[dc.wireframe.NAME]
    assert actor.GetVisibility()
    assert actor.GetProperty().GetRepresentationAsString() == "Wireframe"
    assert dc.wireframe.mesh_data.n_cells == dc.prepared.coarse.n_faces
    dc.panel.coarse.setValue(40.0)  # above the 2000-face floor of this 7k-face character
    qtbot.waitUntil(lambda: dc.ready and not dc.busy, timeout=20000)
    settle(qtbot)
    coarse = dc.prepared.coarse.n_faces
    assert abs(coarse - 0.4 * n_faces) <= 0.01 * n_faces
    actor = w.viewport.plotter.actors[dc.wireframe.NAME]
    assert dc.wireframe.mesh_data.n_cells == coarse and actor.GetVisibility()
    dc.panel.show_coarse.setChecked(False)
    assert not actor.GetVisibility()
    w.undo_stack.undo()  # back to the default size
    qtbot.waitUntil(lambda: dc.ready and not dc.busy, timeout=20000)
    assert dc.prepared.coarse.n_faces < coarse


def test_the_dock_comes_as_a_tab_behind_the_rig_dock(trex, qtbot):
    w, dc = trex, trex.deform_controller
    rig_panel = w.rig_panel
    rig_panel.show()
    assert not dc.panel.isVisible()  # the fixture's rig came while the Rig dock was hidden
    rig = w.document.state.rig
    w.undo_stack.push(BindSkinCommand(w.document, rig.with_weights(rig.weights)))
    settle(qtbot)
    assert dc.panel in w.tabifiedDockWidgets(rig_panel)
    assert rig_panel.isVisible()  # the Rig dock stays in front
    assert dc.panel.toggleViewAction() in w.rig_menu.actions()


def test_the_papers_displacement_rebuild_is_one_choice_away(trex, qtbot):
    w, dc = trex, trex.deform_controller
    choose(w, qtbot, "DUAL_RESOLUTION")
    assert dc.prepared.data.settings.rebuild == "correction"
    assert dc.panel.rebuild.isEnabled()
    pose = bent_pose(w.document.state.rig)
    w.undo_stack.push(DocumentCommand(w.document, "pose", pose=pose))
    settle(qtbot)
    corrected = shown(w).copy()
    coarse = dc.prepared.coarse
    panel = dc.panel
    panel.rebuild.setCurrentIndex(panel.rebuild.findData("displacement"))
    assert w.document.state.smoothing.rebuild == "displacement"
    qtbot.waitUntil(lambda: dc.ready and not dc.busy, timeout=20000)
    settle(qtbot)
    assert dc.prepared.data.settings.rebuild == "displacement"
    assert dc.prepared.coarse is coarse  # the same coarse mesh: no new simplification
    diag = w.document.state.mesh.bbox_diagonal
    assert np.abs(shown(w) - corrected).max() > 1e-3 * diag  # another fine mesh at the joint
    w.undo_stack.undo()
    qtbot.waitUntil(lambda: dc.ready and not dc.busy, timeout=20000)
    settle(qtbot)
    assert w.document.state.smoothing.rebuild == "correction"
    assert panel.rebuild.currentData() == "correction"
    np.testing.assert_allclose(shown(w), corrected, atol=1e-6 * diag)
    choose(w, qtbot, "LBS")
    assert not panel.rebuild.isEnabled()  # only dual resolution has a fine-mesh rebuild


def test_holding_the_joint_volume_is_one_undoable_click(trex, qtbot):
    w, dc = trex, trex.deform_controller
    choose(w, qtbot, "DUAL_RESOLUTION")
    panel = dc.panel
    assert panel.keep_volume.isEnabled() and panel.keep_volume.isChecked()
    assert dc.prepared.data.volume is not None
    w.undo_stack.push(DocumentCommand(w.document, "pose", pose=bent_pose(w.document.state.rig)))
    settle(qtbot)
    held = shown(w).copy()
    coarse = dc.prepared.coarse
    panel.keep_volume.click()
    assert w.document.state.smoothing.keep_volume is False
    qtbot.waitUntil(lambda: dc.ready and not dc.busy, timeout=20000)
    settle(qtbot)
    assert dc.prepared.data.volume is None
    assert dc.prepared.coarse is coarse  # no new simplification
    diag = w.document.state.mesh.bbox_diagonal
    assert np.abs(shown(w) - held).max() > 1e-4 * diag  # the bent joint moved
    w.undo_stack.undo()
    qtbot.waitUntil(lambda: dc.ready and not dc.busy, timeout=20000)
    settle(qtbot)
    assert panel.keep_volume.isChecked()
    np.testing.assert_allclose(shown(w), held, atol=1e-6 * diag)
    choose(w, qtbot, "TAUBIN_FULL")
    assert not panel.keep_volume.isEnabled()
