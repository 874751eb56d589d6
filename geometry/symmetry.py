"""Left and right: the joint pairs of a rig, its mirror plane, and mirrored poses.

A rig's joints pair up by their names where the names say the side (:func:`name_pairs`: the
conventions of Mixamo ``mixamorig:LeftArm``, Blender ``upperarm.L``, Unreal ``thigh_l``, 3ds Max
``Bone_lf_leg``, ``L_hand``, ``LHipJoint`` ..., case-insensitive), and otherwise by the skeleton's
geometry (:func:`geometric_pairs`: the rest pose mirrored across a plane through the root lands
joint on joint; a Hungarian assignment matches them), so a rig extracted from a mesh with generic
names pairs its limbs too.  :func:`rig_symmetry` does both and returns a :class:`Symmetry`.

Mirroring a pose (:func:`mirror_pose`, the Flip Pose command) and copying one side's rotations to
the other (:func:`copy_pose_to_other_side`) reflect rotations across the plane: a rotation's axis
is reflected and its angle negated, ``Q' = H Q H`` for the reflection ``H``.  The local rotation
``R_j`` of a joint acts in its rest frame ``D_j``, so the world rotation it stands for is
``Q_j = D_j R_j D_j^T``; the counterpart ``k`` gets ``R_k = D_k^T H Q_j H D_k``, which holds
when the rest frames of a pair are not mirror images of each other (they rarely are: a
reflection turns a right-handed frame left-handed).

References
----------
Chen, Wu, Lin, Su (2009), section IV: the joint frames ``D_i`` and ``M_i`` of the skinning.
"""

from __future__ import annotations

import logging
import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment
from scipy.spatial.transform import Rotation

from geometry.errors import GeometryError
from geometry.orientation import Orientation
from geometry.rig import Pose, Rig, quat_multiply
from geometry.sketch import limb_chains
from geometry.types import FloatArray, IntArray

logger = logging.getLogger(__name__)

#: Side words (left, right) a name token may be, compared case-insensitively.
SIDE_WORDS: tuple[tuple[str, str], ...] = (("left", "right"), ("l", "r"), ("lt", "rt"),
                                           ("lft", "rgt"))
#: Default pairing tolerance of :func:`geometric_pairs`: a mirrored limb lies this close to its
#: counterpart on average, over the rest pose's bounding-box diagonal.
TOLERANCE = 0.05
#: Samples along a limb when limbs are matched.
RUN_SAMPLES = 16
_NO_PAIRS = np.zeros((0, 2), dtype=np.int64)

#: Name tokens: capitalised or lower-case words, upper-case runs (``LHip`` -> ``L``, ``Hip``),
#: digit runs; separators (``_ . : - space``) fall between them.
_TOKEN = re.compile(r"[A-Z]+(?![a-z])|[A-Z]?[a-z]+|[0-9]+")


@dataclass(frozen=True, eq=False)
class Symmetry:
    """A rig's left/right joint pairs and its mirror plane.

    Attributes
    ----------
    pairs : (P, 2) int64
        ``(left, right)`` joint indices; a joint is in one pair at most.
    normal : (3,) float64
        Unit normal of the mirror plane, pointing to the left side.
    point : (3,) float64
        A point of the plane.
    """

    pairs: IntArray
    normal: FloatArray
    point: FloatArray

    def counterpart(self, n_joints: int) -> IntArray:
        """``(n_joints,)`` the mirror joint of each joint (itself on the plane or unpaired)."""
        out = np.arange(n_joints, dtype=np.int64)
        if len(self.pairs):
            out[self.pairs[:, 0]] = self.pairs[:, 1]
            out[self.pairs[:, 1]] = self.pairs[:, 0]
        return out

    @property
    def reflection(self) -> FloatArray:
        """``(3, 3)`` the reflection across the plane's direction, ``I - 2 n n^T``."""
        return np.eye(3) - 2.0 * np.outer(self.normal, self.normal)

    def mirror_points(self, points: FloatArray) -> FloatArray:
        """``(n, 3)`` points reflected across the plane."""
        p = np.asarray(points, dtype=np.float64)
        return p - 2.0 * np.outer((p - self.point) @ self.normal, self.normal)


def _tokens(name: str) -> list[tuple[int, int, str]]:
    return [(m.start(), m.end(), m.group()) for m in _TOKEN.finditer(name)]


def _like(word: str, template: str) -> str:
    """``word`` in the letter case of ``template``."""
    if template.isupper() and (len(template) > 1 or len(word) == 1):
        return word.upper()
    if template[:1].isupper():
        return word[:1].upper() + word[1:].lower()
    return word.lower()


