"""Skeleton-constrained simplification (paper IV-D)."""

from __future__ import annotations

import numpy as np
import pytest

from geometry.errors import GeometryError
from geometry.mesh import TriMesh
from geometry.simplify import (
    LIMB_TOLERANCE,
    PART_MIN_FACES,
    default_target,
    rig_skeleton_points,
    simplify_with_skeleton,
    skeleton_quality,
    surface_distance,
)
from tests.rigs import rigged


@pytest.fixture(scope="module")
def trex(shared_data):
    mesh, rig = rigged(shared_data, "m2m_trex")
    return mesh, rig


def test_quality_is_highest_near_the_skeleton_and_its_ends() -> None:
    v = np.array([[0.0, 0, 0], [0, 1.0, 0], [10.0, 0.1, 0], [5.0, 3.0, 0]])
    skel = np.stack([np.linspace(0, 10, 50), np.zeros(50), np.zeros(50)], axis=1)
    q = skeleton_quality(v, skel, np.array([[10.0, 0, 0]]))
    assert q[2] > q[0] > q[1] > q[3]


@pytest.mark.shared_data
def test_simplification_keeps_the_shape_and_the_limbs(trex) -> None:
    mesh, rig = trex
    pts, ends = rig_skeleton_points(rig)
    before = mesh.vertices.copy()
    res = simplify_with_skeleton(mesh, pts, ends, target_faces=1000)
    np.testing.assert_array_equal(mesh.vertices, before)
    assert abs(res.coarse.n_faces - 1000) <= 20
    assert res.hausdorff < 0.03 * mesh.bbox_diagonal
    assert res.mean_distance < 0.003 * mesh.bbox_diagonal
    assert res.limb_errors.shape == (ends.shape[0],)
    assert res.limb_errors.max() <= LIMB_TOLERANCE
    d = surface_distance(mesh.vertices, res.coarse.vertices, res.coarse.faces, candidates=4)
    assert d.max() == pytest.approx(res.hausdorff)


@pytest.mark.shared_data
def test_default_target_grows_until_every_limb_survives(trex) -> None:
    mesh, rig = trex
    pts, ends = rig_skeleton_points(rig)
    res = simplify_with_skeleton(mesh, pts, ends)
    assert abs(res.coarse.n_faces - default_target(mesh.n_faces)) <= 20
    assert res.limb_errors.max() <= LIMB_TOLERANCE
    # A target below what the limbs need grows (x1.5 steps) rather than failing.
    small = simplify_with_skeleton(mesh, pts, ends, target_faces=None, w_ends=0.0, w_skeleton=0.0)
    assert small.limb_errors.max() <= LIMB_TOLERANCE
    assert res.limb_errors.max() <= LIMB_TOLERANCE


@pytest.mark.shared_data
def test_a_target_too_small_for_the_limbs_is_an_error(trex) -> None:
    mesh, rig = trex
    pts, ends = rig_skeleton_points(rig)
    with pytest.raises(GeometryError, match="target too small to keep the limbs"):
        simplify_with_skeleton(mesh, pts, ends, target_faces=200)
    with pytest.raises(GeometryError, match="between 4 and"):
        simplify_with_skeleton(mesh, pts, ends, target_faces=mesh.n_faces)


def _in_pieces(pieces: list) -> TriMesh:
    """One mesh of ``((vertices, faces), centre, scale)`` pieces."""
    verts, faces, n = [], [], 0
    for (v, f), centre, r in pieces:
        verts.append(v * r + centre)
        faces.append(f + n)
        n += len(v)
    return TriMesh(np.vstack(verts), np.vstack(faces))


def test_small_parts_of_a_character_in_pieces_keep_their_shape() -> None:
    from geometry.parts import matched_parts
    from tests.geometry.test_smoothing import icosphere

    # A body and twelve finger pieces, and a tiny piece below the floor: one global
    # reduction would leave each piece a tetrahedron.
    pieces = [(icosphere(4), np.zeros(3), 1.0)]
    pieces += [(icosphere(2), np.array([1.5 + 0.25 * k, 0.0, 0.0]), 0.1) for k in range(12)]
    pieces += [(icosphere(0), np.array([0.0, 1.5, 0.0]), 0.1)]
    mesh = _in_pieces(pieces)
    skel = np.stack([np.linspace(-1, 4.5, 60), np.zeros(60), np.zeros(60)], axis=1)
    res = simplify_with_skeleton(mesh, skel, np.zeros((0, 3)), target_faces=600,
                                 check_limbs=False)
    fine_parts, coarse_parts = matched_parts(mesh.vertices, mesh.faces, res.coarse.vertices,
                                             res.coarse.faces)
    own = np.bincount(fine_parts[mesh.faces[:, 0]])
    kept = np.bincount(coarse_parts[res.coarse.faces[:, 0]], minlength=own.size)
    # Every piece is there, with at least the floor's faces (the tiny one whole) ...
    assert np.all(kept >= np.minimum(own, PART_MIN_FACES))
    assert kept[-1] == own[-1] == 20
    # ... and the body still takes most of the budget.
    assert kept[0] >= 600 - 13 * PART_MIN_FACES - 40
    # Each finger piece stays round: its coarse vertices lie on the fine sphere.
    for k in range(1, 13):
        centre = pieces[k][1]
        r = np.linalg.norm(res.coarse.vertices[coarse_parts == k] - centre, axis=1)
        assert r.min() > 0.08


def test_specks_of_debris_do_not_blow_up_the_coarse_mesh() -> None:
    from tests.geometry.test_smoothing import icosphere

    rng = np.random.default_rng(2)
    mesh = _in_pieces([(icosphere(4), np.zeros(3), 1.0)] + [
        (icosphere(0), centre, 0.02) for centre in rng.uniform(1.5, 3.0, size=(300, 3))])
    skel = np.stack([np.linspace(-1, 1, 20), np.zeros(20), np.zeros(20)], axis=1)
    res = simplify_with_skeleton(mesh, skel, np.zeros((0, 3)), target_faces=800,
                                 check_limbs=False)
    # Kept whole, 300 specks of 20 faces would add up to 4800 faces to what one reduction of
    # the whole mesh gives; the extra is capped.
    from geometry.simplify import PART_EXTRA, _qem_part

    once = _qem_part(mesh, 800, None)
    assert 0 < res.coarse.n_faces - once.n_faces <= PART_EXTRA * 800
