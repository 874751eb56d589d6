"""Retargeting motion (BVH, glTF clips) from one skeleton onto another.

Correspondence is found from the rest poses alone, by topology and limb direction: the hips
(first joint below the root that branches into legs and spine), the chest (where the spine
branches into neck and arms), the end-effector chains (legs, arms, hands, neck/head), their side
(sign along the lateral axis) and the body frame (up = hips to chest, forward = the feet).  Along
each chain, target bones are matched to the source bone they overlap most in normalized arc
length.  Skeletons that are not bipeds by these rules (a quadruped, a dinosaur with a tail,
a fish) are matched another way: their leaves (feet, head, tail, ears, fins) pair up by where
their tips lie in the body's box and where their branches point, both skeletons taken in one
frame: the motion's as it is (glTF and BVH: y up, facing +z), the character's turned from its
orientation (the document's :class:`geometry.orientation.Orientation`) into it, and every bone
along the matched hub-to-leaf paths takes the source bone it overlaps most in arc length.  The
result is a plain ``{target joint: source joint or None}`` dict the user can edit.

Rotations are transferred as world-space rotation deltas from the rest pose.  In the default
``"rest"`` mode each mapped joint's delta is expressed relative to its rest direction (conjugated
by the rotation that aligns the target's rest bone with the source's), so the source's rest pose
gives exactly the target's rest pose and every mapped limb turns by the same angle about the
corresponding axis.  ``"direction"`` mode instead makes mapped limbs point where the source's do
(the target takes on the source's rest pose too).

References
----------
Chen, Wu, Lin, Su (2009), section III-C ("each skeleton can be assigned a motion data").
Gleicher (1998), "Retargetting motion to new characters".
"""

from __future__ import annotations

import logging
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace

import numpy as np
from scipy.spatial.transform import Rotation

from geometry.animation import Clip
from geometry.errors import DualPoseError
from geometry.orientation import Orientation
from geometry.polyline import arc_fractions
from geometry.rig import Pose, Rig, forward_kinematics, local_rest_transforms
from geometry.types import FloatArray, IntArray

logger = logging.getLogger(__name__)

MODES = ("rest", "direction")


class RetargetError(DualPoseError):
    """Two skeletons could not be put in correspondence, or a mapping is invalid."""


# --------------------------------------------------------------------------- landmarks


@dataclass(frozen=True)
class _Landmarks:
    hips: int
    chest: int
    frame: FloatArray  # (3, 3) columns: left, up, forward
    leg_height: float
    segments: dict[str, tuple[list[int], FloatArray]]  # name -> (joints on path, node positions)
    keys: dict[str, int]  # key joint per name ("hips", "chest", "wrist_l", ...)


def _children(rig: Rig) -> list[list[int]]:
    ch: list[list[int]] = [[] for _ in range(rig.n_joints)]
    for j, p in enumerate(rig.parents):
        if p >= 0:
            ch[int(p)].append(j)
    return ch


def _subtree_sizes(rig: Rig) -> IntArray:
    size = np.ones(rig.n_joints, dtype=np.int64)
    for j in range(rig.n_joints - 1, -1, -1):
        if rig.parents[j] >= 0:
            size[rig.parents[j]] += size[j]
    return size


def _tip_points(rig: Rig, end_sites: FloatArray | None) -> FloatArray:
    """Tip position of every joint's own bone end for leaves (end site or the joint itself)."""
    tips = rig.positions
    if end_sites is not None:
        es = np.asarray(end_sites, dtype=np.float64)
        ok = np.all(np.isfinite(es), axis=1)
        tips = tips.copy()
        tips[ok] = tips[ok] + es[ok]
    return tips


def _farthest_leaf(rig: Rig, children: list[list[int]], start: int, origin: FloatArray,
                   tips: FloatArray) -> int:
    stack, best, best_d = [start], start, -1.0
    while stack:
        j = stack.pop()
        if not children[j]:
            d = float(np.linalg.norm(tips[j] - origin))
            if d > best_d:
                best, best_d = j, d
        stack.extend(children[j])
    return best


