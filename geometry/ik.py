"""Inverse kinematics: turn a chain of joints so that its end reaches a target.

A chain is the run of joints from a start joint down to an end effector, each the parent of the
next (:func:`chain_to`); by default it starts where the end's limb starts (:func:`limb_start`,
the same limbs as :func:`geometry.sketch.limb_chains`), so solving an arm never turns the chest
or the other arm.  Two solvers place the chain's joints:

- :func:`two_bone_ik`, analytic (law of cosines), for an arm or a leg: the elbow or knee bends
  in the plane through the limb's start, the target and a pole target, towards the pole;
- :func:`fabrik_ik`, iterative (FABRIK: Aristidou and Lasenby 2011, "FABRIK: A fast, iterative
  solver for the Inverse Kinematics problem"), for longer chains (spines, tails, tentacles).

Both keep the chain's start where it is and its bone lengths; a target out of reach straightens
the chain towards it, or with ``stretch=True`` lengthens its bones (:attr:`geometry.rig.Pose.
stretch`) so that it is reached.  The new joint positions become rotations by turning each
bone with the minimal rotation from its old to its new direction (no twist about the bone, as
:func:`geometry.bones.pose_from_chain_positions`), all bones at once: only the joints of the
chain change their rotations.

Pins hold joints in place while the rest of the pose is edited (feet while the hips move):
:func:`pins_from_pose` records where pinned joints are, :func:`hold_pins` re-solves the chain
ending at each of them after any edit.

Every function takes a :class:`geometry.rig.Rig` and a :class:`geometry.rig.Pose` and returns a
new pose; none keeps state.  A viewport drag calls :func:`solve_ik` (which picks the solver) per
mouse move with the pose at the drag's start, the dragged point as target and, for a pole
gizmo, a pole that starts at :func:`pole_position`; then :func:`hold_pins` if joints are pinned.

References
----------
Chen, Wu, Lin, Su (2009), section III-B: a limb's rotations from the change of its bones'
directions.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from geometry.errors import GeometryError
from geometry.rig import (
    STRETCH_RANGE,
    Pose,
    Rig,
    ancestor_frames,
    forward_kinematics,
    quat_multiply,
)
from geometry.types import FloatArray, IntArray

logger = logging.getLogger(__name__)

#: Default FABRIK tolerance: the end's distance to a reachable target, over the chain's length.
TOLERANCE = 1e-6
#: Default FABRIK iteration limit (a reachable target usually needs a few dozen at most).
MAX_ITERATIONS = 200
#: Tolerance of :func:`hold_pins` (over the chain's length): pinned joints stay put.
PIN_TOLERANCE = 1e-10
#: Bones shorter than this fraction of the chain's length have no direction to turn.
_DEGENERATE = 1e-12


def limb_start(rig: Rig, joint: int) -> int:
    """The first joint of ``joint``'s limb: walking up from it, the last joint before a
    branching joint (one with several children) or a root.

    Parameters
    ----------
    rig : Rig
    joint : int

    Returns
    -------
    int
        A root, or a child of a branching joint; ``joint`` itself when its parent branches.
        The chain from it to ``joint`` is a piece of one of :func:`geometry.sketch.limb_chains`.
    """
    _check_joint(rig, joint)
    counts = np.bincount(rig.parents[rig.parents >= 0], minlength=rig.n_joints)
    k = int(joint)
    while rig.parents[k] >= 0 and counts[rig.parents[k]] == 1:
        k = int(rig.parents[k])
    return k


def chain_to(rig: Rig, end: int, start: int | None = None) -> IntArray:
    """Joints from ``start`` down to ``end``, each the parent of the next.

    Parameters
    ----------
    rig : Rig
    end : int
        The end effector.
    start : int, optional
        An ancestor of ``end`` (default: :func:`limb_start` of ``end``).

    Returns
    -------
    (k,) int64
        ``start`` first, ``end`` last.

    Raises
    ------
    GeometryError
        If ``start`` is not ``end`` or one of its ancestors.
    """
    _check_joint(rig, end)
    first = limb_start(rig, end) if start is None else int(start)
    _check_joint(rig, first)
    chain = [int(end)]
    while chain[-1] != first:
        p = int(rig.parents[chain[-1]])
        if p < 0:
            raise GeometryError(
                f"joint {rig.names[first]!r} is not an ancestor of {rig.names[end]!r}"
            )
        chain.append(p)
    return np.asarray(chain[::-1], dtype=np.int64)


def two_bone_ik(
    rig: Rig,
    pose: Pose,
    end: int,
    target: FloatArray,
    *,
    pole: FloatArray | None = None,
    stretch: bool = False,
    end_rotation: FloatArray | None = None,
) -> Pose:
    """Turn the two bones above ``end`` (upper arm and forearm, thigh and shin) to reach a target.

    The chain is ``end``'s grandparent ``a`` (shoulder, hip), its parent ``b`` (elbow, knee) and
    ``end`` ``c``; ``a`` stays where it is, ``c`` goes to the target and ``b`` lies in the plane
    through ``a``, the target and ``pole``, on the pole's side of the line from ``a`` to the
    target.

    Parameters
    ----------
    rig : Rig
    pose : Pose
    end : int
        The end effector (a wrist, an ankle); it needs a parent and a grandparent.
    target : (3,) float64
        World position for ``end``.
    pole : (3,) float64, optional
        World point the middle joint bends towards.  Default: the middle joint's side now (the
        current bend plane); for a straight limb, its rest side.
    stretch : bool
        A target beyond the limb's length: ``False`` straightens the limb towards it,
        ``True`` scales both bones' length factors by the same amount to reach it (within
        :data:`geometry.rig.STRETCH_RANGE`).
    end_rotation : (3, 3) float64, optional
        World rotation ``end`` keeps (its rotation changes to undo the turn of its parent);
        default: ``end``'s local rotation is kept and it turns with the forearm.

    Returns
    -------
    Pose
        Only ``a`` and ``b`` (and ``end`` with ``end_rotation``) change rotation; with
        ``stretch``, the length factors of ``b`` and ``end``.

    Raises
    ------
    GeometryError
        If ``end`` has no grandparent.
    """
    chain, world = _two_bones(rig, pose, end)
    p = world[:, :3, 3]
    t = _point(target, "target")
    lengths = np.linalg.norm(np.diff(p, axis=0), axis=1)
    factors = pose.stretch[chain[1:]].copy()
    axis = t - p[0]
    d = float(np.linalg.norm(axis))
    if stretch and d > lengths.sum() > 0:
        k = _stretch_factor(d / lengths.sum(), factors)
        factors *= k
        lengths *= k
    l1, l2 = float(lengths[0]), float(lengths[1])
    u = axis / d if d > _DEGENERATE * (l1 + l2) else _unit(p[2] - p[0], world[1, :3, 0])
    v = _bend_direction(rig, chain, p, u, world, pole)
    reach = min(max(d, abs(l1 - l2)), l1 + l2)
    if reach != d:
        logger.debug("two-bone IK: target %.6g from the limb's start, reach %.6g..%.6g",
                     d, abs(l1 - l2), l1 + l2)
    cos_a = 1.0 if l1 * reach == 0 else (l1 * l1 + reach * reach - l2 * l2) / (2 * l1 * reach)
    cos_a = min(max(cos_a, -1.0), 1.0)
    new = np.stack([p[0], p[0] + l1 * (cos_a * u + math.sqrt(1 - cos_a * cos_a) * v),
                    p[0] + reach * u])
    return _pose_from_positions(rig, pose, world, chain, new, factors, end_rotation)


def pole_position(rig: Rig, pose: Pose, end: int, *, distance: float | None = None) -> FloatArray:
    """Where a pole target for :func:`two_bone_ik` of ``end`` starts: off the middle joint
    (elbow, knee) on the side it bends to now (for a straight limb, its rest side).

    A viewport's pole gizmo can start here; passed back as ``pole`` it keeps the limb's bend.

    Parameters
    ----------
    rig : Rig
    pose : Pose
    end : int
        The end effector of the two bones.
    distance : float, optional
        From the middle joint (default: the two bones' length).

    Returns
    -------
    (3,) float64
        World point.
    """
    chain, world = _two_bones(rig, pose, end)
    p = world[:, :3, 3]
    length = float(np.linalg.norm(p[1] - p[0]) + np.linalg.norm(p[2] - p[1]))
    u = _unit(p[2] - p[0], world[1, :3, 0])
    v = _bend_direction(rig, chain, p, u, world, None)
    return p[1] + (length if distance is None else float(distance)) * v


def fabrik_ik(
    rig: Rig,
    pose: Pose,
    end: int,
    target: FloatArray,
    *,
    start: int | None = None,
    pole: FloatArray | None = None,
    stretch: bool = False,
    tolerance: float = TOLERANCE,
    max_iterations: int = MAX_ITERATIONS,
    end_rotation: FloatArray | None = None,
) -> Pose:
    """Turn a chain of any length so that its end reaches a target (FABRIK).

    The chain (:func:`chain_to`) starts from its current shape, so it bends the way it bends
    now; its start joint stays where it is.

    Parameters
    ----------
    rig : Rig
    pose : Pose
    end : int
        The end effector (a tail's tip).
    target : (3,) float64
        World position for ``end``.
    start : int, optional
        First joint of the chain, an ancestor of ``end`` (default: :func:`limb_start`).
    pole : (3,) float64, optional
        World point the chain bends towards: the solved chain is turned about the line from its
        start to its end so that its inner joints lean, on average, towards the pole.
    stretch : bool
        A target beyond the chain's length: ``False`` lays the chain straight towards it,
        ``True`` scales all its bones' length factors by the same amount to reach it.
    tolerance : float
        Distance of the end to a reachable target, as a fraction of the chain's length.
    max_iterations : int
        FABRIK passes (each one backward and one forward) at most.
    end_rotation : (3, 3) float64, optional
        World rotation ``end`` keeps (default: its local rotation is kept).

    Returns
    -------
    Pose
        Only the chain's joints change rotation (its end only with ``end_rotation``); with
        ``stretch``, only the length factors of the chain's bones.

    Raises
    ------
    GeometryError
        If the chain has no bone (``end`` starts its limb and ``start`` is not given).
    """
    chain = chain_to(rig, end, start)
    if chain.size < 2:
        raise GeometryError(
            f"joint {rig.names[end]!r} starts its limb: choose a start joint above it"
        )
    world = ancestor_frames(rig, pose, end)[1][-chain.size:]
    p = world[:, :3, 3]
    t = _point(target, "target")
    lengths = np.linalg.norm(np.diff(p, axis=0), axis=1)
    factors = pose.stretch[chain[1:]].copy()
    total = float(lengths.sum())
    d = float(np.linalg.norm(t - p[0]))
    if stretch and d > total > 0:
        k = _stretch_factor(d / total, factors)
        factors *= k
        lengths *= k
        total *= k
    if d >= total:
        u = (t - p[0]) / d if d > 0 else _unit(p[-1] - p[0], world[0, :3, 1])
        new = p[0] + np.concatenate([[0.0], np.cumsum(lengths)])[:, None] * u
    else:
        new = _fabrik(p, lengths, t, tolerance * total, max_iterations)
    if pole is not None and chain.size > 2:
        new = _towards_pole(new, _point(pole, "pole"))
    return _pose_from_positions(rig, pose, world, chain, new, factors, end_rotation)


def solve_ik(
    rig: Rig,
    pose: Pose,
    end: int,
    target: FloatArray,
    *,
    start: int | None = None,
    pole: FloatArray | None = None,
    stretch: bool = False,
    tolerance: float = TOLERANCE,
    end_rotation: FloatArray | None = None,
) -> Pose:
    """Reach a target with the chain from ``start`` (default :func:`limb_start`) to ``end``:
    :func:`two_bone_ik` when the chain has two bones, :func:`fabrik_ik` otherwise.

    Parameters and returns as :func:`fabrik_ik` (``tolerance`` is FABRIK's).
    """
    chain = chain_to(rig, end, start)
    if chain.size == 3:
        return two_bone_ik(rig, pose, end, target, pole=pole, stretch=stretch,
                           end_rotation=end_rotation)
    return fabrik_ik(rig, pose, end, target, start=int(chain[0]), pole=pole, stretch=stretch,
                     tolerance=tolerance, end_rotation=end_rotation)


@dataclass(frozen=True, eq=False)
class Pin:
    """A joint held in place.

    Attributes
    ----------
    joint : int
    position : (3,) float64
        World position the joint keeps.
    rotation : (3, 3) float64 or None
        World rotation the joint keeps (a planted foot does not turn); None: it follows its
        parent bone.
    """

    joint: int
    position: FloatArray
    rotation: FloatArray | None = None


def pins_from_pose(
    rig: Rig, pose: Pose, joints: Iterable[int], *, keep_rotation: bool = True
) -> tuple[Pin, ...]:
    """Pins holding ``joints`` where they are in ``pose`` (before an edit).

    Parameters
    ----------
    rig : Rig
    pose : Pose
    joints : iterable of int
    keep_rotation : bool
        Also keep their world rotations.

    Returns
    -------
    tuple of Pin
        In joint order (parents before children).
    """
    world = forward_kinematics(rig, pose)
    out = []
    for j in sorted({int(j) for j in joints}):
        _check_joint(rig, j)
        rot = world[j, :3, :3].copy() if keep_rotation else None
        out.append(Pin(j, world[j, :3, 3].copy(), rot))
    return tuple(out)


def hold_pins(rig: Rig, pose: Pose, pins: Sequence[Pin], *, stretch: bool = False) -> Pose:
    """Re-solve the chain ending at each pinned joint so that it is back where it was pinned.

    Call it after any edit of the pose (a root translation, a spine rotation, an IK drag of
    another limb).  Each pin's chain runs from its limb's start (:func:`limb_start`), or from
    below the nearest pinned joint above it, down to the pin, and is solved by
    :func:`solve_ik` with the pin's position as target, its current bend kept; a pinned root
    is held by the root translation.  A pin whose limb starts at it (nothing above it to turn)
    is left as it is, and a pin out of reach (hips pulled too far) ends as close as the
    straightened chain allows (or stretched, with ``stretch``).

    Parameters
    ----------
    rig : Rig
    pose : Pose
        The edited pose.
    pins : sequence of Pin
    stretch : bool
        Lengthen bones to hold pins out of reach.

    Returns
    -------
    Pose
    """
    pinned = {p.joint for p in pins}
    for pin in sorted(pins, key=lambda p: p.joint):
        j = pin.joint
        _check_joint(rig, j)
        if rig.parents[j] < 0:
            frame = ancestor_frames(rig, pose, j)[1][-1]
            pose = Pose(pose.rotations, pose.translation + pin.position - frame[:3, 3],
                        pose.stretch)
            if pin.rotation is not None:
                pose = _with_world_rotation(pose, frame, j, pin.rotation)
            continue
        chain = chain_to(rig, j)
        above = [i for i, k in enumerate(chain[:-1]) if int(k) in pinned]
        if above:
            chain = chain[above[-1] + 1:]
        if chain.size < 2:
            if pin.rotation is not None:
                pose = _with_world_rotation(pose, ancestor_frames(rig, pose, j)[1][-1], j,
                                            pin.rotation)
            logger.debug("pin %s starts its limb: nothing above it to turn", rig.names[j])
            continue
        pose = solve_ik(rig, pose, j, pin.position, start=int(chain[0]), stretch=stretch,
                        tolerance=PIN_TOLERANCE, end_rotation=pin.rotation)
    return pose


# -- helpers --------------------------------------------------------------------------------


def _check_joint(rig: Rig, joint: int) -> None:
    if not 0 <= int(joint) < rig.n_joints:
        raise GeometryError(f"joint index {joint} is outside the rig ({rig.n_joints} joints)")


def _two_bones(rig: Rig, pose: Pose, end: int) -> tuple[IntArray, FloatArray]:
    """``end``'s grandparent, parent and itself, and their ``(3, 4, 4)`` world frames."""
    _check_joint(rig, end)
    b = int(rig.parents[end])
    a = int(rig.parents[b]) if b >= 0 else -1
    if a < 0:
        raise GeometryError(f"joint {rig.names[end]!r} needs two bones above it for two-bone IK")
    return (np.array([a, b, int(end)], dtype=np.int64),
            ancestor_frames(rig, pose, end)[1][-3:])


def _point(value: FloatArray, what: str) -> FloatArray:
    p = np.asarray(value, dtype=np.float64).reshape(-1)
    if p.shape != (3,) or not np.all(np.isfinite(p)):
        raise GeometryError(f"the IK {what} must be a finite 3D point, got {value!r}")
    return p


def _unit(v: FloatArray, fallback: FloatArray) -> FloatArray:
    n = float(np.linalg.norm(v))
    return v / n if n > 0 else fallback / np.linalg.norm(fallback)


def _stretch_factor(k: float, factors: FloatArray) -> float:
    """``k`` limited so that every ``factors * k`` stays within :data:`STRETCH_RANGE`."""
    lo, hi = STRETCH_RANGE
    limit = float(hi / factors.max())
    if k > limit:
        logger.warning("IK stretch of %.3gx kept to %.3gx (length factors at most %g)",
                       k, limit, hi)
    return min(max(k, float(lo / factors.min())), limit)


def _bend_direction(rig: Rig, chain: IntArray, p: FloatArray, u: FloatArray,
                    world: FloatArray, pole: FloatArray | None) -> FloatArray:
    """Unit vector perpendicular to ``u`` on the side the middle joint of the ``(3,)`` chain
    (world frames ``(3, 4, 4)``) bends to: the pole's, else the middle joint's now, else its
    rest side (turned with the joint), else one of the joint's axes."""
    mid = world[1, :3, :3]
    candidates = [] if pole is None else [_point(pole, "pole") - p[0]]
    candidates.append(p[1] - p[0])
    rest = rig.positions[chain]
    turn = mid @ rig.rest_frames[chain[1], :3, :3].T
    candidates += [turn @ (rest[1] - 0.5 * (rest[0] + rest[2])), mid[:, 0], mid[:, 2]]
    scale = float(np.linalg.norm(p[1] - p[0]) + np.linalg.norm(p[2] - p[1]))
    for c in candidates:
        perp = c - (c @ u) * u
        n = float(np.linalg.norm(perp))
        if n > 1e-9 * max(scale, float(np.linalg.norm(c))):
            return perp / n
    fallback = np.cross(u, [1.0, 0.0, 0.0] if abs(u[0]) < 0.9 else [0.0, 1.0, 0.0])
    return fallback / np.linalg.norm(fallback)


def _fabrik(p: FloatArray, lengths: FloatArray, target: FloatArray, tol: float,
            max_iterations: int) -> FloatArray:
    """FABRIK passes on ``(n, 3)`` joint positions until the end is within ``tol`` of a
    reachable target; the first joint stays.

    The passes are a recurrence along the chain (each joint follows its neighbour), so they run
    on Python floats: for the short chains of a rig that is several times faster than numpy
    calls on 3-vectors.
    """
    pts = [list(map(float, q)) for q in p]
    ls = [float(x) for x in lengths]
    tx, ty, tz = (float(x) for x in target)
    bx, by, bz = pts[0]
    n = len(pts)
    tol2 = tol * tol

    def follow(i: int, j: int, length: float) -> None:
        # place joint i at ``length`` from joint j, on the line towards its old place
        xi, yi, zi = pts[i]
        xj, yj, zj = pts[j]
        dx, dy, dz = xi - xj, yi - yj, zi - zj
        r = math.sqrt(dx * dx + dy * dy + dz * dz)
        s = length / r if r > 0 else 0.0
        pts[i] = [xj + dx * s, yj + dy * s, zj + dz * s]

    for _ in range(max_iterations):
        ex, ey, ez = pts[-1]
        if (ex - tx) ** 2 + (ey - ty) ** 2 + (ez - tz) ** 2 <= tol2:
            break
        pts[-1] = [tx, ty, tz]
        for i in range(n - 2, -1, -1):
            follow(i, i + 1, ls[i])
        pts[0] = [bx, by, bz]
        for i in range(1, n):
            follow(i, i - 1, ls[i - 1])
    else:
        ex, ey, ez = pts[-1]
        logger.debug("FABRIK stopped after %d passes, %.3g from the target", max_iterations,
                     math.sqrt((ex - tx) ** 2 + (ey - ty) ** 2 + (ez - tz) ** 2))
    return np.asarray(pts)


def _towards_pole(p: FloatArray, pole: FloatArray) -> FloatArray:
    """Turn the inner joints of ``(n, 3)`` positions about the line from the first to the last
    so that their mean offset from it points at ``pole`` (ends and lengths stay)."""
    axis = p[-1] - p[0]
    n = float(np.linalg.norm(axis))
    if n == 0:
        return p
    u = axis / n
    rel = p - p[0]
    offsets = rel - np.outer(rel @ u, u)
    lean = offsets[1:-1].sum(axis=0)
    want = (pole - p[0]) - ((pole - p[0]) @ u) * u
    if np.linalg.norm(lean) < 1e-12 * n or np.linalg.norm(want) < 1e-12 * n:
        return p
    angle = math.atan2(float(np.cross(lean, want) @ u), float(lean @ want))
    return p[0] + Rotation.from_rotvec(angle * u).apply(rel)


def _swing(a: FloatArray, b: FloatArray) -> FloatArray:
    """``(k, 4)`` quaternions of the minimal rotations taking unit vectors ``a`` to ``b``, no
    twist about them (as :func:`geometry.bones.minimal_rotation`, in quaternions: the half-way
    form ``(a x b, 1 + a . b)`` normalised, which an IK solve per mouse move can afford)."""
    q = np.concatenate([np.cross(a, b), 1.0 + np.einsum("ij,ij->i", a, b)[:, None]], axis=1)
    anti = q[:, 3] < 1e-12
    if np.any(anti):  # half a turn about any axis perpendicular to a
        helper = np.where(np.abs(a[anti, :1]) < 0.9, [[1.0, 0, 0]], [[0, 1.0, 0]])
        q[anti] = np.concatenate([np.cross(a[anti], helper), np.zeros((int(anti.sum()), 1))],
                                 axis=1)
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def _pose_from_positions(
    rig: Rig,
    pose: Pose,
    world: FloatArray,
    chain: IntArray,
    new: FloatArray,
    factors: FloatArray,
    end_rotation: FloatArray | None,
) -> Pose:
    """The pose whose chain joints are at ``new``, each bone turned by the minimal rotation.

    With ``W_i`` joint ``i``'s world rotation (``world``: the chain's ``(k, 4, 4)`` frames) and
    ``S_i`` the minimal rotation of its bone's direction, its new world rotation is
    ``S_i W_i``; since ``W_i = W_parent L_i R_i`` (the rest offset ``L_i``), its new local
    rotation is ``R_i W_i^T (S_parent^T S_i) W_i`` (``S_parent = I`` for the chain's start), all
    bones at once.  In quaternions the conjugation by ``W_i`` turns the vector part of
    ``S_parent^T S_i`` by ``W_i^T``.  The end joint's new world rotation is ``end_rotation`` if
    given, else it follows its parent (its local rotation is kept).
    """
    w = world[:, :3, :3]
    old = np.diff(world[:, :3, 3], axis=0)
    dirs = np.diff(new, axis=0)
    n_old = np.linalg.norm(old, axis=1)
    n_new = np.linalg.norm(dirs, axis=1)
    scale = float(n_new.sum()) or 1.0
    ok = (n_old > _DEGENERATE * scale) & (n_new > _DEGENERATE * scale)
    swing = np.zeros((chain.size, 4))
    swing[:, 3] = 1.0
    if np.any(ok):
        swing[:-1][ok] = _swing(old[ok] / n_old[ok, None], dirs[ok] / n_new[ok, None])
    if end_rotation is not None:
        # S_end chosen so that S_end W_end = end_rotation
        swing[-1] = Rotation.from_matrix(np.asarray(end_rotation, dtype=np.float64)
                                         @ w[-1].T).as_quat()
    else:
        swing[-1] = swing[-2]
    parent = np.concatenate([[[0.0, 0.0, 0.0, 1.0]], swing[:-1]])
    relative = quat_multiply(parent * [-1.0, -1.0, -1.0, 1.0], swing)
    change = np.concatenate([(np.swapaxes(w, 1, 2) @ relative[:, :3, None])[:, :, 0],
                             relative[:, 3:]], axis=1)
    quats = pose.rotations.copy()
    quats[chain] = quat_multiply(quats[chain], change)
    stretch = pose.stretch.copy()
    stretch[chain[1:]] = factors
    return Pose(quats, pose.translation, stretch)


def _with_world_rotation(pose: Pose, frame: FloatArray, joint: int,
                         rotation: FloatArray) -> Pose:
    """``pose`` with joint ``joint``'s local rotation set so that its world rotation is
    ``rotation`` (its ``(4, 4)`` world frame now ``frame``)."""
    w = frame[:3, :3]
    change = w.T @ np.asarray(rotation, dtype=np.float64)
    q = quat_multiply(pose.rotations[joint], Rotation.from_matrix(change).as_quat())
    return pose.with_rotation(joint, q)
