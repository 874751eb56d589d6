"""Reading skins and animations of glTF 2.0 files as a :class:`Rig` and :class:`Clip` s.

The skin's joints become the rig's joints (parent = nearest ancestor node that is also a joint),
rest frames ``D_j`` are the inverse of the inverse bind matrices, and the weights come from
``JOINTS_0``/``WEIGHTS_0`` of every primitive, merged in the vertex order of
:func:`geometry.io.gltf_io.read_gltf_mesh`.  Animations are evaluated through the whole node tree
(TRS channels, ``LINEAR``/``STEP``/``CUBICSPLINE``), sampled at a fixed rate and turned into
per-joint local rotations in the rest axes plus a root translation (the :class:`Pose` model); a
joint translated along its rest offset from its parent in every sample becomes a stretched bone
(:attr:`geometry.rig.Pose.stretch`, the length ratio against the rest offset).

References
----------
Chen, Wu, Lin, Su (2009), section IV: v' = sum_i w_i M_i D_i^-1 v.
Khronos glTF 2.0 specification, sections 3.7.3 (skins) and 3.11 (animations).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import scipy.sparse as sp
from scipy.spatial.transform import Rotation

from geometry.animation import Clip, slerp
from geometry.errors import MeshReadError
from geometry.io.gltf_io import (
    FLOAT,
    GltfDocument,
    GltfObject,
    load_gltf,
    read_accessor,
    read_gltf_mesh,
    scene_roots,
    triangle_primitives,
)
from geometry.mesh import TriMesh
from geometry.rig import STRETCH_RANGE, Rig, local_rest_transforms
from geometry.types import FloatArray, IntArray

logger = logging.getLogger(__name__)


class GltfSkinError(MeshReadError):
    """A glTF file has no usable skin or animation."""


_NORMALIZED_SCALE = {5121: 255.0, 5123: 65535.0, 5120: 127.0, 5122: 32767.0}
#: most node samples (samples times nodes) an animation may take: about 500 MB of transforms
MAX_NODE_SAMPLES = 4_000_000


def _node_trs(node: GltfObject) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Translation (3,), rotation quaternion xyzw (4,), scale (3,) of a node's rest transform."""
    if node.matrix:
        m = np.asarray(node.matrix, dtype=np.float64).reshape(4, 4).T
        s = np.linalg.norm(m[:3, :3], axis=0)
        r = m[:3, :3] / np.where(s > 0, s, 1.0)
        if np.linalg.det(r) < 0:
            s[0] = -s[0]
            r[:, 0] = -r[:, 0]
        return m[:3, 3].copy(), Rotation.from_matrix(r).as_quat(), s
    t = np.asarray(node.translation or (0.0, 0.0, 0.0), dtype=np.float64)
    q = np.asarray(node.rotation or (0.0, 0.0, 0.0, 1.0), dtype=np.float64)
    s = np.asarray(node.scale or (1.0, 1.0, 1.0), dtype=np.float64)
    return t, q / np.linalg.norm(q), s


def _compose(t: FloatArray, q: FloatArray, s: FloatArray) -> FloatArray:
    """``(..., 4, 4)`` matrices ``T R S`` from ``(..., 3)``, ``(..., 4)``, ``(..., 3)``."""
    shape = t.shape[:-1]
    m = np.zeros((*shape, 4, 4))
    m[..., :3, :3] = Rotation.from_quat(q.reshape(-1, 4)).as_matrix().reshape(*shape, 3, 3)
    m[..., :3, :3] *= s[..., None, :]
    m[..., :3, 3] = t
    m[..., 3, 3] = 1.0
    return m


@dataclass(frozen=True)
class _Structure:
    parent_node: IntArray  # (n_nodes,) parent node index, -1 for none
    order: tuple[int, ...]  # nodes of the default scene, parents first
    joint_nodes: tuple[int, ...]  # rig joint i <- node joint_nodes[i], in rig order
    names: tuple[str, ...]
    inverse_bind: FloatArray  # (J, 4, 4) per joint_nodes entry


def gltf_has_skin(path: str | Path) -> bool:
    """Whether a glTF file has a skin (a skeleton to read with :func:`read_gltf_rig`).

    Raises
    ------
    MeshReadError
        When the file cannot be read as glTF.
    """
    return bool(load_gltf(path).skins)


