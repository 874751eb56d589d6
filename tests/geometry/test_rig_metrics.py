"""Rig metrics on hand-made rigs with known answers."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from geometry.mesh import TriMesh
from geometry.metrics.rig_metrics import (
    inside_fraction,
    rig_metrics,
    sample_bones,
    topology_metrics,
    winding_number,
)
from geometry.rig import Rig, frames_from_positions
from geometry.skeleton import Linkage, NodeKind, Skeleton
from tests.rigs import rigged


def _box(lo, hi) -> TriMesh:
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    v = np.array(
        [[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]
    )
    f = np.array(
        [
            [0, 1, 3],
            [0, 3, 2],
            [4, 6, 7],
            [4, 7, 5],
            [0, 4, 5],
            [0, 5, 1],
            [2, 3, 7],
            [2, 7, 6],
            [0, 2, 6],
            [0, 6, 4],
            [1, 5, 7],
            [1, 7, 3],
        ]
    )
    # orient outward whatever the corner order
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    if np.einsum("ij,ij->i", a, np.cross(b, c)).sum() < 0:
        f = f[:, ::-1]
    return TriMesh(v, f)


def _chain_rig(points, weights=None) -> Rig:
    p = np.asarray(points, float)
    return Rig(
        tuple(f"j{i}" for i in range(len(p))),
        np.arange(len(p)) - 1,
        frames_from_positions(p),
        weights,
    )


def test_parallel_bones_offset_by_a_known_distance() -> None:
    mesh = _box([0, -0.5, -0.5], [2, 0.5, 0.5])  # longest side 2 -> scale 1/2
    a = _chain_rig([[0, 0, 0], [1, 0, 0], [2, 0, 0]])
    b = _chain_rig([[0, 0.2, 0], [1, 0.2, 0], [2, 0.2, 0]])
    m = rig_metrics(a, b, mesh)
    assert m["cd_j2j"] == pytest.approx(0.1)
    assert m["cd_j2b"] == pytest.approx(0.1)
    assert m["cd_b2b"] == pytest.approx(0.1)
    assert rig_metrics(a, a, mesh)["cd_b2b"] == 0.0


def test_joint_on_the_other_bone_counts_zero_for_j2b_not_j2j() -> None:
    mesh = _box([0, -0.5, -0.5], [1, 0.5, 0.5])
    a = _chain_rig([[0, 0, 0], [1, 0, 0]])
    b = _chain_rig([[0, 0, 0], [0.5, 0, 0], [1, 0, 0]])
    m = rig_metrics(a, b, mesh)
    assert m["cd_j2b"] == pytest.approx(0.0, abs=1e-12)
    # b's middle joint is 0.5 from a's joints: J2J = (0 + 0.5/3) / 2
    assert m["cd_j2j"] == pytest.approx(0.5 / 3 / 2)
    assert m["cd_b2b"] == pytest.approx(0.0, abs=1e-12)


def test_unweighted_gt_joints_are_ignored() -> None:
    mesh = _box([0, -0.5, -0.5], [1, 0.5, 0.5])
    pred = _chain_rig([[0, 0, 0], [1, 0, 0]])
    # GT: a root far below (no weight), then the same bone as pred
    w = sp.csr_array(np.array([[0, 1, 0], [0, 0, 1]], dtype=float))
    gt = _chain_rig([[0, -5, 0], [0, 0, 0], [1, 0, 0]], weights=w)
    m = rig_metrics(pred, gt, mesh)
    assert m["gt_joints"] == 2
    assert m["cd_b2b"] == pytest.approx(0.0, abs=1e-12)
    # without weights every GT joint counts and the far root shows
    assert rig_metrics(pred, _chain_rig([[0, -5, 0], [0, 0, 0], [1, 0, 0]]), mesh)["cd_j2j"] > 0.5


def test_topology_of_a_tree_and_of_a_cycle() -> None:
    nodes = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [-1, 0, 0]], float)
    kinds = np.array([NodeKind.JOINT, NodeKind.END, NodeKind.END, NodeKind.END])
    links = tuple(Linkage(0, i, nodes[[0, i]]) for i in (1, 2, 3))
    tree = Skeleton(nodes, kinds, links, 0)
    t = topology_metrics(tree)
    assert t == {"is_tree": True, "components": 1, "cycles": 0, "end_points": 3, "joints": 1}
    cyc = Skeleton(nodes, kinds, (*links, Linkage(1, 2, nodes[[1, 2]])), 0)
    c = topology_metrics(cyc)
    assert c["cycles"] == 1 and not c["is_tree"] and c["end_points"] == 1


def test_winding_number_and_inside_fraction() -> None:
    box = _box([-1, -1, -1], [1, 1, 1])
    w = winding_number(box, np.array([[0, 0, 0], [0.9, 0.5, -0.3], [2, 0, 0], [0, 3, 1]], float))
    assert np.allclose(w, [1, 1, 0, 0], atol=1e-9)
    flipped = TriMesh(box.vertices, box.faces[:, ::-1])
    assert np.allclose(winding_number(flipped, np.zeros((1, 3))), -1)
    # a skeleton half inside: one linkage from the centre to x = 3
    sk = Skeleton(
        np.array([[0, 0, 0], [3, 0, 0]], float),
        np.array([0, 0]),
        (Linkage(0, 1, np.linspace([0, 0, 0], [3, 0, 0], 31)),),
        0,
    )
    frac, inside = inside_fraction(sk, box, max_samples=300)
    assert frac == pytest.approx(1 / 3, abs=0.02)
    assert inside.shape[0] <= 300


def test_sample_bones_spacing() -> None:
    s = sample_bones(np.array([[[0, 0, 0], [1, 0, 0]]], float), 0.1)
    assert s.shape == (11, 3)
    assert np.allclose(np.diff(s[:, 0]), 0.1)


def test_a_weighted_rig_scored_against_itself_differs_by_its_floor_root_only(
    shared_data,
) -> None:
    from geometry.metrics.rig_metrics import mesh_scale

    mesh, gt = rigged(shared_data, "m2m_fox")
    m = rig_metrics(gt, gt, mesh)
    # the prediction keeps all 49 joints; the GT drops its floor root (no weight, and its one
    # bone's parent has none) and keeps the four weightless leg tips that end the foot bones
    assert m["pred_joints"] == 49 and m["gt_joints"] == 48
    root = gt.index("root")
    others = np.delete(gt.positions, root, axis=0)
    d_root = np.linalg.norm(others - gt.positions[root], axis=1).min() * mesh_scale(mesh)
    assert m["cd_j2j"] == pytest.approx(0.5 * d_root / 49)


def test_a_predicted_rig_keeps_its_weightless_joints() -> None:
    mesh = _box([0, -0.5, -0.5], [2, 0.5, 0.5])
    gt = _chain_rig([[0, 0, 0], [1, 0, 0], [2, 0, 0]])
    # the prediction's tip carries no weight (as the tips of DualPose's rigs): still a bone
    w = sp.csr_array(np.array([[1, 0, 0], [0, 1, 0]], dtype=float))
    pred = _chain_rig([[0, 0, 0], [1, 0, 0], [2, 0, 0]], weights=w)
    m = rig_metrics(pred, gt, mesh)
    assert m["pred_joints"] == 3
    assert m["cd_b2b"] == pytest.approx(0.0, abs=1e-12)


def test_gt_tips_without_weight_stay_a_floor_root_goes() -> None:
    mesh = _box([0, -0.5, -0.5], [2, 0.5, 0.5])
    # GT: floor root (no weight) -> hip -> knee -> tip (no weight: the end of the knee's bone)
    w = sp.csr_array(np.array([[0, 1, 0, 0], [0, 0, 1, 0]], dtype=float))
    gt = _chain_rig([[0, -0.4, 0], [0, 0, 0], [1, 0, 0], [2, 0, 0]], weights=w)
    pred = _chain_rig([[0, 0, 0], [1, 0, 0], [2, 0, 0]])
    m = rig_metrics(pred, gt, mesh)
    assert m["gt_joints"] == 3
    assert m["cd_b2b"] == pytest.approx(0.0, abs=1e-12)


def test_bones_are_sampled_every_step_rounded_as_rignet() -> None:
    # a bone of 0.0124 with step 0.005: round(2.48) = 2 intervals -> 3 points 0.0062 apart
    s = sample_bones(np.array([[[0, 0, 0], [0.0124, 0, 0]]], float), 0.005)
    assert s.shape == (3, 3)
    assert np.allclose(np.diff(s[:, 0]), 0.0062)
    # shorter than half a step: its start only
    assert sample_bones(np.array([[[0, 0, 0], [0.002, 0, 0]]], float), 0.005).shape == (1, 3)