def _swaps(name: str) -> list[tuple[str, bool]]:
    """Candidate mirror names of ``name`` with whether ``name`` is the left one: a whole token
    that is a side word swapped, then a token's leading ``l``/``r`` swapped (``lf`` -> ``rf``,
    ``lhumerus`` -> ``rhumerus``)."""
    out: list[tuple[str, bool]] = []
    tokens = _tokens(name)
    for a, b, tok in tokens:
        low = tok.lower()
        for left, right in SIDE_WORDS:
            if low in (left, right):
                other = right if low == left else left
                out.append((name[:a] + _like(other, tok) + name[b:], low == left))
    for a, b, tok in tokens:
        first = tok[0].lower()
        if len(tok) > 1 and first in "lr":
            other = "r" if first == "l" else "l"
            other = other.upper() if tok[0].isupper() else other
            out.append((name[:a] + other + tok[1:] + name[b:], first == "l"))
    return out


def name_pairs(names: Sequence[str]) -> IntArray:
    """Left/right pairs of joints whose names differ only by the side they say.

    A name pairs with the name it becomes when one of its tokens (words split at separators,
    case changes and digits) is turned to the other side: ``Left``/``Right``, ``L``/``R``,
    ``Lt``/``Rt``, ``Lft``/``Rgt`` (``mixamorig:LeftArm``, ``upperarm.L``, ``thigh_l``,
    ``L_hand``, ``LHipJoint``), or, failing that, a token's first letter ``l``/``r``
    (``Bone_lf_leg`` and ``Bone_rf_leg``), provided a joint of that name exists (compared
    case-insensitively).

    Parameters
    ----------
    names : sequence of str

    Returns
    -------
    (P, 2) int64
        ``(left, right)`` indices, ordered by the left joint; each joint in one pair at most.
    """
    lookup: dict[str, int] = {}
    for i, n in enumerate(names):
        lookup.setdefault(n.lower(), i)
    taken: set[int] = set()
    pairs: list[tuple[int, int]] = []
    for i, n in enumerate(names):
        if i in taken:
            continue
        for other, is_left in _swaps(n):
            j = lookup.get(other.lower())
            if j is None or j == i or j in taken:
                continue
            pairs.append((i, j) if is_left else (j, i))
            taken.update((i, j))
            break
    pairs.sort()
    return np.asarray(pairs, dtype=np.int64).reshape(-1, 2)


def _diagonal(points: FloatArray) -> float:
    return max(float(np.linalg.norm(np.ptp(points, axis=0))), 1e-300)


def plane_from_pairs(rig: Rig, pairs: IntArray,
                     orientation: Orientation | None = None) -> tuple[FloatArray, FloatArray]:
    """The mirror plane that best maps the rest positions of each pair onto each other.

    Parameters
    ----------
    rig : Rig
    pairs : (P, 2) int
        ``(left, right)`` joints, ``P >= 1``.
    orientation : Orientation, optional
        The character's orientation: its left axis is the normal (default: the main direction
        of the pairs' left-minus-right offsets).

    Returns
    -------
    point : (3,) float64
        The mean of the pairs' midpoints.
    normal : (3,) float64
        Unit normal towards the left joints.
    """
    pos = rig.positions
    d = pos[pairs[:, 0]] - pos[pairs[:, 1]]
    if orientation is not None:
        normal = orientation.left_vector.astype(np.float64)
    else:
        normal = np.linalg.svd(d, full_matrices=False)[2][0]
        if float((d @ normal).sum()) < 0:
            normal = -normal
    mid = 0.5 * (pos[pairs[:, 0]] + pos[pairs[:, 1]])
    return mid.mean(axis=0), normal / np.linalg.norm(normal)


def _runs(rig: Rig, joints: IntArray) -> list[IntArray]:
    """The rig's limbs (:func:`geometry.sketch.limb_chains`) and its joints in none of them,
    each as a run of joints from its start to its tip, keeping only runs within ``joints``."""
    keep = np.zeros(rig.n_joints, dtype=bool)
    keep[joints] = True
    runs = list(limb_chains(rig.parents))
    covered = np.zeros(rig.n_joints, dtype=bool)
    for r in runs:
        covered[r] = True
    runs += [np.array([j], dtype=np.int64) for j in np.flatnonzero(~covered)]
    return sorted((r for r in runs if keep[r].all()), key=lambda r: int(r[0]))


def _run_samples(points: FloatArray, count: int = RUN_SAMPLES) -> FloatArray:
    """``(count, 3)`` points at equal arc-length steps along a run's joints."""
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    if s[-1] <= 0:
        return np.repeat(points[:1], count, axis=0)
    t = np.linspace(0.0, s[-1], count)
    return np.stack([np.interp(t, s, points[:, k]) for k in range(3)], axis=1)


