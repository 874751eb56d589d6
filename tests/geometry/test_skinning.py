"""LBS and DQS: agreement with the plain loop, exact rest pose, rigid parts, volume under twist."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.spatial.transform import Rotation

from geometry.errors import GeometryError
from geometry.rig import Pose, Rig, frames_from_positions, quat_multiply, skinning_matrices
from geometry.skinning import (
    apply_dual_quaternions,
    dqs_precompute,
    dqs_solve,
    hierarchy_signed_dual_quaternions,
    joint_weight_field,
    lbs_precompute,
    lbs_reference,
    lbs_solve,
    matrices_to_dual_quaternions,
    padded_influences,
    skin_precompute,
    skin_solve,
    vertex_influences,
)
from tests.rigs import rigged


def random_weights(rng: np.random.Generator, n: int, n_joints: int, k: int) -> sp.csr_array:
    cols = np.argsort(rng.random((n, n_joints)), axis=1)[:, :k]
    w = rng.random((n, k)) + 0.05
    w /= w.sum(axis=1, keepdims=True)
    return sp.csr_array((w.ravel(), cols.ravel(), np.arange(0, n * k + 1, k)), shape=(n, n_joints))


def random_rigid(rng: np.random.Generator, n_joints: int) -> np.ndarray:
    m = np.tile(np.eye(4), (n_joints, 1, 1))
    m[:, :3, :3] = Rotation.random(n_joints, random_state=int(rng.integers(1 << 30))).as_matrix()
    m[:, :3, 3] = rng.normal(size=(n_joints, 3))
    return m


def test_lbs_matches_the_loop_over_influences() -> None:
    rng = np.random.default_rng(1)
    v = rng.normal(size=(500, 3))
    w = random_weights(rng, 500, 7, 4)
    m = random_rigid(rng, 7)
    ref = lbs_reference(v, w, m)
    assert np.abs(lbs_solve(lbs_precompute(v, w), m) - ref).max() < 1e-12
    assert np.abs(lbs_solve(lbs_precompute(v, w, layout="stacked"), m) - ref).max() < 1e-12


def test_weight_view_helpers() -> None:
    w = sp.csr_array(np.array([[0.2, 0.8, 0.0], [0.0, 0.0, 1.0]]))
    assert joint_weight_field(w, 1).tolist() == [0.8, 0.0]
    joints, values = vertex_influences(w, 0)
    assert joints.tolist() == [1, 0] and values.tolist() == [0.8, 0.2]
    with pytest.raises(GeometryError, match="outside"):
        vertex_influences(w, 2)


def test_padded_influences_sorted_largest_first() -> None:
    w = sp.csr_array(np.array([[0.2, 0.8, 0.0], [0.0, 0.0, 1.0]]))
    joints, values = padded_influences(w)
    assert joints.tolist() == [[1, 0], [2, 2]]
    assert np.allclose(values, [[0.8, 0.2], [1.0, 0.0]])


@pytest.fixture(scope="module")
def trex(shared_data):
    mesh, rig = rigged(shared_data, "m2m_trex")
    return mesh, rig


@pytest.mark.shared_data
def test_rest_pose_reproduces_the_mesh_exactly(trex) -> None:
    mesh, rig = trex
    m = skinning_matrices(rig, Pose.identity(rig.n_joints))
    tol = 1e-9 * mesh.bbox_diagonal
    assert (
        np.abs(lbs_solve(lbs_precompute(mesh.vertices, rig.weights), m) - mesh.vertices).max()
        <= tol
    )
    assert (
        np.abs(dqs_solve(dqs_precompute(mesh.vertices, rig.weights), m) - mesh.vertices).max()
        <= tol
    )


@pytest.mark.shared_data
def test_dqs_equals_lbs_for_rigid_parts_and_differs_on_blends(trex) -> None:
    mesh, rig = trex
    rng = np.random.default_rng(3)
    q = Rotation.from_rotvec(rng.normal(size=(rig.n_joints, 3)) * 0.4).as_quat()
    m = skinning_matrices(rig, Pose(q, np.array([0.1, 0.2, 0.3])))
    lbs = lbs_solve(lbs_precompute(mesh.vertices, rig.weights), m)
    dqs = dqs_solve(dqs_precompute(mesh.vertices, rig.weights), m)
    single = np.diff(rig.weights.indptr) == 1
    assert single.sum() > 100
    assert np.abs(lbs[single] - dqs[single]).max() < 1e-9 * mesh.bbox_diagonal
    assert np.abs(lbs[~single] - dqs[~single]).max() > 1e-4 * mesh.bbox_diagonal


def test_dqs_takes_the_short_way_round_antipodal_quaternions() -> None:
    # Two joints turned +170° and -170° (= +190°) about z: their quaternions lie in opposite
    # hemispheres; blended without the sign flip they would give the identity (x stays at +1).
    v = np.array([[1.0, 0.0, 0.0]])
    w = sp.csr_array(np.array([[0.5, 0.5]]))
    m = np.tile(np.eye(4), (2, 1, 1))
    m[0, :3, :3] = Rotation.from_euler("z", 170, degrees=True).as_matrix()
    m[1, :3, :3] = Rotation.from_euler("z", -170, degrees=True).as_matrix()
    out = dqs_solve(dqs_precompute(v, w), m)
    assert np.allclose(out, [[-1.0, 0.0, 0.0]], atol=1e-12)


def test_dual_quaternions_are_stored_x_y_z_w_like_scipy_and_gltf() -> None:
    # Turned 90° about z and moved by t: the real part is scipy's quaternion (x, y, z, w), the
    # dual part half of (t, 0) times it in the same order, and applying it moves a point so.
    rot = Rotation.from_euler("z", 90, degrees=True)
    t = np.array([1.0, 2.0, 3.0])
    m = np.eye(4)[None].copy()
    m[0, :3, :3] = rot.as_matrix()
    m[0, :3, 3] = t
    dq = matrices_to_dual_quaternions(m)
    np.testing.assert_allclose(dq[0, :4], rot.as_quat(), atol=1e-15)
    np.testing.assert_allclose(dq[0, 4:], 0.5 * quat_multiply(np.append(t, 0.0), rot.as_quat()),
                               atol=1e-15)
    assert dq[0, 3] == pytest.approx(np.sqrt(0.5))  # w last
    p = np.array([[1.0, 0.0, 0.0]])
    np.testing.assert_allclose(apply_dual_quaternions(dq.T, p.T), [[1.0, 3.0, 3.0]], atol=1e-14)


def test_hierarchy_signs_put_each_joint_in_its_parents_hemisphere() -> None:
    # A chain turned 100° per joint about z: scipy's quaternions (w >= 0) flip sign from the
    # third joint on (300° > 180°); aligned with the parents, the blend of neighbours is the
    # rotation half-way between them, as DQS's per-vertex alignment gives.
    n = 5
    m = np.tile(np.eye(4), (n, 1, 1))
    for j in range(n):
        m[j, :3, :3] = Rotation.from_euler("z", 100 * j, degrees=True).as_matrix()
        m[j, :3, 3] = [j, 0.0, 0.0]
    parents = np.arange(n) - 1
    raw = matrices_to_dual_quaternions(m)
    dq = hierarchy_signed_dual_quaternions(m, parents)
    assert np.any(np.einsum("ij,ij->i", raw[1:, :4], raw[:-1, :4]) < 0)
    assert np.all(np.einsum("ij,ij->i", dq[1:, :4], dq[:-1, :4]) > 0)
    # The same motions: each row is the raw one or its negative.
    np.testing.assert_allclose(np.abs(dq), np.abs(raw), atol=1e-15)
    np.testing.assert_allclose(np.abs(np.einsum("ij,ij->i", dq[:, :4], raw[:, :4])), 1.0)
    v = np.array([[1.0, 2.0, 0.5]])
    for j in range(1, n):
        w = sp.csr_array(np.eye(n)[[j]] * 0.5 + np.eye(n)[[j - 1]] * 0.5)
        blend = (0.5 * (dq[j] + dq[j - 1]))[:, None]
        blend = blend / np.linalg.norm(blend[:4])
        np.testing.assert_allclose(apply_dual_quaternions(blend, v.T),
                                   dqs_solve(dqs_precompute(v, w), m), atol=1e-12)


def closed_cylinder(n_around: int = 32, n_along: int = 40, length: float = 4.0):
    """A capped cylinder along z from 0 to ``length``, radius 1 (faces outward)."""
    ang = np.linspace(0, 2 * np.pi, n_around, endpoint=False)
    z = np.linspace(0, length, n_along)
    ring = np.stack([np.cos(ang), np.sin(ang)], axis=1)
    v = np.concatenate(
        [
            np.column_stack([np.tile(ring, (n_along, 1)), np.repeat(z, n_around)]),
            [[0, 0, 0], [0, 0, length]],
        ]
    )
    faces = []
    for i in range(n_along - 1):
        for j in range(n_around):
            a, b = i * n_around + j, i * n_around + (j + 1) % n_around
            c, d = a + n_around, b + n_around
            faces += [[a, b, d], [a, d, c]]
    bottom, top = len(v) - 2, len(v) - 1
    last = (n_along - 1) * n_around
    for j in range(n_around):
        faces.append([bottom, (j + 1) % n_around, j])
        faces.append([top, last + j, last + (j + 1) % n_around])
    return v, np.array(faces)


def volume(v: np.ndarray, f: np.ndarray) -> float:
    return float(np.einsum("ij,ij->i", v[f[:, 0]], np.cross(v[f[:, 1]], v[f[:, 2]])).sum() / 6.0)


def test_dqs_keeps_volume_better_than_lbs_under_a_90_degree_twist() -> None:
    v, f = closed_cylinder()
    rig = Rig(
        ("a", "b"), np.array([-1, 0]), frames_from_positions(np.array([[0, 0, 0], [0, 0, 2.0]]))
    )
    # Linear blend from joint a to joint b over the middle half of the cylinder.
    t = np.clip((v[:, 2] - 1.0) / 2.0, 0, 1)
    w = sp.csr_array(np.column_stack([1 - t, t]))
    pose = Pose.identity(2).with_rotation(1, Rotation.from_euler("z", 90, degrees=True).as_quat())
    m = skinning_matrices(rig, pose)
    v0 = volume(v, f)
    lbs_ratio = volume(lbs_solve(lbs_precompute(v, w), m), f) / v0
    dqs_ratio = volume(dqs_solve(dqs_precompute(v, w), m), f) / v0
    assert v0 > 0
    assert lbs_ratio < 0.95  # the candy-wrapper loss LBS is known for
    assert abs(dqs_ratio - 1.0) < 0.25 * abs(lbs_ratio - 1.0)


def test_the_method_switch_dispatches_and_rejects_unknown_names() -> None:
    rng = np.random.default_rng(5)
    v = rng.normal(size=(50, 3))
    w = random_weights(rng, 50, 3, 2)
    m = random_rigid(rng, 3)
    assert np.array_equal(skin_solve(skin_precompute(v, w), m), lbs_solve(lbs_precompute(v, w), m))
    dqs = skin_solve(skin_precompute(v, w, method="dqs"), m)
    assert np.array_equal(dqs, dqs_solve(dqs_precompute(v, w), m))
    with pytest.raises(GeometryError, match="unknown skinning method"):
        skin_precompute(v, w, method="cor")


def test_bad_shapes_raise_clear_errors() -> None:
    v = np.zeros((3, 3))
    w = sp.csr_array(np.ones((2, 1)))
    with pytest.raises(GeometryError, match="rows"):
        lbs_precompute(v, w)
    data = lbs_precompute(v, sp.csr_array(np.ones((3, 1))))
    with pytest.raises(GeometryError, match="skinning matrices"):
        lbs_solve(data, np.zeros((2, 4, 4)))


@pytest.mark.shared_data
def test_a_rigged_gltf_character_skins_with_its_own_weights(shared_data) -> None:
    from geometry.io.gltf_skin import read_gltf_rig

    mesh, rig = read_gltf_rig(shared_data / "gltf" / "m2m_fox.glb")
    tol = 1e-9 * mesh.bbox_diagonal
    for method in ("lbs", "dqs"):
        data = skin_precompute(mesh.vertices, rig.weights, method=method)
        rest = skin_solve(data, skinning_matrices(rig, Pose.identity(rig.n_joints)))
        assert np.abs(rest - mesh.vertices).max() <= tol
    # Turning one joint moves exactly the vertices it (or its subtree) carries.
    j = int(np.argmax(np.asarray(rig.weights.sum(axis=0)).ravel()[1:])) + 1
    inside = np.zeros(rig.n_joints, dtype=bool)
    inside[j] = True
    for k in range(j + 1, rig.n_joints):
        inside[k] = inside[rig.parents[k]]
    pose = Pose.identity(rig.n_joints).with_rotation(
        j, Rotation.from_euler("y", 30, degrees=True).as_quat()
    )
    moved = np.linalg.norm(
        lbs_solve(lbs_precompute(mesh.vertices, rig.weights), skinning_matrices(rig, pose))
        - mesh.vertices,
        axis=1,
    )
    carried = np.asarray(rig.weights[:, inside].sum(axis=1)).ravel() > 1e-6
    assert moved[~carried].max() <= tol
    assert moved[carried].max() > 1e-3 * mesh.bbox_diagonal