def _path(rig: Rig, a: int, b: int) -> list[int]:
    """Joints from ``a`` down to its descendant ``b``, both included."""
    out = [b]
    while out[-1] != a:
        p = int(rig.parents[out[-1]])
        if p < 0:
            raise RetargetError("internal: joint is not below the segment start")
        out.append(p)
    return out[::-1]


def _hub(rig: Rig, children: list[list[int]], size: IntArray) -> int:
    """The first joint below the (largest) root that branches (a leaf if none does)."""
    roots = rig.roots
    j = int(roots[np.argmax(size[roots])])
    while len(children[j]) == 1:
        j = children[j][0]
    return j


def _landmarks(rig: Rig, end_sites: FloatArray | None, what: str) -> _Landmarks:
    children = _children(rig)
    size = _subtree_sizes(rig)
    pos = rig.positions
    tips = _tip_points(rig, end_sites)
    j = _hub(rig, children, size)
    if len(children[j]) < 3:
        raise RetargetError(
            f"the {what} skeleton has no hips (a joint branching into two legs and a spine): "
            "automatic correspondence needs a biped; map the joints by hand")
    hips = j
    by_size = sorted(children[hips], key=lambda c: -size[c])
    spine_child, legs = by_size[0], by_size[1:3]
    j = spine_child
    while len(children[j]) < 3:
        if not children[j]:
            raise RetargetError(f"the {what} skeleton's spine does not branch into neck and "
                                "arms: map the joints by hand")
        j = max(children[j], key=lambda c: size[c])
    chest = j
    up = pos[chest] - pos[hips]
    if np.linalg.norm(up) < 1e-12:
        raise RetargetError(f"the {what} skeleton's hips and chest coincide")
    up /= np.linalg.norm(up)
    branch_tip = {c: _farthest_leaf(rig, children, c, pos[chest], tips) for c in children[chest]}
    neck = max(children[chest], key=lambda c: float(np.dot(tips[branch_tip[c]] - pos[chest],
                                                           up)))
    arms = sorted((c for c in children[chest] if c != neck), key=lambda c: -size[c])[:2]
    if len(arms) < 2:
        raise RetargetError(f"the {what} skeleton has fewer than two arms")
    leg_tip = {c: _farthest_leaf(rig, children, c, pos[hips], tips) for c in legs}
    fwd = np.zeros(3)
    for c in legs:
        path = _path(rig, hips, leg_tip[c])
        ankle = path[-3] if len(path) >= 3 else path[0]
        d = tips[leg_tip[c]] - pos[ankle]
        fwd += d - np.dot(d, up) * up
    arm_tip = {c: _farthest_leaf(rig, children, c, pos[chest], tips) for c in arms}
    lateral = tips[arm_tip[arms[0]]] - tips[arm_tip[arms[1]]]
    lateral -= np.dot(lateral, up) * up
    if np.linalg.norm(fwd) < 1e-9 * max(np.linalg.norm(lateral), 1e-12):
        fwd = np.cross(lateral, up)  # flat feet: any consistent choice (the sides may swap)
        logger.warning("%s skeleton: feet give no forward direction", what)
    fwd /= np.linalg.norm(fwd)
    left = np.cross(up, fwd)
    left /= np.linalg.norm(left)
    fwd = np.cross(left, up)
    frame = np.stack([left, up, fwd], axis=1)

    def side(point: FloatArray, base: FloatArray) -> str:
        return "l" if np.dot(point - base, left) > 0 else "r"

    segments: dict[str, tuple[list[int], FloatArray]] = {}
    keys = {"hips": hips, "chest": chest}

    def add(name: str, start: int, end: int, with_tip: bool) -> None:
        joints = _path(rig, start, end)
        nodes = [pos[k] for k in joints]
        if with_tip and not np.allclose(tips[end], pos[end]):
            nodes.append(tips[end])
        segments[name] = (joints, np.array(nodes))

    add("spine", hips, chest, False)
    add("neck", chest, _farthest_leaf(rig, children, neck, pos[chest], tips), True)
    for c in legs:
        add(f"leg_{side(tips[leg_tip[c]], pos[hips])}", hips, leg_tip[c], True)
    for c in arms:
        s = side(tips[arm_tip[c]], pos[chest])
        path = _path(rig, chest, arm_tip[c])
        wrist = next((k for k in path[1:-1] if len(children[k]) >= 2), None)
        if wrist is None:
            add(f"arm_{s}", chest, arm_tip[c], True)
        else:
            keys[f"wrist_{s}"] = wrist
            add(f"arm_{s}", chest, wrist, False)
            add(f"hand_{s}", wrist, arm_tip[c], True)
    if sorted(k for k in segments if k.startswith("leg")) != ["leg_l", "leg_r"] or sorted(
            k for k in segments if k.startswith("arm")) != ["arm_l", "arm_r"]:
        raise RetargetError(f"the {what} skeleton's limbs are not one left and one right of "
                            "each kind: map the joints by hand")
    leg_height = float(np.mean([np.dot(pos[hips] - tips[leg_tip[c]], up) for c in legs]))
    return _Landmarks(hips, chest, frame, max(leg_height, 1e-12), segments, keys)


