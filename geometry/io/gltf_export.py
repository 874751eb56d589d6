"""glTF 2.0 export (.glb / .gltf) of a skinned character and its animation clips.

The rig maps one-to-one onto a glTF skin: one node per joint with the rest transform relative to
its parent (``D_parent^-1 D_j``) as TRS, inverse bind matrices ``D_j^-1``, and per vertex the four
largest weights (``JOINTS_0`` / ``WEIGHTS_0``).  Each :class:`geometry.animation.Clip` becomes one
animation with a rotation channel per joint (rest rotation times the pose rotation), a
translation channel per root and per stretched joint (``stretch`` times the rest translation), so
any glTF viewer plays what :func:`geometry.rig.forward_kinematics` computes.

Optionally the first clip carries *corrective shapes* (``morph_frames``): at chosen samples the
exact result of the deformation pipeline (Taubin or dual-resolution smoothing, which no engine
runs) is stored as a morph target, the offset ``d`` in the bind pose that skinning turns into
the missing correction: per vertex ``sum_j w_j M_j D_j^-1 (v + d) = e``, so
``d = A^-1 (e - LBS(v))`` with ``A = sum_j w_j R_j`` the blended rotation, computed with the very
four float32 weights the file carries.  A weights channel switches each shape on at its sample
and blends neighbours linearly between them, so an engine shows the exact result at those
samples and a blend of the two nearest corrections in between.  A shape is stored as a sparse
accessor (only the vertices that move by more than 1e-5 of the bounding-box diagonal) when
smoothing is limited to a region such as the joints, densely when most vertices move.

References
----------
Chen, Wu, Lin, Su (2009), section IV: v' = sum_i w_i M_i D_i^-1 v (linear blend skinning).
Khronos glTF 2.0 specification, sections 3.7.3 (skins) and 3.11 (animations).
"""

from __future__ import annotations

import base64
import json
import logging
import struct
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pygltflib
import scipy.sparse as sp
from scipy.spatial.transform import Rotation

from geometry.animation import Clip
from geometry.atomic import atomic_file
from geometry.errors import DualPoseError
from geometry.mesh import TriMesh
from geometry.normals import vertex_normals
from geometry.rig import Rig, local_rest_transforms, quat_multiply, skinning_matrices
from geometry.types import FloatArray

logger = logging.getLogger(__name__)

_FLOAT, _UBYTE, _USHORT, _UINT = 5126, 5121, 5123, 5125
_ARRAY_BUFFER, _ELEMENT_ARRAY_BUFFER = 34962, 34963
MAX_INFLUENCES = 4


class ExportError(DualPoseError):
    """A file could not be exported."""


def top_influences(weights: sp.csr_array, k: int = MAX_INFLUENCES) -> tuple[np.ndarray, FloatArray]:
    """The ``k`` largest weights of every vertex, renormalized to sum to one.

    Parameters
    ----------
    weights : (n, J) csr_array
    k : int

    Returns
    -------
    joints : (n, k) int64
        Joint indices, unused slots 0.
    values : (n, k) float64
        Weights, largest first, unused slots 0, rows summing to one (a vertex with no weight
        gets joint 0 with weight 1).
    """
    w = sp.csr_array(weights, copy=True)  # summed and sorted here, not in the caller's arrays
    w.sum_duplicates()
    n = w.shape[0]
    counts = np.diff(w.indptr)
    rows = np.repeat(np.arange(n), counts)
    keep = w.data > 0
    rows, cols, vals = rows[keep], w.indices[keep], w.data[keep]
    order = np.lexsort((-vals, rows))
    rows, cols, vals = rows[order], cols[order], vals[order]
    starts = np.searchsorted(rows, np.arange(n))
    rank = np.arange(rows.size) - starts[rows]
    sel = rank < k
    joints = np.zeros((n, k), dtype=np.int64)
    values = np.zeros((n, k))
    joints[rows[sel], rank[sel]] = cols[sel]
    values[rows[sel], rank[sel]] = vals[sel]
    total = values.sum(axis=1)
    empty = total <= 0
    values[empty, 0] = 1.0
    total[empty] = 1.0
    return joints, values / total[:, None]


