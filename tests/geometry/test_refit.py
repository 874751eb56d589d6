"""Skin binding adjustment by least squares (paper IV-C)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from geometry.deform import DeformSettings, Method, deform_precompute, deform_solve
from geometry.errors import GeometryError
from geometry.metrics.deform_metrics import scripted_pose
from geometry.refit import refit_weights
from geometry.rig import skinning_matrices
from geometry.simplify import rig_skeleton_points, simplify_with_skeleton
from geometry.skinning import lbs_precompute, lbs_solve
from tests.rigs import rigged


@pytest.fixture(scope="module")
def fox(shared_data):
    mesh, rig = rigged(shared_data, "m2m_fox")
    poses = [
        scripted_pose(rig, rig.index(j), a)
        for j, a in [("Front_Leg_Lower_L", 80), ("Back_Leg_Lower_L", 100), ("Head", 40)]
    ]
    mats = np.stack([skinning_matrices(rig, p) for p in poses])
    return mesh, rig, poses, mats


def _check_weights(w: sp.csr_array) -> None:
    assert w.data.min() >= 0
    np.testing.assert_allclose(np.asarray(w.sum(axis=1)).ravel(), 1.0, atol=1e-12)
    assert np.diff(w.indptr).max() <= 4


@pytest.mark.shared_data
def test_refit_recovers_weights_that_made_the_key_poses(fox) -> None:
    mesh, rig, _, mats = fox
    # Targets made by LBS with other weights (each vertex's weights blended with its parent
    # bone's): plain LBS can reproduce them exactly, so the refit must get close.
    w0 = sp.csr_array(rig.weights)
    parent_w = sp.csr_array(
        (np.ones(rig.n_joints), (np.maximum(rig.parents, 0), np.arange(rig.n_joints))),
        shape=(rig.n_joints, rig.n_joints),
    )
    w1 = sp.csr_array(0.7 * w0 + 0.3 * (w0 @ parent_w.T))
    lbs = lbs_precompute(mesh.vertices, w1)
    targets = np.stack([lbs_solve(lbs, m) for m in mats])
    res = refit_weights(mesh.vertices, w0, mats, targets, rig=rig)
    _check_weights(res.weights)
    assert res.rms_before > 1e-3 * mesh.bbox_diagonal
    assert res.rms_after < 0.2 * res.rms_before


@pytest.mark.shared_data
def test_refit_to_smoothed_key_poses_lowers_the_residual(fox) -> None:
    mesh, rig, poses, mats = fox
    pts, ends = rig_skeleton_points(rig)
    coarse = simplify_with_skeleton(mesh, pts, ends).coarse
    data = deform_precompute(mesh, rig, settings=DeformSettings(method=Method.DUAL_RESOLUTION),
                             coarse=coarse)
    targets = np.stack([deform_solve(data, p).vertices for p in poses])
    before = rig.weights.copy()
    res = refit_weights(mesh.vertices, rig.weights, mats, targets, rig=rig)
    _check_weights(res.weights)
    assert res.refitted > 0
    assert res.rms_after < 0.9 * res.rms_before
    assert res.max_after <= res.max_before
    assert (rig.weights != before).nnz == 0


def test_mismatched_key_poses_are_refused() -> None:
    v = np.zeros((3, 3))
    w = sp.csr_array(np.ones((3, 1)))
    with pytest.raises(GeometryError):
        refit_weights(v, w, np.zeros((0, 1, 4, 4)), np.zeros((0, 3, 3)))
    with pytest.raises(GeometryError):
        refit_weights(v, w, np.tile(np.eye(4), (2, 1, 1, 1)), np.zeros((2, 4, 3)))
