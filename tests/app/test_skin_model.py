"""The skin model: one LBS cache, the handed-over pipeline, and one signal per shown skin."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from scipy.spatial.transform import Rotation

from app.core.pipeline import prepare_state
from app.document.document import Document, DocumentState
from app.skin_model import SkinModel
from geometry.deform import deform_solve
from geometry.rig import Pose, skinning_matrices
from tests.app.test_rig_commands import _chain_rig, _tetra


def _bent(n: int) -> Pose:
    q = np.tile([0.0, 0.0, 0.0, 1.0], (n, 1))
    q[1] = Rotation.from_euler("z", 60, degrees=True).as_quat()
    return replace(Pose.identity(n), rotations=q)


def _reference_lbs(state: DocumentState, pose: Pose) -> np.ndarray:
    mats = skinning_matrices(state.rig, pose)
    w = state.rig.weights.toarray()
    vh = np.hstack([state.mesh.vertices, np.ones((state.mesh.n_vertices, 1))])
    return np.einsum("vj,jab,vb->va", w, mats[:, :3, :], vh)


def test_the_skin_follows_the_pose_by_lbs_and_shows_the_rest_pose_when_asked() -> None:
    doc = Document(DocumentState(mesh=_tetra(), rig=_chain_rig()))
    skin = SkinModel(doc)
    emitted: list[int] = []
    skin.skin_changed.connect(lambda: emitted.append(1))
    lbs = skin.lbs_data()
    doc.apply(pose=_bent(3))
    assert emitted == [1] and not skin.deformed and skin.normals is None
    np.testing.assert_allclose(skin.points, _reference_lbs(doc.state, doc.state.pose), atol=1e-12)
    assert np.abs(skin.points - doc.state.mesh.vertices).max() > 0.5
    assert skin.lbs_data() is lbs  # one cache per (mesh, rig), not one per pose
    doc.set_view_options(rest_pose=True)
    assert emitted == [1, 1] and skin.points is doc.state.mesh.vertices
    np.testing.assert_array_equal(skin.pose.rotations, Pose.identity(3).rotations)
    doc.set_view_options(xray=False)  # nothing the skin shows
    doc.select(joints=(1,))
    assert emitted == [1, 1]
    doc.set_view_options(rest_pose=False)
    np.testing.assert_allclose(skin.points, _reference_lbs(doc.state, doc.state.pose), atol=1e-12)


def test_the_handed_over_pipeline_poses_the_skin_while_its_key_holds() -> None:
    doc = Document(DocumentState(mesh=_tetra(), rig=_chain_rig(), pose=_bent(3)))
    skin = SkinModel(doc)
    doc.apply(smoothing=replace(doc.state.smoothing, method="DQS"))
    assert not skin.ready and not skin.deformed  # LBS meanwhile
    np.testing.assert_allclose(skin.points, _reference_lbs(doc.state, doc.state.pose), atol=1e-12)
    key = skin.key()
    prepared = prepare_state(doc.state)
    skin.set_prepared(key, prepared)
    assert skin.ready and skin.deformed
    want = deform_solve(prepared.data, doc.state.pose)
    np.testing.assert_allclose(skin.points, want.vertices, atol=1e-12)
    np.testing.assert_allclose(skin.normals, want.normals, atol=1e-12)
    doc.apply(smoothing=replace(doc.state.smoothing, method="LBS"))  # another key: LBS again
    assert skin.ready and not skin.deformed and skin.key() is None
