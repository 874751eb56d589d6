"""Smoothing regions picked on the screen or around the joints, and reference-curve constraints."""

from __future__ import annotations

import numpy as np
import pytest

from geometry.camera import CameraState
from geometry.deform import DeformSettings, Method, deform_precompute, deform_solve
from geometry.errors import GeometryError
from geometry.normals import normals_precompute
from geometry.polyline import resample_polyline
from geometry.reference import (
    ReferenceConstraint,
    limb_assignment,
    reference_from_curve,
    rig_limbs,
)
from geometry.region import (
    around_joints,
    points_in_polygon,
    points_near_polyline,
    region_weights,
    screen_select,
)
from geometry.rig import Pose, skinning_matrices
from geometry.simplify import rig_skeleton_points, simplify_with_skeleton
from tests.rigs import rigged


def test_points_in_polygon_matches_a_box_and_a_concave_notch() -> None:
    rng = np.random.default_rng(3)
    pts = rng.uniform(-1, 3, size=(2000, 2))
    box = np.array([[0, 0], [2, 0], [2, 2], [0, 2]], dtype=float)
    expect = (pts[:, 0] > 0) & (pts[:, 0] < 2) & (pts[:, 1] > 0) & (pts[:, 1] < 2)
    np.testing.assert_array_equal(points_in_polygon(pts, box), expect)
    # a U shape: the notch x in (0.5, 1.5), y > 1 is outside
    u = np.array([[0, 0], [2, 0], [2, 2], [1.5, 2], [1.5, 1], [0.5, 1], [0.5, 2], [0, 2]], float)
    notch = (pts[:, 0] > 0.5) & (pts[:, 0] < 1.5) & (pts[:, 1] > 1)
    np.testing.assert_array_equal(points_in_polygon(pts, u), expect & ~notch)
    near = points_near_polyline(pts, box[:2], 0.25)
    d = np.where((pts[:, 0] >= 0) & (pts[:, 0] <= 2), np.abs(pts[:, 1]),
                 np.hypot(np.minimum(np.abs(pts[:, 0]), np.abs(pts[:, 0] - 2)), pts[:, 1]))
    np.testing.assert_array_equal(near, d <= 0.25)


@pytest.fixture(scope="module")
def trex(shared_data):
    mesh, rig = rigged(shared_data, "m2m_trex")
    pts, ends = rig_skeleton_points(rig)
    coarse = simplify_with_skeleton(mesh, pts, ends, target_faces=2000).coarse
    return mesh, rig, coarse


def test_screen_selection_is_the_front_facing_vertices_inside_the_lasso(trex) -> None:
    mesh = trex[0]
    c = mesh.vertices.mean(axis=0)
    cam = CameraState((c[0] + 6.0, c[1] + 1.0, c[2]), tuple(c), (0.0, 1.0, 0.0), 30.0, 400, 300)
    normals = normals_precompute(mesh.faces, mesh.n_vertices)(mesh.vertices)
    lasso = np.array([[120, 80], [280, 90], [300, 220], [150, 230]], dtype=float)
    sel = screen_select(mesh.vertices, normals, cam, lasso)
    px = cam.project(mesh.vertices)
    x, y = px[:, 0], px[:, 1]
    # the lasso is convex: inside = on the inner side of its four edges
    inside = np.ones(len(px), dtype=bool)
    for a, b in zip(lasso, np.roll(lasso, -1, axis=0)):
        inside &= (b[0] - a[0]) * (y - a[1]) - (b[1] - a[1]) * (x - a[0]) > 0
    facing = np.einsum("ij,ij->i", normals, np.asarray(cam.position) - mesh.vertices) > 0
    np.testing.assert_array_equal(sel, np.flatnonzero(inside & facing))
    assert 0 < sel.size < mesh.n_vertices // 2
    brush = screen_select(mesh.vertices, normals, cam, lasso[:2], shape="brush",
                          brush_radius=15.0, previous=sel, op="add")
    assert set(sel) <= set(brush) and brush.size > sel.size
    removed = screen_select(mesh.vertices, normals, cam, lasso[:2], shape="brush",
                            brush_radius=15.0, previous=brush, op="remove")
    assert set(removed) <= set(sel) and removed.size < sel.size


