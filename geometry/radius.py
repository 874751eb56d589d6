"""The radius constraint of :mod:`geometry.deform`: after the smoothing, vertices are pulled
back towards their rest distance from their bone.

References
----------
Chen, Wu, Lin, Su (2009), section IV-B (the domain-surface constraint).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from geometry.errors import GeometryError
from geometry.rig import Rig
from geometry.types import FloatArray, IntArray

#: Share of the radius the skin itself lost that :func:`radius_apply` restores after the
#: smoothing (``DUAL_RESOLUTION``; of what the smoothing took, :data:`SMOOTH_RADIUS_SHARE`).
#: The rest radius is measured to the nearest bone segment, which near a joint is not the axis
#: the dual-quaternion skin turned the vertex about: restoring all of it inflated the
#: armadillo's twist (+21 % against +4 % at this share).
SKIN_RADIUS_SHARE = 0.25

#: Share of the radius the smoothing took that :func:`radius_apply` gives back after the
#: smoothing of a dual-quaternion skin (``DUAL_RESOLUTION``), counted net of what the rest
#: smoothing took (``RadiusConstraint.skin_offset``).  The same bone-axis mismatch made a full
#: share inflate joints (trex twist +8 % against +4 %, fox knee +18 % against +14 %).
SMOOTH_RADIUS_SHARE = 0.7


@dataclass(frozen=True, eq=False)
class RadiusConstraint:
    """Each constrained vertex's bone segment and its distance from it in the reference pose.

    Parameters
    ----------
    vertices : (k,) int64
    bone_a, bone_b : (k,) int64
        The joints at the two ends of the vertex's bone.
    radius : (k,) float64
    strength : float
    skin_offset : (k,) float64, optional
        How much farther from the bone the vertex is on the mesh that is skinned than on the
        reference shape (the unsmoothed against the smoothed rest coarse mesh); subtracted
        from the skinned distance so that only what the pose took counts as lost.
    """

    vertices: IntArray
    bone_a: IntArray
    bone_b: IntArray
    radius: FloatArray
    strength: float
    skin_offset: FloatArray | None = None


def segment_distance(
    p: FloatArray, a: FloatArray, b: FloatArray
) -> tuple[FloatArray, FloatArray]:
    ab = b - a
    t = np.einsum("...i,...i->...", p - a, ab) / np.maximum(
        np.einsum("...i,...i->...", ab, ab), 1e-300
    )
    t = np.clip(t, 0.0, 1.0)
    foot = a + t[..., None] * ab
    return np.linalg.norm(p - foot, axis=-1), foot


def radius_precompute(
    vertices: FloatArray, weights: sp.csr_array, rig: Rig, *, strength: float = 1.0
) -> RadiusConstraint:
    """Bind vertices to the nearest bone among those of their influencing joints.

    Parameters
    ----------
    vertices : (n, 3) float64
        The reference shape whose radii are kept (the smoothed rest coarse mesh, or the rest
        mesh).
    weights : (n, J) sparse
    rig : Rig
    strength : float

    Returns
    -------
    RadiusConstraint

    References
    ----------
    Chen, Wu, Lin, Su (2009), section IV-B (domain surface around the skeleton).
    """
    pos = rig.positions
    bones = [(int(p), j) for j, p in enumerate(rig.parents) if p >= 0]
    if not bones:
        raise GeometryError("the rig has no bone")
    ba = np.array([b[0] for b in bones])
    bb = np.array([b[1] for b in bones])
    w = sp.csr_array(weights)
    # A bone is a candidate for a vertex when either end joint moves the vertex.
    infl = sp.csr_array(w[:, ba]) + sp.csr_array(w[:, bb])
    coo = infl.tocoo()
    rows, cols = coo.row, coo.col
    d, _ = segment_distance(vertices[rows], pos[ba[cols]], pos[bb[cols]])
    n = vertices.shape[0]
    best = np.full(n, np.inf)
    best_bone = np.full(n, -1, dtype=np.int64)
    order = np.lexsort((d, rows))
    first = np.ones(order.size, dtype=bool)
    first[1:] = rows[order][1:] != rows[order][:-1]
    pick = order[first]
    best[rows[pick]] = d[pick]
    best_bone[rows[pick]] = cols[pick]
    vid = np.flatnonzero(best_bone >= 0)
    return RadiusConstraint(
        vid.astype(np.int64), ba[best_bone[vid]], bb[best_bone[vid]], best[vid], float(strength)
    )


def radius_apply(rc: RadiusConstraint, vertices: FloatArray, matrices: FloatArray,
                 rig: Rig, *, skinned: FloatArray | None = None,
                 skin_share: float = SKIN_RADIUS_SHARE,
                 smooth_share: float = 1.0) -> FloatArray:
    """Pull vertices towards their reference distance from their posed bone.

    Parameters
    ----------
    rc : RadiusConstraint
    vertices : (n, 3) float64
        Smoothed posed positions; not modified.
    matrices : (J, 4, 4) float64
        Skinning matrices of the pose (they carry the joints to their posed positions).
    rig : Rig
    skinned : (n, 3) float64, optional
        The positions before the smoothing.  When given, a vertex is pushed outwards to its
        smoothed distance from the bone plus ``smooth_share`` of what the smoothing took of
        its skinned distance, plus ``skin_share`` of what remains to the reference radius (the
        radius the skin itself lost); inwards it is still pulled to the reference radius.
    skin_share : float
        See ``skinned``: 1 restores the full reference radius, 0 only what the smoothing took.
    smooth_share : float
        See ``skinned``: 1 gives back all the radius the smoothing took, 0 none of it.

    Returns
    -------
    (n, 3) float64
    """
    pos = rig.positions
    posed = (np.einsum("jab,jb->ja", matrices[:, :3, :3], pos) + matrices[:, :3, 3]).T
    # Coordinate rows (3, k) throughout: a few contiguous passes instead of row gathers and
    # einsums (this runs every frame on the whole coarse mesh).
    # np.take along the rows: five times faster than fancy indexing along the second axis.
    vt = np.ascontiguousarray(vertices.T)
    v = np.take(vt, rc.vertices, axis=1)
    a = np.take(posed, rc.bone_a, axis=1)
    ab = np.take(posed, rc.bone_b, axis=1) - a
    inv = 1.0 / np.maximum((ab * ab).sum(axis=0), 1e-300)

    def distance(p: FloatArray) -> tuple[FloatArray, FloatArray]:
        t = np.clip(((p - a) * ab).sum(axis=0) * inv, 0.0, 1.0)
        radial = p - (a + t * ab)
        return np.sqrt((radial * radial).sum(axis=0)), radial

    dist, radial = distance(v)
    radius = rc.radius
    if skinned is not None:
        # The reference radius is measured to the nearest bone segment, which near a joint
        # (a twist turning a curved chain of bones, say) is not the axis the skin turned the
        # vertex about: restoring the full rest radius there inflates the joint (+21 % at the
        # armadillo's twist).  What the skin itself lost is restored only in part.
        skin_dist, _ = distance(np.take(np.ascontiguousarray(skinned.T), rc.vertices, axis=1))
        if rc.skin_offset is not None:
            # The skin is of the unsmoothed mesh, the reference radius of the smoothed one:
            # what the rest smoothing took is no loss of the pose's.
            skin_dist = skin_dist - rc.skin_offset
        kept = dist + smooth_share * np.maximum(skin_dist - dist, 0.0)
        radius = np.where(radius > kept, kept + skin_share * (radius - kept), radius)
    scale = np.divide(radius, dist, out=np.ones_like(dist), where=dist > 0)
    # v + strength (foot + scale radial - v) = v + strength (scale - 1) radial
    moved = v + (rc.strength * (scale - 1.0)) * radial
    for row, values in zip(vt, moved, strict=True):
        row[rc.vertices] = values
    return np.ascontiguousarray(vt.T)


def restrict_radius(rc: RadiusConstraint, active: IntArray) -> RadiusConstraint:
    """The radius constraint of the smoothed (active) vertices only: a vertex the region
    leaves alone must stay where skinning puts it."""
    keep = np.isin(rc.vertices, active)
    return RadiusConstraint(rc.vertices[keep], rc.bone_a[keep], rc.bone_b[keep],
                            rc.radius[keep], rc.strength,
                            None if rc.skin_offset is None else rc.skin_offset[keep])
