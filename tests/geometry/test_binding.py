"""Automatic skin binding (domain balls and bone heat) on real meshes with their GT skeletons."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.spatial.transform import Rotation

import geometry.binding as binding
from geometry.binding import bind_skin, bind_skin_result, heat
from geometry.binding.heat import cotangent_stiffness
from geometry.errors import CancelledError, GeometryError
from geometry.io.meshio import load_mesh
from geometry.io.rignet import read_rignet
from geometry.mesh import TriMesh
from geometry.metrics.skin_metrics import ground_truth_bindable, influence_precision_recall
from geometry.rig import Pose, Rig, frames_from_positions, skinning_matrices
from geometry.skinning import lbs_precompute, lbs_solve


def load_pair(shared_data, name: str) -> tuple[TriMesh, Rig]:
    mesh = load_mesh(shared_data / "meshes" / f"{name}.obj")
    rig = read_rignet(shared_data / "rigs" / f"{name}_rig.txt", n_vertices=mesh.n_vertices)
    return mesh, rig


@pytest.fixture(scope="module")
def human(shared_data):
    mesh, rig = load_pair(shared_data, "m2m_human_male")
    mask = ground_truth_bindable(rig)
    results = {m: bind_skin_result(mesh, rig, method=m, bindable=mask) for m in ("domain", "heat")}
    return mesh, rig, results


def assert_valid(w: sp.csr_array, n: int, n_joints: int, k: int = 4) -> None:
    assert w.shape == (n, n_joints)
    assert np.all(w.data > 0)
    assert np.abs(np.asarray(w.sum(axis=1)).ravel() - 1.0).max() < 1e-12
    assert np.diff(w.indptr).max() <= k
    assert np.diff(w.indptr).min() >= 1


@pytest.mark.shared_data
@pytest.mark.parametrize("method", ["domain", "heat"])
def test_weights_are_valid_and_zero_weight_joints_stay_empty(human, method) -> None:
    mesh, rig, results = human
    w = results[method].weights
    assert_valid(w, mesh.n_vertices, rig.n_joints)
    col = np.asarray(w.sum(axis=0)).ravel()
    assert np.all(col[~ground_truth_bindable(rig)] == 0)  # root on the floor, leaf tips
    assert results[method].filled_vertices == 0


@pytest.mark.shared_data
@pytest.mark.parametrize("method", ["domain", "heat"])
def test_influences_match_the_artist_weights(human, method) -> None:
    _mesh, rig, results = human
    precision, recall = influence_precision_recall(results[method].weights, rig.weights)
    assert precision >= 0.8
    assert recall >= 0.7


def subtree(rig: Rig, j: int) -> np.ndarray:
    inside = np.zeros(rig.n_joints, dtype=bool)
    inside[j] = True
    for k in range(j + 1, rig.n_joints):  # parents come first
        inside[k] = inside[rig.parents[k]]
    return inside


@pytest.mark.shared_data
@pytest.mark.parametrize("method", ["domain", "heat"])
def test_bending_the_elbow_moves_the_forearm_rigidly_and_not_the_other_arm(human, method) -> None:
    mesh, rig, results = human
    w = results[method].weights
    elbow = rig.index("lowerarm_l")
    q = Rotation.from_euler("x", 70, degrees=True).as_quat()
    m = skinning_matrices(rig, Pose.identity(rig.n_joints).with_rotation(elbow, q))
    moved = lbs_solve(lbs_precompute(mesh.vertices, w), m)
    gt = rig.weights.toarray()
    # Forearm and hand, away from the elbow: the artist skin has them wholly on the subtree.
    fore = subtree(rig, elbow)
    e = rig.positions[elbow]
    hand = rig.positions[rig.index("hand_l")]
    far = np.linalg.norm(mesh.vertices - e, axis=1) > 0.5 * np.linalg.norm(hand - e)
    forearm = (gt[:, fore].sum(axis=1) > 1 - 1e-6) & far
    assert forearm.sum() > 100
    rigid = mesh.vertices[forearm] @ m[elbow, :3, :3].T + m[elbow, :3, 3]
    tol = 1e-9 * mesh.bbox_diagonal
    assert np.abs(moved[forearm] - rigid).max() <= tol
    # The right arm does not move at all.
    right = gt[:, subtree(rig, rig.index("clavicle_r"))].sum(axis=1) > 1 - 1e-6
    assert right.sum() > 100
    assert np.abs(moved[right] - mesh.vertices[right]).max() <= tol


@pytest.mark.shared_data
@pytest.mark.parametrize("method", ["domain", "heat"])
def test_no_vertex_binds_across_to_the_wrong_limb(human, method) -> None:
    _mesh, rig, results = human
    w = results[method].weights.toarray()
    gt = rig.weights.toarray()
    # Left-leg vertices (wholly left leg in the artist skin) get nothing from the right leg.
    left_leg = gt[:, subtree(rig, rig.index("thigh_l"))].sum(axis=1) > 1 - 1e-6
    assert left_leg.sum() > 100
    assert w[left_leg][:, subtree(rig, rig.index("thigh_r"))].sum() == 0
    # Arm vertices get nothing from the torso.
    arm = gt[:, subtree(rig, rig.index("upperarm_l"))].sum(axis=1) > 1 - 1e-6
    torso = [rig.index(n) for n in ("pelvis", "spine_01", "spine_02", "spine_03")]
    assert arm.sum() > 100
    assert w[arm][:, torso].sum() == 0


@pytest.mark.shared_data
def test_binding_is_deterministic(shared_data) -> None:
    mesh, rig = load_pair(shared_data, "m2m_fox")
    mask = ground_truth_bindable(rig)
    for method in ("domain", "heat"):
        a = bind_skin(mesh, rig, method=method, bindable=mask)
        b = bind_skin(mesh, rig, method=method, bindable=mask)
        assert (a != b).nnz == 0


@pytest.mark.shared_data
def test_separate_parts_are_bound_and_reported(shared_data) -> None:
    mesh, rig = load_pair(shared_data, "m2m_fox")  # body plus two separate eyes
    for method in ("domain", "heat"):
        res = bind_skin_result(mesh, rig, method=method, bindable=ground_truth_bindable(rig))
        assert_valid(res.weights, mesh.n_vertices, rig.n_joints)
        assert any("3 separate parts" in note for note in res.notes)


@pytest.mark.shared_data
def test_max_influences_is_honoured(shared_data) -> None:
    mesh, rig = load_pair(shared_data, "m2m_fox")
    w = bind_skin(mesh, rig, method="heat", max_influences=2, bindable=ground_truth_bindable(rig))
    assert_valid(w, mesh.n_vertices, rig.n_joints, k=2)


@pytest.mark.shared_data
def test_grouped_heat_solves_agree_with_one_solve_per_bone(shared_data, monkeypatch) -> None:
    mesh, rig = load_pair(shared_data, "m2m_trex")
    mask = ground_truth_bindable(rig)
    grouped = bind_skin_result(mesh, rig, method="heat", bindable=mask)
    monkeypatch.setattr(heat, "HEAT_GROUP_SEPARATION", 0)
    exact = bind_skin_result(mesh, rig, method="heat", bindable=mask)
    assert grouped.timings["solves"] < exact.timings["solves"]
    l1 = np.asarray(abs(grouped.weights - exact.weights).sum(axis=1)).ravel()
    assert l1.mean() < 0.02
    assert np.quantile(l1, 0.99) < 0.2


@pytest.mark.shared_data
def test_degenerate_triangles_and_loose_vertices_are_handled(shared_data) -> None:
    mesh, rig = load_pair(shared_data, "m2m_fox")
    v = np.vstack([mesh.vertices, mesh.vertices[:1]])  # one vertex used by no triangle
    f0 = mesh.faces[0]
    degenerate = np.array([[f0[0], f0[1], f0[1]], [f0[0], f0[1], f0[0]]])  # zero-area faces
    bad = TriMesh(v, np.vstack([mesh.faces, degenerate]))
    k, _ = cotangent_stiffness(bad.vertices, bad.faces)
    assert np.all(np.isfinite(k.data))
    res = bind_skin_result(bad, rig, method="heat", bindable=ground_truth_bindable(rig))
    assert_valid(res.weights, bad.n_vertices, rig.n_joints)
    assert res.filled_vertices == 1
    assert any("1 vertices got no weight" in note for note in res.notes)


@pytest.mark.shared_data
def test_bad_input_gives_clear_errors(shared_data) -> None:
    mesh, rig = load_pair(shared_data, "m2m_fox")
    with pytest.raises(GeometryError, match="no skeleton"):
        bind_skin(mesh, None)
    far = Rig(
        rig.names,
        rig.parents,
        rig.rest_frames + np.pad(np.full((1, 3, 1), 50.0), ((0, 0), (0, 1), (3, 0))),
    )
    assert np.allclose(far.positions - rig.positions, 50.0)
    with pytest.raises(GeometryError, match="outside the mesh"):
        bind_skin(mesh, far)
    with pytest.raises(GeometryError, match="unknown binding method"):
        bind_skin(mesh, rig, method="magic")
    lone = Rig(("a",), np.array([-1]), frames_from_positions(np.zeros((1, 3))))
    with pytest.raises(GeometryError, match="no bones"):
        bind_skin(mesh, lone)


@pytest.mark.shared_data
def test_progress_reports_and_cancels(shared_data) -> None:
    mesh, rig = load_pair(shared_data, "m2m_fox")
    seen: list[float] = []
    bind_skin(mesh, rig, method="domain", progress=lambda f, _m: seen.append(f))
    assert seen[0] == 0.0 and seen[-1] == 1.0 and np.all(np.diff(seen) >= 0)

    def cancel(fraction: float, _message: str) -> None:
        if fraction > 0.3:
            raise CancelledError("cancelled")

    with pytest.raises(CancelledError):
        bind_skin(mesh, rig, method="heat", progress=cancel)


@pytest.mark.shared_data
def test_bones_from_an_extracted_skeleton_bind_and_pose(shared_data) -> None:
    from geometry.bones import build_bones
    from geometry.skeleton import extract_skeleton

    mesh = load_mesh(shared_data / "meshes" / "m2m_fox.obj")
    bones = build_bones(extract_skeleton(mesh))
    rig = bones.rig
    for method in ("domain", "heat"):
        w = bind_skin(mesh, rig, method=method)
        assert_valid(w, mesh.n_vertices, rig.n_joints)
        col = np.asarray(w.sum(axis=0)).ravel()
        # The root hub and the tip joints define no bone, so they carry nothing.
        tips = [j for j, name in enumerate(rig.names) if name.endswith("_tip") or name == "root"]
        assert np.all(col[tips] == 0)
        assert np.count_nonzero(col) >= 0.8 * (rig.n_joints - len(tips))
    # Turning the first joint of one limb chain moves only the vertices that limb carries.
    chain = max(bones.chains, key=len)
    q = Rotation.from_euler("z", 40, degrees=True).as_quat()
    m = skinning_matrices(rig, Pose.identity(rig.n_joints).with_rotation(int(chain[0]), q))
    moved = np.linalg.norm(lbs_solve(lbs_precompute(mesh.vertices, w), m) - mesh.vertices, axis=1)
    on_limb = np.asarray(w[:, subtree(rig, int(chain[0]))].sum(axis=1)).ravel() > 0
    assert moved[~on_limb].max() <= 1e-12 * mesh.bbox_diagonal
    assert moved[on_limb].max() > 1e-3 * mesh.bbox_diagonal


@pytest.mark.shared_data
def test_inward_facing_mesh_binds_like_the_outward_one(shared_data) -> None:
    mesh, rig = load_pair(shared_data, "m2m_trex")
    flipped = TriMesh(mesh.vertices, mesh.faces[:, ::-1].copy())
    mask = ground_truth_bindable(rig)
    for method in ("domain", "heat"):
        a = bind_skin(mesh, rig, method=method, bindable=mask)
        b = bind_skin(flipped, rig, method=method, bindable=mask)
        assert np.abs((a - b).toarray()).max() < 1e-9


def tube(start, end, radius: float, n_around: int = 24, n_along: int = 30):
    """A capped cylinder from ``start`` to ``end`` (faces outward)."""
    start, end = np.asarray(start, float), np.asarray(end, float)
    axis = end - start
    length = np.linalg.norm(axis)
    z = axis / length
    x = np.cross(z, [0.0, 0.0, 1.0] if abs(z[2]) < 0.9 else [1.0, 0.0, 0.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    ang = np.linspace(0, 2 * np.pi, n_around, endpoint=False)
    s = np.linspace(0, 1, n_along)
    ring = radius * (np.cos(ang)[:, None] * x + np.sin(ang)[:, None] * y)
    v = (start + s[:, None, None] * axis + ring[None, :, :]).reshape(-1, 3)
    v = np.vstack([v, start, end])
    i, j = np.meshgrid(np.arange(n_along - 1), np.arange(n_around), indexing="ij")
    a = i * n_around + j
    b = i * n_around + (j + 1) % n_around
    faces = [np.stack([a, b, b + n_around], -1), np.stack([a, b + n_around, a + n_around], -1)]
    faces = np.concatenate([f.reshape(-1, 3) for f in faces])
    bottom, top, last = len(v) - 2, len(v) - 1, (n_along - 1) * n_around
    jj = np.arange(n_around)
    caps = np.concatenate(
        [
            np.stack([np.full(n_around, bottom), (jj + 1) % n_around, jj], -1),
            np.stack([np.full(n_around, top), last + jj, last + (jj + 1) % n_around], -1),
        ]
    )
    faces = np.concatenate([faces, caps])
    # Orient outward whatever the frame's handedness did.
    vol = np.einsum("ij,ij->i", v[faces[:, 0]], np.cross(v[faces[:, 1]], v[faces[:, 2]])).sum()
    return v, faces if vol > 0 else faces[:, ::-1]


def two_arm_figure() -> tuple[TriMesh, Rig]:
    """A torso tube and two arm tubes (three separate closed parts) with a 9-joint rig."""
    parts = [
        tube([0, 0, 0], [0, 0, 3], 0.5),
        tube([0.5, 0, 2.5], [3.5, 0, 2.5], 0.2),
        tube([-0.5, 0, 2.5], [-3.5, 0, 2.5], 0.2),
    ]
    verts, faces, offset = [], [], 0
    for v, f in parts:
        verts.append(v)
        faces.append(f + offset)
        offset += len(v)
    names = (
        "hips",
        "chest",
        "head",
        "shoulder_l",
        "elbow_l",
        "wrist_l",
        "shoulder_r",
        "elbow_r",
        "wrist_r",
    )
    parents = np.array([-1, 0, 1, 1, 3, 4, 1, 6, 7])
    pos = np.array(
        [
            [0, 0, 0.2],
            [0, 0, 2.5],
            [0, 0, 3.0],
            [0.3, 0, 2.5],
            [2.0, 0, 2.5],
            [3.4, 0, 2.5],
            [-0.3, 0, 2.5],
            [-2.0, 0, 2.5],
            [-3.4, 0, 2.5],
        ]
    )
    rig = Rig(names, parents, frames_from_positions(pos))
    return TriMesh(np.vstack(verts), np.vstack(faces)), rig


@pytest.mark.parametrize("method", ["domain", "heat"])
def test_synthetic_figure_elbow_moves_the_forearm_rigidly(method) -> None:
    mesh, rig = two_arm_figure()
    res = bind_skin_result(mesh, rig, method=method)
    w = res.weights
    assert_valid(w, mesh.n_vertices, rig.n_joints)
    assert any("3 separate parts" in note for note in res.notes)
    elbow = rig.index("elbow_l")
    q = Rotation.from_euler("y", 60, degrees=True).as_quat()
    m = skinning_matrices(rig, Pose.identity(rig.n_joints).with_rotation(elbow, q))
    moved = lbs_solve(lbs_precompute(mesh.vertices, w), m)
    x = mesh.vertices[:, 0]
    forearm = x > 2.0 + 0.6  # beyond the elbow by three arm radii
    rigid = mesh.vertices[forearm] @ m[elbow, :3, :3].T + m[elbow, :3, 3]
    tol = 1e-9 * mesh.bbox_diagonal
    assert np.abs(moved[forearm] - rigid).max() <= tol
    other = x < -0.5  # the right arm
    assert np.abs(moved[other] - mesh.vertices[other]).max() <= tol
    # The torso does not follow the left elbow either.
    torso = np.abs(x) < 0.45
    assert np.abs(moved[torso] - mesh.vertices[torso]).max() <= tol


@pytest.mark.shared_data
def test_heat_above_the_direct_size_solves_on_a_simplified_copy_and_agrees(
    human, monkeypatch
) -> None:
    """A mesh above HEAT_DIRECT_FACES is bound on a simplified copy: the sparse LU of the
    full system grew faster than the mesh (817 s and 5.4 GB at 1M faces)."""
    mesh, rig, results = human
    mask = ground_truth_bindable(rig)
    monkeypatch.setattr(binding, "HEAT_DIRECT_FACES", mesh.n_faces // 3)
    factorized: list[int] = []
    splu = heat.spla.splu
    monkeypatch.setattr(heat.spla, "splu",
                        lambda a, **kw: factorized.append(a.shape[0]) or splu(a, **kw))
    result = bind_skin_result(mesh, rig, method="heat", bindable=mask)
    assert_valid(result.weights, mesh.n_vertices, rig.n_joints)
    assert len(factorized) == 1 and factorized[0] < 0.6 * mesh.n_vertices
    assert "simplified to" in result.notes[0]
    l1 = np.abs(result.weights - results["heat"].weights).sum(axis=1)
    assert l1.mean() < 0.15  # a strong reduction of a low-poly mesh; 0.03 for lucy 400k -> 200k
    precision, recall = influence_precision_recall(result.weights, rig.weights)
    assert precision >= 0.8 and recall >= 0.7


def test_too_many_joints_are_refused_before_binding() -> None:
    """A 10,000-joint rig asked for 2.23 GiB before any check."""
    mesh = TriMesh(np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1.0]]),
                   np.array([[0, 2, 1], [0, 1, 3], [1, 2, 3], [0, 3, 2]]))
    n = binding.MAX_JOINTS["domain"] + 1
    pos = np.random.default_rng(0).random((n, 3)) * 0.3
    rig = Rig(tuple(f"j{i}" for i in range(n)), np.arange(n) - 1, frames_from_positions(pos))
    for method in ("domain", "heat"):
        with pytest.raises(GeometryError, match=f"{n} joints, more than {method} binding"):
            bind_skin_result(mesh, rig, method=method)
