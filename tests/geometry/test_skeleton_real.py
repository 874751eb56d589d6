"""Skeleton extraction on real shared meshes: topology and metrics against artist rigs."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from geometry.io.meshio import load_mesh
from geometry.io.rignet import read_rignet
from geometry.metrics.rig_metrics import inside_fraction, rig_metrics, topology_metrics
from geometry.skeleton import NodeKind, extract_skeleton, skeleton_to_rig

pytestmark = pytest.mark.shared_data


def _ends(sk) -> np.ndarray:
    return sk.nodes[sk.kinds == NodeKind.END]


def test_smpl_human_has_head_hands_and_feet(shared_data: Path) -> None:
    mesh = load_mesh(shared_data / "meshes" / "human_man_smpl.obj")
    sk = extract_skeleton(mesh)
    assert topology_metrics(sk)["is_tree"]
    ends = _ends(sk)
    assert ends.shape[0] == 5
    v = mesh.vertices
    # the five limb tips: top of the head (max y), hands (extreme x), feet (lowest, each side)
    tips = [
        v[np.argmax(v[:, 1])],
        v[np.argmax(v[:, 0])],
        v[np.argmin(v[:, 0])],
        v[np.argmin(v[:, 1] + 10 * np.maximum(v[:, 0], 0) ** 2)],  # low and on the -x side
        v[np.argmin(v[:, 1] + 10 * np.minimum(v[:, 0], 0) ** 2)],  # low and on the +x side
    ]
    d = np.linalg.norm(ends[:, None] - np.asarray(tips)[None], axis=2)
    assert np.all(d.min(axis=0) < 0.08 * mesh.bbox_diagonal)
    assert inside_fraction(sk, mesh)[0] >= 0.95
    # root: a joint, in the trunk (between the shoulders and the hips)
    assert sk.kinds[sk.root] == NodeKind.JOINT
    assert 0.8 < sk.nodes[sk.root][1] < 1.6


def test_spot_has_four_legs_and_a_head(shared_data: Path) -> None:
    mesh = load_mesh(shared_data / "meshes" / "spot.obj")
    sk = extract_skeleton(mesh)
    assert topology_metrics(sk)["is_tree"]
    ends = _ends(sk)
    assert 5 <= ends.shape[0] <= 9  # 4 legs + head; horns, ears, tail are short
    lo, hi = mesh.bounds
    feet = ends[ends[:, 1] < lo[1] + 0.15 * (hi[1] - lo[1])]
    assert feet.shape[0] == 4
    # one foot per quadrant of the ground plane (x: left/right, z: front/back)
    quadrants = {(bool(x > 0), bool(z > 0.2)) for x, _, z in feet}
    assert len(quadrants) == 4
    assert inside_fraction(sk, mesh)[0] >= 0.95


def test_multi_part_ant_attaches_its_legs(shared_data: Path) -> None:
    mesh = load_mesh(shared_data / "meshes" / "ant_vtk.obj")
    sk = extract_skeleton(mesh)
    topo = topology_metrics(sk)
    assert topo["is_tree"]
    assert any("15 parts" in n for n in sk.notes)
    assert 8 <= topo["end_points"] <= 11  # 6 legs, 2 antennae, head/abdomen
    assert np.all(sk.vertex_linkage >= 0)
    assert inside_fraction(sk, mesh)[0] >= 0.9


@pytest.mark.parametrize(
    ("name", "max_b2b", "max_j2b"),
    [("m2m_fox", 0.035, 0.035), ("m2m_trex", 0.035, 0.035), ("m2m_human_male", 0.025, 0.025)],
)
def test_metrics_against_artist_rigs(
    shared_data: Path, name: str, max_b2b: float, max_j2b: float
) -> None:
    # CGAL's mean-curvature skeleton scores 0.039 on average over the six shared rigs
    mesh = load_mesh(shared_data / "meshes" / f"{name}.obj")
    gt = read_rignet(shared_data / "rigs" / f"{name}_rig.txt", n_vertices=mesh.n_vertices)
    sk = extract_skeleton(mesh)
    m = rig_metrics(skeleton_to_rig(sk), gt, mesh)
    assert m["cd_b2b"] < max_b2b
    assert m["cd_j2b"] < max_j2b
    assert topology_metrics(sk)["is_tree"]
    assert inside_fraction(sk, mesh)[0] >= 0.95
    assert sk.vertex_linkage.shape == (mesh.n_vertices,) and np.all(sk.vertex_linkage >= 0)
