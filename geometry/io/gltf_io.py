"""glTF 2.0 (.gltf/.glb) reading: the validated document, its accessors, and its meshes.

:func:`load_gltf` parses a file with the standard library (``json``, ``struct``) and checks the
whole document before anything reads from it: every index names an existing object, the node
hierarchy is a forest, node transforms are finite, and accessors, buffer views and buffers fit
into each other and into the bytes the file holds.  :func:`read_accessor` is the only place that
turns buffer bytes into arrays; the mesh reader here and the skin and animation reader
(:mod:`geometry.io.gltf_skin`) both read through it.

A buffer is the GLB binary chunk, a base64 data URI (``application/octet-stream`` or
``application/gltf-buffer``) or a file named by a relative URI, resolved (percent-decoded, links
followed) inside the folder of the glTF file only: a file elsewhere is never opened.

References
----------
Khronos glTF 2.0 specification, sections 3.5 (scenes and nodes), 3.6 (binary data storage),
3.7 (geometry) and 4.4 (GLB).
"""

from __future__ import annotations

import base64
import binascii
import json
import math
import struct
import urllib.parse
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from geometry.bounded import MAX_BINARY_BYTES, MAX_TEXT_BYTES, read_bounded
from geometry.errors import MeshReadError
from geometry.mesh import TriMesh
from geometry.types import FloatArray

COMPONENT_DTYPES = {5120: np.int8, 5121: np.uint8, 5122: np.int16, 5123: np.uint16,
                    5125: np.uint32, 5126: np.float32}
TYPE_SIZES = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}
FLOAT = 5126
#: MIME types of a base64 buffer data URI (specification 3.6.1.1)
BUFFER_MIME_TYPES = ("application/octet-stream", "application/gltf-buffer")
_GLB_JSON, _GLB_BIN = 0x4E4F534A, 0x004E4942
_ARRAYS = ("accessors", "bufferViews", "buffers", "nodes", "meshes", "skins", "animations",
           "scenes")


class GltfObject:
    """Attribute view of a JSON object: missing keys read as ``None`` (as pygltflib's fields).

    Nested objects are wrapped when read, one level at a time, so that deep junk in a field no
    reader looks at (``extras``) is never walked.
    """

    def __init__(self, d: dict[str, Any]) -> None:
        self._d = d

    def __getattr__(self, name: str) -> Any:
        if name.startswith("__"):
            raise AttributeError(name)
        return _wrap(self._d.get(name))

    def __getitem__(self, name: str) -> Any:
        return _wrap(self._d[name])



def _wrap(v: Any) -> Any:
    if isinstance(v, dict):
        return GltfObject(v)
    if isinstance(v, list):
        return [GltfObject(x) if isinstance(x, dict) else x for x in v]
    return v


def _is_index(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _numbers(v: Any, n: int) -> bool:
    """Whether ``v`` is a list of ``n`` finite numbers."""
    return (isinstance(v, list) and len(v) == n and all(
        isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x) for x in v))


