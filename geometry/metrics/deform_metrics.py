"""Measures of deformation quality: joint artifacts and detail preservation.

- *Joint artifact*: the local volume of the surface patch around a joint (a fan of tetrahedra from
  the joint to the patch's faces) and how much a pose changes it (LBS collapses an elbow, a 90°
  twist pinches a wrist into a candy wrapper); plus the sharpest crease there (largest angle
  between adjacent face normals) and the number of folded faces (adjacent normals more than 90°
  apart: the surface folded over itself).
- *Detail preservation*: the Laplacian (differential) coordinates of vertices away from the
  joints whose one-ring one bone moves rigidly, compared with the rest pose's after undoing
  the rigid motion of each vertex's one-ring (Procrustes of its neighbours); full-mesh
  smoothing erases them, the dual-resolution pipeline should not, and LBS scores zero.

References
----------
Chen, Wu, Lin, Su (2009), sections IV-B and IV-D (the artifacts smoothing removes, and the detail
the dual structure keeps); Sorkine et al. (2004), "Laplacian surface editing" (differential
coordinates).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.spatial.transform import Rotation

from geometry.errors import GeometryError
from geometry.polyline import cumulative_length
from geometry.rig import Pose, Rig
from geometry.smoothing import mesh_edges
from geometry.types import BoolArray, FloatArray, IntArray

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class JointArtifact:
    """Artifact measures of one joint in one pose.

    Parameters
    ----------
    volume_change : float
        ``(V_posed - V_rest) / V_rest`` of the joint's local volume (negative: collapse).
    max_crease_deg : float
        Largest growth, over the region's edges, of the angle between the two adjacent face
        normals (the sharpest crease the pose made; the model's own sharp edges do not count).
    folded_faces : int
        Faces of the region that got an adjacent face more than 90° away (folded over).
    """

    volume_change: float
    max_crease_deg: float
    folded_faces: int


def joint_region(
    rig: Rig,
    vertices: FloatArray,
    joint: int,
    *,
    radius_fraction: float = 0.4,
    faces: IntArray | None = None,
    min_faces: int = 64,
) -> BoolArray:
    """Vertices around a joint: within a fraction of its parent bone's length.

    Parameters
    ----------
    rig : Rig
        With weights; only vertices influenced by the joint, its parent or its children count
        (so that a nearby body part does not join the elbow's patch).
    vertices : (n, 3) float64
        Rest positions.
    joint : int
    radius_fraction : float
    faces : (m, 3) int64, optional
        With them, the region grows (by steps of a quarter of its radius) until it holds at
        least ``min_faces`` whole faces: the volume of a patch of a dozen faces swings by
        several percent when one face turns (the shark's head held 12).
    min_faces : int

    Returns
    -------
    (n,) bool

    Raises
    ------
    GeometryError
        If the region holds no vertex.
    """
    pos = rig.positions
    length = rig.joint_size(joint)
    if length <= 0:
        raise GeometryError(f"joint {rig.names[joint]} has no bone to size its region")
    d = np.linalg.norm(vertices - pos[joint], axis=1)
    if rig.weights is not None:
        infl = np.asarray(rig.weights[:, rig.family(joint)].sum(axis=1)).ravel() > 0
    else:
        infl = np.ones(d.shape[0], dtype=bool)
    if not infl.any():
        raise GeometryError(f"no vertex is skinned to joint {rig.names[joint]} or its neighbours")
    # A thick limb (a neck) has its surface farther from the joint than a fraction of a short
    # bone: the region reaches at least one and a half times the nearest skin distance.
    radius = max(radius_fraction * length, 1.5 * float(d[infl].min()))
    near = (d <= radius) & infl
    if faces is not None:
        f = np.asarray(faces)
        reach = float(d[infl].max())
        while radius < reach and int(near[f].all(axis=1).sum()) < min_faces:
            radius *= 1.25
            near = (d <= radius) & infl
    if not near.any():
        raise GeometryError(f"no vertex lies around joint {rig.names[joint]}")
    return near


def local_volume(vertices: FloatArray, faces: IntArray, centre: FloatArray) -> float:
    """Signed volume of the tetrahedron fan from ``centre`` to ``faces``."""
    a = vertices[faces[:, 0]] - centre
    b = vertices[faces[:, 1]] - centre
    c = vertices[faces[:, 2]] - centre
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)


def _region_faces(faces: IntArray, region: BoolArray) -> IntArray:
    return faces[region[faces].all(axis=1)]


def _dihedral(vertices: FloatArray, faces: IntArray) -> tuple[FloatArray, IntArray, IntArray]:
    """Angle (degrees) between the normals of each pair of faces sharing an edge."""
    a = vertices[faces[:, 0]]
    n = np.cross(vertices[faces[:, 1]] - a, vertices[faces[:, 2]] - a)
    ln = np.linalg.norm(n, axis=1, keepdims=True)
    n = np.divide(n, ln, out=np.zeros_like(n), where=ln > 0)
    m = faces.shape[0]
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    e.sort(axis=1)
    fid = np.tile(np.arange(m), 3)
    key = e[:, 0] * (int(faces.max()) + 1) + e[:, 1]
    order = np.argsort(key, kind="stable")
    key, fid = key[order], fid[order]
    same = key[1:] == key[:-1]
    f1, f2 = fid[:-1][same], fid[1:][same]
    cosang = np.clip(np.einsum("ij,ij->i", n[f1], n[f2]), -1.0, 1.0)
    return np.degrees(np.arccos(cosang)), f1, f2


def joint_artifact(
    rest_vertices: FloatArray,
    posed_vertices: FloatArray,
    faces: IntArray,
    region: BoolArray,
    rest_centre: FloatArray,
    posed_centre: FloatArray,
) -> JointArtifact:
    """Volume change, sharpest crease and folded faces of a joint's patch.

    Parameters
    ----------
    rest_vertices, posed_vertices : (n, 3) float64
    faces : (m, 3) int64
    region : (n,) bool
        From :func:`joint_region`.
    rest_centre, posed_centre : (3,) float64
        The joint's position at rest and in the pose (the fan's apex).

    Returns
    -------
    JointArtifact
    """
    rf = _region_faces(np.asarray(faces), region)
    if rf.shape[0] == 0:
        raise GeometryError("the joint region holds no face")
    v0 = local_volume(rest_vertices, rf, np.asarray(rest_centre))
    v1 = local_volume(posed_vertices, rf, np.asarray(posed_centre))
    change = (v1 - v0) / abs(v0) if abs(v0) > 0 else 0.0
    a0, f1, f2 = _dihedral(np.asarray(rest_vertices), rf)
    a1, _, _ = _dihedral(np.asarray(posed_vertices), rf)
    if a0.size == 0:
        return JointArtifact(float(change), 0.0, 0)
    # A crease the pose made: the dihedral angle grew; the model's own sharp edges do not count.
    grown = a1 - a0
    folded = np.zeros(rf.shape[0], dtype=bool)
    new_fold = (a1 > 90.0) & (a0 <= 90.0)
    folded[f1[new_fold]] = True
    folded[f2[new_fold]] = True
    return JointArtifact(float(change), float(max(grown.max(), 0.0)), int(folded.sum()))


def rigid_groups(
    rig: Rig,
    vertices: FloatArray,
    *,
    min_weight: float = 0.95,
    clearance_fraction: float = 0.35,
    min_size: int = 12,
    faces: IntArray | None = None,
) -> list[IntArray]:
    """Vertices away from every joint, grouped by the bone that moves them.

    Parameters
    ----------
    rig : Rig
        With weights.
    vertices : (n, 3) float64
        Rest positions.
    min_weight : float
        A vertex belongs to a group when its largest weight is at least this.
    clearance_fraction : float
        ... and it is farther from every *weighted* joint than this fraction of its bone's length.
    min_size : int
        Smaller groups are dropped (Procrustes needs a few points).
    faces : (m, 3) int64, optional
        With them, a vertex joins only if its neighbours too are moved by its bone with at
        least ``min_weight``: a differential coordinate is made of the whole one-ring, and a
        seam of the skin weights can lie far from any joint (a hard binding switches from one
        bone to the next along a limb).  Across one, LBS itself, which keeps the groups'
        shape, scored 0.42 on the armadillo's twisted forearm, 99 % of it from 1 % of the
        vertices, all on seams.

    Returns
    -------
    list of (k,) int64
    """
    if rig.weights is None:
        raise GeometryError("the rig has no skin weights")
    w = sp.csr_array(rig.weights)
    dense_max = np.asarray(w.max(axis=1).toarray()).ravel()
    dominant = np.asarray(w.argmax(axis=1)).ravel()
    pos = rig.positions
    bone_len = np.zeros(rig.n_joints)
    for j in range(rig.n_joints):
        kids = rig.children(j)
        if kids.size:
            bone_len[j] = np.linalg.norm(pos[kids] - pos[j], axis=1).max()
        elif rig.parents[j] >= 0:
            bone_len[j] = np.linalg.norm(pos[j] - pos[rig.parents[j]])
    used = np.asarray(w.sum(axis=0)).ravel() > 0
    from scipy.spatial import cKDTree

    d_joint, _ = cKDTree(pos[used]).query(vertices)
    ok = (dense_max >= min_weight) & (d_joint >= clearance_fraction * bone_len[dominant])
    if faces is not None:
        e = mesh_edges(np.asarray(faces), vertices.shape[0])
        rigid = dense_max >= min_weight
        for a, b in ((e[:, 0], e[:, 1]), (e[:, 1], e[:, 0])):
            ok[a[(dominant[a] != dominant[b]) | ~rigid[b]]] = False
    groups = []
    for j in np.unique(dominant[ok]):
        idx = np.flatnonzero(ok & (dominant == j))
        if idx.size >= min_size:
            groups.append(idx.astype(np.int64))
    return groups


def differential_coordinates(vertices: FloatArray, faces: IntArray) -> FloatArray:
    """Uniform Laplacian coordinates ``δ_i = v_i - mean of its neighbours``, ``(n, 3)``."""
    n = vertices.shape[0]
    e = mesh_edges(faces, n)
    adj = sp.csr_array(
        (np.ones(2 * len(e)), (e.ravel(), e[:, ::-1].ravel())), shape=(n, n)
    )
    deg = np.asarray(adj.sum(axis=1)).ravel()
    mean = np.divide(adj @ vertices, deg[:, None], out=vertices.copy(), where=deg[:, None] > 0)
    return vertices - mean


def _ring_rotations(rest: FloatArray, posed: FloatArray, faces: IntArray) -> FloatArray:
    """Per vertex, the rotation ``(n, 3, 3)`` that best carries its rest one-ring (about the
    ring's centroid) onto the posed one (Kabsch, all vertices at once)."""
    n = rest.shape[0]
    e = mesh_edges(faces, n)
    adj = sp.csr_array(
        (np.ones(2 * len(e)), (e.ravel(), e[:, ::-1].ravel())), shape=(n, n)
    )
    deg = np.maximum(np.asarray(adj.sum(axis=1)).ravel(), 1.0)
    pm = (adj @ rest) / deg[:, None]
    qm = (adj @ posed) / deg[:, None]
    # Σ_k p_k q_kᵀ over the ring, less deg · p̄ q̄ᵀ: the ring's cross-covariance.
    outer = (rest[:, :, None] * posed[:, None, :]).reshape(n, 9)
    h = (adj @ outer).reshape(n, 3, 3) - deg[:, None, None] * pm[:, :, None] * qm[:, None, :]
    u, _, vt = np.linalg.svd(h)
    d = np.sign(np.linalg.det(np.einsum("nij,njk->nik", u, vt)))
    u[:, :, 2] *= d[:, None]
    # R = V Uᵀ maps rest offsets onto posed ones: q - q̄ ≈ R (p - p̄).
    return np.einsum("nji,nkj->nik", vt, u)


def detail_error(
    rest_vertices: FloatArray,
    posed_vertices: FloatArray,
    faces: IntArray,
    groups: list[IntArray],
) -> float:
    """Relative error of the differential coordinates away from the joints, rigid motion removed.

    Parameters
    ----------
    rest_vertices, posed_vertices : (n, 3) float64
    faces : (m, 3) int64
    groups : list of (k,) int64
        From :func:`rigid_groups`: the vertices measured.

    Returns
    -------
    float
        ``sqrt(Σ_i |δ'_i - R_i δ_i|² / Σ_i |δ_i|²)`` over the groups' vertices, with ``R_i`` the
        rotation of vertex ``i``'s one-ring from rest to pose.  The rotation is the ring's own
        rather than one per bone: skin blended along a limb bends and twists it gently even
        away from the joints, and a single rotation per bone counted that as lost detail (LBS,
        which keeps the surface's shape there, scored 0.41 on the armadillo's twisted forearm).
        A rotation fitted to the neighbours cannot give back a differential coordinate the
        smoothing shrank, so smoothing still scores as it did.
    """
    if not groups:
        raise GeometryError("no vertex lies away from the joints to measure detail on")
    rest_vertices = np.asarray(rest_vertices, dtype=np.float64)
    posed_vertices = np.asarray(posed_vertices, dtype=np.float64)
    f = np.asarray(faces)
    idx = np.concatenate(groups)
    d0 = differential_coordinates(rest_vertices, f)[idx]
    d1 = differential_coordinates(posed_vertices, f)[idx]
    r = _ring_rotations(rest_vertices, posed_vertices, f)[idx]
    diff = d1 - np.einsum("nij,nj->ni", r, d0)
    den = float((d0**2).sum())
    return float(np.sqrt((diff**2).sum() / den)) if den > 0 else 0.0


def scripted_pose(rig: Rig, joint: int, angle_deg: float, *, twist: bool = False) -> Pose:
    """A test pose: one joint bent (or twisted about its bone) by an angle, the rest at rest.

    Parameters
    ----------
    rig : Rig
    joint : int
        The joint that rotates (its descendants follow).
    angle_deg : float
    twist : bool
        Rotate about the bone from the joint to its child (a forearm twist); otherwise about an
        axis across it (an elbow or knee bend).

    Returns
    -------
    Pose
    """
    pos = rig.positions
    kids = rig.children(joint)
    if kids.size:
        far = kids[np.argmax(np.linalg.norm(pos[kids] - pos[joint], axis=1))]
        bone = pos[far] - pos[joint]
    elif rig.parents[joint] >= 0:
        bone = pos[joint] - pos[rig.parents[joint]]
    else:
        raise GeometryError("a lone joint has no bone to bend about")
    bone = bone / max(np.linalg.norm(bone), 1e-300)
    if twist:
        axis = bone
    else:
        up = np.array([0.0, 1.0, 0.0]) if abs(bone[1]) < 0.9 else np.array([0.0, 0.0, 1.0])
        axis = np.cross(bone, up)
        axis /= np.linalg.norm(axis)
    # Rest frames may carry rotations: express the world axis in the joint's rest axes.
    local_axis = rig.rest_frames[joint, :3, :3].T @ axis
    rot = Rotation.from_rotvec(np.radians(angle_deg) * local_axis).as_quat()
    return Pose.identity(rig.n_joints).with_rotation(joint, rot)


def limb_poses(rig: Rig, end_joints: list[str] | tuple[str, ...],
               branch_joints: list[str] | tuple[str, ...]) -> list[tuple[str, str, float, bool]]:
    """Scripted test poses on the limbs of a rig that has no joint names to go by.

    The limbs are the chains from each end joint up to the first branch joint (or a root);
    chains of fewer than four joints are left out.  The longest limb is bent 90° at half its
    length ("elbow 90"), the second longest 120° there ("knee 120"), the longest twisted 90° at
    three quarters ("twist 90"), and the limb reaching highest (+y) bent 60° at a third
    ("neck 60").

    Parameters
    ----------
    rig : Rig
        E.g. :func:`geometry.skeleton.io.skeleton_to_rig` of an extracted skeleton.
    end_joints, branch_joints : sequence of str
        Names of the joints at limb tips and where limbs meet (an extracted skeleton's END and
        JOINT nodes).

    Returns
    -------
    list of (label, joint name, angle in degrees, twist)
        For :func:`scripted_pose`.

    Raises
    ------
    GeometryError
        If fewer than two limbs are found.
    """
    ends = set(end_joints)
    branches = set(branch_joints)
    pos = rig.positions
    limbs = []
    for j, nm in enumerate(rig.names):
        if nm not in ends:
            continue
        chain = [j]
        while rig.parents[chain[-1]] >= 0:
            p = int(rig.parents[chain[-1]])
            chain.append(p)
            if rig.names[p] in branches or rig.parents[p] < 0:
                break
        chain = chain[::-1]
        if len(chain) < 4:
            continue
        arc = cumulative_length(pos[chain])
        limbs.append((float(arc[-1]), chain, arc / arc[-1]))
    if len(limbs) < 2:
        raise GeometryError("fewer than two limbs of four joints or more: no scripted poses")
    limbs.sort(key=lambda x: -x[0])

    def at(limb: tuple, frac: float) -> str:
        _, chain, arc = limb
        k = int(np.argmin(np.abs(arc[1:-1] - frac))) + 1
        return rig.names[chain[k]]

    top = max(limbs, key=lambda x: pos[x[1][-1], 1])
    return [
        ("elbow 90", at(limbs[0], 0.5), 90.0, False),
        ("knee 120", at(limbs[1], 0.5), 120.0, False),
        ("twist 90", at(limbs[0], 0.75), 90.0, True),
        ("neck 60", at(top, 0.33), 60.0, False),
    ]