def _structure(gltf: GltfDocument, path: Path) -> _Structure:
    n = len(gltf.nodes)
    parent = np.asarray(gltf.parent, dtype=np.int64).reshape(n)
    if not gltf.skins:
        raise GltfSkinError(
            f"{path.name}: the glTF file has no skin (no skeleton): open it as a plain mesh and "
            "rig it automatically instead"
        )
    order: list[int] = []
    stack = list(reversed(scene_roots(gltf)))
    while stack:  # a checked forest (geometry.io.gltf_io.load_gltf): every node comes once
        i = stack.pop()
        order.append(i)
        stack.extend(reversed(gltf.nodes[i].children or []))
    # Union of the joints of every skin, each with its inverse bind matrix.
    ibm: dict[int, FloatArray] = {}
    for skin in gltf.skins:
        if skin.inverseBindMatrices is not None:
            mats = read_accessor(gltf, skin.inverseBindMatrices, path,
                                 role="inverse bind matrices", types=("MAT4",),
                                 components=(FLOAT,)).astype(np.float64)
            mats = mats.reshape(-1, 4, 4).transpose(0, 2, 1)  # column-major in the file
            if not np.all(np.linalg.cond(mats) < 1e12):
                raise GltfSkinError(f"{path.name}: an inverse bind matrix of a skin is "
                                    "singular (it cannot be inverted into a joint's rest frame)")
        else:
            mats = np.tile(np.eye(4), (len(skin.joints), 1, 1))
        if mats.shape[0] != len(skin.joints):
            raise GltfSkinError(f"{path.name}: a skin has {len(skin.joints)} joints but "
                                f"{mats.shape[0]} inverse bind matrices")
        for j, m in zip(skin.joints, mats):
            ibm.setdefault(int(j), m)
    in_scene = set(order)
    joints = [i for i in order if i in ibm] + [i for i in ibm if i not in in_scene]
    names: list[str] = []
    for i in joints:
        base = gltf.nodes[i].name or f"node{i}"
        nm, k = base, 1
        while nm in names:
            k += 1
            nm = f"{base}.{k}"
        names.append(nm)
    return _Structure(parent, tuple(order), tuple(joints), tuple(names),
                      np.stack([ibm[i] for i in joints]))


def _joint_parents(st: _Structure) -> IntArray:
    index = {node: j for j, node in enumerate(st.joint_nodes)}
    parents = np.full(len(st.joint_nodes), -1, dtype=np.int64)
    for j, node in enumerate(st.joint_nodes):
        p = int(st.parent_node[node])
        while p >= 0 and p not in index:
            p = int(st.parent_node[p])
        parents[j] = index.get(p, -1)
    return parents


def _weights_of(gltf: GltfDocument, acc_index: int, path: Path, role: str) -> FloatArray:
    acc = gltf.accessors[acc_index]
    w = read_accessor(gltf, acc_index, path, role=role, types=("VEC4",),
                      components=(FLOAT, 5121, 5123)).astype(np.float64)
    if acc.componentType in _NORMALIZED_SCALE:
        w /= _NORMALIZED_SCALE[acc.componentType]
    if np.any(w < 0):
        raise GltfSkinError(f"{path.name}: accessor {acc_index} ({role}) holds negative skin "
                            "weights")
    return w