class GltfDocument:
    """A glTF document checked by :func:`load_gltf`, with its buffers' bytes on demand.

    Attributes
    ----------
    accessors, bufferViews, buffers, nodes, meshes, skins, animations, scenes : list
        The document's arrays, as :class:`GltfObject` s (attribute names as in the file).
    scene : int
        The scene to show (the ``scene`` field, else 0); meaningful when ``scenes`` is not empty.
    parent : list of int
        Parent node of each node, ``-1`` for a root.
    path : Path
        The file.
    """

    def __init__(self, path: Path, doc: dict[str, Any], blob: bytes | None) -> None:
        self.path = path
        self._blob = blob
        self._data: dict[int, bytes] = {}
        for key in _ARRAYS:
            setattr(self, key, _wrap(doc.get(key, [])))
        self.scene: int = doc.get("scene") or 0
        self.parent: list[int] = []

    # -- buffers -----------------------------------------------------------------------------

    def buffer_data(self, index: int) -> bytes:
        """The bytes of buffer ``index`` (its first ``byteLength``).

        Raises
        ------
        MeshReadError
            When the data is missing or shorter than ``byteLength``, a data URI is not a base64
            buffer, or a URI points outside the file's folder or to another scheme.
        """
        if index not in self._data:
            buf = self.buffers[index]
            uri = buf.uri
            name = self.path.name
            if uri is None:
                data = self._blob
                if data is None:
                    raise MeshReadError(f"{name}: buffer {index} has no URI and the file has no "
                                        "binary chunk; the file is damaged")
            elif uri.startswith("data:"):
                data = self._data_uri(index, uri)
            else:
                data = self._external(index, uri)
            if len(data) < buf.byteLength:
                raise MeshReadError(f"{name}: buffer {index} holds {len(data)} bytes but declares "
                                    f"{buf.byteLength}; the file is truncated or damaged")
            self._data[index] = data[: buf.byteLength]
        return self._data[index]

    def _data_uri(self, index: int, uri: str) -> bytes:
        head, _, payload = uri[5:].partition(",")
        mime, _, encoding = head.partition(";")
        if mime not in BUFFER_MIME_TYPES or encoding != "base64":
            raise MeshReadError(
                f"{self.path.name}: buffer {index} is a data URI of type {head[:60]!r}; glTF "
                f"buffers are base64 data of type {' or '.join(BUFFER_MIME_TYPES)}")
        try:
            return base64.b64decode(payload, validate=True)
        except (binascii.Error, ValueError):
            raise MeshReadError(f"{self.path.name}: the base64 data of buffer {index} is "
                                "damaged") from None

    def _external(self, index: int, uri: str) -> bytes:
        name = self.path.name
        shown = uri if len(uri) <= 80 else uri[:77] + "..."
        parts = urllib.parse.urlsplit(uri)
        if parts.scheme or parts.netloc:
            raise MeshReadError(f"{name}: buffer {index} ({shown!r}) is not a file beside the "
                                "glTF file; only files in its folder and data URIs are read")
        rel = urllib.parse.unquote(parts.path).replace("\\", "/")
        try:
            folder = self.path.parent.resolve()
            target = (folder / rel).resolve()
            if not target.is_relative_to(folder):
                raise MeshReadError(f"{name}: buffer {index} ({shown!r}) lies outside the glTF "
                                    "file's folder; buffers are read from that folder only")
            if not target.is_file():
                what = "is a folder" if target.is_dir() else "is missing"
                raise MeshReadError(f"{name}: the data of buffer {index} ({shown!r}) {what}; "
                                    "keep the .bin file beside the .gltf file")
            return read_bounded(target, limit=MAX_BINARY_BYTES, what="glTF buffer",
                                error=MeshReadError)
        except (OSError, ValueError) as exc:
            raise MeshReadError(f"{name}: cannot read its buffer {shown!r} "
                                f"({getattr(exc, 'strerror', None) or exc})") from None


def _parse(path: Path) -> tuple[Any, bytes | None]:
    """The JSON value and the binary chunk of a ``.gltf`` or ``.glb`` file."""
    name = path.name
    limit = MAX_BINARY_BYTES if path.suffix.lower() == ".glb" else MAX_TEXT_BYTES
    raw = read_bounded(path, limit=limit, what="glTF file", error=MeshReadError)
    blob = None
    try:
        if raw[:4] == b"glTF":
            if len(raw) < 20:
                raise ValueError("the GLB header is cut short")
            _, version, total = struct.unpack_from("<4sII", raw, 0)
            if version != 2:
                raise ValueError(f"GLB version {version}; this program reads version 2")
            if total > len(raw):
                raise ValueError(f"the GLB header says {total} bytes, the file has {len(raw)}")
            pos, text = 12, None
            while pos + 8 <= total:
                length, kind = struct.unpack_from("<II", raw, pos)
                if pos + 8 + length > total:
                    raise ValueError("a GLB chunk runs past the end of the file")
                chunk = raw[pos + 8 : pos + 8 + length]
                if text is None and kind != _GLB_JSON:
                    raise ValueError("the first GLB chunk is not JSON")
                if kind == _GLB_JSON and text is None:
                    text = chunk.decode("utf-8")
                elif kind == _GLB_BIN and blob is None:
                    blob = chunk
                pos += 8 + length
            if text is None:
                raise ValueError("no JSON chunk")
        else:
            text = raw.decode("utf-8-sig")
        doc = json.loads(text)
    except RecursionError:
        raise MeshReadError(f"{name}: not a readable glTF file (its JSON is nested too deeply)"
                            ) from None
    except (ValueError, UnicodeDecodeError, struct.error) as exc:
        raise MeshReadError(f"{name}: not a readable glTF file ({str(exc)[:200]})") from None
    return doc, blob