def test_region_weights_and_an_exact_lbs_outside_the_region(trex) -> None:
    mesh, rig, coarse = trex
    w = region_weights("JOINTS", mesh.faces, mesh.vertices, rig=rig, falloff=2)
    core = around_joints(mesh.vertices, rig)
    np.testing.assert_array_equal(w == 1.0, core)
    assert (w > 0).sum() > core.sum()  # the fall-off reaches past the core
    assert region_weights("EVERYWHERE", mesh.faces, mesh.vertices) is None
    with pytest.raises(GeometryError, match="no vertex"):
        region_weights("SELECTION", mesh.faces, mesh.vertices, selection=np.zeros(0, np.int64))
    pose = Pose.identity(rig.n_joints).with_rotation(
        rig.index("Back_Leg_Upper_L"), np.array([np.sin(0.6), 0, 0, np.cos(0.6)]))
    lbs = deform_solve(deform_precompute(mesh, rig, settings=DeformSettings(method=Method.LBS)),
                       pose).vertices
    for method in (Method.TAUBIN_FULL, Method.DUAL_RESOLUTION):
        data = deform_precompute(mesh, rig, settings=DeformSettings(method=method),
                                 coarse=coarse, region=w)
        out = deform_solve(data, pose).vertices
        np.testing.assert_array_equal(out[w == 0], lbs[w == 0])
        assert np.abs(out[w == 1] - lbs[w == 1]).max() > 1e-3 * mesh.bbox_diagonal


def _tail_curve(mesh, rig, factor: float, lo: float = 0.25, hi: float = 0.6):
    limbs = rig_limbs(rig)
    k = next(i for i, c in enumerate(limbs) if rig.names[c[0]] == "Tail_Base")
    lines = [rig.positions[c] for c in limbs]
    which, dist, par = limb_assignment(mesh.vertices, lines)
    mask = (which == k) & (par > lo) & (par < hi)
    r0 = float(dist[mask].mean())
    line = lines[k]
    side = np.cross(line[-1] - line[0], [0.0, 1.0, 0.0])
    side /= np.linalg.norm(side)
    dense = resample_polyline(line, 200)[int(lo * 200):int(hi * 200)]
    return dense + factor * r0 * side, mask, r0, line


def test_a_reference_curve_sets_the_limb_radius(trex) -> None:
    mesh, rig, coarse = trex
    curve, mask, r0, line = _tail_curve(mesh, rig, 1.3)
    c = reference_from_curve(curve, rig, rig.positions, mesh.vertices)
    assert rig.names[int(c.limb[0])] == "Tail_Base"
    assert c.radii.mean() == pytest.approx(1.3 * r0, rel=0.05)
    ident = skinning_matrices(rig, Pose.identity(rig.n_joints))
    for method in (Method.TAUBIN_FULL, Method.DUAL_RESOLUTION):
        s = DeformSettings(method=method)
        plain = deform_solve(deform_precompute(mesh, rig, settings=s, coarse=coarse), ident)
        held = deform_solve(deform_precompute(mesh, rig, settings=s, coarse=coarse,
                                              references=[c]), ident)
        r_plain = limb_assignment(plain.vertices[mask], [line])[1].mean() / r0
        r_held = limb_assignment(held.vertices[mask], [line])[1].mean() / r0
        assert abs(r_plain - 1.0) < 0.05
        assert r_held > 1.0 + 0.6 * 0.3  # most of the way to 1.3
        # away from the limb nothing moved
        far = limb_assignment(mesh.vertices, [line])[1] > 6 * r0
        np.testing.assert_allclose(held.vertices[far], plain.vertices[far], atol=1e-9)


def test_a_reference_curve_far_from_every_limb_is_refused(trex) -> None:
    mesh, rig, _ = trex
    curve, _, _, _ = _tail_curve(mesh, rig, 1.3)
    with pytest.raises(GeometryError, match="far from"):
        reference_from_curve(curve + np.array([0.0, 3.0, 0.0]), rig, rig.positions,
                             mesh.vertices)
    with pytest.raises(GeometryError, match="another rig"):
        bad = ReferenceConstraint(np.array([0, 5]), np.array([0.1, 0.5]), np.array([1.0, 1.0]))
        deform_precompute(mesh, rig, settings=DeformSettings(method=Method.TAUBIN_FULL),
                          references=[bad])
