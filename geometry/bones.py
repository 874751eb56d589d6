"""Bones from the skeleton: each linkage's curve sampled into a chain of joints with rest frames.

The rig built here has

- one ``root`` joint at ``skeleton.root`` (a hub, it carries no skin weight);
- for every linkage, walked away from the root, joints ``<limb>_0 .. <limb>_{k-1}`` at the
  starts of its ``k`` bones (``<limb>_0`` sits on the linkage's first node), chained parent to
  child, where ``<limb>`` names the linkage by where it points (:func:`limb_labels`:
  ``arm_l``, ``leg_r``, ``head``, ``tail``, ``spine`` ...);
- a tip joint ``<limb>_tip`` at every end node, closing the last bone of its linkage (no weight).

At a node where several linkages leave, each outgoing chain starts with its own joint (all at the
node, all children of the incoming chain's last joint), so posing one limb never drags its
siblings.  Each joint's rest frame has its local ``+y`` axis along the curve tangent at the joint
(Blender's bone convention) and a roll carried along the chain by parallel transport (the minimal
rotation between consecutive tangents), so the frames do not twist along a limb.

Joint positions are samples of the linkage's NURBS limb curve
(:func:`geometry.skeleton.curves.fit_limb_curve`) at equal arc-length steps; a linkage whose curve
cannot be fit falls back to an arc-length resampling of its polyline (:func:`_sample_linkage` is
the one place that decides).

References
----------
Chen, Wu, Lin, Su (2009), sections III-B (limb curves; rotation from the change of tangent
direction) and IV (dress-pose frames D_i).
"""

from __future__ import annotations

import logging
from collections import deque
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from geometry.errors import GeometryError
from geometry.orientation import Orientation, detect_orientation
from geometry.polyline import arc_fractions, points_at, segment_lengths
from geometry.rig import STRETCH_RANGE, Pose, Rig, forward_kinematics, local_rest_transforms
from geometry.skeleton.curves import LimbCurve, fit_limb_curve
from geometry.skeleton.graph import NodeKind, Skeleton
from geometry.types import FloatArray, IntArray

logger = logging.getLogger(__name__)

#: Default bone count bounds per linkage.
MIN_BONES, MAX_BONES = 1, 6
#: A bone is added for every this much turning of the limb curve (radians).
TURN_PER_BONE = np.pi / 6


@dataclass(frozen=True, eq=False)
class SkeletonBones:
    """A rig built from a skeleton, with the joint <-> linkage correspondence.

    Attributes
    ----------
    rig : Rig
    joint_linkage : (J,) int64
        Linkage each joint lies on, ``-1`` for the root hub.
    joint_param : (J,) float64
        Arc-length fraction of the joint along its linkage, from the linkage's ``start`` node
        to its ``end`` node (so a linkage walked end -> start has decreasing params).
    chains : tuple of (k_l + 1,) int64 arrays
        Per linkage (indexed like ``skeleton.linkages``), the joints along it in parent -> child
        order, including the joint that closes the last bone (a tip, or the first joint of a
        child chain).  Empty for a linkage that got no bones (it closed a cycle or is not
        connected to the root).
    reversed_linkage : (L,) bool
        True where the linkage was walked from ``end`` to ``start``.
    """

    rig: Rig
    joint_linkage: IntArray
    joint_param: FloatArray
    chains: tuple[IntArray, ...]
    reversed_linkage: np.ndarray


