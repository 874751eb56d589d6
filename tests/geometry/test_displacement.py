"""The displacement map of the fine mesh over the coarse mesh (paper IV-D)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from geometry.closest import closest_point_on_triangles
from geometry.displacement import (
    displacement_bind,
    displacement_rebuild,
    interpolation_matrix,
)
from geometry.errors import GeometryError
from geometry.normals import normals_precompute
from geometry.simplify import rig_skeleton_points, simplify_with_skeleton
from tests.geometry.test_smoothing import icosphere
from tests.rigs import rigged


def _rigid(points: np.ndarray, seed: int = 0) -> np.ndarray:
    rot = Rotation.from_rotvec(np.random.default_rng(seed).normal(size=3)).as_matrix()
    return points @ rot.T + np.array([0.3, -1.0, 2.0])


def test_closest_point_matches_dense_sampling() -> None:
    rng = np.random.default_rng(3)
    a, b, c = rng.normal(size=(3, 3))
    p = rng.normal(size=(200, 3)) * 2
    q, bary = closest_point_on_triangles(p, *(np.broadcast_to(x, p.shape) for x in (a, b, c)))
    np.testing.assert_allclose(bary.sum(axis=1), 1.0)
    assert bary.min() >= -1e-12
    np.testing.assert_allclose(bary @ np.stack([a, b, c]), q, atol=1e-12)
    s = np.linspace(0, 1, 301)
    uu, vv = np.meshgrid(s, s)
    keep = (uu + vv) <= 1
    samples = a + uu[keep][:, None] * (b - a) + vv[keep][:, None] * (c - a)
    d_dense = np.linalg.norm(p[:, None] - samples[None], axis=2).min(axis=1)
    d_exact = np.linalg.norm(p - q, axis=1)
    assert np.all(d_exact <= d_dense + 1e-12)
    assert np.all(d_dense - d_exact < 0.02)


def test_sphere_round_trips_and_moves_rigidly_with_the_coarse_mesh() -> None:
    fine, _ = icosphere(4)
    rng = np.random.default_rng(4)
    fine = fine * (1.0 + 0.02 * rng.standard_normal((fine.shape[0], 1)))
    cv, cf = icosphere(1)
    cv = cv * 0.98
    dm = displacement_bind(fine, cv, cf)
    diag = float(np.linalg.norm(np.ptp(fine, axis=0)))
    rest = displacement_rebuild(dm, cv)
    assert np.abs(rest - fine).max() <= 1e-6 * diag
    moved = displacement_rebuild(dm, _rigid(cv))
    np.testing.assert_allclose(moved, _rigid(fine), atol=1e-9)
    # The naive binding (closest point + offset along the interpolated normal) would be far off.
    assert np.abs(dm.offset).max() > 1e-3


def _grid(height: Callable[[np.ndarray], np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """An open 9 x 9 grid over ``[-1, 1]^2`` at ``z = height(x)``: vertices, triangles."""
    g = np.linspace(-1, 1, 9)
    xx, yy = np.meshgrid(g, g)
    cv = np.stack([xx.ravel(), yy.ravel(), height(xx.ravel())], axis=1)
    idx = np.arange(81).reshape(9, 9)
    cf = np.concatenate([
        np.stack([idx[:-1, :-1], idx[:-1, 1:], idx[1:, 1:]], -1).reshape(-1, 3),
        np.stack([idx[:-1, :-1], idx[1:, 1:], idx[1:, :-1]], -1).reshape(-1, 3),
    ])
    return cv, cf


def test_vertices_beyond_an_open_coarse_mesh_bind_through_mls_planes() -> None:
    cv, cf = _grid(lambda x: 0.05 * np.sin(3 * x))
    rng = np.random.default_rng(5)
    fine = rng.uniform(-1.4, 1.4, size=(400, 3)) * np.array([1, 1, 0.1])
    dm = displacement_bind(fine, cv, cf)
    outside = np.abs(fine[:, :2]).max(axis=1) > 1.2
    assert dm.n_mls > 0
    assert set(np.flatnonzero(outside)) <= set(dm.mls_vertices.tolist())
    np.testing.assert_allclose(displacement_rebuild(dm, cv), fine, atol=1e-9)
    np.testing.assert_allclose(displacement_rebuild(dm, _rigid(cv, 1)), _rigid(fine, 1), atol=1e-9)


def test_the_interpolation_reproduces_linear_fields_on_faces_and_beyond_the_border() -> None:
    cv, cf = _grid(np.zeros_like)
    rng = np.random.default_rng(8)
    fine = rng.uniform(-1.3, 1.3, size=(300, 3)) * np.array([1, 1, 0.05])
    dm = displacement_bind(fine, cv, cf)
    b = interpolation_matrix(dm)
    assert b.shape == (300, 81) and dm.n_mls > 0
    np.testing.assert_allclose(b.sum(axis=1), 1.0, atol=1e-12)
    # A linear field of the plane is reproduced at the foot of every face-bound vertex...
    field = cv[:, :2] @ np.array([[2.0, -1.0], [0.5, 3.0]]) + np.array([0.2, -0.7])
    on_face = np.setdiff1d(np.arange(300), dm.mls_vertices)
    expect = fine[:, :2] @ np.array([[2.0, -1.0], [0.5, 3.0]]) + np.array([0.2, -0.7])
    np.testing.assert_allclose((b @ field)[on_face], expect[on_face], atol=1e-9)
    # ... and a vertex beyond the open border takes the value at its closest point on the
    # coarse mesh (on the border), so that the field stays continuous there.
    foot = np.clip(fine[dm.mls_vertices, :2], -1.0, 1.0)
    np.testing.assert_allclose(
        (b @ field)[dm.mls_vertices],
        foot @ np.array([[2.0, -1.0], [0.5, 3.0]]) + np.array([0.2, -0.7]), atol=1e-9,
    )


def test_fast_normals_match_the_definition() -> None:
    v, f = icosphere(2)
    n = normals_precompute(f, v.shape[0])(v)
    # On a sphere the area-weighted normal is close to the radial direction.
    assert np.einsum("ij,ij->i", n, v).min() > 0.995
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0)


def test_wrong_inputs_are_refused() -> None:
    v, f = icosphere(1)
    with pytest.raises(GeometryError):
        displacement_bind(v, v, np.zeros((0, 3), dtype=np.int64))
    dm = displacement_bind(v, v, f)
    with pytest.raises(GeometryError):
        displacement_rebuild(dm, v[:-1])


@pytest.mark.shared_data
def test_real_character_round_trips_within_1e_6_of_the_diagonal(shared_data) -> None:
    mesh, rig = rigged(shared_data, "m2m_trex")
    pts, ends = rig_skeleton_points(rig)
    coarse = simplify_with_skeleton(mesh, pts, ends).coarse
    dm = displacement_bind(mesh.vertices, coarse.vertices, coarse.faces)
    err = np.abs(displacement_rebuild(dm, coarse.vertices) - mesh.vertices).max()
    assert err <= 1e-6 * mesh.bbox_diagonal
    assert dm.n_mls < 0.2 * mesh.n_vertices
    assert np.all(dm.face[dm.mls_vertices] == -1)


def test_cancelling_the_binding_raises_and_changes_nothing() -> None:
    from geometry.errors import CancelledError

    fine, _ = icosphere(3)
    cv, cf = icosphere(1)
    before = fine.copy()
    calls = []

    def cancel(fraction: float, message: str) -> None:
        calls.append(fraction)
        if fraction > 0.2:
            raise CancelledError("cancelled")

    with pytest.raises(CancelledError):
        displacement_bind(fine, cv, cf, progress=cancel)
    assert calls and calls[0] == 0.0
    np.testing.assert_array_equal(fine, before)


def _box_part(centre: np.ndarray, subdivisions: int) -> tuple[np.ndarray, np.ndarray]:
    v, f = icosphere(subdivisions)
    return v * np.array([0.5, 0.2, 0.2]) + centre, f


def test_each_part_binds_to_its_own_coarse_faces() -> None:
    # Two fingers side by side, closer to each other than to their own coarse versions'
    # far side: the nearest coarse face of many fine vertices is the other finger's.
    fine_parts, coarse_parts, fine_v, fine_f, coarse_v, coarse_f = [], [], [], [], [], []
    offset_f = offset_c = 0
    for k, y in enumerate((0.0, 0.42)):
        fv, ff = _box_part(np.array([0.0, y, 0.0]), 3)
        cv, cf = _box_part(np.array([0.0, y, 0.0]), 1)
        # Coarse fingers that shrank, the first one also off its centre (as a piece
        # collapsed to a few vertices ends up).
        cv = (cv - [0.0, y, 0.0]) * 0.5 + [0.0, y - (0.15 if k == 0 else 0.0), 0.0]
        fine_v.append(fv)
        fine_f.append(ff + offset_f)
        coarse_v.append(cv)
        coarse_f.append(cf + offset_c)
        fine_parts.append(np.full(len(fv), k))
        coarse_parts.append(np.full(len(cv), k))
        offset_f += len(fv)
        offset_c += len(cv)
    fv, ff, cv, cf = (np.concatenate(a) for a in (fine_v, fine_f, coarse_v, coarse_f))
    from geometry.parts import matched_parts

    fp, cp = matched_parts(fv, ff, cv, cf)
    np.testing.assert_array_equal(fp, np.concatenate(fine_parts))
    np.testing.assert_array_equal(cp, np.concatenate(coarse_parts))
    plain = displacement_bind(fv, cv, cf)
    wrong = plain.face >= 0
    wrong &= cp[cf[np.maximum(plain.face, 0), 0]] != fp
    assert wrong.sum() > 20  # the premise: without parts, vertices cross to the other finger
    dm = displacement_bind(fv, cv, cf, fine_parts=fp, coarse_parts=cp)
    b = interpolation_matrix(dm).tocoo()
    # Every interpolation weight of a fine vertex lies on its own part ...
    assert np.all(cp[b.col] == fp[b.row])
    # ... and the rest pose still round-trips, MLS planes included.
    np.testing.assert_allclose(displacement_rebuild(dm, cv), fv, atol=1e-9)
    if dm.n_mls:
        assert np.all(cp[dm.mls_weights.tocoo().col] == cp[dm.mls_centres[
            dm.mls_weights.tocoo().row]])