def _map_segment(mapping: dict[str, str | None], source: Rig, target: Rig,
                 tseg: tuple[list[int], FloatArray], sseg: tuple[list[int], FloatArray]) -> None:
    """Map the bones of a target segment onto the source bones they overlap most, in
    normalized arc length (the segment's first joint is a key joint, mapped elsewhere)."""
    tjoints, tnodes = tseg
    sjoints, snodes = sseg
    tp, sp_ = arc_fractions(tnodes), arc_fractions(snodes)
    for k in range(1, min(len(tjoints), len(tp) - 1)):
        j = tjoints[k]
        if mapping[target.names[j]] is not None:
            continue
        a, b = tp[k], tp[k + 1]
        best, best_overlap = None, 0.0
        for m in range(1, min(len(sjoints), len(sp_) - 1)):
            lo, hi = max(a, sp_[m]), min(b, sp_[m + 1])
            if hi - lo > best_overlap:
                best, best_overlap = sjoints[m], hi - lo
        # A bone must share at least half of itself (or of the source bone) to take its
        # motion; tiny helper bones stay unmapped and follow their parent.
        if best is not None and best_overlap >= 0.5 * min(
                b - a, float(np.diff(sp_)[sjoints.index(best)])):
            mapping[target.names[j]] = source.names[best]


@dataclass(frozen=True)
class _Body:
    hub: int  # the first joint below the root that branches
    size: float  # bounding-box diagonal of joints and tips
    leaves: list[int]
    paths: list[list[int]]  # hub ... leaf, per leaf
    nodes: list[FloatArray]  # positions along each path, plus the leaf's tip
    tip: FloatArray  # (L, 3) leaf tips relative to the box centre, in body sizes
    direction: FloatArray  # (L, 3) unit: from where the leaf's branch leaves to its tip


def _body(rig: Rig, end_sites: FloatArray | None, frame: FloatArray | None = None) -> _Body:
    """The hub, the size and every leaf's path of a skeleton in its rest pose, in the
    coordinates of ``frame``'s columns (left, up, forward; default: the world's)."""
    children = _children(rig)
    pos = rig.positions
    tips = _tip_points(rig, end_sites)
    if frame is not None:
        pos, tips = pos @ frame, tips @ frame
    hub = _hub(rig, children, _subtree_sizes(rig))
    every = np.vstack([pos, tips])
    body = max(float(np.linalg.norm(np.ptp(every, axis=0))), 1e-12)
    centre = (every.min(axis=0) + every.max(axis=0)) / 2.0
    leaves, paths, nodes, tip, direction = [], [], [], [], []
    stack = [hub]
    while stack:
        j = stack.pop()
        stack.extend(children[j])
        if children[j] or j == hub:
            continue
        path = _path(rig, hub, j)
        pts = [pos[k] for k in path]
        if not np.allclose(tips[j], pos[j]):
            pts.append(tips[j])
        # The branch this leaf hangs on starts at its last ancestor with other children
        # (zero-length joints on a node count as one place).
        start = len(path) - 1
        while start > 0 and (len(children[path[start - 1]]) == 1 or np.allclose(
                pos[path[start - 1]], pos[path[start]])):
            start -= 1
        d = pts[-1] - pos[path[max(start - 1, 0)]]
        if np.linalg.norm(d) < 1e-9 * body:
            continue
        leaves.append(j)
        paths.append(path)
        nodes.append(np.array(pts))
        tip.append((pts[-1] - centre) / body)
        direction.append(d / np.linalg.norm(d))
    return _Body(hub, body, leaves, paths, nodes, np.array(tip).reshape(-1, 3),
                 np.array(direction).reshape(-1, 3))


