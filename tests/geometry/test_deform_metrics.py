"""The deformation-quality measures (geometry.metrics.deform_metrics) on known shapes."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.spatial.transform import Rotation

from geometry.metrics.deform_metrics import detail_error, joint_region, rigid_groups
from geometry.rig import Pose, Rig, frames_from_positions, skinning_matrices
from geometry.skinning import lbs_precompute, lbs_solve
from geometry.smoothing import taubin_precompute, taubin_solve
from tests.geometry.test_skinning import closed_cylinder


@pytest.fixture(scope="module")
def bumpy_arm():
    """A capped cylinder along z (0..4) with radial bumps (the detail), joints at 0, 2 and 4,
    and a hard weight seam at z = 2 (bone a below, bone b above)."""
    v, f = closed_cylinder(n_around=48, n_along=61)
    ang = np.arctan2(v[:, 1], v[:, 0])
    bump = 1.0 + 0.05 * np.sin(6 * ang) * np.sin(3 * np.pi * v[:, 2])
    side = np.linalg.norm(v[:, :2], axis=1) > 0.5
    v = v.copy()
    v[side, :2] *= bump[side, None]
    rig = Rig(("a", "b", "c"), np.array([-1, 0, 1]),
              frames_from_positions(np.array([[0, 0, 0], [0, 0, 2.0], [0, 0, 4.0]])))
    above = v[:, 2] >= 2.0
    w = sp.csr_array(np.column_stack([~above, above, np.zeros(len(v))]).astype(float))
    return v, f, rig.with_weights(w)


def test_detail_error_ignores_rigid_motion_and_sees_smoothing(bumpy_arm) -> None:
    v, f, rig = bumpy_arm
    groups = rigid_groups(rig, v, faces=f)
    r = Rotation.from_euler("xyz", [20, 70, -40], degrees=True).as_matrix()
    assert detail_error(v, v @ r.T + [1.0, 2.0, 3.0], f, groups) < 1e-9
    smooth = taubin_solve(taubin_precompute(f, len(v)), v, iterations=10)
    assert detail_error(v, smooth, f, groups) > 0.1


def test_rigid_groups_leave_out_one_rings_across_a_weight_seam(bumpy_arm) -> None:
    v, f, rig = bumpy_arm
    loose = np.concatenate(rigid_groups(rig, v, clearance_fraction=0.0))
    strict = np.concatenate(rigid_groups(rig, v, clearance_fraction=0.0, faces=f))
    seam_rings = np.unique(f[(v[f, 2] >= 2.0).any(axis=1) & (v[f, 2] < 2.0).any(axis=1)])
    assert np.isin(seam_rings, loose).any()
    assert not np.isin(seam_rings, strict).any()
    assert np.isin(strict, loose).all()


def test_lbs_keeps_the_detail_of_the_parts_one_bone_moves(bumpy_arm) -> None:
    v, f, rig = bumpy_arm
    pose = Pose.identity(3).with_rotation(1, Rotation.from_euler("x", 60, degrees=True).as_quat())
    posed = lbs_solve(lbs_precompute(v, rig.weights), skinning_matrices(rig, pose))
    # Rigid parts, rigid one-rings: nothing lost.  Counting the one-rings across the seam
    # (where the skin tears) measures the seam instead.
    assert detail_error(v, posed, f, rigid_groups(rig, v, clearance_fraction=0.0,
                                                  faces=f)) < 1e-9
    assert detail_error(v, posed, f, rigid_groups(rig, v, clearance_fraction=0.0)) > 0.1


def test_a_joint_region_grows_until_it_holds_enough_faces(bumpy_arm) -> None:
    v, f, rig = bumpy_arm
    small = joint_region(rig, v, 1)
    grown = joint_region(rig, v, 1, faces=f, min_faces=4000)
    assert small[f].all(axis=1).sum() < 4000 <= grown[f].all(axis=1).sum()
    assert np.all(grown[small])