def load_gltf(path: str | Path) -> GltfDocument:
    """Read and check a ``.gltf``/``.glb`` file (see the module notes).

    Raises
    ------
    MeshReadError
        Naming the first object of the document that is malformed or refers to a missing one.
    """
    path = Path(path)
    doc, blob = _parse(path)
    if not isinstance(doc, dict):
        raise MeshReadError(f"{path.name}: not a glTF file: its JSON must be an object, not "
                            f"{type(doc).__name__}")
    gltf = GltfDocument(path, doc, blob)
    _Checker(path.name, doc).run(gltf)
    return gltf


class _Checker:
    """The structural checks of :func:`load_gltf`, one method per array of the document."""

    def __init__(self, name: str, doc: dict[str, Any]) -> None:
        self.name = name
        self.doc = doc
        self.sizes: dict[str, int] = {}

    def fail(self, msg: str) -> MeshReadError:
        return MeshReadError(f"{self.name}: {msg}; the file is damaged")

    def index(self, value: Any, array: str, where: str, singular: str | None = None) -> int:
        what = singular or array[:-1]
        if not _is_index(value):
            raise self.fail(f"{where} refers to {what} {str(value)[:40]!r}, not an index")
        if not 0 <= value < self.sizes[array]:
            raise self.fail(f"{where} refers to a missing {what} {value}")
        return value

    def run(self, gltf: GltfDocument) -> None:
        for key in _ARRAYS:
            items = self.doc.get(key, [])
            if not isinstance(items, list):
                raise self.fail(f"'{key}' must be a list")
            for i, item in enumerate(items):
                if not isinstance(item, dict):
                    raise self.fail(f"{key[:-1]} {i} must be an object")
            self.sizes[key] = len(items)
        self.buffers()
        self.views()
        self.accessors()
        self.meshes()
        gltf.parent = self.nodes()
        self.scenes(gltf.parent)
        self.skins()
        self.animations()

    def count(self, obj: dict[str, Any], key: str, where: str, *, minimum: int,
              default: int | None = None) -> int:
        v = obj.get(key, default)
        if not _is_index(v) or v < minimum:
            raise self.fail(f"{where} has {key} {str(v)[:40]!r}; it must be a whole number of at "
                            f"least {minimum}")
        return v

    def buffers(self) -> None:
        for i, b in enumerate(self.doc.get("buffers", [])):
            self.count(b, "byteLength", f"buffer {i}", minimum=1)
            if "uri" in b and not isinstance(b["uri"], str):
                raise self.fail(f"buffer {i} has a uri that is not text")

    def views(self) -> None:
        buffers = self.doc.get("buffers", [])
        for i, v in enumerate(self.doc.get("bufferViews", [])):
            where = f"bufferView {i}"
            b = self.index(v.get("buffer"), "buffers", where)
            offset = self.count(v, "byteOffset", where, minimum=0, default=0)
            length = self.count(v, "byteLength", where, minimum=1)
            if offset + length > buffers[b]["byteLength"]:
                raise self.fail(f"{where} runs past the end of buffer {b}")
            stride = v.get("byteStride")
            if stride is not None and (not _is_index(stride) or not 4 <= stride <= 252
                                       or stride % 4):
                raise self.fail(f"{where} has byteStride {str(stride)[:40]!r}; it must be a "
                                "multiple of 4 from 4 to 252")

    def accessors(self) -> None:
        for i, a in enumerate(self.doc.get("accessors", [])):
            where = f"accessor {i}"
            ct, kind = a.get("componentType"), a.get("type")
            if not _is_index(ct) or ct not in COMPONENT_DTYPES:
                raise self.fail(f"{where} has the unknown componentType {str(ct)[:40]!r}")
            if not isinstance(kind, str) or kind not in TYPE_SIZES:
                raise self.fail(f"{where} has the unknown type {str(kind)[:40]!r}")
            self.count(a, "count", where, minimum=1)
            self.count(a, "byteOffset", where, minimum=0, default=0)
            if "bufferView" in a:
                self.index(a["bufferView"], "bufferViews", where, "bufferView")
            if not isinstance(a.get("normalized", False), bool):
                raise self.fail(f"{where} has a 'normalized' that is not true or false")

    def meshes(self) -> None:
        for m, mesh in enumerate(self.doc.get("meshes", [])):
            prims = mesh.get("primitives")
            if not isinstance(prims, list) or not all(isinstance(p, dict) for p in prims):
                raise self.fail(f"mesh {m} must have a list of primitives")
            for k, prim in enumerate(prims):
                where = f"mesh {m} primitive {k}"
                attrs = prim.get("attributes")
                if not isinstance(attrs, dict):
                    raise self.fail(f"{where} has no attributes object")
                for key, acc in attrs.items():
                    self.index(acc, "accessors", f"{where} {key}", "accessor")
                if "indices" in prim:
                    self.index(prim["indices"], "accessors", f"{where} indices", "accessor")
                mode = prim.get("mode", 4)
                if not _is_index(mode) or not 0 <= mode <= 6:
                    raise self.fail(f"{where} has the unknown mode {str(mode)[:40]!r}")
                targets = prim.get("targets", [])
                if not isinstance(targets, list) or not all(isinstance(t, dict) for t in targets):
                    raise self.fail(f"{where} has malformed morph targets")

    def nodes(self) -> list[int]:
        """Check every node; the parent of each (``-1`` for roots), the hierarchy a forest."""
        nodes = self.doc.get("nodes", [])
        parent = [-1] * len(nodes)
        for i, node in enumerate(nodes):
            where = f"node {i}"
            children = node.get("children", [])
            if not isinstance(children, list):
                raise self.fail(f"{where} has children that are not a list")
            for c in children:
                self.index(c, "nodes", where, "child node")
                if parent[c] >= 0 or c == i:
                    raise self.fail(f"node {c} is a child of more than one node (or of itself): "
                                    "a node hierarchy must be a tree")
                parent[c] = i
            for key, array in (("mesh", "meshes"), ("skin", "skins")):
                if key in node:
                    self.index(node[key], array, where, key)
            if "matrix" in node and not _numbers(node["matrix"], 16):
                raise self.fail(f"{where} has a matrix that is not 16 finite numbers")
            for key, n in (("translation", 3), ("rotation", 4), ("scale", 3)):
                if key in node and not _numbers(node[key], n):
                    raise self.fail(f"{where} has a {key} that is not {n} finite numbers")
            if "rotation" in node and not np.linalg.norm(node["rotation"]) > 1e-12:
                raise self.fail(f"{where} has a zero rotation quaternion")
        # A chain of parents that never reaches a root is a cycle.
        state = [0] * len(nodes)  # 0 unseen, 1 on the current chain, 2 reaches a root
        for start in range(len(nodes)):
            chain, k = [], start
            while k >= 0 and state[k] == 0:
                state[k] = 1
                chain.append(k)
                k = parent[k]
            if k >= 0 and state[k] == 1:
                raise self.fail(f"node {k} is its own ancestor: the node hierarchy has a cycle")
            for c in chain:
                state[c] = 2
        return parent

    def scenes(self, parent: list[int]) -> None:
        if "scene" in self.doc:
            self.index(self.doc["scene"], "scenes", "the document", "scene")
        for s, scene in enumerate(self.doc.get("scenes", [])):
            roots = scene.get("nodes", [])
            if not isinstance(roots, list):
                raise self.fail(f"scene {s} has nodes that are not a list")
            for r in roots:
                self.index(r, "nodes", f"scene {s}", "node")
                if parent[r] >= 0:
                    raise self.fail(f"scene {s} lists node {r}, which is not a root node")
            if len(set(roots)) != len(roots):
                raise self.fail(f"scene {s} lists a node twice")

    def skins(self) -> None:
        for s, skin in enumerate(self.doc.get("skins", [])):
            joints = skin.get("joints")
            if not isinstance(joints, list) or not joints:
                raise self.fail(f"skin {s} has no list of joints")
            for j in joints:
                self.index(j, "nodes", f"skin {s}", "joint node")
            if len(set(joints)) != len(joints):
                raise self.fail(f"skin {s} lists a joint twice")
            if "inverseBindMatrices" in skin:
                self.index(skin["inverseBindMatrices"], "accessors", f"skin {s}", "accessor")

    def animations(self) -> None:
        for a, anim in enumerate(self.doc.get("animations", [])):
            samplers, channels = anim.get("samplers", []), anim.get("channels", [])
            if not isinstance(samplers, list) or not all(isinstance(x, dict) for x in samplers):
                raise self.fail(f"animation {a} has malformed samplers")
            if not isinstance(channels, list) or not all(isinstance(x, dict) for x in channels):
                raise self.fail(f"animation {a} has malformed channels")
            for k, smp in enumerate(samplers):
                where = f"animation {a} sampler {k}"
                for key in ("input", "output"):
                    self.index(smp.get(key), "accessors", f"{where} {key}", "accessor")
                interp = smp.get("interpolation", "LINEAR")
                if interp not in ("LINEAR", "STEP", "CUBICSPLINE"):
                    raise self.fail(f"{where} has the unknown interpolation {str(interp)[:40]!r}")
            for k, ch in enumerate(channels):
                where = f"animation {a} channel {k}"
                smp = ch.get("sampler")
                if not _is_index(smp) or not 0 <= smp < len(samplers):
                    raise self.fail(f"{where} refers to a missing sampler {str(smp)[:40]}")
                target = ch.get("target")
                if not isinstance(target, dict):
                    raise self.fail(f"{where} has no target")
                if "node" in target:
                    self.index(target["node"], "nodes", where, "node")