def _assign(rig: Rig, point: FloatArray, normal: FloatArray, runs: list[IntArray],
            tolerance: float) -> tuple[IntArray, float]:
    """Mirror pairs of joints among ``runs`` for one plane, and the mean matching cost over
    the diagonal (the plane's score).

    Runs are matched as wholes (their samples mirrored onto the other's); in a matched pair of
    runs, joints pair in order from the start and the tips with each other, so limbs with a
    different number of bones still pair (the longer one's extra joints stay unpaired).
    """
    pos = rig.positions
    diag = _diagonal(pos)
    sym = Symmetry(np.zeros((0, 2), dtype=np.int64), normal, point)
    samples = np.stack([_run_samples(pos[r]) for r in runs])
    mirrored = sym.mirror_points(samples.reshape(-1, 3)).reshape(samples.shape)
    cost = np.linalg.norm(mirrored[:, None] - samples[None], axis=3).mean(axis=2)
    rows, cols = linear_sum_assignment(cost)
    match = np.empty(len(runs), dtype=np.int64)
    match[rows] = cols
    score = float(np.minimum(cost[rows, cols], diag).mean()) / diag
    pairs: list[tuple[int, int]] = []
    for a, b in enumerate(match):
        if a >= b or match[b] != a or cost[a, b] > tolerance * diag:
            continue
        ra, rb = runs[a], runs[b]
        if (samples[a] - samples[b]).mean(axis=0) @ normal < 0:
            ra, rb = rb, ra  # the left limb first
        k = min(ra.size, rb.size)
        pairs += [(int(i), int(j)) for i, j in
                  [*zip(ra[: k - 1], rb[: k - 1], strict=True), (ra[-1], rb[-1])]]
    return np.asarray(sorted(pairs), dtype=np.int64).reshape(-1, 2), score


def geometric_pairs(
    rig: Rig,
    *,
    orientation: Orientation | None = None,
    tolerance: float = TOLERANCE,
    joints: Iterable[int] | None = None,
    plane: tuple[FloatArray, FloatArray] | None = None,
) -> Symmetry:
    """Pair the limbs whose rest positions are mirror images of each other, and their joints.

    The mirror plane passes through the root (the mean of the joints for several roots) and
    is normal to the character's left axis (``orientation``), or, without one, to whichever of
    the coordinate axes and the joints' principal axes gives the best match.  Each limb
    (:func:`geometry.sketch.limb_chains`; a joint in none is a limb of its own) is sampled at
    equal arc-length steps, mirrored across the plane, and matched to a limb by a Hungarian
    assignment (:func:`scipy.optimize.linear_sum_assignment`) on the mean distance of the
    samples; mutual matches within ``tolerance`` pair up (a limb matched to itself lies on the
    plane), and their joints pair in order from the limbs' starts, the tips with each other.
    The plane is then refit to the pairs (:func:`plane_from_pairs`) and the limbs matched once
    more.

    Parameters
    ----------
    rig : Rig
    orientation : Orientation, optional
    tolerance : float
        Largest mean distance of a mirrored limb to its counterpart, over the bounding-box
        diagonal of the rest pose.
    joints : iterable of int, optional
        Only pair limbs made of these joints (default: all).
    plane : (point, normal), optional
        A known mirror plane: skips the search and the refit.

    Returns
    -------
    Symmetry
    """
    pos = rig.positions
    idx = (np.arange(rig.n_joints, dtype=np.int64) if joints is None
           else np.asarray(sorted({int(j) for j in joints}), dtype=np.int64))
    runs = _runs(rig, idx)
    if plane is not None:
        point, normal = (np.asarray(v, dtype=np.float64) for v in plane)
        normal = normal / np.linalg.norm(normal)
        pairs = _assign(rig, point, normal, runs, tolerance)[0] if runs else _NO_PAIRS
        return Symmetry(pairs, normal, point)
    roots = rig.roots
    point = pos[roots[0]] if roots.size == 1 else pos.mean(axis=0)
    if orientation is not None:
        normals = [orientation.left_vector.astype(np.float64)]
    else:
        centred = pos - pos.mean(axis=0)
        normals = [*np.eye(3), *np.linalg.svd(centred, full_matrices=False)[2]]
    best: tuple[float, IntArray, FloatArray] | None = None
    for n in normals:
        n = n / np.linalg.norm(n)
        pairs, score = _assign(rig, point, n, runs, tolerance)
        if best is None or score < best[0]:
            best = (score, pairs, n)
    assert best is not None
    _, pairs, normal = best
    if len(pairs):
        point, normal = plane_from_pairs(rig, pairs, orientation)
        pairs, _ = _assign(rig, point, normal, runs, tolerance)
    return Symmetry(pairs, normal, point)