def _float32_weights(values: FloatArray) -> np.ndarray:
    """Weights as float32 whose sum is 1 to float32 precision (the validator checks it)."""
    w = values.astype(np.float32)
    residual = 1.0 - w.astype(np.float64).sum(axis=1)
    w[:, 0] = (w[:, 0].astype(np.float64) + residual).astype(np.float32)
    return w


class _Buffer:
    """Accumulates buffer views and accessors, 4-byte aligned."""

    def __init__(self, gltf: pygltflib.GLTF2) -> None:
        self.gltf = gltf
        self.chunks: list[bytes] = []
        self.size = 0

    def add(self, array: np.ndarray, kind: str, component: int, *, target: int | None = None,
            bounds: bool = False, normalized: bool = False) -> int:
        data = np.ascontiguousarray(array).tobytes()
        pad = (-self.size) % 4
        if pad:
            self.chunks.append(b"\0" * pad)
            self.size += pad
        self.gltf.bufferViews.append(pygltflib.BufferView(
            buffer=0, byteOffset=self.size, byteLength=len(data), target=target))
        self.chunks.append(data)
        self.size += len(data)
        count = int(array.shape[0])
        acc = pygltflib.Accessor(bufferView=len(self.gltf.bufferViews) - 1, byteOffset=0,
                                 componentType=component, count=count, type=kind,
                                 normalized=True if normalized else None)
        if bounds:
            flat = array.reshape(count, -1).astype(np.float64)
            acc.min = [float(x) for x in flat.min(axis=0)]
            acc.max = [float(x) for x in flat.max(axis=0)]
        self.gltf.accessors.append(acc)
        return len(self.gltf.accessors) - 1

    def blob(self) -> bytes:
        pad = (-self.size) % 4
        return b"".join(self.chunks) + b"\0" * pad