def read_accessor(gltf: GltfDocument, index: int, path: Path, *, role: str = "data",
                  types: tuple[str, ...] | None = None,
                  components: tuple[int, ...] | None = None) -> np.ndarray:
    """The data of accessor ``index`` as a numpy array of shape ``(count, size)``.

    Parameters
    ----------
    gltf : GltfDocument
    index : int
    path : Path
        The file (for messages).
    role : str
        What the data is (for messages), e.g. ``"POSITION"``.
    types, components : tuple, optional
        The accessor types (``"VEC3"``) and component types (5126) the role allows.

    Raises
    ------
    MeshReadError
        When the accessor does not exist, has the wrong type for its role, has no buffer view
        (sparse), reaches past its buffer view, or holds NaN or infinite floats.
    """
    name = path.name
    if not _is_index(index) or not 0 <= index < len(gltf.accessors):
        raise MeshReadError(f"{name}: accessor {index} ({role}) does not exist; the file is "
                            "damaged")
    acc = gltf.accessors[index]
    where = f"accessor {index} ({role})"
    if (types is not None and acc.type not in types) or (
            components is not None and acc.componentType not in components):
        raise MeshReadError(
            f"{name}: {where} is {acc.type} of component type {acc.componentType}; {role} must "
            f"be {' or '.join(types or (acc.type,))} of component type "
            f"{' or '.join(map(str, components or (acc.componentType,)))}")
    if acc.bufferView is None:
        raise MeshReadError(f"{name}: {where} has no data (sparse or missing bufferView); "
                            "re-export the file")
    view = gltf.bufferViews[acc.bufferView]
    dtype = np.dtype(COMPONENT_DTYPES[acc.componentType])
    size = TYPE_SIZES[acc.type]
    element = dtype.itemsize * size
    stride = view.byteStride or element
    if stride < element:
        raise MeshReadError(f"{name}: {where}: bufferView {acc.bufferView} has byteStride "
                            f"{stride}, less than an element's {element} bytes")
    need = (acc.byteOffset or 0) + stride * (acc.count - 1) + element
    if need > view.byteLength:
        raise MeshReadError(f"{name}: {where} runs past the end of bufferView {acc.bufferView} "
                            f"({acc.count} elements need {need} bytes, the view has "
                            f"{view.byteLength})")
    data = gltf.buffer_data(view.buffer)
    start = (view.byteOffset or 0) + (acc.byteOffset or 0)
    raw = np.frombuffer(data, dtype=np.uint8, count=need - (acc.byteOffset or 0), offset=start)
    rows = np.lib.stride_tricks.as_strided(raw, shape=(acc.count, element), strides=(stride, 1))
    out = rows.copy().view(dtype).reshape(acc.count, size)
    if dtype.kind == "f" and not np.all(np.isfinite(out)):
        raise MeshReadError(f"{name}: {where} holds NaN or infinite numbers")
    return out