def _generic_correspondence(source: Rig, target: Rig, source_end_sites: FloatArray | None,
                            target_orientation: Orientation) -> dict[str, str | None]:
    """Match the skeletons' leaves (feet, head, tail, ears) by where their tips are and where
    their branches point, both skeletons in the motion's frame (the target turned from its
    orientation); then map every bone along the matched hub-to-leaf paths by arc length (any
    animal, not only bipeds)."""
    from scipy.optimize import linear_sum_assignment

    bs = _body(source, source_end_sites)
    bt = _body(target, None, target_orientation.frame())
    mapping: dict[str, str | None] = dict.fromkeys(target.names)
    mapping[target.names[bt.hub]] = source.names[bs.hub]
    if not bs.leaves or not bt.leaves:
        raise RetargetError("the skeletons have no limbs to match: map the joints by hand")
    place = np.linalg.norm(bt.tip[:, None] - bs.tip[None], axis=2)
    turn = 1.0 - bt.direction @ bs.direction.T
    cost = np.where((place < 0.25) & (turn < 0.8), place + 0.25 * turn, 1e6)
    rows, cols = linear_sum_assignment(cost)
    pairs = [(i, k) for i, k in zip(rows, cols, strict=True) if cost[i, k] < 1e6]
    if not pairs:
        raise RetargetError("no limb of the character lies like a limb of the motion's "
                            "skeleton: map the joints by hand")
    # Longest paths first: the spine takes the mapping of the paths that run its full length.
    pairs.sort(key=lambda ik: -len(bt.paths[ik[0]]))
    for i, k in pairs:
        _map_segment(mapping, source, target, (bt.paths[i], bt.nodes[i]),
                     (bs.paths[k], bs.nodes[k]))
    logger.info("retarget: not bipeds; %d of %d character limbs matched by place and direction",
                len(pairs), len(bt.leaves))
    return mapping


def auto_correspondence(
    source: Rig,
    target: Rig,
    *,
    source_end_sites: FloatArray | None = None,
    target_orientation: Orientation | None = None,
) -> dict[str, str | None]:
    """Match the joints of ``target`` to those of ``source`` from their rest poses.

    Parameters
    ----------
    source : Rig
        The motion's skeleton (e.g. :attr:`geometry.io.bvh.BvhMotion.rig`).
    target : Rig
        The character's rig.
    source_end_sites : (J_source, 3) float64, optional
        End Site offsets of the source's leaves (BVH), the tips of its end bones.
    target_orientation : Orientation, optional
        The character's up axis and facing (default: Y up, facing +Z, as the motion).

    Returns
    -------
    dict
        ``{target joint name: source joint name or None}`` for every target joint, in the
        target's order.  Unmapped joints (fingers, tail, helper joints) follow their parent.

    Raises
    ------
    RetargetError
        When no limb of one skeleton lies like a limb of the other (e.g. a bare chain of bones).

    References
    ----------
    Chen, Wu, Lin, Su (2009), section III-C.
    """
    try:
        ls = _landmarks(source, source_end_sites, "motion")
        lt = _landmarks(target, None, "character")
    except RetargetError as exc:
        logger.info("retarget: %s; matching limbs by direction instead", exc)
        return _generic_correspondence(source, target, source_end_sites,
                                       target_orientation or Orientation())
    mapping: dict[str, str | None] = dict.fromkeys(target.names)
    for key, tj in lt.keys.items():
        if key in ls.keys:
            mapping[target.names[tj]] = source.names[ls.keys[key]]
    for name, (tjoints, tnodes) in lt.segments.items():
        if name in ls.segments:
            _map_segment(mapping, source, target, (tjoints, tnodes), ls.segments[name])
    logger.debug("correspondence: %d of %d target joints mapped",
                 sum(v is not None for v in mapping.values()), target.n_joints)
    return mapping


