"""The stored camera of a project: position, focal point and up, three lists of three numbers."""

from __future__ import annotations

from typing import Any

import numpy as np

from app.document.codecs.base import Codec, Reader, Writer, vec3
from app.document.document import DocumentState

View = tuple[tuple[float, float, float], ...]


def _encode(view: View | None, w: Writer) -> list[list[float]] | None:
    return None if view is None else [[float(x) for x in v] for v in view]


def _decode(r: Reader, d: Any, loaded: DocumentState) -> View | None:
    """The camera, which must make a view: a distance between the two points, an up that is
    not zero nor along the line of sight."""
    if d is None:
        return None
    if not isinstance(d, list) or len(d) != 3:
        raise r.fail("'view' must be [position, focal point, up]")
    pos, focal, up = (vec3(r, v, "view") for v in d)
    sight = focal - pos
    span = max(float(np.abs(pos).max()), float(np.abs(focal).max()), 1.0)
    if np.linalg.norm(sight) <= 1e-9 * span:
        raise r.fail("'view': the camera's position and focal point coincide")
    if np.linalg.norm(np.cross(sight / np.linalg.norm(sight), up)) <= 1e-9 * max(
            float(np.linalg.norm(up)), 1e-300):
        raise r.fail("'view': the up direction is zero or along the line of sight")
    return tuple(tuple(float(x) for x in v) for v in (pos, focal, up))


VIEW = Codec("view", _encode, _decode)
