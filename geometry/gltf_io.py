"""glTF 2.0 (.gltf/.glb) reading of meshes (and, later, skins and animations)."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

from geometry.errors import MeshReadError
from geometry.mesh import TriMesh

_COMPONENT_DTYPES = {5120: np.int8, 5121: np.uint8, 5122: np.int16, 5123: np.uint16,
                     5125: np.uint32, 5126: np.float32}
_TYPE_SIZES = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT4": 16}


def _load(path: Path):
    import pygltflib

    try:
        with warnings.catch_warnings():
            # pygltflib warns (rather than fails) on buffers it cannot identify
            warnings.simplefilter("ignore")
            gltf = pygltflib.GLTF2().load(str(path))
    except Exception as exc:  # pygltflib raises many types on bad input
        raise MeshReadError(f"{path.name}: not a readable glTF file ({exc})") from None
    if gltf is None:
        raise MeshReadError(f"{path.name}: not a readable glTF file")
    return gltf


def read_accessor(gltf, index: int, path: Path) -> np.ndarray:
    """The data of accessor ``index`` as a numpy array of shape ``(count, size)``."""
    if not 0 <= index < len(gltf.accessors):
        raise MeshReadError(f"{path.name}: accessor {index} does not exist; the file is damaged")
    acc = gltf.accessors[index]
    if acc.componentType not in _COMPONENT_DTYPES or acc.type not in _TYPE_SIZES:
        raise MeshReadError(f"{path.name}: accessor {index} has an invalid type")
    if acc.bufferView is None or not 0 <= acc.bufferView < len(gltf.bufferViews):
        raise MeshReadError(f"{path.name}: accessor {index} has no data (sparse or missing "
                            "bufferView); re-export the file")
    view = gltf.bufferViews[acc.bufferView]
    if not 0 <= view.buffer < len(gltf.buffers):
        raise MeshReadError(f"{path.name}: buffer {view.buffer} does not exist")
    uri = gltf.buffers[view.buffer].uri
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        data = gltf.get_data_from_buffer_uri(uri) if uri else gltf.binary_blob()
    if data is None:
        where = f" ('{uri}')" if uri and not uri.startswith("data:") else ""
        raise MeshReadError(
            f"{path.name}: the data of buffer {view.buffer}{where} is missing; keep the .bin "
            "file beside the .gltf file"
        )
    dtype = np.dtype(_COMPONENT_DTYPES[acc.componentType])
    size = _TYPE_SIZES[acc.type]
    stride = view.byteStride or dtype.itemsize * size
    start = (view.byteOffset or 0) + (acc.byteOffset or 0)
    need = start + stride * (acc.count - 1) + dtype.itemsize * size if acc.count else start
    if need > len(data):
        raise MeshReadError(f"{path.name}: accessor {index} runs past the end of its buffer")
    raw = np.frombuffer(data, dtype=np.uint8, count=need - start, offset=start)
    if stride == dtype.itemsize * size:
        out = raw.view(dtype).reshape(acc.count, size)
    else:
        rows = np.lib.stride_tricks.as_strided(
            raw, shape=(acc.count, dtype.itemsize * size), strides=(stride, 1)
        )
        out = np.ascontiguousarray(rows).view(dtype).reshape(acc.count, size)
    return out.copy()


def read_gltf_mesh(path: str | Path) -> TriMesh:
    """All triangle primitives of a glTF file, merged, in the scene's world coordinates.

    Node transforms of the default scene are applied; vertices are not welded.
    """
    path = Path(path)
    gltf = _load(path)
    verts: list[np.ndarray] = []
    faces: list[np.ndarray] = []
    offset = 0

    def node_matrix(node) -> np.ndarray:
        if node.matrix:
            return np.asarray(node.matrix, dtype=np.float64).reshape(4, 4).T
        from scipy.spatial.transform import Rotation

        m = np.eye(4)
        if node.rotation:
            m[:3, :3] = Rotation.from_quat(node.rotation).as_matrix()
        if node.scale:
            m[:3, :3] = m[:3, :3] @ np.diag(node.scale)
        if node.translation:
            m[:3, 3] = node.translation
        return m

    scene_index = gltf.scene if gltf.scene is not None else 0
    roots = gltf.scenes[scene_index].nodes if gltf.scenes else list(range(len(gltf.nodes)))
    stack = [(r, np.eye(4)) for r in roots]
    visited: set[int] = set()
    while stack:
        ni, parent = stack.pop()
        if ni in visited or not 0 <= ni < len(gltf.nodes):
            # a node hierarchy must be a forest; a cycle or a dangling index means damage
            raise MeshReadError(f"{path.name}: node {ni} is listed twice or does not exist")
        visited.add(ni)
        node = gltf.nodes[ni]
        world = parent @ node_matrix(node)
        if node.mesh is not None and not 0 <= node.mesh < len(gltf.meshes):
            raise MeshReadError(f"{path.name}: node {ni} refers to a missing mesh {node.mesh}")
        if node.mesh is not None:
            # A skinned mesh is placed by its joints, not its node (glTF spec 3.7.3).
            place = np.eye(4) if node.skin is not None else world
            for prim in gltf.meshes[node.mesh].primitives:
                if prim.mode not in (None, 4) or prim.attributes.POSITION is None:
                    continue
                p = read_accessor(gltf, prim.attributes.POSITION, path).astype(np.float64)
                p = p @ place[:3, :3].T + place[:3, 3]
                if prim.indices is not None:
                    idx = read_accessor(gltf, prim.indices, path).astype(np.int64).reshape(-1, 3)
                else:
                    idx = np.arange(p.shape[0], dtype=np.int64).reshape(-1, 3)
                if idx.size and (idx.max() >= p.shape[0] or idx.min() < 0):
                    raise MeshReadError(f"{path.name}: a triangle index is out of range")
                verts.append(p)
                faces.append(idx + offset)
                offset += p.shape[0]
        stack.extend((c, world) for c in (node.children or []))
    if not verts:
        raise MeshReadError(f"{path.name}: the glTF file holds no triangle mesh")
    return TriMesh(np.concatenate(verts), np.concatenate(faces), path.stem)
