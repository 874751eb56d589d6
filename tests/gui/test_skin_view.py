"""The viewport's mesh is a view of the window's skin model: one render per pose."""

from __future__ import annotations

import numpy as np

from app.commands.rig_commands import RotateBoneCommand
from geometry.rig import forward_kinematics, quat_from_euler_degrees
from tests.gui.harness import settle
from tests.gui.test_rig_gui import _arm_root_joint, _bound


def test_a_pose_moves_skin_bones_and_mesh_in_one_render(window, qtbot, monkeypatch) -> None:
    rig = _bound(window, qtbot)
    joint, _ = _arm_root_joint(window.document.state, 1.0)
    renders: list[int] = []
    render = window.viewport.render
    monkeypatch.setattr(window.viewport, "render", lambda: (renders.append(1), render())[1])
    q = quat_from_euler_degrees(np.array([0.0, 0.0, 40.0]))
    window.undo_stack.push(RotateBoneCommand(window.document, joint, q))
    assert len(renders) == 1
    skin = window.skin_model
    np.testing.assert_allclose(window.viewport.mesh_data.points, skin.points, atol=1e-5)
    assert np.abs(skin.points - window.document.state.mesh.vertices).max() > 0.01
    posed = forward_kinematics(rig, window.document.state.pose)[:, :3, 3]
    drawn = np.asarray(window.skeleton_view.actor("bones").mapper.dataset.points)
    np.testing.assert_allclose(drawn.reshape(-1, 2, 3)[:, 1], posed[rig.parents >= 0], atol=1e-5)
    settle(qtbot)