# --------------------------------------------------------------------------- transfer


@dataclass(frozen=True, eq=False)
class Retargeter:
    """Everything precomputed to retarget poses of ``source`` onto ``target``.

    Build it with :func:`prepare_retarget`; apply it with :func:`retarget_pose`,
    :func:`retarget_clip` or :func:`retarget_keys`.
    """

    source: Rig
    target: Rig
    mapping: dict[str, str | None]
    mode: str
    source_of: IntArray  # (J_target,) source joint index or -1
    align: FloatArray  # (3, 3) source body frame -> target body frame
    offset: FloatArray  # (J_target, 3, 3) C_j: target rest bone -> aligned source rest bone
    scale: float  # target / source leg height, for the root translation
    source_hips: int
    target_rest_rot: FloatArray  # (J_target, 3, 3)
    source_rest_rot: FloatArray  # (J_source, 3, 3)
    target_up: FloatArray  # (3,) the target's up direction in its world frame


def _rot_part(frames: FloatArray) -> FloatArray:
    u, _, vt = np.linalg.svd(frames[..., :3, :3])
    d = np.sign(np.linalg.det(u @ vt))
    u[..., :, 2] *= d[..., None]
    return u @ vt


def _minimal_rotation(a: FloatArray, b: FloatArray) -> FloatArray:
    a = a / np.linalg.norm(a)
    b = b / np.linalg.norm(b)
    axis = np.cross(a, b)
    s, c = np.linalg.norm(axis), float(np.dot(a, b))
    if s < 1e-12:
        if c > 0:
            return np.eye(3)
        perp = np.cross(a, [1.0, 0, 0]) if abs(a[0]) < 0.9 else np.cross(a, [0, 1.0, 0])
        return Rotation.from_rotvec(np.pi * perp / np.linalg.norm(perp)).as_matrix()
    return Rotation.from_rotvec(axis / s * np.arctan2(s, c)).as_matrix()


