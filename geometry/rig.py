"""Joint hierarchies, poses and forward kinematics.

A :class:`Rig` is what the skin binds to: joints with rest (dress-pose) frames ``D_j``, a parent
per joint, and optionally the skin weights.  A :class:`Pose` gives each joint a rotation relative
to its rest frame, a length factor of its bone (the offset from its parent), and the roots a
translation; :func:`forward_kinematics` turns it into world frames ``M_j``.  Linear blend
skinning then moves a vertex by ``sum_j w_j M_j D_j^-1 v``.

The same representation maps one-to-one onto a glTF skin (node TRS = ``D_parent^-1 D_j R_j``,
inverse bind matrices = ``D_j^-1``; a stretched bone's node translation is scaled) and onto BVH
channels (a stretched joint gets position channels).

References
----------
Chen, Wu, Lin, Su (2009), section IV: v' = sum_i w_i M_i D_i^-1 v.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
from scipy.spatial.transform import Rotation

from geometry.errors import GeometryError
from geometry.types import FloatArray, IntArray


@dataclass(frozen=True, eq=False)
class Rig:
    """A joint hierarchy in its rest pose, with optional skin weights.

    Parameters
    ----------
    names : tuple of str, length J
        Unique joint names.
    parents : (J,) int64
        Parent index of each joint, ``-1`` for a root.  Parents come before their children.
    rest_frames : (J, 4, 4) float64
        World transform of each joint in the rest pose (``D_j``): translation = joint position,
        rotation = the joint's local axes.
    weights : (n_vertices, J) scipy.sparse.csr_array or None
        Skin weights, non-negative, rows summing to one.
    """

    names: tuple[str, ...]
    parents: IntArray
    rest_frames: FloatArray
    weights: sp.csr_array | None = field(default=None)

    def __post_init__(self) -> None:
        parents = np.asarray(self.parents, dtype=np.int64).copy()
        frames = np.asarray(self.rest_frames, dtype=np.float64).copy()
        n = len(self.names)
        if parents.shape != (n,) or frames.shape != (n, 4, 4):
            raise GeometryError(
                f"rig arrays disagree: {n} names, parents {parents.shape}, frames {frames.shape}"
            )
        if len(set(self.names)) != n:
            raise GeometryError("rig joint names must be unique")
        if np.any(parents >= np.arange(n)) or np.any(parents < -1):
            raise GeometryError("rig parents must come before their children (use Rig.sorted)")
        parents.flags.writeable = False
        frames.flags.writeable = False
        object.__setattr__(self, "parents", parents)
        object.__setattr__(self, "rest_frames", frames)
        if self.weights is not None:
            w = sp.csr_array(self.weights, dtype=np.float64)
            if w.shape[1] != n:
                raise GeometryError(f"weights have {w.shape[1]} columns for {n} joints")
            object.__setattr__(self, "weights", w)

    @property
    def n_joints(self) -> int:
        return len(self.names)

    @property
    def positions(self) -> FloatArray:
        """``(J, 3)`` rest positions of the joints."""
        return self.rest_frames[:, :3, 3].copy()

    @property
    def roots(self) -> IntArray:
        return np.flatnonzero(self.parents < 0).astype(np.int64)

    def children(self, j: int) -> IntArray:
        return np.flatnonzero(self.parents == j).astype(np.int64)

    def is_below(self, j: int, k: int) -> bool:
        """Whether joint ``j`` is ``k`` or one of its descendants."""
        while j >= 0:
            if j == k:
                return True
            j = int(self.parents[j])
        return False

    def family(self, j: int) -> list[int]:
        """Joint ``j``, its parent and its children: the joints whose skin meets at ``j``."""
        p = int(self.parents[j])
        return [int(j), *([p] if p >= 0 else []), *self.children(j).tolist()]

    def joint_size(self, j: int) -> float:
        """The length that sizes the region around joint ``j``: its parent bone (the upper arm
        for an elbow, the forearm for a wrist), or for a root its longest child bone; 0 for a
        lone joint."""
        pos = self.positions
        p = int(self.parents[j])
        if p >= 0:
            length = float(np.linalg.norm(pos[j] - pos[p]))
            if length > 0:
                return length
        kids = self.children(j)
        return float(np.linalg.norm(pos[kids] - pos[j], axis=1).max()) if kids.size else 0.0

    def index(self, name: str) -> int:
        try:
            return self.names.index(name)
        except ValueError:
            raise GeometryError(f"the rig has no joint named {name!r}") from None

    def with_weights(self, weights: sp.csr_array | None) -> Rig:
        return Rig(self.names, self.parents, self.rest_frames, weights)

    @staticmethod
    def sorted(
        names: list[str] | tuple[str, ...],
        parents: IntArray | list[int],
        rest_frames: FloatArray,
        weights: sp.csr_array | None = None,
    ) -> Rig:
        """Build a rig from joints in any order, reordering them so parents come first.

        Raises
        ------
        GeometryError
            If the hierarchy has a cycle or a parent index out of range.
        """
        parents = np.asarray(parents, dtype=np.int64)
        n = len(names)
        if np.any((parents < -1) | (parents >= n)):
            raise GeometryError("a joint's parent index is out of range")
        order: list[int] = []
        depth = np.full(n, -1)
        for j in range(n):
            chain: list[int] = []
            on_chain: set[int] = set()
            k = j
            while k >= 0 and depth[k] < 0:
                if k in on_chain:
                    raise GeometryError("the joint hierarchy has a cycle")
                chain.append(k)
                on_chain.add(k)
                k = int(parents[k])
            base = depth[k] if k >= 0 else -1
            for i, c in enumerate(reversed(chain)):
                depth[c] = base + 1 + i
        order = sorted(range(n), key=lambda j: (depth[j], j))
        new_index = np.empty(n, dtype=np.int64)
        new_index[order] = np.arange(n)
        new_parents = np.array(
            [new_index[parents[j]] if parents[j] >= 0 else -1 for j in order], dtype=np.int64
        )
        w = None if weights is None else sp.csr_array(weights)[:, order]
        return Rig(tuple(names[j] for j in order), new_parents, np.asarray(rest_frames)[order], w)


#: Range a bone's length factor (:attr:`Pose.stretch`) may take.
STRETCH_RANGE = (0.05, 20.0)

#: Largest joint coordinate a rig file may hold: squared distances between joints stay finite
#: in float64 (the rig readers refuse larger ones rather than measure infinities).
MAX_COORDINATE = 1e150


@dataclass(frozen=True, eq=False)
class Pose:
    """Joint rotations relative to the rest frames, bone length factors, and a root translation.

    Parameters
    ----------
    rotations : (J, 4) float64
        Unit quaternions ``(x, y, z, w)`` (scipy's and glTF's order), each applied in the joint's
        own rest axes.
    translation : (3,) float64
        World offset added to every root.
    stretch : (J,) float64, optional
        Length factor of each joint's rest offset from its parent (the translation of
        ``D_parent^-1 D_j``), applied before the joint's rotation: ``2`` makes the bone that
        ends at joint ``j`` twice as long.  Ignored for roots.  Default all ones.  Every
        skinning matrix stays rigid (rotation + translation), so a stretched limb's skin
        stretches in the blend zones of the weights.

    Raises
    ------
    GeometryError
        For non-finite or zero quaternions, or a stretch outside :data:`STRETCH_RANGE`.
    """

    rotations: FloatArray
    translation: FloatArray = field(default_factory=lambda: np.zeros(3))
    stretch: FloatArray | None = None

    def __post_init__(self) -> None:
        q = np.asarray(self.rotations, dtype=np.float64).copy()
        t = np.asarray(self.translation, dtype=np.float64).reshape(3).copy()
        if q.ndim != 2 or q.shape[1] != 4:
            raise GeometryError(f"pose rotations must be (J, 4) quaternions, got {q.shape}")
        norms = np.linalg.norm(q, axis=1, keepdims=True)
        if np.any(~np.isfinite(q)) or np.any(norms < 1e-12):
            raise GeometryError("pose rotations must be finite, non-zero quaternions")
        q /= norms
        if self.stretch is None:
            s = np.ones(q.shape[0])
        else:
            s = np.array(self.stretch, dtype=np.float64).reshape(-1)
            if s.shape != (q.shape[0],):
                raise GeometryError(
                    f"pose stretch must have one factor per joint ({q.shape[0]}), got {s.shape}"
                )
            lo, hi = STRETCH_RANGE
            if np.any(~np.isfinite(s)) or np.any((s < lo) | (s > hi)):
                raise GeometryError(
                    f"bone length factors must be finite and within [{lo:g}, {hi:g}], got "
                    f"{s.min():.3g}..{s.max():.3g}: reset the stretch (1 = rest length)"
                )
        q.flags.writeable = False
        t.flags.writeable = False
        s.flags.writeable = False
        object.__setattr__(self, "rotations", q)
        object.__setattr__(self, "translation", t)
        object.__setattr__(self, "stretch", s)

    @staticmethod
    def identity(n_joints: int) -> Pose:
        q = np.zeros((n_joints, 4))
        q[:, 3] = 1.0
        return Pose(q)

    @property
    def is_stretched(self) -> bool:
        """Whether any bone length factor differs from one."""
        return bool(np.any(self.stretch != 1.0))

    def with_rotation(self, joint: int, quat: FloatArray) -> Pose:
        """The same pose with joint ``joint``'s local rotation replaced.

        Parameters
        ----------
        joint : int
        quat : (4,) float64
            Unit quaternion ``(x, y, z, w)`` (scipy's and glTF's order).

        Returns
        -------
        Pose
        """
        q = self.rotations.copy()
        q[joint] = quat
        return Pose(q, self.translation, self.stretch)

    def with_stretch(
        self, factors: FloatArray | float, *, joints: IntArray | list[int] | None = None
    ) -> Pose:
        """The same pose with new bone length factors.

        Parameters
        ----------
        factors : float or array
            One factor for all the chosen joints, or one per chosen joint.
        joints : (k,) int, optional
            Joints whose factor changes (default: all).
        """
        s = np.array(self.stretch, dtype=np.float64)
        idx = slice(None) if joints is None else np.asarray(joints, dtype=np.int64)
        s[idx] = factors
        return Pose(self.rotations, self.translation, s)

    def equals(self, other: Pose, *, atol: float = 0.0) -> bool:
        # q and -q are the same rotation.
        d = np.minimum(
            np.abs(self.rotations - other.rotations).max(axis=1),
            np.abs(self.rotations + other.rotations).max(axis=1),
        )
        return (
            bool(np.all(d <= atol))
            and bool(np.allclose(self.translation, other.translation, atol=atol, rtol=0))
            and self.stretch.shape == other.stretch.shape
            and bool(np.allclose(self.stretch, other.stretch, atol=atol, rtol=0))
        )


def quat_multiply(a: FloatArray, b: FloatArray) -> FloatArray:
    """Hamilton product ``a b`` of quaternions stored ``(x, y, z, w)`` (scipy's and glTF's order).

    For unit quaternions this is the rotation ``b`` followed by ``a``, as scipy's
    ``Rotation.from_quat(a) * Rotation.from_quat(b)``; nothing is normalized, so it also
    multiplies the pure and dual parts of dual quaternions (:mod:`geometry.skinning`).

    Parameters
    ----------
    a, b : (..., 4) float64
        Broadcast against each other.

    Returns
    -------
    (..., 4) float64
    """
    ax, ay, az, aw = np.moveaxis(np.asarray(a, dtype=np.float64), -1, 0)
    bx, by, bz, bw = np.moveaxis(np.asarray(b, dtype=np.float64), -1, 0)
    return np.stack(
        [
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz,
        ],
        axis=-1,
    )


def local_rest_transforms(rig: Rig) -> FloatArray:
    """``(J, 4, 4)`` rest transform of each joint relative to its parent (``D_p^-1 D_j``)."""
    local = rig.rest_frames.copy()
    has_parent = rig.parents >= 0
    if np.any(has_parent):
        inv_parent = np.linalg.inv(rig.rest_frames[rig.parents[has_parent]])
        local[has_parent] = inv_parent @ rig.rest_frames[has_parent]
    return local


def forward_kinematics(rig: Rig, pose: Pose) -> FloatArray:
    """World frames ``M_j`` of every joint under a pose.

    Parameters
    ----------
    rig : Rig
    pose : Pose
        ``pose.rotations`` must have one row per joint.

    Returns
    -------
    (J, 4, 4) float64
        ``M_j = M_parent S_j(D_parent^-1 D_j) R_j``, where ``S_j`` scales the translation of
        the rest offset by ``pose.stretch[j]``; roots: ``T(translation) D_j R_j``.
        The identity pose gives back ``rig.rest_frames``.
    """
    n = rig.n_joints
    if pose.rotations.shape[0] != n:
        raise GeometryError(f"the pose has {pose.rotations.shape[0]} joints, the rig {n}")
    rot = np.zeros((n, 4, 4))
    rot[:, :3, :3] = Rotation.from_quat(pose.rotations).as_matrix()
    rot[:, 3, 3] = 1.0
    rest_local = local_rest_transforms(rig)
    roots = rig.parents < 0
    if pose.is_stretched:
        rest_local[~roots, :3, 3] *= pose.stretch[~roots, None]
    local = rest_local @ rot
    local[roots, :3, 3] += pose.translation
    world = np.empty_like(local)
    # Parents precede children, so one pass in index order suffices; batching by depth keeps
    # the Python loop to the depth of the tree rather than the number of joints.
    depth = np.zeros(n, dtype=np.int64)
    for j in range(n):
        if rig.parents[j] >= 0:
            depth[j] = depth[rig.parents[j]] + 1
    for d in range(int(depth.max()) + 1 if n else 0):
        idx = np.flatnonzero(depth == d)
        if d == 0:
            world[idx] = local[idx]
        else:
            world[idx] = world[rig.parents[idx]] @ local[idx]
    return world


def ancestor_frames(rig: Rig, pose: Pose, joint: int) -> tuple[IntArray, FloatArray]:
    """World frames of a joint and its ancestors only, one product per joint down the path.

    The same frames as :func:`forward_kinematics` gives them, without the rest of the rig: an
    inverse-kinematics solve (:mod:`geometry.ik`) on a long chain of a big rig needs no more.

    Parameters
    ----------
    rig : Rig
    pose : Pose
    joint : int

    Returns
    -------
    path : (k,) int64
        The root above ``joint`` first, ``joint`` last, each the parent of the next.
    frames : (k, 4, 4) float64
        Their world frames ``M_j``.
    """
    path = [int(joint)]
    while rig.parents[path[-1]] >= 0:
        path.append(int(rig.parents[path[-1]]))
    idx = np.asarray(path[::-1], dtype=np.int64)
    local = rig.rest_frames[idx].copy()
    if idx.size > 1:
        local[1:] = np.linalg.inv(rig.rest_frames[idx[:-1]]) @ rig.rest_frames[idx[1:]]
        local[1:, :3, 3] *= pose.stretch[idx[1:], None]
    local[:, :3, :3] = local[:, :3, :3] @ Rotation.from_quat(pose.rotations[idx]).as_matrix()
    local[0, :3, 3] += pose.translation
    frames = np.empty_like(local)
    frames[0] = local[0]
    for i in range(1, idx.size):
        frames[i] = frames[i - 1] @ local[i]
    return idx, frames


def skinning_matrices(rig: Rig, pose: Pose) -> FloatArray:
    """``(J, 4, 4)`` matrices ``M_j D_j^-1`` that move rest-pose points with joint ``j``."""
    return forward_kinematics(rig, pose) @ np.linalg.inv(rig.rest_frames)


#: Euler convention of a joint's local angles as the Rig dock shows and takes them: extrinsic
#: rotations about the rest axes x, then y, then z (scipy's lowercase ``"xyz"``), in degrees.
EULER_ORDER = "xyz"


def local_euler_degrees(quat: FloatArray) -> FloatArray:
    """A joint's local rotation as Euler angles in :data:`EULER_ORDER`.

    Parameters
    ----------
    quat : (4,) float64
        Unit quaternion ``(x, y, z, w)``, a row of :attr:`Pose.rotations`.

    Returns
    -------
    (3,) float64
        Degrees about x, y and z.
    """
    return Rotation.from_quat(quat).as_euler(EULER_ORDER, degrees=True)


def quat_from_euler_degrees(angles: FloatArray) -> FloatArray:
    """The ``(4,)`` quaternion ``(x, y, z, w)`` of ``(3,)`` Euler angles (degrees) in
    :data:`EULER_ORDER`: the inverse of :func:`local_euler_degrees`."""
    return Rotation.from_euler(EULER_ORDER, angles, degrees=True).as_quat()


def rotated_local(rig: Rig, pose: Pose, joint: int, axis: FloatArray, degrees: float) -> FloatArray:
    """Joint ``joint``'s new local quaternion after turning it by ``degrees`` about a world axis.

    The joint's world frame is ``M_j = A R_j`` (``A`` from the parent chain and the rest frames,
    :func:`forward_kinematics`); turning it by ``Δ`` about its own origin gives
    ``R_j' = A^-1 Δ A R_j``.

    Parameters
    ----------
    rig : Rig
    pose : Pose
    joint : int
        The joint turned; its children follow it.
    axis : (3,) float64
        World axis, any non-zero length.
    degrees : float
        Angle, right-handed about ``axis``.

    Returns
    -------
    (4,) float64
        The joint's new rotation ``(x, y, z, w)`` for :meth:`Pose.with_rotation`.

    References
    ----------
    Chen, Wu, Lin, Su (2009), section IV: the joint frames ``M_i`` of the skinning.
    """
    world = forward_kinematics(rig, pose)
    mj = world[joint, :3, :3]
    local = Rotation.from_quat(pose.rotations[joint]).as_matrix()
    a = mj @ local.T
    ax = np.asarray(axis, dtype=np.float64)
    ax = ax / np.linalg.norm(ax)
    delta = Rotation.from_rotvec(np.radians(degrees) * ax).as_matrix()
    new_local = np.linalg.inv(a) @ delta @ a @ local
    return Rotation.from_matrix(new_local).as_quat()


def frames_from_positions(positions: FloatArray) -> FloatArray:
    """Rest frames with identity rotation at the given joint positions.

    Parameters
    ----------
    positions : (J, 3) float64

    Returns
    -------
    (J, 4, 4) float64
    """
    positions = np.asarray(positions, dtype=np.float64)
    frames = np.tile(np.eye(4), (positions.shape[0], 1, 1))
    frames[:, :3, 3] = positions
    return frames
