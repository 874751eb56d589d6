"""Small valid files for the reader fuzz tests to mutate: a skinned, animated glTF, a BVH, a rig.

They are made here (not read from ``../shared/data``) so that the fuzz tier runs in any clone; the
shared characters only add seeds where they are present.
"""

from __future__ import annotations

import base64
import json
import struct
from pathlib import Path
from typing import Any

import numpy as np
import scipy.sparse as sp

from geometry.animation import Clip
from geometry.io.bvh import bvh_text
from geometry.io.gltf_export import gltf_document
from geometry.io.rignet import write_rignet
from geometry.mesh import TriMesh
from geometry.rig import Rig, frames_from_positions
from tests.geometry.data.mesh_sources import torus


def small_character() -> tuple[TriMesh, Rig, Clip]:
    """A 30-vertex torus bound to a three-joint chain, and a four-frame clip bending it."""
    v, f = torus(6, 5)
    mesh = TriMesh(v, f, "torus")
    pos = np.array([[-2.0, 0.0, 0.0], [0.0, 0.0, 0.0], [2.0, 0.0, 0.0]])
    near = np.argmin(np.linalg.norm(v[:, None, :] - pos[None], axis=2), axis=1)
    weights = sp.csr_array((np.ones(len(v)), (np.arange(len(v)), near)), shape=(len(v), 3))
    rig = Rig(("hip", "knee", "foot"), np.array([-1, 0, 1]), frames_from_positions(pos), weights)
    rot = np.tile([0.0, 0.0, 0.0, 1.0], (4, 3, 1))
    rot[:, 1] = [[0.0, 0.0, np.sin(a / 2), np.cos(a / 2)] for a in np.linspace(0, 1, 4)]
    clip = Clip("bend", 30.0, np.arange(4) / 30.0, rot, np.zeros((4, 3)), rig.names)
    return mesh, rig, clip


def gltf_seed() -> tuple[dict[str, Any], bytes]:
    """The glTF JSON document and binary buffer of :func:`small_character`."""
    mesh, rig, clip = small_character()
    gltf, blob = gltf_document(mesh, rig, [clip])
    return json.loads(gltf.to_json()), blob


def data_uri(blob: bytes, mime: str = "application/octet-stream") -> str:
    return f"data:{mime};base64," + base64.b64encode(blob).decode("ascii")


def glb_bytes(doc: Any, blob: bytes | None) -> bytes:
    """A GLB container of a JSON document (any JSON value, or its text) and a binary chunk."""
    js = (doc if isinstance(doc, str) else json.dumps(doc, separators=(",", ":"))).encode()
    js += b" " * ((-len(js)) % 4)
    chunks = [struct.pack("<II", len(js), 0x4E4F534A), js]
    if blob is not None:
        blob = blob + b"\0" * ((-len(blob)) % 4)
        chunks += [struct.pack("<II", len(blob), 0x004E4942), blob]
    body = b"".join(chunks)
    return struct.pack("<4sII", b"glTF", 2, 12 + len(body)) + body


def write_gltf(path: Path, doc: Any, blob: bytes | None = None) -> Path:
    """``doc`` (a JSON value or its text) as ``.glb`` with ``blob`` as its binary chunk, or as
    ``.gltf`` text."""
    if path.suffix == ".glb":
        path.write_bytes(glb_bytes(doc, blob))
    else:
        path.write_text(doc if isinstance(doc, str) else json.dumps(doc), encoding="utf-8")
    return path


def embedded(doc: dict[str, Any], blob: bytes, mime: str = "application/octet-stream"
             ) -> dict[str, Any]:
    """A copy of ``doc`` whose first buffer holds ``blob`` as a data URI (a ``.gltf`` file)."""
    out = json.loads(json.dumps(doc))
    out["buffers"][0]["uri"] = data_uri(blob, mime)
    return out


def bvh_seed() -> str:
    """The BVH text of :func:`small_character`'s clip."""
    _, rig, clip = small_character()
    return bvh_text(rig.with_weights(None), clip)


def rignet_seed(path: Path) -> Path:
    """:func:`small_character`'s rig with its skin, in RigNet text."""
    _, rig, _ = small_character()
    write_rignet(path, rig)
    return path