def node_matrix(node: GltfObject) -> FloatArray:
    """``(4, 4)`` local transform of a node: its ``matrix`` or ``T R S`` (specification 3.5.3)."""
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


def scene_roots(gltf: GltfDocument) -> list[int]:
    """The root nodes of the default scene (every root node when the file has no scene)."""
    if gltf.scenes:
        return list(gltf.scenes[gltf.scene].nodes or [])
    return [i for i, p in enumerate(gltf.parent) if p < 0]


def triangle_primitives(gltf: GltfDocument) -> Iterator[tuple[int, FloatArray, GltfObject]]:
    """``(node, placement, primitive)`` of every triangle primitive of the default scene.

    ``placement`` is the node's world matrix, or the identity for a skinned node (a skinned
    mesh is placed by its joints, not its node: specification 3.7.3).  The order is the one
    :func:`read_gltf_mesh` merges the primitives in.
    """
    stack = [(r, np.eye(4)) for r in scene_roots(gltf)]
    while stack:  # the hierarchy is a checked forest: every node comes once
        ni, parent = stack.pop()
        node = gltf.nodes[ni]
        world = parent @ node_matrix(node)
        if node.mesh is not None:
            place = np.eye(4) if node.skin is not None else world
            for prim in gltf.meshes[node.mesh].primitives:
                if prim.mode not in (None, 4) or prim.attributes.POSITION is None:
                    continue
                yield ni, place, prim
        stack.extend((c, world) for c in (node.children or []))