def rig_symmetry(
    rig: Rig, *, orientation: Orientation | None = None, tolerance: float = TOLERANCE
) -> Symmetry:
    """A rig's joint pairs: by name (:func:`name_pairs`), and by geometry
    (:func:`geometric_pairs`) among the joints the names leave unpaired, across the plane the
    name pairs give (or the one found from the geometry when no name says a side).

    Parameters
    ----------
    rig : Rig
    orientation : Orientation, optional
        The character's orientation (its left axis is the plane's normal).
    tolerance : float
        As :func:`geometric_pairs`.

    Returns
    -------
    Symmetry
    """
    named = name_pairs(rig.names)
    if not len(named):
        return geometric_pairs(rig, orientation=orientation, tolerance=tolerance)
    point, normal = plane_from_pairs(rig, named, orientation)
    rest = np.setdiff1d(np.arange(rig.n_joints), named.ravel())
    extra = geometric_pairs(rig, tolerance=tolerance, joints=rest, plane=(point, normal)).pairs
    pairs = np.concatenate([named, extra]) if len(extra) else named
    return Symmetry(pairs[np.argsort(pairs[:, 0], kind="stable")], normal, point)


def _rest_rotations(rig: Rig) -> FloatArray:
    """``(J, 3, 3)`` the rotations of the rest frames (orthonormalised)."""
    return Rotation.from_matrix(rig.rest_frames[:, :3, :3]).as_matrix()


def _mirrored_rotations(rig: Rig, symmetry: Symmetry, quats: FloatArray, src: IntArray,
                        dst: IntArray) -> FloatArray:
    """``(k, 4)`` local rotations for joints ``dst`` mirroring those of ``src``.

    ``R_dst = M R_src M^T`` with ``M = D_dst^T H D_src`` (improper); ``-M`` is a rotation that
    conjugates the same way, so in quaternions ``q_dst = m q_src m*``.
    """
    rest = _rest_rotations(rig)
    m = -np.einsum("kji,jl,klm->kim", rest[dst], symmetry.reflection, rest[src])
    mq = Rotation.from_matrix(m).as_quat()
    conj = mq * np.array([-1.0, -1.0, -1.0, 1.0])
    return quat_multiply(quat_multiply(mq, quats[src]), conj)


def _symmetry_of(rig: Rig, symmetry: Symmetry | None) -> Symmetry:
    sym = rig_symmetry(rig) if symmetry is None else symmetry
    if len(sym.pairs) and int(sym.pairs.max()) >= rig.n_joints:
        raise GeometryError("the symmetry's joint pairs do not fit the rig")
    return sym


def mirror_pose(rig: Rig, pose: Pose, symmetry: Symmetry | None = None) -> Pose:
    """The whole pose mirrored across the rig's plane (Flip Pose).

    Each joint takes its counterpart's rotation, reflected (a joint on the plane its own),
    and its counterpart's bone length factor; the root translation is reflected.  On a rig
    whose rest pose is symmetric, every joint lands on the mirror image of its counterpart's
    place in ``pose``; mirroring twice gives ``pose`` back.

    Parameters
    ----------
    rig : Rig
    pose : Pose
    symmetry : Symmetry, optional
        Default: :func:`rig_symmetry` of the rig.

    Returns
    -------
    Pose
    """
    sym = _symmetry_of(rig, symmetry)
    src = sym.counterpart(rig.n_joints)
    dst = np.arange(rig.n_joints, dtype=np.int64)
    quats = _mirrored_rotations(rig, sym, pose.rotations, src, dst)
    return Pose(quats, sym.reflection @ pose.translation, pose.stretch[src])


def copy_pose_to_other_side(
    rig: Rig, pose: Pose, joints: Iterable[int], symmetry: Symmetry | None = None
) -> Pose:
    """Mirror the rotations (and bone length factors) of the chosen joints onto their pairs.

    Parameters
    ----------
    rig : Rig
    pose : Pose
    joints : iterable of int
        The selected joints; those on the plane or unpaired are skipped.  When both joints of
        a pair are chosen, each takes the other's mirrored rotation from ``pose``.
    symmetry : Symmetry, optional
        Default: :func:`rig_symmetry` of the rig.

    Returns
    -------
    Pose
        Only the counterparts of the chosen joints change.
    """
    sym = _symmetry_of(rig, symmetry)
    other = sym.counterpart(rig.n_joints)
    src = np.asarray(sorted({int(j) for j in joints}), dtype=np.int64)
    src = src[other[src] != src]
    if not src.size:
        logger.debug("copy to the other side: no paired joint chosen")
        return pose
    dst = other[src]
    quats = pose.rotations.copy()
    quats[dst] = _mirrored_rotations(rig, sym, pose.rotations, src, dst)
    stretch = pose.stretch.copy()
    stretch[dst] = pose.stretch[src]
    return Pose(quats, pose.translation, stretch)