def _polyline_sample(points: FloatArray, ts: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Positions and unit tangents at arc-length fractions ``ts`` of a polyline."""
    seg_len = segment_lengths(points)
    keep = seg_len > 1e-12 * max(float(seg_len.max(initial=0.0)), 1e-300)
    if not np.any(keep):
        raise GeometryError("a skeleton linkage has zero length; merge its two nodes")
    pts = np.vstack([points[:1], points[1:][keep]])
    s = arc_fractions(pts)
    pos = points_at(pts, s, ts)
    # Tangent: central difference over a window of a few percent of the length, which smooths
    # the kinks of a raw polyline without needing a fitted curve.
    h = 0.05
    tan = points_at(pts, s, np.clip(ts + h, 0, 1)) - points_at(pts, s, np.clip(ts - h, 0, 1))
    tan /= np.maximum(np.linalg.norm(tan, axis=1, keepdims=True), 1e-300)
    return pos, tan


def _sample_linkage(points: FloatArray, ts: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Positions ``(k, 3)`` and unit tangents ``(k, 3)`` at arc-length fractions ``ts``.

    The limb curve is used when its fit is sane: repeated points are dropped first (they make
    the chord-length least squares ill-posed), and a curve more than half again as long as
    the polyline is an overshooting fit, so the polyline is used instead (and logged).
    """
    seg = segment_lengths(points)
    poly_length = float(seg.sum())
    keep = np.concatenate([[True], seg > 1e-9 * max(poly_length, 1e-300)])
    pts = points[keep]
    if pts.shape[0] >= 2:
        try:
            curve = fit_limb_curve(pts)
        except (GeometryError, ValueError) as exc:  # a degenerate chain: say so, use the points
            logger.warning("limb curve fit failed (%s); using the polyline", exc)
        else:
            if curve.length <= 1.5 * poly_length:
                return _curve_sample(curve, ts)
            logger.warning(
                "limb curve overshoots (length %.3g for a %.3g polyline); using the polyline",
                curve.length,
                poly_length,
            )
    return _polyline_sample(points, ts)


def _curve_sample(curve: LimbCurve, ts: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Sample a limb curve at arc-length fractions ``ts``."""
    u = curve.param_at_length(np.asarray(ts) * curve.length)
    pos = np.asarray(curve.evaluate(u), dtype=np.float64).reshape(-1, 3)
    tan = np.asarray(curve.tangent(u), dtype=np.float64).reshape(-1, 3)
    return pos, tan


def default_bone_count(points: FloatArray, reference_length: float) -> int:
    """Bones a linkage needs: one per ``reference_length`` of length and one per 30° of turning.

    The turning is measured between chords of eight equal arc-length pieces (so jitter of the
    extracted chain does not count), and no bone gets shorter than a quarter of
    ``reference_length`` (a short, wiggly linkage does not become a stack of tiny bones).

    Parameters
    ----------
    points : (p, 3) float64
        The linkage polyline.
    reference_length : float
        Length that one straight bone may span (a fraction of the skeleton's size).
    """
    seg = np.diff(points, axis=0)
    length = float(np.linalg.norm(seg, axis=1).sum())
    ref = max(reference_length, 1e-300)
    pos, _ = _polyline_sample(points, np.linspace(0, 1, 9))
    chord = np.diff(pos, axis=0)
    chord /= np.maximum(np.linalg.norm(chord, axis=1, keepdims=True), 1e-300)
    turn = float(np.arccos(np.clip(np.einsum("ij,ij->i", chord[:-1], chord[1:]), -1, 1)).sum())
    n_len = int(np.ceil(length / ref - 1e-9))
    n_turn = int(np.ceil(turn / TURN_PER_BONE - 1e-9))
    n_max = max(1, int(np.ceil(4.0 * length / ref - 1e-9)))
    return int(np.clip(min(max(n_len, n_turn, 1), n_max), MIN_BONES, MAX_BONES))


def minimal_rotation(a: FloatArray, b: FloatArray) -> FloatArray:
    """``(..., 3, 3)`` rotations taking unit vectors ``a`` to ``b`` with no twist about them."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    a2 = a.reshape(-1, 3)
    b2 = b.reshape(-1, 3)
    axis = np.cross(a2, b2)
    s = np.linalg.norm(axis, axis=1)
    c = np.einsum("ij,ij->i", a2, b2)
    angle = np.arctan2(s, c)
    # Antiparallel vectors: any axis perpendicular to a is minimal; pick a stable one.
    anti = (s < 1e-12) & (c < 0)
    if np.any(anti):
        helper = np.where(np.abs(a2[anti, :1]) < 0.9, [[1.0, 0, 0]], [[0, 1.0, 0]])
        axis[anti] = np.cross(a2[anti], helper)
    norm = np.linalg.norm(axis, axis=1, keepdims=True)
    axis = np.where(norm > 1e-300, axis / np.maximum(norm, 1e-300), 0.0)
    rot = Rotation.from_rotvec(axis * angle[:, None]).as_matrix()
    return rot.reshape((*a.shape[:-1], 3, 3))


def _frame_from_axis(y: FloatArray, parent_rot: FloatArray | None) -> FloatArray:
    """Rotation whose +y is ``y``: parallel transport of ``parent_rot`` (or a fixed seed)."""
    if parent_rot is None:
        return minimal_rotation(np.array([0.0, 1.0, 0.0]), y)
    return minimal_rotation(parent_rot[:, 1], y) @ parent_rot


def _adjacency(skeleton: Skeleton) -> list[list[tuple[int, int]]]:
    """Per node, its ``(linkage, other node)`` pairs."""
    adjacency: list[list[tuple[int, int]]] = [[] for _ in range(skeleton.n_nodes)]
    for li, lk in enumerate(skeleton.linkages):
        adjacency[lk.start].append((li, lk.end))
        adjacency[lk.end].append((li, lk.start))
    return adjacency


def _linkage_tree(skeleton: Skeleton) -> tuple[list[int], list[int], list[int]]:
    """Breadth-first from the root: linkage order, the near and the far node of each (-1 when
    the linkage is not reached or closes a cycle)."""
    n_links = len(skeleton.linkages)
    adjacency = _adjacency(skeleton)
    near, far = [-1] * n_links, [-1] * n_links
    order: list[int] = []
    seen = {skeleton.root}
    queue = deque([skeleton.root])
    done = np.zeros(n_links, dtype=bool)
    while queue:
        node = queue.popleft()
        for li, other in sorted(adjacency[node]):
            if done[li]:
                continue
            done[li] = True
            if other in seen:
                continue
            near[li], far[li] = node, other
            order.append(li)
            seen.add(other)
            queue.append(other)
    return order, near, far


@dataclass(frozen=True)
class _Runs:
    """The reached linkages, breadth-first from the root, grouped into named runs."""

    order: list[int]  # reached linkages, breadth-first
    near: list[int]  # node of each linkage on the root side (-1: not reached)
    ends_below: dict[int, list[int]]  # reached linkage -> end points below it
    top: dict[int, int]  # reached linkage -> the top linkage of its run


def _limb_runs(skeleton: Skeleton) -> _Runs:
    """Each linkage's run: a spine linkage alone, or the linkages from where a limb leaves the
    body (a shoulder, a hip) down to its one end."""
    order, near, far = _linkage_tree(skeleton)
    # The end points below each reached linkage, and the parent linkage of each.
    children: dict[int, list[int]] = {}
    parent_link: dict[int, int] = {}
    by_far = {far[li]: li for li in order}
    for li in order:
        children.setdefault(near[li], []).append(li)
        if near[li] in by_far:
            parent_link[li] = by_far[near[li]]
    ends_below: dict[int, list[int]] = {}
    for li in reversed(order):
        below = [e for c in children.get(far[li], []) for e in ends_below[c]]
        ends_below[li] = below or [far[li]]
    top: dict[int, int] = {}
    for li in order:
        t = li
        if len(ends_below[li]) == 1:
            while t in parent_link and len(ends_below[parent_link[t]]) == 1:
                t = parent_link[t]
        top[li] = t
    return _Runs(order, near, ends_below, top)


def _direction_label(d: FloatArray, orientation: Orientation) -> str:
    """``head``, ``leg_l``/``leg_r``, ``arm_l``/``arm_r`` or ``tail`` for a limb along ``d``."""
    a_up = float(d @ orientation.up_vector)
    a_side = float(d @ orientation.left_vector)
    a_fwd = float(d @ orientation.forward_vector)
    if a_up > max(abs(a_side), abs(a_fwd)):
        return "head"
    if -a_up > max(abs(a_side), abs(a_fwd)):
        return "leg_l" if a_side > 0 else "leg_r"
    if abs(a_side) >= abs(a_fwd):
        return "arm_l" if a_side > 0 else "arm_r"
    return "head" if a_fwd > 0 else "tail"


def _run_labels(
    skeleton: Skeleton, runs: _Runs, orientation: Orientation
) -> dict[int, tuple[str, float]]:
    """Run (its top linkage) -> its label and how far forward its end lies."""
    base: dict[int, tuple[str, float]] = {}
    for t in dict.fromkeys(runs.top[li] for li in runs.order):
        ends = runs.ends_below[t]
        if len(ends) > 1:
            base[t] = ("spine", 0.0)
            continue
        d = skeleton.nodes[ends[0]] - skeleton.nodes[runs.near[t]]
        base[t] = (_direction_label(d, orientation),
                   float(skeleton.nodes[ends[0]] @ orientation.forward_vector))
    return base


def _front_to_back(base: dict[int, tuple[str, float]]) -> dict[int, str]:
    """The runs' labels, several arms or legs on one side told apart front to back."""
    labels = {t: name for t, (name, _) in base.items()}
    groups: dict[str, list[int]] = {}
    for t, (name, _) in base.items():
        if name[:3] in ("arm", "leg"):
            groups.setdefault(name, []).append(t)
    for name, group in groups.items():
        if len(group) < 2:
            continue
        group.sort(key=lambda t: -base[t][1])
        tags = ("front", "back") if len(group) == 2 else tuple(
            str(i + 1) for i in range(len(group)))
        for t, tag in zip(group, tags, strict=True):
            labels[t] = f"{name}_{tag}"
    return labels


def _numbered(labels: dict[int, str]) -> dict[int, str]:
    """Repeated labels numbered (``head2``) in the labels' (breadth-first) order: the run
    nearest the root keeps the plain name."""
    unique: dict[int, str] = {}
    used: dict[str, int] = {}
    for t in labels:
        used[labels[t]] = used.get(labels[t], 0) + 1
        unique[t] = labels[t] if used[labels[t]] == 1 else f"{labels[t]}{used[labels[t]]}"
    return unique


def limb_labels(skeleton: Skeleton, orientation: Orientation | None = None) -> tuple[str, ...]:
    """A readable, unique name per linkage, from where it points in the character's frame.

    The character stands along ``orientation.up`` and faces ``orientation.forward``, its left
    is ``up x forward`` (the document's orientation; by default the one
    :func:`geometry.orientation.detect_orientation` finds for the skeleton's points).  A
    linkage leading to one end point is named by
    the direction from where its limb leaves the body (the top of its run of one-end linkages)
    to that end: up ``head``, down ``leg``, sideways ``arm``, forward
    ``head``, backward ``tail``; arms and legs get ``_l``/``_r`` by side, and several on one
    side are told apart front to back (``leg_l_front``, ``leg_l_back``; more than two are
    numbered).  All linkages of one limb share its name (their joints are numbered on along
    it); each linkage with several ends below it is a ``spine``.  Repeats get a number
    (``head2``), nearest the root first.

    Parameters
    ----------
    skeleton : Skeleton
    orientation : Orientation, optional
        The character's up axis and facing.

    Returns
    -------
    tuple of str
        One per linkage (``"link{l}"`` for one not reached from the root).

    References
    ----------
    Chen, Wu, Lin, Su (2009), section III-A (end points, joint points and linkages).
    """
    if orientation is None:
        points = np.vstack([lk.points for lk in skeleton.linkages] + [skeleton.nodes])
        orientation = detect_orientation(points)
    runs = _limb_runs(skeleton)
    unique = _numbered(_front_to_back(_run_labels(skeleton, runs, orientation)))
    out = [f"link{li}" for li in range(len(skeleton.linkages))]
    for li in runs.order:
        out[li] = unique[runs.top[li]]
    return tuple(out)


def build_bones(
    skeleton: Skeleton,
    *,
    bones_per_linkage: int | dict[int, int] | None = None,
    orientation: Orientation | None = None,
) -> SkeletonBones:
    """Sample every skeleton linkage into a chain of bones.

    Joint names come from :func:`limb_labels` with ``orientation``, once, here: the rig keeps
    them when the document's orientation is corrected later, because key-poses, joint
    mappings and exported files refer to joints by name; a skeleton is named anew each time
    it is bound.

    Parameters
    ----------
    skeleton : Skeleton
    bones_per_linkage : int or dict of int -> int, optional
        Bones per linkage: one count for all, or per linkage index (others get the default).
        Default: from the limb's length and curvature (:func:`default_bone_count`).
    orientation : Orientation, optional
        The character's up axis and facing, for the joint names (:func:`limb_labels`).

    Returns
    -------
    SkeletonBones

    Raises
    ------
    GeometryError
        If the skeleton has no linkages or a bone count is not positive.

    References
    ----------
    Chen, Wu, Lin, Su (2009), section III-B (limb curves) and IV.
    """
    if not skeleton.linkages:
        raise GeometryError("the skeleton has no linkages; extract a skeleton first")
    n_links = len(skeleton.linkages)
    ext = np.ptp(np.vstack([lk.points for lk in skeleton.linkages]), axis=0)
    reference = 0.2 * float(np.linalg.norm(ext))

    def count(link: int) -> int:
        if isinstance(bones_per_linkage, dict) and link in bones_per_linkage:
            k = int(bones_per_linkage[link])
        elif isinstance(bones_per_linkage, int | np.integer):
            k = int(bones_per_linkage)
        else:
            k = default_bone_count(skeleton.linkages[link].points, reference)
        if k < 1:
            raise GeometryError(f"linkage {link} needs at least one bone, got {k}")
        return k

    degree = [len(a) for a in _adjacency(skeleton)]
    order, near, far = _linkage_tree(skeleton)
    reached = {skeleton.root, *(far[li] for li in order)}
    for li, lk in enumerate(skeleton.linkages):
        if near[li] < 0 and lk.start in reached:
            logger.warning("skeleton linkage %d closes a cycle; it gets no bones", li)

    labels = limb_labels(skeleton, orientation)
    numbered: dict[str, int] = {}  # joints named so far per limb: a run's linkages continue
    names: list[str] = ["root"]
    parents: list[int] = [-1]
    rots: list[FloatArray] = []
    pos: list[FloatArray] = [skeleton.nodes[skeleton.root]]
    j_link: list[int] = [-1]
    j_param: list[float] = [0.0]
    chains: list[IntArray] = [np.zeros(0, dtype=np.int64)] * n_links
    reversed_link = np.zeros(n_links, dtype=bool)
    # The joint whose bone ends at each node (the hub for the root).
    node_joint = {skeleton.root: 0}
    root_rot: FloatArray | None = None
    pending_tip: list[tuple[int, int]] = []  # (linkage, node) of ends to close
    for li in order:  # breadth-first from the root, as _linkage_tree found them
        node, other = near[li], far[li]
        lk = skeleton.linkages[li]
        rev = lk.start != node
        reversed_link[li] = rev
        pts = lk.points[::-1] if rev else lk.points
        k = count(li)
        ts = np.linspace(0.0, 1.0, k + 1)
        p, _ = _sample_linkage(pts, ts)
        p[0] = skeleton.nodes[node]
        p[-1] = skeleton.nodes[other]
        # Bone axis = chord direction: then a joint's +y points exactly at its child, which
        # makes posing by positions and the bind-time bone segments agree.
        chord = np.diff(p, axis=0)
        chord /= np.maximum(np.linalg.norm(chord, axis=1, keepdims=True), 1e-300)
        parent = node_joint[node]
        chain = []
        prot = rots[parent - 1] if parent > 0 else root_rot
        for b in range(k):
            rot = _frame_from_axis(chord[b], prot)
            if parent == 0 and root_rot is None:
                root_rot = rot
            names.append(f"{labels[li]}_{numbered.get(labels[li], 0)}")
            numbered[labels[li]] = numbered.get(labels[li], 0) + 1
            parents.append(parent)
            rots.append(rot)
            pos.append(p[b])
            j_link.append(li)
            j_param.append(float(1.0 - ts[b]) if rev else float(ts[b]))
            parent = len(names) - 1
            chain.append(parent)
            prot = rot
        chains[li] = np.array(chain, dtype=np.int64)
        node_joint[other] = parent
        if skeleton.kinds[other] == NodeKind.END or degree[other] == 1:
            pending_tip.append((li, other))
    for li, node in pending_tip:
        last = int(chains[li][-1])
        names.append(f"{labels[li]}_tip")
        parents.append(last)
        rots.append(rots[last - 1])
        pos.append(skeleton.nodes[node])
        j_link.append(li)
        j_param.append(0.0 if reversed_link[li] else 1.0)
    # Close every chain with the joint at its far end (a tip or the first joint of a child
    # chain; all of them sit on the far node).
    parents_arr = np.array(parents, dtype=np.int64)
    full_chains = []
    for li in range(n_links):
        c = chains[li]
        if c.size:
            kids = np.flatnonzero(parents_arr == c[-1])
            c = np.append(c, kids[0] if kids.size else -1)
        full_chains.append(c.astype(np.int64))
    frames = np.tile(np.eye(4), (len(names), 1, 1))
    frames[0, :3, :3] = root_rot if root_rot is not None else np.eye(3)
    frames[1:, :3, :3] = np.array(rots)
    frames[:, :3, 3] = np.array(pos)
    unreached = sum(near[li] < 0 and lk.start not in reached
                    for li, lk in enumerate(skeleton.linkages))
    if unreached:
        logger.warning(
            "%d skeleton linkages are not connected to the root; they get no bones", unreached
        )
    rig = Rig(tuple(names), parents_arr, frames)
    return SkeletonBones(
        rig=rig,
        joint_linkage=np.array(j_link, dtype=np.int64),
        joint_param=np.array(j_param),
        chains=tuple(full_chains),
        reversed_linkage=reversed_link,
    )


def rig_from_skeleton(
    skeleton: Skeleton,
    *,
    bones_per_linkage: int | dict[int, int] | None = None,
    orientation: Orientation | None = None,
) -> Rig:
    """The rig of :func:`build_bones` (without the correspondence tables).

    Parameters
    ----------
    skeleton : Skeleton
    bones_per_linkage : int or dict of int -> int, optional
    orientation : Orientation, optional
        The character's up axis and facing, for the joint names.

    Returns
    -------
    Rig

    References
    ----------
    Chen, Wu, Lin, Su (2009), sections III-B and IV.
    """
    return build_bones(skeleton, bones_per_linkage=bones_per_linkage,
                       orientation=orientation).rig


def node_joints(rig: Rig, skeleton: Skeleton, *, tolerance: float = 1e-6) -> np.ndarray:
    """Which joints of a rig sit on a node of the skeleton it was built from.

    :func:`build_bones` puts a joint on a linkage's first node and samples the others along the
    linkage: those are automatic sub-joints, which the user did not place (a node is, be it
    extracted or added with *Split Link*).

    Parameters
    ----------
    rig : Rig
    skeleton : Skeleton
    tolerance : float
        Distance to a node, as a fraction of the skeleton's bounding-box diagonal, within which a
        joint's rest position sits on it.

    Returns
    -------
    (J,) bool
        True where the joint's rest position is a node's.
    """
    pos = rig.rest_frames[:, :3, 3]
    nodes = np.asarray(skeleton.nodes, dtype=np.float64).reshape(-1, 3)
    if nodes.shape[0] == 0:
        return np.zeros(rig.n_joints, dtype=bool)
    diag = float(np.linalg.norm(np.ptp(nodes, axis=0)))
    d = np.linalg.norm(pos[:, None, :] - nodes[None, :, :], axis=2).min(axis=1)
    return d <= tolerance * max(diag, 1e-300)


def pose_from_chain_positions(
    rig: Rig,
    chain_joints: IntArray | list[int],
    new_positions: FloatArray,
    *,
    base_pose: Pose | None = None,
    stretch: bool = False,
) -> Pose:
    """Rotate (and optionally stretch) a chain of joints so its joints reach new positions.

    Each bone ``chain[i] -> chain[i+1]`` is turned by the minimal rotation from its current to
    its new direction (no twist about the bone), in parent-to-child order, so the result is the
    paper's "rotation from the change of tangent direction".  Without ``stretch`` the bone
    lengths are kept (the chain keeps the base pose's length factors) and only the directions of
    ``new_positions`` matter; with it each bone also takes the length factor
    (:attr:`geometry.rig.Pose.stretch` of its child joint) that puts the child exactly on its
    target.  When ``chain[0]`` is a root, the root translation moves it to ``new_positions[0]``.

    Parameters
    ----------
    rig : Rig
    chain_joints : (k + 1,) int
        Joints, each the parent of the next.
    new_positions : (k + 1, 3) float64
        Target world positions of those joints.
    base_pose : Pose, optional
        Pose to start from (default: the rest pose); joints off the chain keep their rotation
        and length factor.
    stretch : bool
        Also change the bone lengths so every joint after ``chain[0]`` reaches its target.
        Factors are kept within :data:`geometry.rig.STRETCH_RANGE` (a target further away or
        nearer than that is missed, and logged).

    Returns
    -------
    Pose

    Raises
    ------
    GeometryError
        If the joints are not a parent -> child chain or the shapes disagree.

    References
    ----------
    Chen, Wu, Lin, Su (2009), section III-B.
    """
    chain = np.asarray(chain_joints, dtype=np.int64)
    target = np.asarray(new_positions, dtype=np.float64)
    if chain.ndim != 1 or chain.size < 2 or target.shape != (chain.size, 3):
        raise GeometryError(
            f"a chain needs k+1 >= 2 joints and (k+1, 3) positions, got {chain.shape}, "
            f"{target.shape}"
        )
    if np.any((chain < 0) | (chain >= rig.n_joints)):
        raise GeometryError("a chain joint index is outside the rig")
    if np.any(rig.parents[chain[1:]] != chain[:-1]):
        raise GeometryError("the chain's joints must each be the parent of the next")
    pose = base_pose if base_pose is not None else Pose.identity(rig.n_joints)
    quats = pose.rotations.copy()
    translation = pose.translation.copy()
    factors = pose.stretch.copy()
    rest_length = np.linalg.norm(local_rest_transforms(rig)[:, :3, 3], axis=1)
    if rig.parents[chain[0]] < 0:
        world = forward_kinematics(rig, pose)
        translation = translation + target[0] - world[chain[0], :3, 3]
        pose = Pose(quats, translation, factors)
    lo, hi = STRETCH_RANGE
    for i in range(chain.size - 1):
        j, c = int(chain[i]), int(chain[i + 1])
        world = forward_kinematics(rig, pose)
        cur = world[c, :3, 3] - world[j, :3, 3]
        if stretch:
            # From where the joint really is, so each child lands on its target exactly.
            new = target[i + 1] - world[j, :3, 3]
            want = float(np.linalg.norm(new))
            if rest_length[c] > 1e-12 and want > 1e-12:
                factor = want / rest_length[c]
                if not lo <= factor <= hi:
                    logger.warning("bone %s would stretch %.3gx; kept to [%g, %g]",
                                   rig.names[c], factor, lo, hi)
                factors[c] = float(np.clip(factor, lo, hi))
        else:
            new = target[i + 1] - target[i]
        if np.linalg.norm(cur) < 1e-12 or np.linalg.norm(new) < 1e-12:
            pose = Pose(quats, translation, factors)
            continue
        delta = minimal_rotation(cur / np.linalg.norm(cur), new / np.linalg.norm(new))
        # M_j = A R_j with A = M_parent D_parent^-1 D_j; want M_j' = delta M_j on rotations.
        mj = world[j, :3, :3]
        local = Rotation.from_quat(quats[j]).as_matrix()
        a_rot = mj @ local.T
        new_local = a_rot.T @ delta @ mj
        quats[j] = Rotation.from_matrix(new_local).as_quat()
        pose = Pose(quats, translation, factors)
    return pose