def read_positions(gltf: GltfDocument, prim: GltfObject, place: FloatArray) -> FloatArray:
    """``(n, 3)`` float64 positions of a primitive, placed by ``place``."""
    p = read_accessor(gltf, prim.attributes.POSITION, gltf.path, role="POSITION",
                      types=("VEC3",), components=(FLOAT,)).astype(np.float64)
    return p @ place[:3, :3].T + place[:3, 3]


def read_gltf_mesh(path: str | Path, gltf: GltfDocument | None = None) -> TriMesh:
    """All triangle primitives of a glTF file, merged, in the scene's world coordinates.

    Node transforms of the default scene are applied; vertices are not welded.  ``gltf`` is the
    file's document when the caller has it already (:func:`load_gltf`).
    """
    path = Path(path)
    gltf = load_gltf(path) if gltf is None else gltf
    verts: list[np.ndarray] = []
    faces: list[np.ndarray] = []
    offset = 0
    for _ni, place, prim in triangle_primitives(gltf):
        p = read_positions(gltf, prim, place)
        if prim.indices is not None:
            idx = read_accessor(gltf, prim.indices, path, role="indices", types=("SCALAR",),
                                components=(5121, 5123, 5125)).astype(np.int64)
            if idx.size % 3:
                raise MeshReadError(f"{path.name}: a triangle list has {idx.size} indices, not "
                                    "a multiple of 3")
            idx = idx.reshape(-1, 3)
        else:
            if p.shape[0] % 3:
                raise MeshReadError(f"{path.name}: a triangle list has {p.shape[0]} vertices, "
                                    "not a multiple of 3")
            idx = np.arange(p.shape[0], dtype=np.int64).reshape(-1, 3)
        if idx.size and idx.max() >= p.shape[0]:
            raise MeshReadError(f"{path.name}: a triangle index is out of range")
        verts.append(p)
        faces.append(idx + offset)
        offset += p.shape[0]
    if not verts:
        raise MeshReadError(f"{path.name}: the glTF file holds no triangle mesh")
    return TriMesh(np.concatenate(verts), np.concatenate(faces), path.stem)