def prepare_retarget(
    source: Rig,
    target: Rig,
    mapping: Mapping[str, str | None] | None = None,
    *,
    source_end_sites: FloatArray | None = None,
    mode: str = "rest",
    target_orientation: Orientation | None = None,
) -> Retargeter:
    """Precompute the transfer of ``source`` poses onto ``target``.

    Parameters
    ----------
    source, target : Rig
    mapping : dict, optional
        ``{target joint: source joint or None}``; by default :func:`auto_correspondence`.
        Names missing from it are unmapped.
    source_end_sites : (J_source, 3) float64, optional
        BVH End Site offsets (tips of the source's leaf bones).
    mode : {"rest", "direction"}
        ``"rest"``: the source's rest pose maps to the target's rest pose, and each mapped
        joint rotates by the source joint's delta expressed relative to its rest direction.
        ``"direction"``: mapped limbs point along the source's limbs.
    target_orientation : Orientation, optional
        The character's up axis and facing (default: Y up, facing +Z, as the motion).  A
        biped's body frame comes from its own hips, chest and feet; for other skeletons this
        turns the motion into the character's frame and gives its ground.

    Returns
    -------
    Retargeter

    Raises
    ------
    RetargetError
        On an unknown joint name in ``mapping`` or an unknown mode.

    References
    ----------
    Chen, Wu, Lin, Su (2009), section III-C.
    """
    if mode not in MODES:
        raise RetargetError(f"unknown retarget mode {mode!r}: use one of {', '.join(MODES)}")
    orientation = target_orientation or Orientation()
    if mapping is None:
        mapping = auto_correspondence(source, target, source_end_sites=source_end_sites,
                                      target_orientation=orientation)
    unknown_t = [t for t in mapping if t not in target.names]
    unknown_s = [s for s in mapping.values() if s is not None and s not in source.names]
    if unknown_t or unknown_s:
        raise RetargetError(
            "the joint mapping names joints that do not exist: "
            + ", ".join([f"character {n!r}" for n in unknown_t[:3]]
                        + [f"motion {n!r}" for n in unknown_s[:3]]))
    src_index = {n: i for i, n in enumerate(source.names)}
    source_of = np.array([src_index[mapping[n]] if mapping.get(n) is not None else -1
                          for n in target.names], dtype=np.int64)
    try:
        ls = _landmarks(source, source_end_sites, "motion")
        lt = _landmarks(target, None, "character")
        align = lt.frame @ ls.frame.T
        scale = lt.leg_height / ls.leg_height
        source_hips = ls.hips
        # The ground is a world plane: the axis nearest the body's hips-to-chest direction.
        k = int(np.argmax(np.abs(lt.frame[:, 1])))
        up = np.eye(3)[k] * np.sign(lt.frame[k, 1])
    except RetargetError as exc:
        # Not bipeds: the motion (glTF and BVH: y up, facing +z) is turned into the
        # character's orientation, the root motion scaled by body size.
        logger.info("retarget: no biped body frame (%s); the character's orientation (%s) "
                    "turns the motion", exc, orientation.label())
        bs, bt = _body(source, source_end_sites), _body(target, None)
        align, scale, source_hips = orientation.frame(), bt.size / bs.size, bs.hub
        up = orientation.up_vector
    s_tips = _tip_points(source, source_end_sites)
    t_pos, s_pos = target.positions, source.positions
    offset = np.tile(np.eye(3), (target.n_joints, 1, 1))
    children = _children(target)
    s_parent = source.parents
    for j in np.flatnonzero(source_of >= 0):
        s = int(source_of[j])
        # The first mapped joint down each branch, whose source lies below s, pins a direction.
        pairs_t, pairs_s = [], []
        stack = list(children[j])
        while stack:
            k = stack.pop()
            sk = int(source_of[k])
            below = sk >= 0 and _is_descendant(s_parent, sk, s)
            if below:
                u, v = t_pos[k] - t_pos[j], align @ (s_pos[sk] - s_pos[s])
                if np.linalg.norm(u) > 1e-9 and np.linalg.norm(v) > 1e-9:
                    pairs_t.append(u / np.linalg.norm(u))
                    pairs_s.append(v / np.linalg.norm(v))
                    continue
            stack.extend(children[k])
        if not pairs_t and not children[j]:
            # A leaf: its bone continues the parent's; the source leaf may have an end site.
            p = int(target.parents[j])
            u = t_pos[j] - t_pos[p] if p >= 0 else np.zeros(3)
            v = align @ (s_tips[s] - s_pos[s])
            if np.linalg.norm(u) > 1e-9 and np.linalg.norm(v) > 1e-9:
                pairs_t.append(u / np.linalg.norm(u))
                pairs_s.append(v / np.linalg.norm(v))
        if len(pairs_t) == 1:
            offset[j] = _minimal_rotation(pairs_t[0], pairs_s[0])
        elif len(pairs_t) > 1:
            with warnings.catch_warnings():
                # Nearly parallel pairs (legs hanging side by side) leave the roll about
                # them loose; the best fit is still the rotation we want.
                warnings.simplefilter("ignore", UserWarning)
                r, _ = Rotation.align_vectors(np.array(pairs_s), np.array(pairs_t))
            offset[j] = r.as_matrix()
    return Retargeter(source, target, dict(mapping), mode, source_of, align, offset, scale,
                      source_hips, _rot_part(target.rest_frames), _rot_part(source.rest_frames),
                      np.asarray(up, dtype=np.float64) / np.linalg.norm(up))


def _is_descendant(parents: IntArray, k: int, a: int) -> bool:
    while k >= 0:
        if k == a:
            return True
        k = int(parents[k])
    return False


