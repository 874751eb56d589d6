"""Skin quality metrics: predicted weights against a ground-truth rig's.

- *Influence precision / recall* per vertex: the set of bones that influence a vertex, after
  dropping weights below ``1e-3`` and below 15% of the vertex's largest weight, compared between
  prediction and ground truth (RigNet's measure), averaged over vertices.
- *L1 weight error*: ``sum_j |w_pred - w_gt|`` per vertex, averaged.
- *Pose distance*: both skins deformed by LBS under the same random poses of the GT skeleton;
  mean and max vertex distance (also as fractions of the bbox diagonal).

The weights must be over the same joints (columns) and vertices (rows).

References
----------
Xu et al. (2020), "RigNet: Neural Rigging for Articulated Characters", section 5 (skinning metrics).
Chen, Wu, Lin, Su (2009), section IV-A (the binding being judged).
"""

from __future__ import annotations

import logging

import numpy as np
import scipy.sparse as sp
from scipy.spatial.transform import Rotation

from geometry.errors import GeometryError
from geometry.mesh import TriMesh
from geometry.rig import Pose, Rig, skinning_matrices
from geometry.skinning import lbs_precompute, lbs_solve

logger = logging.getLogger(__name__)

#: Influence pruning of the precision/recall measure: absolute floor and fraction of the largest.
ABS_FLOOR = 1e-3
REL_FLOOR = 0.15


def influence_sets(weights: sp.csr_array) -> sp.csr_array:
    """``(n, J)`` boolean sparse matrix of each vertex's significant influences."""
    w = sp.csr_array(weights, dtype=np.float64).copy()
    w.sum_duplicates()
    n = w.shape[0]
    row_max = np.zeros(n)
    counts = np.diff(w.indptr)
    if w.nnz:
        np.maximum.at(row_max, np.repeat(np.arange(n), counts), w.data)
    keep = (w.data >= ABS_FLOOR) & (w.data >= REL_FLOOR * np.repeat(row_max, counts))
    w.data = keep.astype(np.float64)
    w.eliminate_zeros()
    return w


def influence_precision_recall(pred: sp.csr_array, gt: sp.csr_array) -> tuple[float, float]:
    """Mean per-vertex precision and recall of the influencing bones.

    Vertices where the ground truth has no influence are skipped; a vertex where the prediction
    has none counts precision 0.

    Returns
    -------
    precision, recall : float
    """
    p, g = _check_pair(pred, gt)
    ps, gs = influence_sets(p), influence_sets(g)
    hit = np.asarray(ps.multiply(gs).sum(axis=1)).ravel()
    n_p = np.diff(ps.indptr).astype(np.float64)
    n_g = np.diff(gs.indptr).astype(np.float64)
    rows = n_g > 0
    if not np.any(rows):
        raise GeometryError("the ground-truth rig has no skin weights to compare with")
    precision = np.where(n_p[rows] > 0, hit[rows] / np.maximum(n_p[rows], 1), 0.0)
    recall = hit[rows] / n_g[rows]
    return float(precision.mean()), float(recall.mean())


def mean_l1_error(pred: sp.csr_array, gt: sp.csr_array) -> float:
    """Mean over vertices of ``sum_j |w_pred - w_gt|`` (0 = equal, 2 = disjoint)."""
    p, g = _check_pair(pred, gt)
    d = sp.csr_array(p - g)
    return float(np.asarray(abs(d).sum(axis=1)).ravel().mean())


def random_poses(
    rig: Rig, rng: np.random.Generator, *, n_poses: int = 10, max_angle: float = np.pi / 4
) -> list[Pose]:
    """Random joint rotations up to ``max_angle`` about uniformly random axes."""
    poses = []
    for _ in range(n_poses):
        axes = rng.normal(size=(rig.n_joints, 3))
        axes /= np.maximum(np.linalg.norm(axes, axis=1, keepdims=True), 1e-300)
        angles = rng.uniform(0.0, max_angle, size=(rig.n_joints, 1))
        poses.append(Pose(Rotation.from_rotvec(axes * angles).as_quat()))
    return poses


def pose_distance(
    mesh: TriMesh,
    rig: Rig,
    pred: sp.csr_array,
    gt: sp.csr_array,
    rng: np.random.Generator,
    *,
    n_poses: int = 10,
    max_angle: float = np.pi / 4,
) -> tuple[float, float]:
    """Mean and max distance between the two LBS skins under random poses of ``rig``.

    Returns
    -------
    mean, max : float
        In mesh units.
    """
    p, g = _check_pair(pred, gt)
    if p.shape[0] != mesh.n_vertices:
        raise GeometryError(f"weights have {p.shape[0]} rows for {mesh.n_vertices} vertices")
    dp, dg = lbs_precompute(mesh.vertices, p), lbs_precompute(mesh.vertices, g)
    means, maxes = [], []
    for pose in random_poses(rig, rng, n_poses=n_poses, max_angle=max_angle):
        m = skinning_matrices(rig, pose)
        d = np.linalg.norm(lbs_solve(dp, m) - lbs_solve(dg, m), axis=1)
        means.append(d.mean())
        maxes.append(d.max())
    return float(np.mean(means)), float(np.max(maxes))


