"""Vertex normals: exact on shapes whose normals are known."""

from __future__ import annotations

import numpy as np

from geometry.normals import normals_precompute, vertex_normals


def _octahedron() -> tuple[np.ndarray, np.ndarray]:
    v = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], float)
    f = np.array(
        [[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4], [2, 0, 5], [1, 2, 5], [3, 1, 5], [0, 3, 5]]
    )
    return v, f


def test_octahedron_normals_point_outward_along_the_vertices() -> None:
    v, f = _octahedron()
    n = vertex_normals(v, f)
    np.testing.assert_allclose(n, v, atol=1e-12)


def test_operator_reuses_connectivity_and_does_not_mutate_inputs() -> None:
    v, f = _octahedron()
    op = normals_precompute(f, len(v))
    scaled = v * [2.0, 1.0, 1.0]
    before = scaled.copy()
    n = op(scaled)
    np.testing.assert_array_equal(scaled, before)
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0)
    np.testing.assert_allclose(n, vertex_normals(scaled, f))
    # stretching along x tilts the equator normals away from x: the +x vertex keeps +x
    np.testing.assert_allclose(n[0], [1.0, 0.0, 0.0], atol=1e-12)
    assert abs(n[2, 0]) < 1e-12 and n[2, 1] > 0.99


def test_isolated_vertex_gets_a_unit_normal() -> None:
    v, f = _octahedron()
    v = np.vstack([v, [[5.0, 5.0, 5.0]]])
    n = vertex_normals(v, f)
    np.testing.assert_allclose(n[-1], [0.0, 0.0, 1.0])


def test_a_vertex_without_a_normal_gets_the_fill_and_the_others_are_unchanged() -> None:
    v, f = _octahedron()
    # vertex 6 isolated; vertices 7-9 only in a face without area (on a line)
    v = np.vstack([v, [[5.0, 5.0, 5.0], [3.0, 0, 0], [4.0, 0, 0], [5.0, 0, 0]]])
    f = np.vstack([f, [[7, 8, 9]]])
    plain = vertex_normals(v, f)
    np.testing.assert_allclose(plain[6:], np.tile([0.0, 0.0, 1.0], (4, 1)))
    zero = vertex_normals(v, f, fill=(0.0, 0.0, 0.0))
    np.testing.assert_array_equal(zero[6:], 0.0)
    np.testing.assert_array_equal(zero[:6], plain[:6])
    np.testing.assert_allclose(plain[:6], v[:6], atol=1e-12)