def read_gltf_rig(path: str | Path) -> tuple[TriMesh, Rig]:
    """The skinned mesh and its rig from a glTF file.

    Parameters
    ----------
    path : str or Path
        ``.gltf`` or ``.glb`` with at least one skin.

    Returns
    -------
    mesh : TriMesh
        As :func:`geometry.io.gltf_io.read_gltf_mesh` returns it (bind pose, all primitives).
    rig : Rig
        Skin joints ordered parents-first, ``rest_frames = inverse(inverseBindMatrices)``,
        weights ``(n_vertices, J)`` with rows summing to one.  Vertices of a primitive without
        weights follow the nearest joint above their node (or the first root) rigidly.

    Raises
    ------
    GltfSkinError
        When the file has no skin, or its skin data are inconsistent.
    MeshReadError
        When the file cannot be read.

    References
    ----------
    Chen, Wu, Lin, Su (2009), section IV; glTF 2.0 specification 3.7.3.
    """
    path = Path(path)
    gltf = load_gltf(path)
    st = _structure(gltf, path)
    mesh = read_gltf_mesh(path, gltf)
    rest = np.linalg.inv(st.inverse_bind)
    parents = _joint_parents(st)
    joint_of_node = {node: j for j, node in enumerate(st.joint_nodes)}
    rows: list[IntArray] = []
    cols: list[IntArray] = []
    vals: list[FloatArray] = []
    offset = 0
    # The primitives in read_gltf_mesh's order: vertex ids follow the merged mesh.
    for ni, _place, prim in triangle_primitives(gltf):
        count = gltf.accessors[prim.attributes.POSITION].count
        skin = gltf.nodes[ni].skin
        vids = np.arange(offset, offset + count)
        got = False
        if skin is not None:
            skin_joints = np.array(
                [joint_of_node[int(j)] for j in gltf.skins[skin].joints], dtype=np.int64)
            for k in range(4):
                ja = getattr(prim.attributes, f"JOINTS_{k}", None)
                wa = getattr(prim.attributes, f"WEIGHTS_{k}", None)
                if ja is None or wa is None:
                    continue
                ji = read_accessor(gltf, ja, path, role=f"JOINTS_{k}", types=("VEC4",),
                                   components=(5121, 5123)).astype(np.int64)
                wv = _weights_of(gltf, wa, path, f"WEIGHTS_{k}")
                if ji.shape != wv.shape or ji.shape[0] != count:
                    raise GltfSkinError(f"{path.name}: JOINTS_{k} and WEIGHTS_{k} disagree")
                if ji.size and ji.max() >= skin_joints.size:
                    raise GltfSkinError(f"{path.name}: a JOINTS_{k} index is out of range")
                keep = wv > 0
                rows.append(np.repeat(vids, ji.shape[1])[keep.ravel()])
                cols.append(skin_joints[ji][keep])
                vals.append(wv[keep])
                got = True
        if not got:
            p = ni
            while p >= 0 and p not in joint_of_node:
                p = int(st.parent_node[p])
            j = joint_of_node.get(p, int(np.flatnonzero(parents < 0)[0]))
            rows.append(vids)
            cols.append(np.full(count, j))
            vals.append(np.ones(count))
        offset += count
    w = sp.coo_array(
        (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
        shape=(offset, len(st.joint_nodes)),
    ).tocsr()
    w.sum_duplicates()
    sums = np.asarray(w.sum(axis=1)).ravel()
    empty = np.flatnonzero(sums <= 0)
    if empty.size:
        logger.warning("%s: %d vertices have no weight; bound to the root", path.name, empty.size)
        root = int(np.flatnonzero(parents < 0)[0])
        w = (w + sp.csr_array((np.ones(empty.size), (empty, np.full(empty.size, root))),
                              shape=w.shape)).tocsr()
        sums[empty] = 1.0
    w = sp.csr_array(sp.diags_array(1.0 / sums) @ w)
    rig = Rig.sorted(list(st.names), parents, rest, w)
    logger.debug("%s: %d joints, %d vertices", path.name, rig.n_joints, mesh.n_vertices)
    return mesh, rig


def _keys(gltf: GltfDocument, path: Path, animation: int, sampler: int, what: str
          ) -> tuple[FloatArray, FloatArray]:
    """Key times ``(K,)`` and values ``(K or 3K, 3 or 4)`` of one sampler of a TRS channel.

    Raises
    ------
    GltfSkinError
        When the times are not increasing or the values do not fit the times and the path
        (glTF 2.0 specification 3.11: three values a key for CUBICSPLINE).
    """
    smp = gltf.animations[animation].samplers[sampler]
    where = f"{path.name}: animation {animation} sampler {sampler}"
    t_in = read_accessor(gltf, smp.input, path, role="key times", types=("SCALAR",),
                         components=(FLOAT,)).astype(np.float64).ravel()
    if np.any(np.diff(t_in) <= 0):
        raise GltfSkinError(f"{where}: its key times do not increase")
    size = 4 if what == "rotation" else 3
    acc = gltf.accessors[smp.output]
    out = read_accessor(gltf, smp.output, path, role=f"{what} keys",
                        types=(f"VEC{size}",)).astype(np.float64)
    if acc.componentType != FLOAT and (what != "rotation" or not acc.normalized):
        raise GltfSkinError(f"{where}: {what} keys must be floats (or normalized rotations)")
    if acc.componentType in _NORMALIZED_SCALE:
        out = np.maximum(out / _NORMALIZED_SCALE[acc.componentType], -1.0)
    per_key = 3 if smp.interpolation == "CUBICSPLINE" else 1
    if out.shape[0] != per_key * t_in.size:
        raise GltfSkinError(f"{where}: {out.shape[0]} {what} keys for {t_in.size} key times")
    if what == "rotation":
        values = out.reshape(t_in.size, per_key, 4)[:, per_key // 2]
        if np.any(np.linalg.norm(values, axis=1) < 1e-12):
            raise GltfSkinError(f"{where}: a rotation key is the zero quaternion")
    return t_in, out


def _sample(interp: str, times: FloatArray, values: FloatArray, at: FloatArray,
            rotation: bool) -> FloatArray:
    """Evaluate one animation sampler at ``at`` (clamped to its key range)."""
    k = times.size
    if interp == "CUBICSPLINE":
        vals = values.reshape(k, 3, -1)
        a_in, v, b_out = vals[:, 0], vals[:, 1], vals[:, 2]
    else:
        v = values.reshape(k, -1)
    if k == 1:
        return np.repeat(v[:1], at.size, axis=0)
    i = np.clip(np.searchsorted(times, at, side="right") - 1, 0, k - 2)
    dt = times[i + 1] - times[i]
    s = np.clip((at - times[i]) / dt, 0.0, 1.0)
    if interp == "STEP":
        out = np.where((at >= times[i + 1])[:, None], v[i + 1], v[i])
    elif interp == "CUBICSPLINE":
        s2, s3 = s * s, s * s * s
        h = [2 * s3 - 3 * s2 + 1, s3 - 2 * s2 + s, -2 * s3 + 3 * s2, s3 - s2]
        out = (h[0][:, None] * v[i] + (h[1] * dt)[:, None] * b_out[i]
               + h[2][:, None] * v[i + 1] + (h[3] * dt)[:, None] * a_in[i + 1])
        if rotation:
            out /= np.linalg.norm(out, axis=1, keepdims=True)
    elif rotation:
        out = slerp(v[i], v[i + 1], s)
    else:
        out = (1 - s)[:, None] * v[i] + s[:, None] * v[i + 1]
    return out


def _infer_fps(inputs: list[FloatArray]) -> float:
    steps = np.concatenate([np.diff(t) for t in inputs if t.size > 1] or [np.zeros(0)])
    steps = steps[steps > 1e-6]
    if steps.size == 0:
        return 30.0
    fps = 1.0 / float(np.median(steps))
    return float(round(fps)) if abs(fps - round(fps)) < 0.01 * fps else fps


@dataclass(frozen=True)
class _Sampler:
    """One animation channel of a node: its keys and how to interpolate them."""

    node: int
    path: str  # "translation", "rotation" or "scale"
    interpolation: str
    times: FloatArray  # (K,) key times
    values: FloatArray  # the keys' values (see _keys)


@dataclass(frozen=True)
class _Solved:
    """A clip's pose: per sample and joint, the rotation, stretch and resulting world frame."""

    rotations: FloatArray  # (T, J, 4) xyzw
    stretches: FloatArray  # (T, J)
    frames: FloatArray  # (J, T, 4, 4) the rig's world frames under that pose


def _rig_joint_nodes(path: Path, st: _Structure, rig: Rig) -> IntArray:
    """``(J,)`` node of each of the rig's joints, matched by name."""
    node_of_name = dict(zip(st.names, st.joint_nodes))
    missing = [nm for nm in rig.names if nm not in node_of_name]
    if missing:
        raise GltfSkinError(f"{path.name}: the rig's joints {missing[:3]} are not in this file")
    return np.array([node_of_name[nm] for nm in rig.names])


def _node_animations(gltf: GltfDocument, path: Path) -> list[tuple[str, list[_Sampler]]]:
    """Each animation's name and node samplers (animations without one are skipped)."""
    parsed = []
    for ai, anim in enumerate(gltf.animations or []):
        samplers = []
        for ch in anim.channels or []:
            if ch.target is None or ch.target.node is None or ch.target.path not in (
                    "translation", "rotation", "scale"):
                continue  # morph weights and pointer extensions are not part of a rig pose
            t_in, out = _keys(gltf, path, ai, ch.sampler, ch.target.path)
            interp = anim.samplers[ch.sampler].interpolation or "LINEAR"
            samplers.append(_Sampler(ch.target.node, ch.target.path, interp, t_in, out))
        name = anim.name or f"Animation {ai}"
        if not samplers:
            logger.warning("%s: animation %r has no node channels; skipped", path.name, name)
            continue
        parsed.append((name, samplers))
    return parsed


def _sample_times(
    path: Path, name: str, samplers: list[_Sampler], rate: float, n_nodes: int
) -> FloatArray:
    """``(T,)`` sample times at ``rate`` from the animation's first to its last key."""
    t0 = min(float(s.times[0]) for s in samplers)
    t1 = max(float(s.times[-1]) for s in samplers)
    count = round((t1 - t0) * rate) + 1
    if count * n_nodes > MAX_NODE_SAMPLES:
        raise GltfSkinError(
            f"{path.name}: animation {name!r} lasts {t1 - t0:.6g} s; at {rate:.6g} samples "
            f"a second over {n_nodes} nodes it is too long to read")
    return t0 + np.arange(count) / rate


def _node_world(
    st: _Structure,
    rest_trs: list[tuple[FloatArray, FloatArray, FloatArray]],
    samplers: list[_Sampler],
    at: FloatArray,
) -> FloatArray:
    """``(n_nodes, T, 4, 4)`` world transform of every node at the sample times."""
    count, n_nodes = at.size, len(rest_trs)
    trs = {i: [np.tile(x, (count, 1)) for x in rest_trs[i]] for i in range(n_nodes)}
    for s in samplers:
        slot = {"translation": 0, "rotation": 1, "scale": 2}[s.path]
        trs[s.node][slot] = _sample(s.interpolation, s.times, s.values, at, s.path == "rotation")
    world = np.zeros((n_nodes, count, 4, 4))
    for i in st.order:
        local = _compose(*trs[i])
        p = st.parent_node[i]
        world[i] = local if p < 0 else world[p] @ local
    return world


def _solve_pose(rig: Rig, lrest: FloatArray, target: FloatArray) -> _Solved:
    """Rotations (and stretches) under which the rig's joints, parents first, reach the
    ``(J, T, 4, 4)`` target frames."""
    count = target.shape[1]
    rot = np.zeros((count, rig.n_joints, 4))
    stretches = np.ones((count, rig.n_joints))
    ours = np.zeros_like(target)
    for j in range(rig.n_joints):
        p = rig.parents[j]
        if p < 0:
            base = rig.rest_frames[j]
        else:
            local = np.broadcast_to(lrest[j], target[j].shape).copy()
            factor = _stretch_factor(ours[p], target[j], lrest[j][:3, 3])
            if factor is not None:
                stretches[:, j] = factor
                local[:, :3, 3] *= factor[:, None]
            base = ours[p] @ local
        rel = np.linalg.solve(np.broadcast_to(base, target[j].shape), target[j])
        r = Rotation.from_matrix(_orthonormal(rel[:, :3, :3]))
        rot[:, j] = r.as_quat()
        m = np.broadcast_to(base, target[j].shape).copy()
        m[:, :3, :3] = m[:, :3, :3] @ r.as_matrix()
        if p < 0:
            m[:, :3, 3] = target[j][:, :3, 3]
        ours[j] = m
    return _Solved(rot, stretches, ours)


def read_gltf_animations(path: str | Path, rig: Rig, *, fps: float | None = None) -> list[Clip]:
    """The animations of a glTF file as clips of ``rig``.

    Parameters
    ----------
    path : str or Path
    rig : Rig
        The rig of the same file (:func:`read_gltf_rig`); joints are matched by name.
    fps : float, optional
        Sample rate; by default the key spacing of the file (snapped to a whole rate).

    Returns
    -------
    list of Clip
        One per glTF animation, samples from its first to its last key time (times start at 0).
        A non-root joint that stays on the line of its rest offset from its parent in every
        sample takes the length ratio as its stretch; other translations of non-root joints
        (beyond a moved hips joint, see :func:`_moved_joint_offset`) and scales are not part of
        the pose model and are dropped (logged).

    Raises
    ------
    GltfSkinError
        When the file has no skin, or the rig's joints are not the file's.

    References
    ----------
    Chen, Wu, Lin, Su (2009), section III-C; glTF 2.0 specification 3.11.
    """
    path = Path(path)
    gltf = load_gltf(path)
    st = _structure(gltf, path)
    joint_nodes = _rig_joint_nodes(path, st, rig)
    rest_trs = [_node_trs(nd) for nd in gltf.nodes]
    lrest = local_rest_transforms(rig)
    parsed = _node_animations(gltf, path)
    # One rate for the whole file: a two-key clip ("Rest Pose") says nothing about the rate.
    rate = fps or _infer_fps([s.times for _, smps in parsed for s in smps])
    clips: list[Clip] = []
    for name, samplers in parsed:
        at = _sample_times(path, name, samplers, rate, len(gltf.nodes))
        # (J, T, 4, 4): M_j must equal the node's world transform
        target = _node_world(st, rest_trs, samplers, at)[joint_nodes]
        pose = _solve_pose(rig, lrest, target)
        root = int(rig.roots[0])
        translation = target[root][:, :3, 3] - rig.rest_frames[root][:3, 3]
        translation += _moved_joint_offset(rig, target, pose.frames, path.name, name)
        # Keep consecutive quaternions on one hemisphere so sample-to-sample slerps are short.
        rot = pose.rotations
        flip = np.sum(rot[1:] * rot[:-1], axis=2) < 0
        sign = np.cumprod(np.where(flip, -1.0, 1.0), axis=0)
        rot[1:] *= sign[..., None]
        clips.append(Clip(name, rate, at - at[0], rot, translation, rig.names, pose.stretches))
        logger.debug("%s: clip %r, %d samples at %g fps", path.name, name, at.size, rate)
    return clips


def _stretch_factor(parent: FloatArray, child: FloatArray, rest_offset: FloatArray
                    ) -> FloatArray | None:
    """``(T,)`` length factors of a joint's offset from its parent, or None (not a stretch).

    A stretch keeps the joint on the line of its rest offset in the parent's axes; a joint that
    leaves that line in any sample (a hips joint moved about) is a translation, not a stretch.
    """
    rest_len = float(np.linalg.norm(rest_offset))
    if rest_len <= 1e-12:
        return None
    # The child's position in the parent's (animated) frame.
    hom = np.linalg.solve(parent, child[:, :, 3:4])[:, :3, 0]
    length = np.linalg.norm(hom, axis=1)
    factor = length / rest_len
    if np.all(np.abs(factor - 1.0) < 1e-5):
        return None
    along = (hom @ rest_offset) / np.maximum(length * rest_len, 1e-300)
    if np.any(along < 1.0 - 1e-6):
        return None
    factor[np.abs(factor - 1.0) < 1e-6] = 1.0  # float32 files: rest length within rounding
    return np.clip(factor, *STRETCH_RANGE)


def _moved_joint_offset(rig: Rig, target: FloatArray, ours: FloatArray, file: str,
                        clip: str) -> FloatArray:
    """Root offset that carries a translated joint below the root to its animated place.

    Blender rigs often keep a static ``root`` and animate the translation of the ``Hips`` joint
    below it.  The pose model translates roots only; when every joint between the root and the
    translated joint has a single child, moving the root by the joint's offset moves exactly that
    chain, so the skin (which the chain above the hips does not carry) follows the file.
    """
    residual = target[:, :, :3, 3] - ours[:, :, :3, 3]  # (J, T, 3)
    scale = max(float(np.ptp(rig.positions, axis=0).max()), 1e-12)
    moved = np.flatnonzero(np.abs(residual).max(axis=(1, 2)) > 1e-7 * scale)
    if moved.size == 0:
        return np.zeros((*target.shape[1:2], 3))
    k = int(moved[0])
    chain, p = [], int(rig.parents[k])
    while p >= 0:
        chain.append(p)
        p = int(rig.parents[p])
    simple = chain and chain[-1] == int(rig.roots[0]) and all(
        rig.children(c).size == 1 for c in chain)
    others = [int(m) for m in moved if m != k and not rig.is_below(int(m), k)]
    if not simple or others:
        logger.warning("%s: clip %r translates joints below the root; those translations are "
                       "dropped", file, clip)
        return np.zeros((*target.shape[1:2], 3))
    return residual[k]


def _orthonormal(m: FloatArray) -> FloatArray:
    """Nearest rotations of ``(..., 3, 3)`` matrices (polar decomposition by SVD)."""
    u, _, vt = np.linalg.svd(m)
    d = np.sign(np.linalg.det(u @ vt))
    u[..., :, 2] *= d[..., None]
    return u @ vt
