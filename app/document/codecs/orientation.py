"""The character's orientation in a project (version 4 on): its up axis and facing."""

from __future__ import annotations

from typing import Any

from app.document.codecs.base import Codec, Reader, Writer, obj
from app.document.document import DocumentState
from geometry.orientation import Orientation, detect_orientation


def _encode(orientation: Orientation, w: Writer) -> dict[str, str]:
    return {"up": orientation.up, "forward": orientation.forward}


def _decode(r: Reader, d: Any, loaded: DocumentState) -> Orientation:
    """The stored orientation; a file before version 4 gets its mesh's detected one, as opening
    the mesh would."""
    if d is None:
        mesh = loaded.mesh
        return Orientation() if mesh is None else detect_orientation(mesh.vertices, mesh.faces)
    od = obj(r, d, "orientation")
    try:
        return Orientation(str(od.get("up")), str(od.get("forward")))
    except ValueError as exc:
        raise r.fail(f"'orientation' is invalid: {exc}") from None


ORIENTATION = Codec("orientation", _encode, _decode)
