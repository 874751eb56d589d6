"""Joint volume held after the smoothing: each joint's patch keeps its rest volume.

Skinning changes the volume around a bent or twisted joint (linear blending collapses it, dual
quaternions bulge it), and Taubin smoothing takes more.  The radius constraint of
:mod:`geometry.deform` pulls each vertex back towards its distance from the nearest bone, which
near a joint is not the axis the limb turned about, so it restores the volume only roughly.
This step holds the volume itself: around each joint a patch of the mesh with a smooth
fall-off (weight ``(1 - (d/r)²)²`` of the rest distance ``d`` to the joint), whose volume is
the fan of tetrahedra from the joint to the patch's faces, each face weighted by its
vertices' fall-off.  After the smoothing, every patch is moved along the vertex normals by
the fall-off times one height per joint, the heights solved together (patches overlap along
short bones) from the linearized volumes, so that each patch gets back its rest volume.

Each face's tetrahedron reaches from the joint as the face's own skin carries it (the
joint's rest position under the blend of the face's vertices' skinning matrices), not from
the joint's posed position: a hip's parent patch holds the top of the thigh, which turns
about the hip, not about the pelvis, and measured from the posed pelvis its fan volume swung
with the leg (a leg raised 90° had the step take 31 % of the hip's volume, and lowered 90°
add 52 %).  So a part of a patch that one bone moves rigidly keeps its fan volume whatever
the other parts do: the step does nothing to a joint that does not bend, and nothing at all
in the rest pose.  It runs on the coarse mesh of the
dual-resolution pipeline, where a frame costs a few sparse products over some thousand faces.

References
----------
Chen, Wu, Lin, Su (2009), section IV-B (constrained smoothing around the skeleton);
von Funck, Theisel, Seidel (2008), "Volume-preserving mesh skinning" (volume held by a
displacement along the normals of a region around the joint).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from geometry.errors import GeometryError
from geometry.rig import Rig
from geometry.types import FloatArray, IntArray

logger = logging.getLogger(__name__)

#: A joint's patch reaches this fraction of its parent bone's length (at least 1.5 times the
#: distance to the nearest vertex its family moves, for thick limbs around short bones).
PATCH_FRACTION = 0.5

#: Joints whose patch holds fewer vertices are left alone (no volume to speak of).
MIN_PATCH_VERTICES = 4

#: Largest height, as a fraction of the patch radius: a pose that folds a patch through
#: itself has no meaningful fan volume, and the step must not blow the joint up there.
MAX_HEIGHT = 0.25


@dataclass(frozen=True, eq=False)
class VolumeConstraint:
    """Per-joint patches of a mesh and their rest volumes.

    Parameters
    ----------
    joints : (k,) int64
        The constrained joints.
    falloff : (k, n) csr_array
        Fall-off of each patch at the mesh's vertices.
    face_falloff : (k, m) csr_array
        Mean fall-off of each face's vertices.
    rest_volume : (k,) float64
        Fan volume of each patch from its joint, in the reference shape.
    system : (k, k) float64
        Inverse of the linearized volume change per unit height (``falloff · area · falloffᵀ``).
    max_height : (k,) float64
    faces : (m, 3) int64
        The faces that touch a patch.
    incidence : (n, m) csr_array
        Vertex-face incidence of those (the patch vertices' normals as sums of face area
        normals).
    strength : float
        Share of the volume change undone (1: all of it).
    face_weights : (m, J) csr_array
        Skin weights of each face's vertices summed, rows normalized: they blend the face's
        skinning matrix, which carries the patch's joint to the apex of the face's
        tetrahedron.
    centres : (k, 3) float64
        Rest positions of the constrained joints.
    """

    joints: IntArray
    falloff: sp.csr_array
    face_falloff: sp.csr_array
    rest_volume: FloatArray
    system: FloatArray
    max_height: FloatArray
    faces: IntArray
    incidence: sp.csr_array
    strength: float
    face_weights: sp.csr_array
    centres: FloatArray


def _face_terms(vertices: FloatArray, faces: IntArray) -> tuple[FloatArray, FloatArray]:
    """Per face ``(a, b, c)``, ``a·(b×c)`` and ``(b-a)×(c-a)`` (twice the area normal; the
    first is also ``a`` dotted with it): the fan volume from a point ``o`` is
    ``(det - o·normal2) / 6``."""
    # Coordinate rows, gathered per corner with np.take (five times faster than fancy
    # indexing along the second axis): contiguous arithmetic below.
    x, y, z = np.ascontiguousarray(vertices.T)
    f0, f1, f2 = np.ascontiguousarray(faces.T)
    ax, ay, az = x.take(f0), y.take(f0), z.take(f0)
    ux, uy, uz = x.take(f1) - ax, y.take(f1) - ay, z.take(f1) - az
    wx, wy, wz = x.take(f2) - ax, y.take(f2) - ay, z.take(f2) - az
    n2 = np.empty((faces.shape[0], 3))
    n2[:, 0] = uy * wz - uz * wy
    n2[:, 1] = uz * wx - ux * wz
    n2[:, 2] = ux * wy - uy * wx
    det = ax * n2[:, 0] + ay * n2[:, 1] + az * n2[:, 2]
    return det, n2


def volume_precompute(
    vertices: FloatArray,
    faces: IntArray,
    weights: sp.csr_array,
    rig: Rig,
    *,
    strength: float = 1.0,
    region: FloatArray | None = None,
) -> VolumeConstraint | None:
    """Patches around the joints of ``rig`` on a mesh, and their volumes in ``vertices``.

    Parameters
    ----------
    vertices : (n, 3) float64
        The reference shape whose volumes are kept (the smoothed rest coarse mesh).
    faces : (m, 3) int64
    weights : (n, J) sparse
        Skin weights of the mesh: a patch holds only vertices that the joint, its parent or
        its children move (an elbow's patch does not reach into the chest).
    rig : Rig
    strength : float
        Share of the volume change undone, in ``[0, 1]``.
    region : (n,) float64, optional
        Smoothing strength per vertex (a smoothing region): the patches' fall-off is scaled
        by it, so that a vertex the region leaves alone stays where skinning puts it.

    Returns
    -------
    VolumeConstraint or None
        None when no joint has a patch of :data:`MIN_PATCH_VERTICES` vertices.

    References
    ----------
    von Funck, Theisel, Seidel (2008), "Volume-preserving mesh skinning".
    """
    if not 0.0 <= strength <= 1.0:
        raise GeometryError(f"the volume strength must lie in [0, 1], got {strength}")
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    n = v.shape[0]
    w = sp.csc_array(weights)
    pos = rig.positions
    rows: list[IntArray] = []
    vals: list[FloatArray] = []
    joints: list[int] = []
    radii: list[float] = []
    for j in range(rig.n_joints):
        moved = np.unique(np.concatenate([w[:, [k]].indices for k in rig.family(j)]))
        if moved.size < MIN_PATCH_VERTICES:
            continue
        d = np.linalg.norm(v[moved] - pos[j], axis=1)
        # As around a joint of geometry.metrics.deform_metrics: a fraction of the joint's
        # bone, and at least one and a half times the nearest skin distance for a thick limb.
        r = max(PATCH_FRACTION * rig.joint_size(j), 1.5 * float(d.min()))
        if r <= 0:
            continue
        t = d / r
        inside = t < 1.0
        if inside.sum() < MIN_PATCH_VERTICES:
            continue
        idx = moved[inside]
        val = (1.0 - t[inside] ** 2) ** 2
        if region is not None:
            val = val * np.asarray(region, dtype=np.float64)[idx]
            if np.count_nonzero(val) < MIN_PATCH_VERTICES:
                continue
        joints.append(j)
        radii.append(r)
        rows.append(idx)
        vals.append(val)
    if not joints:
        return None
    k = len(joints)
    falloff = sp.csr_array(
        (np.concatenate(vals), (np.repeat(np.arange(k), [r.size for r in rows]),
                                np.concatenate(rows))),
        shape=(k, n),
    )
    m = f.shape[0]
    incidence = sp.csr_array(
        (np.ones(3 * m), (f.ravel(), np.repeat(np.arange(m), 3))), shape=(n, m)
    )
    face_falloff = sp.csr_array(falloff @ incidence / 3.0)
    face_falloff.eliminate_zeros()
    # Only the faces that touch a patch are needed, per frame: those give the patches'
    # volumes, and the normals of every patch vertex.
    used = np.unique(face_falloff.indices)
    f = np.ascontiguousarray(f[used])
    face_falloff = sp.csr_array(face_falloff[:, used])
    incidence = sp.csr_array(incidence[:, used])
    jj = np.asarray(joints, dtype=np.int64)
    # Rows normalized: a face with an unweighted vertex (a hole filling the rig does not know)
    # still carries the joint with a rigid blend rather than towards the origin.
    face_weights = sp.csr_array(incidence.T @ sp.csr_array(weights, dtype=np.float64))
    sums = np.asarray(face_weights.sum(axis=1)).ravel()
    face_weights = sp.csr_array(
        sp.diags_array(np.divide(1.0, sums, out=np.zeros_like(sums), where=sums > 0))
        @ face_weights)
    det, n2 = _face_terms(v, f)
    rest = (face_falloff @ det - np.einsum("ij,ij->i", pos[jj], face_falloff @ n2)) / 6.0
    # d vol_j / d h_k = Σ_v falloff_jv falloff_kv (area normal of v · unit normal of v) / 3,
    # with the vertex's area normal the sum of its faces' (twice-area normals / 2).
    area_v = np.linalg.norm(incidence @ n2, axis=1) / 6.0
    jac = (falloff @ sp.diags_array(area_v) @ falloff.T).toarray()
    # Tikhonov for patches that overlap almost entirely (joints at one place, a chain of
    # short bones): their heights are shared rather than opposed.
    jac += 1e-3 * np.trace(jac) / k * np.eye(k)
    system = np.linalg.inv(jac)
    return VolumeConstraint(
        jj, falloff, face_falloff, rest, system, MAX_HEIGHT * np.asarray(radii), f,
        incidence, float(strength), face_weights, np.ascontiguousarray(pos[jj]),
    )


def patch_volumes(vc: VolumeConstraint, vertices: FloatArray,
                  matrices: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Fan volume of every patch in a pose, ``(k,)``, and the faces' twice-area normals
    ``(m, 3)``.

    Parameters
    ----------
    vc : VolumeConstraint
    vertices : (n, 3) float64
    matrices : (J, 4, 4) float64
        Skinning matrices of the pose: each face's blend of them carries the patch's joint to
        the apex of the face's tetrahedron.
    """
    det, n2 = _face_terms(vertices, vc.faces)
    # Face f's apex for joint c is M_f c = R_f c + t_f, so (M_f c)·n2_f = c·(R_fᵀ n2_f) +
    # t_f·n2_f: two sparse products over the faces for all the patches at once.
    n_j = matrices.shape[0]
    mf = vc.face_weights @ np.ascontiguousarray(matrices[:, :3, :]).reshape(n_j, 12)
    rn = np.empty_like(n2)
    rn[:, 0] = mf[:, 0] * n2[:, 0] + mf[:, 4] * n2[:, 1] + mf[:, 8] * n2[:, 2]
    rn[:, 1] = mf[:, 1] * n2[:, 0] + mf[:, 5] * n2[:, 1] + mf[:, 9] * n2[:, 2]
    rn[:, 2] = mf[:, 2] * n2[:, 0] + mf[:, 6] * n2[:, 1] + mf[:, 10] * n2[:, 2]
    tn = mf[:, 3] * n2[:, 0] + mf[:, 7] * n2[:, 1] + mf[:, 11] * n2[:, 2]
    apex = np.einsum("ij,ij->i", vc.centres, vc.face_falloff @ rn) + vc.face_falloff @ tn
    vol = (vc.face_falloff @ det - apex) / 6.0
    return vol, n2


def volume_apply(vc: VolumeConstraint, vertices: FloatArray, matrices: FloatArray) -> FloatArray:
    """Move each joint's patch along the vertex normals until it has its rest volume.

    Parameters
    ----------
    vc : VolumeConstraint
    vertices : (n, 3) float64
        Posed (skinned and smoothed) positions; not modified.
    matrices : (J, 4, 4) float64
        Skinning matrices of the pose (see :func:`patch_volumes`).

    Returns
    -------
    (n, 3) float64
    """
    vol, n2 = patch_volumes(vc, vertices, matrices)
    h = vc.strength * (vc.system @ (vc.rest_volume - vol))
    h = np.clip(h, -vc.max_height, vc.max_height)
    normal = vc.incidence @ n2
    length = np.linalg.norm(normal, axis=1, keepdims=True)
    normal = np.divide(normal, length, out=np.zeros_like(normal), where=length > 0)
    return vertices + (vc.falloff.T @ h)[:, None] * normal
