"""The per-frame pipeline and the deformation quality it reaches (paper IV, IV-B, IV-D)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import scipy.sparse as sp

from geometry.deform import (
    SKIN_RADIUS_SHARE,
    DeformSettings,
    Method,
    RadiusConstraint,
    deform_precompute,
    deform_solve,
    fit_coarse_weights,
    prune_weights,
    radius_apply,
    smooth_weights,
    transfer_weights,
)
from geometry.errors import GeometryError
from geometry.io.meshio import load_mesh
from geometry.io.rignet import read_rignet
from geometry.metrics.deform_metrics import (
    detail_error,
    joint_artifact,
    joint_region,
    rigid_groups,
    scripted_pose,
)
from geometry.rig import forward_kinematics, skinning_matrices
from geometry.simplify import rig_skeleton_points, simplify_with_skeleton
from tests.rigs import rigged


@pytest.fixture(scope="module")
def trex(shared_data):
    mesh, rig = rigged(shared_data, "m2m_trex")
    pts, ends = rig_skeleton_points(rig)
    coarse = simplify_with_skeleton(mesh, pts, ends).coarse
    datas = {
        m: deform_precompute(mesh, rig, settings=DeformSettings(method=m), coarse=coarse)
        for m in Method
    }
    return mesh, rig, coarse, datas


def _reference_lbs(vertices: np.ndarray, weights: sp.csr_array, mats: np.ndarray) -> np.ndarray:
    w = weights.toarray()
    w /= w.sum(axis=1, keepdims=True)  # the files' rows sum to one within 2e-6
    vh = np.hstack([vertices, np.ones((len(vertices), 1))])
    moved = np.einsum("jab,nb->nja", mats[:, :3, :], vh)
    return np.einsum("nj,nja->na", w, moved)


def _measure(trex, method: Method, joint: str, angle: float, twist: bool):
    mesh, rig, _, datas = trex
    j = rig.index(joint)
    pose = scripted_pose(rig, j, angle, twist=twist)
    out = deform_solve(datas[method], pose)
    fk = forward_kinematics(rig, pose)
    region = joint_region(rig, mesh.vertices, j, faces=mesh.faces)
    art = joint_artifact(mesh.vertices, out.vertices, mesh.faces, region, rig.positions[j],
                         fk[j, :3, 3])
    det = detail_error(mesh.vertices, out.vertices, mesh.faces,
                       rigid_groups(rig, mesh.vertices, faces=mesh.faces))
    return out, art, det


@pytest.mark.shared_data
def test_rest_pose_round_trips_for_every_method_but_full_smoothing(trex) -> None:
    mesh, rig, _, datas = trex
    rest = np.tile(np.eye(4), (rig.n_joints, 1, 1))
    for m in (Method.LBS, Method.DQS, Method.DUAL_RESOLUTION):
        out = deform_solve(datas[m], rest)
        assert np.abs(out.vertices - mesh.vertices).max() <= 1e-6 * mesh.bbox_diagonal, m
        # Dual resolution's fine level runs in float32 (unit normals to 1e-7).
        atol = 1e-6 if m == Method.DUAL_RESOLUTION else 1e-9
        np.testing.assert_allclose(np.linalg.norm(out.normals, axis=1), 1.0, atol=atol)
    # Full-resolution smoothing changes even the rest pose: the detail it erases.
    full = deform_solve(datas[Method.TAUBIN_FULL], rest)
    assert np.abs(full.vertices - mesh.vertices).max() > 1e-3 * mesh.bbox_diagonal


@pytest.mark.shared_data
def test_lbs_path_matches_a_reference_lbs(trex) -> None:
    mesh, rig, _, datas = trex
    mats = skinning_matrices(rig, scripted_pose(rig, rig.index("Front_Leg_Lower_L"), 70))
    out = deform_solve(datas[Method.LBS], mats).vertices
    np.testing.assert_allclose(out, _reference_lbs(mesh.vertices, rig.weights, mats), atol=1e-12)


@pytest.mark.shared_data
def test_dual_resolution_reduces_the_twist_artifact(trex) -> None:
    _, lbs, _ = _measure(trex, Method.LBS, "Hand_L", 90, True)
    _, dual, _ = _measure(trex, Method.DUAL_RESOLUTION, "Hand_L", 90, True)
    assert abs(dual.volume_change) < 0.75 * abs(lbs.volume_change)
    assert dual.max_crease_deg < 0.75 * lbs.max_crease_deg
    assert dual.folded_faces <= lbs.folded_faces


@pytest.mark.shared_data
def test_full_smoothing_unfolds_the_elbow(trex) -> None:
    _, lbs, _ = _measure(trex, Method.LBS, "Front_Leg_Lower_L", 90, False)
    _, full, _ = _measure(trex, Method.TAUBIN_FULL, "Front_Leg_Lower_L", 90, False)
    # The patch reaches the claws, whose sharp edges set its largest crease in every method:
    # the folds the bend made are the measure here.
    assert full.folded_faces < lbs.folded_faces
    assert abs(full.volume_change) < abs(lbs.volume_change)


@pytest.mark.shared_data
def test_dual_resolution_keeps_twice_the_detail_of_full_smoothing(trex) -> None:
    for joint, angle, twist in [("Front_Leg_Lower_L", 90, False), ("Head", 60, False)]:
        _, _, full = _measure(trex, Method.TAUBIN_FULL, joint, angle, twist)
        out, _, dual = _measure(trex, Method.DUAL_RESOLUTION, joint, angle, twist)
        assert dual <= 0.5 * full, joint
        assert out.coarse_vertices is not None


@pytest.mark.shared_data
def test_dual_resolution_meets_the_floors_over_the_trexs_four_poses(trex) -> None:
    # The benchmark's poses of the T-rex (elbow, knee, forearm twist, head), their mean |dV|
    # and detail as bench_dualres's table reads them.  Measured: |dV| 5.8 % against full Taubin's
    # 12.1 % and LBS's 29.3 %, detail 0.017 against 0.519.
    poses = [("Front_Leg_Lower_L", 90, False), ("Back_Leg_Lower_L", 120, False),
             ("Hand_L", 90, True), ("Head", 60, False)]
    got = {m: np.array([(abs(art.volume_change), det) for _, art, det in
                        (_measure(trex, m, *p) for p in poses)])
           for m in (Method.LBS, Method.TAUBIN_FULL, Method.DUAL_RESOLUTION)}
    lbs, full, dual = (got[m].mean(axis=0) for m in (Method.LBS, Method.TAUBIN_FULL,
                                                      Method.DUAL_RESOLUTION))
    assert dual[0] <= full[0], (dual, full)
    assert dual[0] <= 0.5 * lbs[0], (dual, lbs)
    assert dual[1] <= 0.5 * full[1], (dual, full)


@pytest.mark.shared_data
def test_dual_resolution_needs_a_coarse_mesh(trex) -> None:
    mesh, rig, _, _ = trex
    with pytest.raises(GeometryError, match="coarse mesh"):
        deform_precompute(mesh, rig, settings=DeformSettings(method=Method.DUAL_RESOLUTION))
    with pytest.raises(GeometryError, match="skin weights"):
        deform_precompute(mesh, rig.with_weights(None))


def test_bad_settings_are_refused() -> None:
    with pytest.raises(GeometryError):
        DeformSettings(lam=0.5, mu=-0.4)
    with pytest.raises(GeometryError):
        DeformSettings(keep_radius=2.0)


@pytest.mark.shared_data
def test_transferred_weights_are_a_valid_skin(trex) -> None:
    mesh, rig, coarse, _ = trex
    w = transfer_weights(mesh, rig.weights, coarse.vertices)
    assert w.shape == (coarse.n_vertices, rig.n_joints)
    assert w.data.min() >= 0
    np.testing.assert_allclose(np.asarray(w.sum(axis=1)).ravel(), 1.0, atol=1e-12)
    assert np.diff(w.indptr).max() <= 4
    # At the fine vertices themselves the transfer gives the fine weights back.
    back = transfer_weights(mesh, rig.weights, mesh.vertices[:200])
    ref = prune_weights(sp.csr_array(rig.weights[:200]))
    assert abs(back - ref).max() < 1e-9


@pytest.mark.shared_data
def test_vertices_a_rig_does_not_weight_still_get_a_dual_resolution_skin(trex) -> None:
    # A rig file read onto a repaired mesh leaves the vertices the repair added without
    # weights; a coarse vertex on them took an empty row, a zero dual quaternion and NaN.
    mesh, rig, coarse, _ = trex
    near = np.argsort(np.linalg.norm(mesh.vertices - coarse.vertices[0], axis=1))[:12]
    w = sp.lil_array(rig.weights)
    w[near] = 0.0
    bare = rig.with_weights(sp.csr_array(w))
    data = deform_precompute(mesh, bare, coarse=coarse)
    sums = np.asarray(data.coarse_weights.sum(axis=1)).ravel()
    np.testing.assert_allclose(sums, 1.0, atol=1e-12)
    pose = scripted_pose(rig, rig.index("Hand_L"), 60.0)
    out = deform_solve(data, pose)
    assert np.isfinite(out.vertices).all() and np.isfinite(out.normals).all()
    # the unweighted vertices follow their neighbourhood, not the origin
    moved = np.linalg.norm(out.vertices[near] - mesh.vertices[near], axis=1)
    assert moved.max() < 0.1 * mesh.bbox_diagonal


@pytest.mark.shared_data
def test_fitted_coarse_weights_interpolate_closer_to_the_fine_weights(trex) -> None:
    from geometry.displacement import displacement_bind, interpolation_matrix
    from geometry.smoothing import taubin_precompute, taubin_solve

    mesh, rig, coarse, _ = trex
    w0 = transfer_weights(mesh, rig.weights, coarse.vertices)
    base = taubin_solve(taubin_precompute(coarse.faces, coarse.n_vertices), coarse.vertices)
    interp = interpolation_matrix(displacement_bind(mesh.vertices, base, coarse.faces))
    w = fit_coarse_weights(interp, rig.weights, w0)
    assert w.data.min() >= 0.02
    np.testing.assert_allclose(np.asarray(w.sum(axis=1)).ravel(), 1.0, atol=1e-12)
    assert np.diff(w.indptr).max() <= 4

    def rms(c: sp.csr_array) -> float:
        return float(np.sqrt(sp.csr_array(interp @ c - rig.weights).power(2).sum()
                             / mesh.n_vertices))

    # Measured: 0.146 with the transferred weights, 0.141 fitted.
    assert rms(w) < 0.98 * rms(w0)


def test_averaged_weights_spread_a_hard_seam_over_a_few_edges() -> None:
    # A strip of 12 x 2 vertices, weights switching from bone 0 to bone 1 between columns 5
    # and 6; a few stray influences of bones 2..9 on column 0 test the influence cap.
    cols = 12
    faces = np.array([f for c in range(cols - 1)
                      for f in ((c, c + cols, c + 1), (c + 1, c + cols, c + 1 + cols))])
    col = np.tile(np.arange(cols), 2)
    w = np.zeros((2 * cols, 10))
    w[col <= 5, 0] = 1.0
    w[col > 5, 1] = 1.0
    w[col == 0, 0] = 0.2
    w[col == 0, 2:] = 0.1
    out = smooth_weights(faces, sp.csr_array(w), steps=2, max_influences=4)
    dense = out.toarray()
    assert dense.min() >= 0
    np.testing.assert_allclose(dense.sum(axis=1), 1.0, atol=1e-12)
    assert np.diff(out.indptr).max() <= 4
    # bone 1's share per column: 0 far left, 1 far right, and the switch now takes four
    # edges (two each side) with nothing but rounding outside them
    share = np.array([dense[col == c, 1].mean() for c in range(cols)])
    assert share[:4].max() < 1e-12 and share[8:].min() > 1 - 1e-12
    assert np.all(np.diff(share[3:9]) > 0.05)
    assert 0.1 < share[5] < 0.5 < share[6] < 0.9
    # no step: the weights as they were
    assert abs(smooth_weights(faces, sp.csr_array(w), steps=0) - sp.csr_array(w)).max() == 0


def test_the_radius_restores_what_the_smoothing_took_and_part_of_the_skins_loss() -> None:
    from types import SimpleNamespace

    # One bone along x; three vertices of rest radius 1 around its middle.
    rig = SimpleNamespace(positions=np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]))
    rc = RadiusConstraint(np.arange(3), np.zeros(3, dtype=np.int64), np.ones(3, dtype=np.int64),
                          np.ones(3), 1.0)
    mats = np.tile(np.eye(4), (2, 1, 1))
    skinned = np.array([[0.5, 0.8, 0.0], [0.5, 0.0, 0.9], [0.5, 1.2, 0.0]])
    smoothed = np.array([[0.5, 0.7, 0.0], [0.5, 0.0, 0.95], [0.5, 1.3, 0.0]])
    r_plain = np.linalg.norm(radius_apply(rc, smoothed, mats, rig)[:, 1:], axis=1)
    np.testing.assert_allclose(r_plain, 1.0)
    out = radius_apply(rc, smoothed, mats, rig, skinned=skinned)
    r = np.linalg.norm(out[:, 1:], axis=1)
    share = SKIN_RADIUS_SHARE
    # Back to the skinned radius plus a share of the skin's own loss; the larger of the
    # skinned and smoothed radii is the floor; a vertex outside goes back to the rest radius.
    np.testing.assert_allclose(r, [0.8 + share * 0.2, 0.95 + share * 0.05, 1.0])
    np.testing.assert_allclose(out[:, 0], 0.5)
    # A share of the smoothing's loss: the first vertex keeps 0.7 + 0.3 * 0.1 = 0.73 before the
    # skin's share is added; the second lost nothing to the smoothing, the third is outside.
    part = radius_apply(rc, smoothed, mats, rig, skinned=skinned, smooth_share=0.3)
    r = np.linalg.norm(part[:, 1:], axis=1)
    np.testing.assert_allclose(r, [0.73 + share * 0.27, 0.95 + share * 0.05, 1.0])
    # A skinned mesh 0.05 wider than the reference at rest: the first vertex lost only
    # 0.75 - 0.7 = 0.05 to the smoothing, the second nothing.
    wide = dataclasses.replace(rc, skin_offset=np.full(3, 0.05))
    r = np.linalg.norm(radius_apply(wide, smoothed, mats, rig, skinned=skinned)[:, 1:], axis=1)
    np.testing.assert_allclose(r, [0.75 + share * 0.25, 0.95 + share * 0.05, 1.0])


@pytest.mark.shared_data
def test_carried_normals_are_exact_at_rest_and_under_a_rigid_motion(trex) -> None:
    mesh, rig, _, datas = trex
    from scipy.spatial.transform import Rotation

    from geometry.normals import normals_precompute

    op = normals_precompute(mesh.faces, mesh.n_vertices)
    rot = Rotation.from_rotvec([0.3, -0.5, 0.2]).as_matrix()
    rigid = np.tile(np.eye(4), (rig.n_joints, 1, 1))
    rigid[:, :3, :3] = rot
    rigid[:, :3, 3] = [0.1, 0.2, -0.3]
    rest_normals = op(mesh.vertices)
    for mats, r, t in ((np.tile(np.eye(4), (rig.n_joints, 1, 1)), np.eye(3), np.zeros(3)),
                       (rigid, rot, rigid[0, :3, 3])):
        out = deform_solve(datas[Method.DUAL_RESOLUTION], mats)
        # The fine level runs in float32: positions within 1e-6 of the diagonal of the rigid
        # motion, normals those of the moved rest mesh to float32 precision.
        moved = mesh.vertices @ r.T + t
        assert np.abs(out.vertices - moved).max() <= 1e-6 * mesh.bbox_diagonal
        np.testing.assert_allclose(out.normals, rest_normals @ r.T, atol=1e-6)


@pytest.mark.shared_data
def test_a_smoothing_region_limits_what_moves(trex) -> None:
    mesh, rig, coarse, datas = trex
    j = rig.index("Front_Leg_Lower_L")
    region = joint_region(rig, mesh.vertices, j, radius_fraction=1.0).astype(float)
    data = deform_precompute(mesh, rig, coarse=coarse, region=region,
                             settings=DeformSettings(method=Method.TAUBIN_FULL, keep_radius=0))
    mats = skinning_matrices(rig, scripted_pose(rig, j, 90))
    lbs = deform_solve(datas[Method.LBS], mats).vertices
    out = deform_solve(data, mats).vertices
    np.testing.assert_array_equal(out[region == 0], lbs[region == 0])
    assert np.abs(out[region > 0] - lbs[region > 0]).max() > 1e-4 * mesh.bbox_diagonal
    with pytest.raises(GeometryError, match="no vertex"):
        deform_precompute(mesh, rig, coarse=coarse, region=np.zeros(mesh.n_vertices))


def _extracted_character(shared_data, name: str):
    """A mesh with an extracted skeleton, bound skin, the default coarse mesh and its limb
    poses."""
    from geometry.binding import bind_skin
    from geometry.metrics.deform_metrics import limb_poses
    from geometry.skeleton.extract import extract_skeleton
    from geometry.skeleton.graph import NodeKind
    from geometry.skeleton.io import skeleton_to_rig

    mesh = load_mesh(shared_data / "meshes" / f"{name}.obj")
    sk = extract_skeleton(mesh)
    rig = skeleton_to_rig(sk)
    rig = rig.with_weights(bind_skin(mesh, rig))
    kinds = {f"node{i}": int(k) for i, k in enumerate(sk.kinds)}
    poses = limb_poses(rig, [n for n, k in kinds.items() if k == NodeKind.END],
                       [n for n, k in kinds.items() if k == NodeKind.JOINT])
    pts, ends = rig_skeleton_points(rig)
    coarse = simplify_with_skeleton(mesh, pts, ends).coarse
    datas = {m: deform_precompute(mesh, rig, settings=DeformSettings(method=m), coarse=coarse)
             for m in (Method.LBS, Method.TAUBIN_FULL, Method.DUAL_RESOLUTION)}
    return mesh, rig, {p[0]: p for p in poses}, datas


@pytest.fixture(scope="module")
def smpl(shared_data):
    return _extracted_character(shared_data, "human_man_smpl")


@pytest.fixture(scope="module")
def armadillo(shared_data):
    return _extracted_character(shared_data, "armadillo_29k")


def _floors(character, label: str) -> dict[Method, tuple[float, float]]:
    """(joint volume change, detail error) of LBS, full Taubin and dual resolution in a pose."""
    mesh, rig, poses, datas = character
    _, joint, angle, twist = poses[label]
    j = rig.index(joint)
    pose = scripted_pose(rig, j, angle, twist=twist)
    fk = forward_kinematics(rig, pose)
    region = joint_region(rig, mesh.vertices, j, faces=mesh.faces)
    groups = rigid_groups(rig, mesh.vertices, faces=mesh.faces)
    out = {}
    for m, d in datas.items():
        v = deform_solve(d, pose, with_normals=False).vertices
        art = joint_artifact(mesh.vertices, v, mesh.faces, region, rig.positions[j], fk[j, :3, 3])
        out[m] = (art.volume_change, detail_error(mesh.vertices, v, mesh.faces, groups))
    return out


@pytest.mark.shared_data
@pytest.mark.parametrize("label", ["elbow 90", "knee 120", "twist 90", "neck 60"])
def test_dual_resolution_meets_the_floors_on_the_smpl_body(smpl, label) -> None:
    r = _floors(smpl, label)
    dual, full, lbs = r[Method.DUAL_RESOLUTION], r[Method.TAUBIN_FULL], r[Method.LBS]
    # Issue 6's floors: joint volume no worse than full-resolution Taubin's and clearly better
    # than LBS's, detail error at most half of full Taubin's.
    assert abs(dual[0]) <= abs(full[0]), (dual, full)
    assert abs(dual[0]) <= 0.75 * abs(lbs[0]), (dual, lbs)
    assert dual[1] <= 0.5 * full[1], (dual, full)


@pytest.mark.shared_data
@pytest.mark.parametrize("label", ["elbow 90", "knee 120", "twist 90", "neck 60"])
def test_dual_resolution_meets_the_floors_on_the_armadillo(armadillo, label) -> None:
    r = _floors(armadillo, label)
    dual, full, lbs = r[Method.DUAL_RESOLUTION], r[Method.TAUBIN_FULL], r[Method.LBS]
    assert abs(dual[0]) <= abs(full[0]), (dual, full)
    # The scan's fine detail, on the one-rings that one bone moves: before the coarse weights
    # were averaged (smooth_weights) the neck kept 0.37 and the twist 0.26 of it against full
    # Taubin's 0.47 and 0.43.
    assert dual[1] <= 0.5 * full[1], (dual, full)
    # Bending the neck inflates its patch under every method (LBS +16 %, DQS +29 %, full
    # Taubin +33 %): there is no collapse to be clearly better than, only LBS's change.
    assert abs(dual[0]) <= (1.0 if label == "neck 60" else 0.75) * abs(lbs[0]), (dual, lbs)


@pytest.mark.shared_data
@pytest.mark.parametrize("character", ["smpl", "armadillo"])
def test_dual_resolution_round_trips_the_rest_pose_of_a_scanned_character(character,
                                                                          request) -> None:
    mesh, rig, _, datas = request.getfixturevalue(character)
    rest = deform_solve(datas[Method.DUAL_RESOLUTION], np.tile(np.eye(4), (rig.n_joints, 1, 1)))
    assert np.abs(rest.vertices - mesh.vertices).max() <= 1e-6 * mesh.bbox_diagonal


@pytest.mark.shared_data
def test_the_papers_displacement_rebuild_stays_available(trex) -> None:
    mesh, rig, coarse, datas = trex
    data = deform_precompute(mesh, rig, coarse=coarse,
                             settings=DeformSettings(rebuild="displacement", skinning="lbs"))
    rest = deform_solve(data, np.tile(np.eye(4), (rig.n_joints, 1, 1)))
    assert np.abs(rest.vertices - mesh.vertices).max() <= 1e-6 * mesh.bbox_diagonal
    mats = skinning_matrices(rig, scripted_pose(rig, rig.index("Front_Leg_Lower_L"), 90))
    paper = deform_solve(data, mats).vertices
    default = deform_solve(datas[Method.DUAL_RESOLUTION], mats).vertices
    # Two different fine meshes of the same pose, both near the skinned one.
    lbs = deform_solve(datas[Method.LBS], mats).vertices
    assert np.abs(paper - default).max() > 1e-3 * mesh.bbox_diagonal
    assert np.abs(paper - lbs).max() < 0.1 * mesh.bbox_diagonal
    with pytest.raises(GeometryError, match="rebuild"):
        DeformSettings(rebuild="barycentric")
    with pytest.raises(GeometryError, match="skinning"):
        DeformSettings(skinning="cor")


@pytest.fixture(scope="module")
def mannequin(shared_data):
    """m2m_human_male: modelled in 61 pieces (each finger segment is one)."""
    mesh = load_mesh(shared_data / "meshes" / "m2m_human_male.obj")
    rig = read_rignet(shared_data / "rigs" / "m2m_human_male_rig.txt",
                      n_vertices=mesh.n_vertices)
    pts, ends = rig_skeleton_points(rig)
    coarse = simplify_with_skeleton(mesh, pts, ends).coarse
    datas = {m: deform_precompute(mesh, rig, settings=DeformSettings(method=m), coarse=coarse)
             for m in (Method.DQS, Method.DUAL_RESOLUTION)}
    return mesh, rig, datas


@pytest.mark.shared_data
@pytest.mark.parametrize("joint", ["index_02_l", "middle_02_l", "thumb_02_l"])
def test_a_bent_finger_of_a_character_in_pieces_folds_no_more_than_its_skin(mannequin,
                                                                             joint) -> None:
    # Bound to the nearest coarse faces, fine vertices of one finger followed the next
    # finger's coarse faces: spikes a finger long and some 60 folded faces per bend.
    mesh, rig, datas = mannequin
    j = rig.index(joint)
    pose = scripted_pose(rig, j, 90.0)
    fk = forward_kinematics(rig, pose)
    region = joint_region(rig, mesh.vertices, j, faces=mesh.faces)
    out = {m: deform_solve(d, pose).vertices for m, d in datas.items()}
    art = {m: joint_artifact(mesh.vertices, v, mesh.faces, region, rig.positions[j],
                             fk[j, :3, 3]) for m, v in out.items()}
    assert art[Method.DUAL_RESOLUTION].folded_faces <= art[Method.DQS].folded_faces
    bone = np.linalg.norm(rig.positions[j] - rig.positions[rig.parents[j]])
    gap = np.linalg.norm(out[Method.DUAL_RESOLUTION] - out[Method.DQS], axis=1)
    assert gap.max() < 0.5 * bone


@pytest.mark.shared_data
@pytest.mark.parametrize("angle", [90.0, -90.0])
def test_raising_or_lowering_a_leg_keeps_the_hips_volume(mannequin, angle) -> None:
    # The pelvis's volume patch holds the top of the thigh, which turns about the hip: its
    # fan volume measured from the posed pelvis swung with the leg, and the volume step took
    # 31 % of the hip's volume at +90° and added 52 % at -90° (DQS: +0.1 %, -0.3 %).
    mesh, rig, datas = mannequin
    j = rig.index("thigh_l")
    pose = scripted_pose(rig, j, angle)
    fk = forward_kinematics(rig, pose)
    region = joint_region(rig, mesh.vertices, j, faces=mesh.faces)
    v = deform_solve(datas[Method.DUAL_RESOLUTION], pose).vertices
    art = joint_artifact(mesh.vertices, v, mesh.faces, region, rig.positions[j], fk[j, :3, 3])
    assert abs(art.volume_change) < 0.06, art
