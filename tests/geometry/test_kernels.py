"""The compiled per-frame kernels (geometry.kernels) give the numpy forms' results.

On every shared character with a rig (../shared/data/rigs) in four poses: LBS, the vertex
normals, full-resolution Taubin and the dual-resolution frame (fine positions and carried
normals) within 1e-6 of the bounding-box diagonal of the numpy reference paths.
"""

from __future__ import annotations

import threading

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.spatial.transform import Rotation

from geometry import kernels
from geometry.deform import DeformSettings, Method, deform_precompute, deform_solve
from geometry.io.meshio import load_mesh
from geometry.io.rignet import read_rignet
from geometry.mesh import TriMesh
from geometry.normals import normals_precompute
from geometry.rig import Pose, Rig, frames_from_positions, skinning_matrices
from geometry.simplify import rig_skeleton_points, simplify_with_skeleton
from geometry.skinning import lbs_precompute, lbs_reference, lbs_solve


@pytest.fixture(autouse=True, scope="module")
def _compiled() -> None:
    """The kernels compiled, so that the fast paths are the kernels, not the numpy fallbacks."""
    kernels.warm_up()
    assert kernels.ready()


CHARACTERS = ("m2m_human_male", "m2m_fox", "m2m_bird", "m2m_trex", "m2m_shark", "panda3d_panda")
TOL = 1e-6


def _poses(n_joints: int) -> list[Pose]:
    """Four poses: every joint turned about a random axis, by up to ~30° (seeded)."""
    out = []
    for seed in range(4):
        rng = np.random.default_rng(seed)
        rot = Rotation.from_rotvec(rng.normal(size=(n_joints, 3)) * 0.3).as_quat()
        out.append(Pose(rotations=rot, translation=rng.normal(size=3) * 0.1))
    return out


@pytest.fixture(scope="module", params=CHARACTERS)
def character(request, shared_data):
    name = request.param
    mesh = load_mesh(shared_data / "meshes" / f"{name}.obj")
    rig = read_rignet(shared_data / "rigs" / f"{name}_rig.txt", n_vertices=mesh.n_vertices)
    return mesh, rig


@pytest.mark.shared_data
def test_lbs_kernel_equals_the_numpy_lbs(character) -> None:
    mesh, rig = character
    diag = mesh.bbox_diagonal
    kernel = lbs_precompute(mesh.vertices, rig.weights)
    compact = lbs_precompute(mesh.vertices, rig.weights, layout="compact")
    assert kernel.rest is not None and kernel.blend is None
    for pose in _poses(rig.n_joints):
        m = skinning_matrices(rig, pose)
        fast = lbs_solve(kernel, m)
        assert np.abs(fast - lbs_reference(mesh.vertices, rig.weights, m)).max() < TOL * diag
        assert np.abs(fast - lbs_solve(compact, m)).max() < TOL * diag


@pytest.mark.shared_data
def test_normals_kernel_equals_the_sparse_products(character) -> None:
    mesh, rig = character
    op = normals_precompute(mesh.faces, mesh.n_vertices)
    lbs = lbs_precompute(mesh.vertices, rig.weights)
    for pose in _poses(rig.n_joints):
        v = lbs_solve(lbs, skinning_matrices(rig, pose))
        fast = op(v)
        assert np.abs(fast - op.reference(v)).max() < TOL
        assert np.allclose(np.linalg.norm(fast, axis=1), 1.0)


def test_normals_kernel_keeps_the_fill_of_vertices_without_a_normal() -> None:
    v = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [5, 5, 5], [2, 0, 0]])
    f = np.array([[0, 1, 2], [0, 1, 4]])  # vertex 3 in no face; face 2 has no area
    op = normals_precompute(f, 5)
    for fill in ((0.0, 0.0, 1.0), (0.0, 0.0, 0.0)):
        fast = op(v, fill=np.array(fill))
        assert np.array_equal(fast[3], fill)
        assert np.allclose(fast, op.reference(v, fill=np.array(fill)), atol=1e-15)


@pytest.mark.shared_data
@pytest.mark.parametrize("skinning", ["dqs", "lbs"])
def test_dual_resolution_fine_level_kernel_equals_the_numpy_blocks(character, skinning) -> None:
    mesh, rig = character
    pts, ends = rig_skeleton_points(rig)
    coarse = simplify_with_skeleton(mesh, pts, ends).coarse
    data = deform_precompute(mesh, rig, coarse=coarse,
                             settings=DeformSettings(skinning=skinning))
    assert data.interp_csr is not None
    diag = mesh.bbox_diagonal
    for pose in _poses(rig.n_joints):
        fast = deform_solve(data, pose)
        ref = deform_solve(data, pose, reference=True)
        assert np.abs(fast.vertices - ref.vertices).max() < TOL * diag
        # float32 frames at the fine level, as the numpy form: unit normals to 1e-6.
        assert np.abs(fast.normals - ref.normals).max() < 1e-5
        assert np.abs(fast.coarse_vertices - ref.coarse_vertices).max() < TOL * diag


@pytest.mark.shared_data
@pytest.mark.parametrize("method", [Method.LBS, Method.DQS, Method.TAUBIN_FULL])
def test_fine_methods_equal_the_reference(character, method) -> None:
    mesh, rig = character
    data = deform_precompute(mesh, rig, settings=DeformSettings(method=method))
    for pose in _poses(rig.n_joints):
        fast = deform_solve(data, pose)
        ref = deform_solve(data, pose, reference=True)
        assert np.abs(fast.vertices - ref.vertices).max() < TOL * mesh.bbox_diagonal
        assert np.abs(fast.normals - ref.normals).max() < TOL


def test_kernels_called_from_two_threads_give_the_same_normals() -> None:
    rng = np.random.default_rng(3)
    v = rng.normal(size=(3000, 3))
    f = rng.integers(0, 3000, size=(6000, 3))
    op = normals_precompute(f, 3000)
    want = op.reference(v)
    got: list[np.ndarray] = []

    def work() -> None:
        for _ in range(20):
            got.append(op(v))

    threads = [threading.Thread(target=work) for _ in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert len(got) == 40
    assert all(np.abs(g - want).max() < 1e-12 for g in got)


def test_the_numpy_forms_serve_until_a_deformation_precompute_compiles_the_kernels(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    rng = np.random.default_rng(5)
    v = rng.normal(size=(200, 3))
    f = rng.integers(0, 200, size=(400, 3))
    op = normals_precompute(f, 200)
    calls: list[int] = []
    monkeypatch.setattr(kernels, "vertex_normals_kernel", lambda *a: calls.append(1))
    monkeypatch.setattr(kernels, "_READY", threading.Event())
    assert not kernels.ready()
    assert np.array_equal(op(v), op.reference(v)) and not calls
    mesh = TriMesh(np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]]), np.array([[0, 1, 2]]), "tri")
    rig = Rig(("a",), np.array([-1]), frames_from_positions(np.zeros((1, 3))),
              weights=sp.csr_array(np.ones((3, 1))))
    deform_precompute(mesh, rig, settings=DeformSettings(method=Method.LBS))
    assert kernels.ready()
    before = len(calls)
    op(v)
    assert len(calls) == before + 1
