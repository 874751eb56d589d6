"""Repairs: exact counts on constructed meshes, stable vertex maps, real meshes."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from geometry.io.meshio import load_mesh
from geometry.mesh import TriMesh
from geometry.repair import RepairRecord, remap_vertex_data, remap_vertex_weights, repair_mesh
from geometry.validate import validate_mesh
from tests.geometry.data.mesh_sources import cube, torus

V, F = cube()


def names(result) -> list[str]:
    return [r.name for r in result.records]


def record(result, name: str) -> RepairRecord:
    (r,) = [r for r in result.records if r.name == name]
    return r


def assert_closed_and_outward(mesh: TriMesh) -> None:
    r = validate_mesh(mesh)
    assert r.watertight and r.consistently_oriented and r.outward is True, r.problems()
    assert r.volume is not None and r.volume > 0


def test_clean_mesh_needs_nothing_and_is_returned_as_is():
    mesh = TriMesh(V, F)
    res = repair_mesh(mesh)
    assert res.records == () and res.mesh is mesh
    np.testing.assert_array_equal(res.vertex_map, np.arange(8))


def test_triangle_soup_cube_is_welded():
    soup = TriMesh(V[F.reshape(-1)], np.arange(36).reshape(-1, 3))
    res = repair_mesh(soup)
    assert names(res) == ["weld"]
    assert record(res, "weld").count == 28
    assert record(res, "weld").message == "welded 28 duplicate vertices"
    assert res.mesh.n_vertices == 8
    # first occurrence kept, in order: new vertex k is the k-th distinct position of the soup
    _, first = np.unique(soup.vertices, axis=0, return_index=True)
    np.testing.assert_array_equal(res.mesh.vertices, soup.vertices[np.sort(first)])
    np.testing.assert_array_equal(res.mesh.vertices[res.vertex_map], soup.vertices)
    assert_closed_and_outward(res.mesh)


def test_weld_tolerance():
    rng = np.random.default_rng(1)
    soup = V[F.reshape(-1)] + rng.uniform(-1e-6, 1e-6, (36, 3))
    mesh = TriMesh(soup, np.arange(36).reshape(-1, 3))
    assert names(repair_mesh(mesh, fill_holes_max_edges=0, orient=False)) == []
    res = repair_mesh(mesh, weld_tolerance=1e-4)
    assert record(res, "weld").count == 28 and res.mesh.n_vertices == 8
    assert record(res, "weld").message == "welded 28 vertices within 0.0001"
    assert_closed_and_outward(res.mesh)


def test_one_welded_vertex_is_singular():
    v = np.concatenate([V, V[6:7]])
    f = F.copy()
    f[f == 6] = np.where(np.arange(f.size).reshape(f.shape)[f == 6] % 2 == 0, 6, 8)
    res = repair_mesh(TriMesh(v, f))
    assert record(res, "weld").message == "welded 1 duplicate vertex"
    assert_closed_and_outward(res.mesh)


def test_flipped_face_is_flipped_back():
    f = F.copy()
    f[4] = f[4][[0, 2, 1]]
    res = repair_mesh(TriMesh(V, f))
    assert names(res) == ["orient"] and record(res, "orient").count == 1
    assert record(res, "orient").message.startswith("flipped 1 face ")
    np.testing.assert_array_equal(np.sort(res.mesh.faces, axis=1), np.sort(F, axis=1))
    assert_closed_and_outward(res.mesh)


def test_majority_orientation_wins_and_inside_out_is_turned():
    # 11 faces inward, 1 outward: consistency flips the 1, then the part is turned outward
    f = F[:, ::-1].copy()
    f[0] = F[0]
    res = repair_mesh(TriMesh(V, f))
    assert record(res, "orient").count == 11
    assert_closed_and_outward(res.mesh)
    inv = repair_mesh(TriMesh(V, F[:, ::-1]))
    assert record(inv, "orient").count == 12
    assert_closed_and_outward(inv.mesh)


def test_each_part_is_oriented_on_its_own():
    v = np.concatenate([V, V + 5.0])
    f = np.concatenate([F, F[:, ::-1] + 8])  # second cube inside out
    res = repair_mesh(TriMesh(v, f))
    assert record(res, "orient").count == 12
    np.testing.assert_array_equal(res.mesh.faces[:12], F)
    assert_closed_and_outward(res.mesh)


def test_one_triangle_hole_is_filled():
    res = repair_mesh(TriMesh(V, F[:-1]))
    assert names(res) == ["fill_holes"]
    assert record(res, "fill_holes").message == "filled 1 hole with 1 new face"
    assert res.mesh.n_vertices == 8 and res.mesh.n_faces == 12
    assert_closed_and_outward(res.mesh)


def test_square_hole_is_filled_with_two_faces():
    res = repair_mesh(TriMesh(V, F[:-2]))
    assert record(res, "fill_holes").count == 1 and res.mesh.n_faces == 12
    assert_closed_and_outward(res.mesh)


def test_holes_larger_than_the_limit_stay_open():
    f = np.delete(F, [0, 1], axis=0)  # a 4-edge hole
    res = repair_mesh(TriMesh(V, f), fill_holes_max_edges=3)
    assert "fill_holes" not in names(res) and res.mesh.n_faces == 10


def test_hole_next_to_a_nonmanifold_edge_is_filled_by_a_fan():
    # pymeshlab refuses meshes with non-manifold edges; the fallback closes the simple loop
    v = np.concatenate([V, [[0.5, -1.0, 0.5]]])
    f = np.concatenate([np.delete(F, [2, 3], axis=0), [[0, 1, 8]], [[1, 0, 8]]])
    before = validate_mesh(TriMesh(v, f))
    assert before.n_nonmanifold_edges == 1 and before.n_holes == 1
    res = repair_mesh(TriMesh(v, f), drop_duplicate_faces=False)
    fill = record(res, "fill_holes")
    assert fill.count == 1 and fill.message == "filled 1 hole with 4 new faces"
    assert res.mesh.n_vertices == 10  # one centre vertex added
    np.testing.assert_allclose(res.mesh.vertices[-1], [0.5, 0.5, 1.0])
    after = validate_mesh(res.mesh)
    assert after.n_boundary_edges == 0 and after.consistently_oriented


def test_degenerate_duplicate_and_unreferenced():
    v = np.concatenate([V, [[7.0, 7.0, 7.0], [0.5, 0.0, 0.0]]])  # 8: unused, 9: on edge 0-1
    f = np.concatenate([F, [[0, 0, 3], [0, 1, 9]], F[:3], F[:1, [1, 2, 0]], F[5:6, ::-1]])
    mesh = TriMesh(v, f)
    res = repair_mesh(mesh)
    assert names(res) == ["drop_degenerate", "drop_duplicate_faces", "drop_unreferenced"]
    assert record(res, "drop_degenerate").count == 2
    assert record(res, "drop_duplicate_faces").count == 5
    assert record(res, "drop_unreferenced").count == 2
    assert record(res, "drop_unreferenced").message == "dropped 2 unreferenced vertices"
    np.testing.assert_array_equal(res.vertex_map, [0, 1, 2, 3, 4, 5, 6, 7, -1, -1])
    np.testing.assert_array_equal(res.mesh.faces, F)
    assert_closed_and_outward(res.mesh)


def test_everything_at_once_on_a_soup_and_input_untouched():
    # a triangle soup, inside out, one face missing, a spare vertex, a degenerate face and a
    # copy of face 0 on three more vertices
    soup_v = np.concatenate([V[F.reshape(-1)], [[3.0, 3.0, 3.0]], V[F[0]]])
    soup_f = np.arange(36).reshape(-1, 3)
    soup_f = np.concatenate([soup_f[:-1][:, ::-1], [[0, 1, 0], [37, 38, 39]]])
    mesh = TriMesh(soup_v, soup_f)
    before_v, before_f = mesh.vertices.copy(), mesh.faces.copy()
    res = repair_mesh(mesh)
    assert names(res) == ["weld", "drop_degenerate", "drop_duplicate_faces",
                          "drop_unreferenced", "fill_holes", "orient"]
    assert record(res, "weld").count == 28 + 3
    assert record(res, "drop_degenerate").count == 1
    assert record(res, "drop_duplicate_faces").count == 1
    assert record(res, "drop_unreferenced").count == 1
    assert record(res, "fill_holes").count == 1
    assert record(res, "orient").count == 11
    assert res.vertex_map[36] == -1 and res.mesh.n_vertices == 8
    np.testing.assert_array_equal(res.vertex_map[37:], res.vertex_map[:3])
    assert_closed_and_outward(res.mesh)
    np.testing.assert_array_equal(mesh.vertices, before_v)
    np.testing.assert_array_equal(mesh.faces, before_f)


@pytest.mark.parametrize(
    "option",
    ["weld", "drop_degenerate", "drop_duplicate_faces", "drop_unreferenced", "orient"],
)
def test_each_repair_can_be_turned_off(option):
    soup_v = np.concatenate([V[F.reshape(-1)], [[3.0, 3.0, 3.0]]])
    f = np.arange(36).reshape(-1, 3)
    f = np.concatenate([f[:, ::-1], f[:1], [[0, 1, 0]]])
    res = repair_mesh(TriMesh(soup_v, f), **{option: False})
    assert option not in names(res)
    assert len(res.records) >= 3


def test_disabling_fill_holes():
    res = repair_mesh(TriMesh(V, F[:-1]), fill_holes_max_edges=0)
    assert res.records == ()


def test_remap_vertex_data_takes_first_occurrence():
    soup = TriMesh(V[F.reshape(-1)], np.arange(36).reshape(-1, 3))
    res = repair_mesh(soup)
    data = np.arange(36, dtype=float)
    out = remap_vertex_data(data, res.vertex_map, res.mesh.n_vertices)
    first = np.array([np.flatnonzero(res.vertex_map == k)[0] for k in range(8)])
    np.testing.assert_array_equal(out, data[first])


def test_torus_survives_repair_unchanged():
    mesh = TriMesh(*torus())
    assert repair_mesh(mesh).records == ()


def test_bird_with_flipped_eye_faces_is_oriented(shared_data):
    mesh = load_mesh(shared_data / "meshes" / "m2m_bird.obj")
    assert not validate_mesh(mesh).consistently_oriented
    res = repair_mesh(mesh)
    assert names(res) == ["orient"]
    after = validate_mesh(res.mesh)
    assert after.consistently_oriented and after.outward is True
    assert after.n_inverted_components == 0


def test_touching_closed_parts_are_not_welded(shared_data):
    # SOURCES.md: diplodocus has 2 coincident pairs; welding them would make 2 non-manifold edges
    mesh = load_mesh(shared_data / "meshes" / "diplodocus_cgal.obj")
    res = repair_mesh(mesh)
    assert validate_mesh(mesh).n_duplicate_vertices == 2
    assert res.records == () and res.mesh is mesh


def test_male_mannequin_small_holes_are_filled(shared_data):
    mesh = load_mesh(shared_data / "meshes" / "m2m_human_male.obj")
    before = validate_mesh(mesh)
    res = repair_mesh(mesh)
    after = validate_mesh(res.mesh)
    fill = record(res, "fill_holes")
    assert fill.count >= 1 and after.n_holes == before.n_holes - fill.count
    assert after.n_boundary_edges < before.n_boundary_edges
    np.testing.assert_array_equal(res.vertex_map, np.arange(mesh.n_vertices))


def test_weights_follow_welded_vertices_and_added_ones_take_their_neighbours() -> None:
    weights = sp.csr_array(np.array([[1.0, 0.0], [0.0, 1.0], [0.5, 0.5], [1.0, 0.0]]))
    vertex_map = np.array([0, 1, 2, 0])  # vertex 3 welded onto 0
    faces = np.array([[0, 1, 3], [1, 2, 3], [2, 0, 3]])  # new vertex 3: a hole's centre
    out = remap_vertex_weights(weights, vertex_map, faces).toarray()
    np.testing.assert_allclose(out[:3], weights.toarray()[:3])
    np.testing.assert_allclose(out[3], [0.5, 0.5])  # the mean of its three neighbours
    np.testing.assert_allclose(out.sum(axis=1), 1.0)