def _batched_world(rig: Rig, rotations: FloatArray, translations: FloatArray) -> FloatArray:
    """``(T, J, 4, 4)`` world frames of many poses at once (as forward_kinematics)."""
    t = rotations.shape[0]
    rot = np.zeros((t, rig.n_joints, 4, 4))
    rot[..., :3, :3] = Rotation.from_quat(rotations.reshape(-1, 4)).as_matrix().reshape(
        t, rig.n_joints, 3, 3)
    rot[..., 3, 3] = 1.0
    local = local_rest_transforms(rig)[None] @ rot
    world = np.empty_like(local)
    for j in range(rig.n_joints):
        p = rig.parents[j]
        if p < 0:
            world[:, j] = local[:, j]
            world[:, j, :3, 3] += translations
        else:
            world[:, j] = world[:, p] @ local[:, j]
    return world


def _retarget_arrays(rt: Retargeter, rotations: FloatArray,
                     translations: FloatArray) -> tuple[FloatArray, FloatArray]:
    src, tgt = rt.source, rt.target
    if rotations.shape[1] != src.n_joints:
        raise RetargetError(f"the motion has {rotations.shape[1]} joints, its skeleton "
                            f"{src.n_joints}")
    world = _batched_world(src, rotations, translations)
    t = rotations.shape[0]
    # World rotation delta of every source joint from its rest orientation.
    delta_s = _rot_part(world) @ np.swapaxes(rt.source_rest_rot, 1, 2)[None]
    a, a_t = rt.align, rt.align.T
    delta = np.empty((t, tgt.n_joints, 3, 3))
    eye = np.broadcast_to(np.eye(3), (t, 3, 3))
    for j in range(tgt.n_joints):
        s = rt.source_of[j]
        p = tgt.parents[j]
        if s < 0:
            delta[:, j] = eye if p < 0 else delta[:, p]
            continue
        d = a @ delta_s[:, s] @ a_t
        c = rt.offset[j]
        delta[:, j] = c.T @ d @ c if rt.mode == "rest" else d @ c
    parent_delta = np.where((tgt.parents >= 0)[None, :, None, None],
                            delta[:, np.maximum(tgt.parents, 0)], eye[:, None])
    r = rt.target_rest_rot[None]
    local = np.swapaxes(r, 2, 3) @ np.swapaxes(parent_delta, 2, 3) @ delta @ r
    quats = Rotation.from_matrix(local.reshape(-1, 3, 3)).as_quat().reshape(t, tgt.n_joints, 4)
    hips = world[:, rt.source_hips, :3, 3] - src.rest_frames[rt.source_hips, :3, 3]
    trans = rt.scale * hips @ a.T
    return quats, trans


def retarget_pose(rt: Retargeter, pose: Pose) -> Pose:
    """The target pose for one source pose.

    References
    ----------
    Chen, Wu, Lin, Su (2009), section III-C.
    """
    q, t = _retarget_arrays(rt, pose.rotations[None], pose.translation[None])
    return Pose(q[0], t[0])


def retarget_clip(rt: Retargeter, clip: Clip, *, frames: Sequence[int] | None = None) -> Clip:
    """Retarget a whole clip (or the given sample indices) onto the target rig.

    References
    ----------
    Chen, Wu, Lin, Su (2009), section III-C.
    """
    idx = np.arange(clip.n_frames) if frames is None else np.asarray(frames, dtype=np.int64)
    if idx.size and (idx.min() < 0 or idx.max() >= clip.n_frames):
        raise RetargetError(f"frame index out of range (the motion has {clip.n_frames} frames)")
    q, t = _retarget_arrays(rt, clip.rotations[idx], clip.translations[idx])
    times = clip.times[idx]
    return Clip(clip.name, clip.fps, times, q, t, rt.target.names)


