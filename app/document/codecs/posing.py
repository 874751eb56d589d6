"""The posing tools' part of a project: the pinned joints (joint indices of the rig) and the pose
library (named poses by joint name, :mod:`geometry.pose_library`), both in the manifest."""

from __future__ import annotations

from typing import Any

from app.document.codecs.base import Codec, Reader, Writer, integer
from app.document.document import DocumentState
from geometry.errors import DualPoseError
from geometry.pose_library import PoseLibrary

#: named poses in a library, and joints in one of them
MAX_POSES = 1_000
MAX_POSE_JOINTS = 10_000


def _encode_pins(pins: tuple[int, ...], w: Writer) -> list[int] | None:
    return [int(j) for j in pins] if pins else None


def _decode_pins(r: Reader, d: Any, loaded: DocumentState) -> tuple[int, ...]:
    if d is None:
        return ()
    rig = loaded.rig
    if rig is None:
        raise r.fail("pins are stored but the project has no rig")
    if not isinstance(d, list) or len(d) > rig.n_joints:
        raise r.fail(f"'pins' must be a list of at most {rig.n_joints} joints")
    joint = integer(0, rig.n_joints - 1)
    pins = [joint(r, j, "pins") for j in d]
    if len(set(pins)) != len(pins):
        raise r.fail("'pins' names a joint twice")
    return tuple(sorted(pins))


def _encode_library(library: PoseLibrary, w: Writer) -> dict[str, Any] | None:
    return library.to_dict() if library.poses else None


def _decode_library(r: Reader, d: Any, loaded: DocumentState) -> PoseLibrary:
    if d is None:
        return PoseLibrary()
    poses = d.get("poses") if isinstance(d, dict) else None
    if not isinstance(poses, list) or len(poses) > MAX_POSES:
        raise r.fail(f"'pose_library' must hold a list of at most {MAX_POSES} poses")
    for p in poses:
        joints = p.get("joints") if isinstance(p, dict) else None
        if not isinstance(joints, list) or len(joints) > MAX_POSE_JOINTS:
            raise r.fail(f"'pose_library': a pose must list at most {MAX_POSE_JOINTS} joints")
    try:
        return PoseLibrary.from_dict(d)
    except (DualPoseError, TypeError, ValueError) as exc:
        raise r.fail(f"pose_library: {exc}") from None


PINS = Codec("pins", _encode_pins, _decode_pins, optional=True)
POSE_LIBRARY = Codec("pose_library", _encode_library, _decode_library, optional=True)
