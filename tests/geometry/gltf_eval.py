"""An independent evaluation of a skinned, animated glTF: pygltflib and the specification's
formulas, none of our reader's code.

The export tests compare what a file makes an engine draw with what :mod:`geometry` computes:
node TRS at an animation sample, world matrices down the node tree, skin matrices
``world_j @ IBM_j``, morph targets (dense or sparse) added before skinning.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pygltflib
from scipy.spatial.transform import Rotation

_DTYPES = {5121: np.uint8, 5123: np.uint16, 5125: np.uint32, 5126: np.float32}
_SIZES = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT4": 16}


def dense_accessor(g: pygltflib.GLTF2, accessor: int) -> np.ndarray:
    """A dense accessor as ``(count, size)`` rows, decoded from pygltflib's buffer bytes."""
    acc = g.accessors[accessor]
    bv = g.bufferViews[acc.bufferView]
    uri = g.buffers[bv.buffer].uri
    data = g.get_data_from_buffer_uri(uri) if uri else g.binary_blob()
    dtype, size = np.dtype(_DTYPES[acc.componentType]), _SIZES[acc.type]
    stride = bv.byteStride or dtype.itemsize * size
    start = (bv.byteOffset or 0) + (acc.byteOffset or 0)
    rows = [np.frombuffer(data, dtype, size, start + i * stride) for i in range(acc.count)]
    return np.array(rows).reshape(acc.count, size)


class GltfEval:
    """One file, read by pygltflib; the first skin, mesh primitive and animation."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.g = pygltflib.GLTF2().load(str(path))
        g = self.g
        self.skin = g.skins[0]
        self.joints = list(self.skin.joints)
        self.prim = g.meshes[0].primitives[0]
        ibm = dense_accessor(g, self.skin.inverseBindMatrices).reshape(-1, 4, 4)
        self.ibm = ibm.transpose(0, 2, 1).astype(float)  # glTF is column-major
        self.positions = self.read(self.prim.attributes.POSITION)
        n = self.positions.shape[0]
        ji = self.read(self.prim.attributes.JOINTS_0).astype(int)
        wv = self.read(self.prim.attributes.WEIGHTS_0)
        self.weights = np.zeros((n, len(self.joints)))
        np.add.at(self.weights, (np.repeat(np.arange(n), ji.shape[1]), ji.ravel()), wv.ravel())
        self.parent = {c: p for p, node in enumerate(g.nodes) for c in (node.children or [])}

    def read(self, accessor: int) -> np.ndarray:
        """An accessor as float64 rows; a sparse one is decoded by hand (zeros + entries)."""
        acc = self.g.accessors[accessor]
        if acc.sparse is None:
            return dense_accessor(self.g, accessor).astype(float)
        assert acc.bufferView is None, "sparse accessors over a base view are not used here"
        blob = self.g.binary_blob()

        def view(i: int) -> bytes:
            bv = self.g.bufferViews[i]
            return blob[(bv.byteOffset or 0):(bv.byteOffset or 0) + bv.byteLength]

        s = acc.sparse
        idx = np.frombuffer(view(s.indices.bufferView), np.uint32)[: s.count]
        size = {"SCALAR": 1, "VEC3": 3, "VEC4": 4}[acc.type]
        val = np.frombuffer(view(s.values.bufferView), np.float32)[: size * s.count]
        out = np.zeros((acc.count, size))
        out[idx] = val.reshape(-1, size)
        return out

    def channels(self, path: str) -> list[tuple[int, np.ndarray, np.ndarray]]:
        """``(node, input times, output values)`` of every channel of the first animation
        targeting ``path`` ("translation", "rotation", "scale" or "weights")."""
        anim = self.g.animations[0]
        out = []
        for ch in anim.channels:
            if ch.target.path == path:
                sampler = anim.samplers[ch.sampler]
                out.append((ch.target.node, self.read(sampler.input)[:, 0],
                            self.read(sampler.output)))
        return out

    def node_trs(self, k: int) -> dict[int, list[np.ndarray]]:
        """Translation, rotation and scale of every node at sample ``k`` of the animation."""
        trs = {}
        for i, node in enumerate(self.g.nodes):
            trs[i] = [np.array(node.translation or [0.0, 0.0, 0.0], dtype=float),
                      np.array(node.rotation or [0.0, 0.0, 0.0, 1.0], dtype=float),
                      np.array(node.scale or [1.0, 1.0, 1.0], dtype=float)]
        for slot, path in enumerate(("translation", "rotation", "scale")):
            for node, _, values in self.channels(path):
                trs[node][slot] = values[k]
        return trs

    def world(self, k: int) -> np.ndarray:
        """``(J, 4, 4)`` world matrices of the skin's joints at sample ``k``."""
        trs = self.node_trs(k)
        cache: dict[int, np.ndarray] = {}

        def world_of(i: int) -> np.ndarray:
            if i not in cache:
                t, q, s = trs[i]
                m = np.eye(4)
                m[:3, :3] = Rotation.from_quat(q).as_matrix() * s[None, :]
                m[:3, 3] = t
                p = self.parent.get(i)
                cache[i] = m if p is None else world_of(p) @ m
            return cache[i]

        return np.stack([world_of(j) for j in self.joints])

    def skin_matrices(self, k: int) -> np.ndarray:
        """``(J, 4, 4)`` joint matrices ``world_j @ IBM_j`` at sample ``k``."""
        return self.world(k) @ self.ibm

    def morph_targets(self) -> np.ndarray:
        """``(K, n, 3)`` POSITION morph targets of the primitive (``(0, n, 3)`` without)."""
        targets = self.prim.targets or []
        n = self.positions.shape[0]
        return np.stack([self.read(t["POSITION"]) for t in targets]) if targets else (
            np.zeros((0, n, 3)))

    def vertices(self, k: int, morph_weights: np.ndarray | None = None) -> np.ndarray:
        """Skinned positions at sample ``k``: rest + weighted morph targets, then LBS."""
        rest = self.positions
        if morph_weights is not None:
            rest = rest + np.tensordot(np.asarray(morph_weights, dtype=float),
                                       self.morph_targets(), axes=1)
        m = self.skin_matrices(k)
        moved = np.einsum("jab,nb->nja", m[:, :3, :3], rest) + m[None, :, :3, 3]
        return np.einsum("nj,nja->na", self.weights, moved)