def anchor_keys(
    rig: Rig,
    keys: Sequence[tuple[int, Pose]],
    *,
    up: FloatArray | None = None,
) -> tuple[tuple[int, Pose], ...]:
    """Shift a motion's keys so that it starts where the rig stands, feet on its ground.

    Retargeted root translations carry the motion's own start position and hip height (a CMU
    clip puts its hips about a metre above its origin, which added to the character's rest
    hips makes it float).  One offset for every key keeps the motion's travel: along the
    ground it puts the first key's roots over the rest pose's roots; along ``up`` it puts the
    first key's lowest joint at the rest pose's lowest joint (its feet on the character's
    ground; a motion that climbs or steps down keeps doing so from there).

    Parameters
    ----------
    rig : Rig
    keys : sequence of (frame, Pose)
    up : (3,) float64, optional
        The rig's up direction (the document's ``orientation.up_vector``); default +Y.

    Returns
    -------
    tuple of (frame, Pose)
        The same frames; poses differ from the input by one common root translation.

    References
    ----------
    Chen, Wu, Lin, Su (2009), section III-C.
    """
    keys = tuple(keys)
    if not keys:
        return keys
    u = np.asarray(Orientation().up_vector if up is None else up, dtype=np.float64)
    u = u / np.linalg.norm(u)
    rest = rig.positions
    roots = rig.roots
    first = forward_kinematics(rig, keys[0][1])[:, :3, 3]
    offset = rest[roots].mean(axis=0) - first[roots].mean(axis=0)
    offset -= u * float(offset @ u)
    offset += u * (float((rest @ u).min()) - float((first @ u).min()))
    return tuple((f, replace(p, translation=p.translation + offset)) for f, p in keys)


def in_place_keys(
    keys: Sequence[tuple[int, Pose]],
    *,
    up: FloatArray | None = None,
) -> tuple[tuple[int, Pose], ...]:
    """A motion's keys walking on the spot: the root translation's travel along the ground
    (across ``up``) is removed, so every key keeps the first key's ground position; its height
    along ``up`` (the bounce of a walk) and every rotation, the root's facing too, are kept.
    A walk cycle imported this way loops in place, as game engines take them (root motion
    driven by the game).

    Parameters
    ----------
    keys : sequence of (frame, Pose)
    up : (3,) float64, optional
        The rig's up direction (the document's ``orientation.up_vector``); default +Y.

    Returns
    -------
    tuple of (frame, Pose)
        The same frames and rotations.
    """
    keys = tuple(keys)
    if not keys:
        return keys
    u = np.asarray(Orientation().up_vector if up is None else up, dtype=np.float64)
    u = u / np.linalg.norm(u)
    t0 = keys[0][1].translation
    out = []
    for f, p in keys:
        travel = p.translation - t0
        out.append((f, replace(p, translation=p.translation - (travel - u * float(travel @ u)))))
    return tuple(out)


def retarget_keys(
    rt: Retargeter,
    clip: Clip,
    frames: Sequence[int],
    *,
    timeline_fps: float,
    start: int = 1,
    anchor: bool = True,
) -> tuple[tuple[int, Pose], ...]:
    """Key-poses for the timeline from chosen motion frames.

    Parameters
    ----------
    rt : Retargeter
    clip : Clip
        The source motion.
    frames : sequence of int
        Sample indices of ``clip`` to make keys of.
    timeline_fps : float
        Rate of the timeline; a sample at ``clip.times[i]`` lands on frame
        ``start + round((clip.times[i] - clip.times[0]) * timeline_fps)``.
    start : int
        Timeline frame of the clip's first sample.
    anchor : bool
        Start the motion where the target stands, feet on its ground (:func:`anchor_keys`);
        False keeps the source's root position scaled into the target's frame.

    Returns
    -------
    tuple of (frame, Pose)
        Sorted by frame; samples landing on the same frame keep the first.

    References
    ----------
    Chen, Wu, Lin, Su (2009), section III-C.
    """
    sub = retarget_clip(rt, clip, frames=sorted(set(int(f) for f in frames)))
    out: dict[int, Pose] = {}
    for i in range(sub.n_frames):
        f = start + round((sub.times[i] - clip.times[0]) * timeline_fps)
        out.setdefault(int(f), sub.pose(i))
    keys = tuple(sorted(out.items()))
    return anchor_keys(rt.target, keys, up=rt.target_up) if anchor else keys