def _decompose(m: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Translation, unit quaternion (xyzw) and scale of ``(J, 4, 4)`` rest transforms."""
    lin = m[:, :3, :3]
    scale = np.linalg.norm(lin, axis=1)
    u, _, vt = np.linalg.svd(lin / scale[:, None, :])
    rot = u @ vt
    q = Rotation.from_matrix(rot).as_quat()
    return m[:, :3, 3].copy(), q, scale


#: a corrective shape ignores vertex offsets below this fraction of the bounding-box diagonal
MORPH_TOLERANCE = 1e-5


def corrective_offsets(
    vertices: FloatArray,
    joints: np.ndarray,
    values: FloatArray,
    matrices: FloatArray,
    target: FloatArray,
) -> FloatArray:
    """Bind-pose offsets that linear blend skinning turns into ``target``.

    Parameters
    ----------
    vertices : (n, 3) float64
        Rest (bind) positions.
    joints, values : (n, k) int, (n, k) float64
        The influences a file carries (:func:`top_influences`).
    matrices : (J, 4, 4) float64
        Skinning matrices ``M_j D_j^-1`` of the pose.
    target : (n, 3) float64
        The deformed positions to reproduce.

    Returns
    -------
    (n, 3) float64
        ``d`` with ``sum_j w_j M_j D_j^-1 (v + d) = target``; zero where the blended rotation is
        singular (opposite rotations cancelling out), which skinning cannot correct.

    References
    ----------
    Chen, Wu, Lin, Su (2009), sections IV and IV-C (keeping the smoothing's correction under
    plain skinning).
    """
    blend = np.einsum("nk,nkab->nab", values, matrices[joints])
    a, t = blend[:, :3, :3], blend[:, :3, 3]
    lbs = np.einsum("nab,nb->na", a, vertices) + t
    residual = np.asarray(target, dtype=np.float64) - lbs
    det = np.linalg.det(a)
    ok = np.abs(det) > 1e-6
    out = np.zeros_like(residual)
    out[ok] = np.linalg.solve(a[ok], residual[ok][:, :, None])[:, :, 0]
    if not np.all(ok):
        logger.warning("corrective shapes: %d vertices have a singular skin blend; left "
                       "uncorrected", int((~ok).sum()))
    return out


def _target_accessor(buf: _Buffer, offsets: FloatArray, tol: float) -> int:
    """A morph-target POSITION accessor: sparse, holding only the vertices that move (glTF
    3.6.2.3), unless most of them move (a sparse entry costs an index more than a dense one)."""
    gltf = buf.gltf
    d = offsets.astype(np.float32)
    moving = np.flatnonzero(np.abs(d).max(axis=1) > tol)
    if moving.size > 0.75 * d.shape[0]:
        return buf.add(d, "VEC3", _FLOAT, bounds=True)
    if moving.size == 0:
        moving = np.array([0])  # a sparse accessor needs one entry; it stores a zero
    idx_acc = buf.add(moving.astype(np.uint32), "SCALAR", _UINT)
    val_acc = buf.add(d[moving], "VEC3", _FLOAT)
    # The two helper accessors only served to lay out buffer views; the sparse accessor
    # references those views directly.
    idx_view = gltf.accessors[idx_acc].bufferView
    val_view = gltf.accessors[val_acc].bufferView
    del gltf.accessors[val_acc]
    del gltf.accessors[idx_acc]
    dense = np.zeros_like(d)
    dense[moving] = d[moving]
    gltf.accessors.append(pygltflib.Accessor(
        bufferView=None, byteOffset=None, componentType=_FLOAT, count=int(d.shape[0]),
        type="VEC3",
        min=[float(x) for x in dense.min(axis=0)], max=[float(x) for x in dense.max(axis=0)],
        sparse=pygltflib.Sparse(
            count=int(moving.size),
            indices=pygltflib.AccessorSparseIndices(bufferView=idx_view, byteOffset=0,
                                                    componentType=_UINT),
            values=pygltflib.AccessorSparseValues(bufferView=val_view, byteOffset=0))))
    return len(gltf.accessors) - 1


@dataclass(frozen=True)
class _Skinned:
    """Accessors of the skinned mesh's attributes, and the influences they hold."""

    position: int
    normal: int
    indices: int
    joints_0: int
    weights_0: int
    inverse_binds: int
    joints: np.ndarray  # (N, 4) joint of each influence
    values: FloatArray  # (N, 4) its weight


@dataclass(frozen=True)
class _RestTRS:
    """Each joint's rest transform relative to its parent, as TRS."""

    translation: FloatArray  # (J, 3)
    rotation: FloatArray  # (J, 4) xyzw
    scale: FloatArray  # (J, 3)


def _checked_morph_frames(
    mesh: TriMesh, rig: Rig, clips: Sequence[Clip], morph_frames: Sequence[tuple[int, FloatArray]]
) -> list[tuple[int, FloatArray]]:
    """Check that the rig, clips and corrective shapes fit the mesh; the shapes by sample."""
    n, nj = mesh.n_vertices, rig.n_joints
    if rig.weights is None:
        raise ExportError("the rig has no skin weights: bind the skin before exporting")
    if rig.weights.shape[0] != n:
        raise ExportError(f"the rig's weights have {rig.weights.shape[0]} rows for a mesh of "
                          f"{n} vertices: bind the skin again")
    if nj > 65535:
        raise ExportError("glTF skins are limited to 65535 joints")
    for c in clips:
        if c.n_joints != nj:
            raise ExportError(f"clip {c.name!r} has {c.n_joints} joints, the rig {nj}")
    frames = sorted(((int(i), np.asarray(e, dtype=np.float64)) for i, e in morph_frames),
                    key=lambda item: item[0])
    if frames:
        if not clips or clips[0].n_frames == 0:
            raise ExportError("corrective shapes need an animation: key a pose first (I)")
        idx = [i for i, _ in frames]
        if len(set(idx)) != len(idx) or idx[0] < 0 or idx[-1] >= clips[0].n_frames:
            raise ExportError("corrective shapes must be at distinct samples of the animation")
        if any(e.shape != (n, 3) or not np.all(np.isfinite(e)) for _, e in frames):
            raise ExportError(f"a corrective shape needs {n} finite vertex positions")
    return frames


def _add_skinned_mesh(buf: _Buffer, mesh: TriMesh, rig: Rig) -> _Skinned:
    """Positions, normals, indices, four influences per vertex and inverse bind matrices."""
    n, nj = mesh.n_vertices, rig.n_joints
    pos = mesh.vertices.astype(np.float32)
    a_pos = buf.add(pos, "VEC3", _FLOAT, target=_ARRAY_BUFFER, bounds=True)
    a_nrm = buf.add(vertex_normals(mesh.vertices, mesh.faces).astype(np.float32), "VEC3", _FLOAT,
                    target=_ARRAY_BUFFER)
    idx_type = (np.uint16, _USHORT) if n <= 65535 else (np.uint32, _UINT)
    a_idx = buf.add(mesh.faces.reshape(-1).astype(idx_type[0]), "SCALAR", idx_type[1],
                    target=_ELEMENT_ARRAY_BUFFER)
    joints, values = top_influences(rig.weights)
    j_type = (np.uint8, _UBYTE) if nj <= 256 else (np.uint16, _USHORT)
    a_jnt = buf.add(joints.astype(j_type[0]), "VEC4", j_type[1], target=_ARRAY_BUFFER)
    a_wgt = buf.add(_float32_weights(values), "VEC4", _FLOAT, target=_ARRAY_BUFFER)
    ibm = np.linalg.inv(rig.rest_frames)
    # glTF matrices are column-major; the last row must be exactly (0, 0, 0, 1).
    ibm[:, 3, :] = (0.0, 0.0, 0.0, 1.0)
    a_ibm = buf.add(ibm.transpose(0, 2, 1).reshape(nj, 16).astype(np.float32), "MAT4", _FLOAT)
    return _Skinned(a_pos, a_nrm, a_idx, a_jnt, a_wgt, a_ibm, joints, values)


def _add_joint_nodes(gltf: pygltflib.GLTF2, rig: Rig) -> _RestTRS:
    """One node per joint with its rest TRS relative to its parent (node ``j`` = joint ``j``)."""
    t_rest, q_rest, s_rest = _decompose(local_rest_transforms(rig))
    for j in range(rig.n_joints):
        node = pygltflib.Node(name=rig.names[j], translation=[float(x) for x in t_rest[j]],
                              rotation=[float(x) for x in q_rest[j]],
                              children=[int(c) for c in rig.children(j)] or None)
        if np.abs(s_rest[j] - 1.0).max() > 1e-6:
            node.scale = [float(x) for x in s_rest[j]]
        gltf.nodes.append(node)
    return _RestTRS(t_rest, q_rest, s_rest)


def _add_morph_targets(
    buf: _Buffer,
    mesh: TriMesh,
    rig: Rig,
    clip: Clip,
    morph_frames: list[tuple[int, FloatArray]],
    skinned: _Skinned,
) -> list[dict[str, int]]:
    """One POSITION target per corrective shape: its bind-pose offset (see
    :func:`corrective_offsets`), with the float32 weights the file carries."""
    targets = []
    w32 = _float32_weights(skinned.values).astype(np.float64)
    diag = float(np.linalg.norm(mesh.vertices.max(axis=0) - mesh.vertices.min(axis=0)))
    for i, exact in morph_frames:
        mats = skinning_matrices(rig, clip.pose(i))
        d = corrective_offsets(mesh.vertices, skinned.joints, w32, mats, exact)
        targets.append({"POSITION": _target_accessor(buf, d, MORPH_TOLERANCE * diag)})
    return targets


def _add_mesh_and_scene(
    gltf: pygltflib.GLTF2,
    mesh: TriMesh,
    rig: Rig,
    skinned: _Skinned,
    targets: list[dict[str, int]],
    morph_frames: list[tuple[int, FloatArray]],
) -> None:
    """The mesh with its primitive, the skin over the joint nodes, the scene."""
    nj = rig.n_joints
    gltf.meshes.append(pygltflib.Mesh(
        name=mesh.name or "mesh",
        primitives=[pygltflib.Primitive(
            attributes=pygltflib.Attributes(POSITION=skinned.position, NORMAL=skinned.normal,
                                            JOINTS_0=skinned.joints_0,
                                            WEIGHTS_0=skinned.weights_0),
            indices=skinned.indices, mode=4, targets=targets or None)],
        weights=[0.0] * len(targets) or None,
        extras={"targetNames": [f"corrective_{i}" for i, _ in morph_frames]} if targets
        else {}))
    roots = [int(r) for r in rig.roots]
    gltf.skins.append(pygltflib.Skin(name="skeleton", joints=list(range(nj)),
                                     inverseBindMatrices=skinned.inverse_binds,
                                     skeleton=roots[0] if len(roots) == 1 else None))
    gltf.scenes.append(pygltflib.Scene(name="Scene", nodes=[nj, *roots]))
    gltf.scene = 0


def _add_channel(
    anim: pygltflib.Animation, input_: int, output: int, node: int, path: str
) -> None:
    """A LINEAR sampler and the channel that drives ``path`` of ``node`` with it."""
    anim.samplers.append(pygltflib.AnimationSampler(input=input_, output=output,
                                                    interpolation="LINEAR"))
    anim.channels.append(pygltflib.AnimationChannel(
        sampler=len(anim.samplers) - 1,
        target=pygltflib.AnimationChannelTarget(node=node, path=path)))


def _clip_animation(
    buf: _Buffer,
    rig: Rig,
    clip: Clip,
    rest: _RestTRS,
    morph_samples: list[int],
    mesh_node: int,
) -> pygltflib.Animation:
    """The animation of one clip: rotations of every joint, translations of the roots and the
    stretched joints, and (``morph_samples``) the corrective shapes' weights."""
    nj = rig.n_joints
    times = clip.times - clip.times[0]
    a_t = buf.add(times.astype(np.float32), "SCALAR", _FLOAT, bounds=True)
    anim = pygltflib.Animation(name=clip.name or "Animation", samplers=[], channels=[])
    q = quat_multiply(rest.rotation[None], clip.rotations)  # (T, J, 4): node TRS D_p^-1 D_j R_j
    # Same hemisphere sample to sample, so engines that lerp quaternions take the short way.
    flip = np.sum(q[1:] * q[:-1], axis=2) < 0
    q[1:] *= np.cumprod(np.where(flip, -1.0, 1.0), axis=0)[..., None]
    for j in range(nj):
        _add_channel(anim, a_t, buf.add(q[:, j].astype(np.float32), "VEC4", _FLOAT), j,
                     "rotation")
    for r in (int(r) for r in rig.roots):
        tr = (rest.translation[r][None] + clip.translations).astype(np.float32)
        _add_channel(anim, a_t, buf.add(tr, "VEC3", _FLOAT), r, "translation")
    # A stretched bone (Pose.stretch) scales its joint's rest offset from the parent: a
    # translation channel for each joint stretched in any sample, the rest TRS otherwise.
    for j in np.flatnonzero((rig.parents >= 0) & np.any(clip.stretches != 1.0, axis=0)):
        tr = (clip.stretches[:, j, None] * rest.translation[j][None]).astype(np.float32)
        _add_channel(anim, a_t, buf.add(tr, "VEC3", _FLOAT), int(j), "translation")
    if morph_samples:
        # One-hot weights at each shape's sample; LINEAR blends neighbours in between
        # and glTF holds the first/last values outside.
        k = len(morph_samples)
        a_mt = buf.add(times[morph_samples].astype(np.float32), "SCALAR", _FLOAT, bounds=True)
        a_mw = buf.add(np.eye(k, dtype=np.float32).reshape(-1), "SCALAR", _FLOAT)
        _add_channel(anim, a_mt, a_mw, mesh_node, "weights")
    return anim


def gltf_document(
    mesh: TriMesh,
    rig: Rig,
    clips: Sequence[Clip] = (),
    *,
    morph_frames: Sequence[tuple[int, FloatArray]] = (),
) -> tuple[pygltflib.GLTF2, bytes]:
    """The glTF document and its binary buffer (see :func:`export_gltf`)."""
    frames = _checked_morph_frames(mesh, rig, clips, morph_frames)
    gltf = pygltflib.GLTF2(asset=pygltflib.Asset(version="2.0", generator="DualPose"))
    buf = _Buffer(gltf)
    skinned = _add_skinned_mesh(buf, mesh, rig)
    rest = _add_joint_nodes(gltf, rig)
    mesh_node = rig.n_joints
    gltf.nodes.append(pygltflib.Node(name=mesh.name or "mesh", mesh=0, skin=0))
    targets = _add_morph_targets(buf, mesh, rig, clips[0], frames, skinned) if frames else []
    _add_mesh_and_scene(gltf, mesh, rig, skinned, targets, frames)
    for c, clip in enumerate(clips):
        if clip.n_frames == 0:
            continue
        morph_samples = [i for i, _ in frames] if c == 0 and targets else []
        gltf.animations.append(_clip_animation(buf, rig, clip, rest, morph_samples, mesh_node))
    blob = buf.blob()
    gltf.buffers.append(pygltflib.Buffer(byteLength=len(blob)))
    return gltf, blob


def _glb_bytes(doc: dict, blob: bytes) -> bytes:
    js = json.dumps(doc, separators=(",", ":")).encode("utf-8")
    js += b" " * ((-len(js)) % 4)
    bin_chunk = blob + b"\0" * ((-len(blob)) % 4)
    total = 12 + 8 + len(js) + 8 + len(bin_chunk)
    return b"".join([
        struct.pack("<4sII", b"glTF", 2, total),
        struct.pack("<II", len(js), 0x4E4F534A), js,
        struct.pack("<II", len(bin_chunk), 0x004E4942), bin_chunk,
    ])


def _atomic_write(path: Path, data: bytes) -> None:
    with atomic_file(path, error=ExportError, hint=" (choose another folder)") as fh:
        fh.write(data)


def export_gltf(
    path: str | Path,
    mesh: TriMesh,
    rig: Rig,
    clips: Sequence[Clip] = (),
    *,
    binary: bool | None = None,
    separate_buffer: bool = False,
    morph_frames: Sequence[tuple[int, FloatArray]] = (),
) -> Path:
    """Write a skinned character with its animations as glTF 2.0.

    Parameters
    ----------
    path : str or Path
        Output file, ``.glb`` or ``.gltf``.
    mesh : TriMesh
        The rest-pose (dress-pose) mesh.
    rig : Rig
        With weights ``(n_vertices, J)``; the four largest per vertex are kept, renormalized.
    clips : sequence of Clip
        Each becomes one animation (per-joint rotation channels, translation channels of the
        roots and of the stretched joints).
    binary : bool, optional
        GLB container (default: when the suffix is ``.glb``).
    separate_buffer : bool
        For ``.gltf``: write the buffer beside it as ``<stem>.bin`` instead of embedding it as
        base64.
    morph_frames : sequence of (int, (n, 3) float64)
        Corrective shapes: ``(sample index of clips[0], exact deformed positions)`` pairs (see
        the module notes), e.g. the dual-resolution result at each key-pose.

    Returns
    -------
    Path
        The written file.  It is written to a temporary file and renamed, so an existing file is
        never left half-written.

    Raises
    ------
    ExportError
        When the rig has no weights that fit the mesh, or the file cannot be written.

    References
    ----------
    Chen, Wu, Lin, Su (2009), section IV; glTF 2.0 specification 3.7.3, 3.11.
    """
    path = Path(path)
    if binary is None:
        binary = path.suffix.lower() == ".glb"
    if not path.parent.is_dir():
        raise ExportError(f"cannot write {path}: the folder {path.parent} does not exist")
    gltf, blob = gltf_document(mesh, rig, clips, morph_frames=morph_frames)
    if binary:
        doc = json.loads(gltf.to_json())
        _atomic_write(path, _glb_bytes(doc, blob))
    else:
        if separate_buffer:
            bin_path = path.with_suffix(".bin")
            _atomic_write(bin_path, blob)
            gltf.buffers[0].uri = bin_path.name
        else:
            gltf.buffers[0].uri = ("data:application/octet-stream;base64,"
                                   + base64.b64encode(blob).decode("ascii"))
        _atomic_write(path, gltf.to_json(indent=1).encode("utf-8"))
    logger.info("exported %s: %d vertices, %d joints, %d clips", path.name, mesh.n_vertices,
                rig.n_joints, len(clips))
    return path
