"""Validation report: numbers on constructed meshes and on the shared meshes (vs SOURCES.md)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from geometry.errors import GeometryError
from geometry.io.meshio import load_mesh
from geometry.mesh import TriMesh
from geometry.validate import ValidationReport, validate_mesh
from tests.geometry.data.mesh_sources import cube, read_mesh_table, torus

V, F = cube()


def test_closed_cube_measures():
    r = validate_mesh(TriMesh(V + 3.0, F))  # off the origin: volume must not depend on it
    assert (r.n_vertices, r.n_faces, r.n_edges) == (8, 12, 18)
    assert r.n_components == 1 and r.component_sizes == (12,)
    assert r.watertight and r.consistently_oriented and r.outward is True
    assert r.genus == 0 and r.euler_characteristic == 2
    assert r.volume == pytest.approx(1.0) and r.surface_area == pytest.approx(6.0)
    assert r.bbox_min == (3.0, 3.0, 3.0) and r.bbox_max == (4.0, 4.0, 4.0)
    assert r.bbox_diagonal == pytest.approx(np.sqrt(3))
    assert r.problems() == [] and r.is_clean
    assert "closed, genus 0" in r.summary() and "\n" not in r.summary()


def test_torus_has_genus_one():
    r = validate_mesh(TriMesh(*torus()))
    assert r.genus == 1 and r.euler_characteristic == 0 and r.watertight and r.outward


def test_open_surface_counts_boundary_and_holes():
    # a cube with two opposite faces removed: a tube with 2 boundary loops of 4 edges
    f = np.delete(F, [0, 1, 2, 3], axis=0)
    r = validate_mesh(TriMesh(V, f))
    assert r.n_boundary_edges == 8 and r.n_holes == 2
    assert not r.watertight and r.genus is None and r.volume is None
    assert r.n_closed_components == 0 and r.outward is None
    assert any("2 holes (8 boundary edges)" in p for p in r.problems())


def test_flipped_face_and_inside_out_part():
    f = F.copy()
    f[5] = f[5][[0, 2, 1]]
    r = validate_mesh(TriMesh(V, f))
    assert not r.consistently_oriented and r.n_inconsistent_edges == 3
    inv = validate_mesh(TriMesh(V, F[:, ::-1]))
    assert inv.consistently_oriented and inv.outward is False and inv.n_inverted_components == 1
    assert inv.signed_volume == pytest.approx(-1.0)
    assert any("inside out" in p for p in inv.problems())


def test_two_cubes_touching_at_a_corner_is_one_part_with_a_nonmanifold_vertex():
    v2 = np.concatenate([V, V[1:] + 1.0])  # second cube's vertex 0 is the first's vertex 6
    f2 = np.where(F == 0, 6, F + 7)
    r = validate_mesh(TriMesh(v2, np.concatenate([F, f2])))
    assert r.n_components == 1 and r.n_nonmanifold_vertices == 1
    assert r.n_nonmanifold_edges == 0 and r.watertight and r.genus is None


def test_nonmanifold_edge():
    # a fin: one extra triangle on a cube edge
    v = np.concatenate([V, [[0.5, -1.0, -1.0]]])
    f = np.concatenate([F, [[0, 1, 8]]])
    r = validate_mesh(TriMesh(v, f))
    assert r.n_nonmanifold_edges == 1 and r.n_boundary_edges == 2 and not r.watertight


def test_defect_counts():
    v = np.concatenate([V, [[9, 9, 9], V[0], [np.nan, 0, 0]]])
    extra = [
        F[0], F[1],  # exact copies
        F[0, ::-1], [0, 1, 2],  # F[0] = [0, 2, 1] reversed, and again with another rotation
        [0, 0, 1], [0, 1, 1], [0, 1, 1],  # repeated indices (the last twice)
    ]
    r = validate_mesh(TriMesh(v, np.concatenate([F, extra])))
    assert r.n_degenerate_faces == 3
    # extra copies: F[0] x3, F[1] x1, [0, 1, 1] x1
    assert r.n_duplicate_faces == 5
    assert r.n_unreferenced_vertices == 3  # [9, 9, 9], the copy of V[0], the NaN vertex
    assert r.n_duplicate_vertices == 1 and r.n_weldable_vertices == 1
    assert r.n_nonfinite_vertices == 1
    assert r.bbox_max == (9.0, 9.0, 9.0)  # the NaN vertex is left out of the box


def test_zero_area_face_with_distinct_indices_is_degenerate():
    v = np.concatenate([V, [[0.5, 0, 0]]])  # on the edge 0-1
    f = np.concatenate([F, [[0, 1, 8]]])
    assert validate_mesh(TriMesh(v, f)).n_degenerate_faces == 1


def test_report_is_frozen_and_json_ready():
    r = validate_mesh(TriMesh(V, F[:-1]))
    d = r.to_dict()
    assert json.loads(json.dumps(d)) == d
    assert d["n_boundary_edges"] == 3 and d["component_sizes"] == [11]
    assert d["problems"] == r.problems() and len(d["problems"]) == 1
    with pytest.raises(AttributeError):
        r.n_faces = 3  # type: ignore[misc]
    assert isinstance(r, ValidationReport)


def test_empty_mesh():
    r = validate_mesh(TriMesh(np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64)))
    assert r.n_faces == 0 and not r.watertight and r.n_components == 0
    assert r.problems() == ["The mesh has no faces: open a triangle mesh, not a point cloud."]


def test_problem_sentences_say_what_to_do():
    v = np.concatenate([V, V[:1]])
    f = np.concatenate([np.delete(F, 0, axis=0), F[1:2]])
    f[-2] = f[-2][[0, 2, 1]]
    r = validate_mesh(TriMesh(v, f))
    assert len(r.problems()) >= 3
    for sentence in r.problems():
        assert sentence[0].isupper() or sentence[0].isdigit()
        assert sentence.endswith(".")
        assert any(w in sentence for w in ("repair", "modeling tool", "open a", "join"))


def test_shared_meshes_agree_with_sources_table(shared_data):
    table = read_mesh_table(shared_data)
    for name, facts in table.items():
        r = validate_mesh(load_mesh(shared_data / "meshes" / name))
        assert (r.n_vertices, r.n_faces) == (facts.n_vertices, facts.n_faces), name
        assert r.n_components == facts.n_components, name
        assert sum(r.component_sizes) == r.n_faces
        assert r.watertight == facts.watertight, name
        manifold = r.n_nonmanifold_edges == 0 and r.n_nonmanifold_vertices == 0
        assert manifold == facts.manifold, name
        assert r.consistently_oriented == facts.consistent_winding, name
        if facts.n_nonmanifold_edges is not None:
            assert r.n_nonmanifold_edges == facts.n_nonmanifold_edges, name
            assert r.n_nonmanifold_vertices == facts.n_nonmanifold_vertices, name
        expected_boundary = facts.n_boundary_edges if facts.n_boundary_edges is not None else 0
        if facts.watertight or facts.n_boundary_edges is not None:
            assert r.n_boundary_edges == expected_boundary, name
        if facts.genus is not None:
            assert r.genus == facts.genus, name
        if facts.n_coincident_vertices is not None:
            assert r.n_duplicate_vertices == facts.n_coincident_vertices, name
        if facts.watertight and facts.consistent_winding:
            assert r.outward is True and r.volume is not None and r.volume > 0, name


def test_named_facts_from_the_brief(shared_data):
    # the table rows the issue discussion relies on, read from SOURCES.md, not copied
    table = read_mesh_table(shared_data)
    ant = validate_mesh(load_mesh(shared_data / "meshes" / "ant_vtk.obj"))
    assert ant.n_components == table["ant_vtk.obj"].n_components == 15
    assert ant.n_closed_components == 15 and ant.outward is True
    male = validate_mesh(load_mesh(shared_data / "meshes" / "m2m_human_male.obj"))
    assert male.n_boundary_edges == table["m2m_human_male.obj"].n_boundary_edges
    diplo = validate_mesh(load_mesh(shared_data / "meshes" / "diplodocus_cgal.obj"))
    assert diplo.n_duplicate_vertices == 2 and diplo.n_weldable_vertices == 0
    assert diplo.problems() == []  # coincident vertices inside a closed surface are harmless


def test_out_of_range_faces_are_an_error_not_a_crash():
    with pytest.raises(GeometryError, match="refer to vertex 8 but it has 8 vertices"):
        validate_mesh(TriMesh(V, np.concatenate([F, [[0, 1, 8]]])))


def test_coordinates_near_the_float_limit_give_a_report_and_no_warning() -> None:
    """1e300 squared overflows: the norms and areas printed RuntimeWarnings (errors here)."""
    v = np.array([[1e300, 0, 0], [0, 1e300, 0], [0, 0, 1e300], [1e300, 1e300, 1e300]])
    f = np.array([[0, 1, 2], [0, 1, 3], [1, 2, 3], [0, 2, 3]])
    report = validate_mesh(TriMesh(v, f))
    assert report.n_faces == 4 and report.n_nonfinite_vertices == 0
    assert report.problems()