def skin_metrics(
    mesh: TriMesh,
    rig: Rig,
    pred: sp.csr_array,
    gt: sp.csr_array,
    rng: np.random.Generator,
    *,
    n_poses: int = 10,
) -> dict[str, float]:
    """All skin metrics of ``pred`` against ``gt`` on the joints of ``rig``.

    Returns
    -------
    dict
        ``precision``, ``recall``, ``l1``, ``pose_mean``, ``pose_max`` and the two pose figures
        divided by the bbox diagonal (``pose_mean_rel``, ``pose_max_rel``).
    """
    precision, recall = influence_precision_recall(pred, gt)
    mean_d, max_d = pose_distance(mesh, rig, pred, gt, rng, n_poses=n_poses)
    diag = max(mesh.bbox_diagonal, 1e-300)
    return {
        "precision": precision,
        "recall": recall,
        "l1": mean_l1_error(pred, gt),
        "pose_mean": mean_d,
        "pose_max": max_d,
        "pose_mean_rel": mean_d / diag,
        "pose_max_rel": max_d / diag,
    }


def skin_metrics_report(
    pred: Rig, gt: Rig, mesh: TriMesh, *, rng: np.random.Generator | None = None
) -> dict[str, float]:
    """Skin metrics of two rigs of one mesh, as ``dualpose eval-rig`` prints them.

    When the two rigs have the same joint names (the prediction is a binding on the GT
    skeleton), weights are compared joint by joint and posed with the GT skeleton.  Otherwise
    the prediction's joints are mapped to their nearest GT joints (by rest position) and weights
    summed per GT joint, so a different skeleton can still be scored.

    Parameters
    ----------
    pred, gt : Rig
        Both with weights over ``mesh``'s vertices.
    mesh : TriMesh
    rng : np.random.Generator, optional
        For the random poses (default: seeded 0, so reports are reproducible).

    Returns
    -------
    dict of str -> float
        See :func:`skin_metrics`; plus ``joint_mapping`` = 1.0 when joints were matched by name.

    Raises
    ------
    GeometryError
        If a rig has no weights or the weights do not match the mesh.
    """
    if pred.weights is None or gt.weights is None:
        raise GeometryError("both rigs need skin weights for the skin metrics")
    rng = np.random.default_rng(0) if rng is None else rng
    if set(pred.names) == set(gt.names):
        order = np.array([pred.index(nm) for nm in gt.names])
        pw = sp.csr_array(pred.weights[:, order])
        by_name = 1.0
    else:
        gp, pp = gt.positions, pred.positions
        near = np.argmin(((pp[:, None, :] - gp[None, :, :]) ** 2).sum(axis=2), axis=1)
        mapping = sp.csr_array(
            (np.ones(pred.n_joints), (np.arange(pred.n_joints), near)),
            shape=(pred.n_joints, gt.n_joints),
        )
        pw = sp.csr_array(pred.weights @ mapping)
        by_name = 0.0
    out = skin_metrics(mesh, gt, pw, gt.weights, rng)
    out["joint_mapping"] = by_name
    return out


def _check_pair(pred: sp.csr_array, gt: sp.csr_array) -> tuple[sp.csr_array, sp.csr_array]:
    p = sp.csr_array(pred, dtype=np.float64)
    g = sp.csr_array(gt, dtype=np.float64)
    if p.shape != g.shape:
        raise GeometryError(
            f"weights differ in shape: predicted {p.shape}, ground truth {g.shape}; both must "
            "cover the same vertices and joints"
        )
    return p, g


def ground_truth_bindable(gt: Rig) -> np.ndarray:
    """Joints that carry weight in a GT rig (what a binding on its skeleton may use)."""
    if gt.weights is None:
        raise GeometryError("the ground-truth rig has no skin weights")
    return np.asarray(sp.csr_array(gt.weights).sum(axis=0)).ravel() > 0


__all__ = [
    "ground_truth_bindable",
    "influence_precision_recall",
    "influence_sets",
    "mean_l1_error",
    "pose_distance",
    "random_poses",
    "skin_metrics",
    "skin_metrics_report",
]
