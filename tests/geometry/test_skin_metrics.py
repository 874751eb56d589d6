"""Skin metrics: influence precision/recall, L1, pose distance, the eval-rig report."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from geometry.errors import GeometryError
from geometry.mesh import TriMesh
from geometry.metrics.skin_metrics import (
    influence_precision_recall,
    influence_sets,
    mean_l1_error,
    pose_distance,
    skin_metrics_report,
)
from geometry.rig import Rig, frames_from_positions
from tests.rigs import rigged


def test_influence_sets_prune_small_and_relative() -> None:
    w = sp.csr_array(np.array([[0.8, 0.1, 0.0995, 0.0005], [0.5, 0.5, 0.0, 0.0]]))
    s = influence_sets(w).toarray()
    # 0.1 < 15% of 0.8 and 0.0005 < 1e-3 are pruned.
    assert s.tolist() == [[1, 0, 0, 0], [1, 1, 0, 0]]


def test_precision_recall_and_l1_on_a_hand_made_case() -> None:
    gt = sp.csr_array(np.array([[1.0, 0.0, 0.0], [0.5, 0.5, 0.0], [0.0, 0.0, 1.0]]))
    pred = sp.csr_array(np.array([[0.5, 0.5, 0.0], [0.5, 0.5, 0.0], [0.0, 1.0, 0.0]]))
    p, r = influence_precision_recall(pred, gt)
    assert p == pytest.approx((0.5 + 1.0 + 0.0) / 3)
    assert r == pytest.approx((1.0 + 1.0 + 0.0) / 3)
    assert mean_l1_error(pred, gt) == pytest.approx((1.0 + 0.0 + 2.0) / 3)
    with pytest.raises(GeometryError, match="shape"):
        mean_l1_error(pred[:, :2], gt)


def two_bone_rig() -> tuple[TriMesh, Rig]:
    v = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0], [2, 1, 0]], float)
    mesh = TriMesh(v, np.array([[0, 1, 3], [1, 2, 3]]))
    rig = Rig(
        ("a", "b"), np.array([-1, 0]), frames_from_positions(np.array([[0, 0, 0], [1, 0, 0.0]]))
    )
    return mesh, rig


def test_pose_distance_is_zero_for_equal_skins_and_positive_otherwise() -> None:
    mesh, rig = two_bone_rig()
    gt = sp.csr_array(np.array([[1, 0], [0.5, 0.5], [0, 1], [0, 1.0]]))
    rng = np.random.default_rng(0)
    assert pose_distance(mesh, rig, gt, gt, rng) == (0.0, 0.0)
    other = sp.csr_array(np.array([[1, 0], [0.5, 0.5], [1, 0], [0, 1.0]]))
    mean_d, max_d = pose_distance(mesh, rig, other, gt, np.random.default_rng(0))
    # Only vertex 2 differs; it sits 1 from joint b, so it moves by < 2 (chord of <= 180°).
    assert 0 < max_d < 2.0
    assert mean_d == pytest.approx(max_d / 4, rel=0.6)


@pytest.mark.shared_data
def test_report_of_gt_against_itself_and_a_renamed_copy(shared_data) -> None:
    mesh, gt = rigged(shared_data, "m2m_fox")
    same = skin_metrics_report(gt, gt, mesh)
    assert same["precision"] == 1.0 and same["recall"] == 1.0
    assert same["l1"] == 0.0 and same["pose_max"] == 0.0 and same["joint_mapping"] == 1.0
    # A rig with other names is matched joint by joint by position.
    renamed = Rig(
        tuple(f"j{i}" for i in range(gt.n_joints)), gt.parents, gt.rest_frames, gt.weights
    )
    mapped = skin_metrics_report(renamed, gt, mesh)
    assert mapped["joint_mapping"] == 0.0
    assert mapped["precision"] > 0.95 and mapped["l1"] < 0.1
    with pytest.raises(GeometryError, match="need skin weights"):
        skin_metrics_report(gt.with_weights(None), gt, mesh)
