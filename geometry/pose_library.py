"""A pose library: named poses (the whole pose, or the joints of a selection) applied with a blend.

A :class:`NamedPose` keeps joint rotations and bone length factors by joint *name*, so it
applies to any rig that has those joints (the same character re-bound, or another one named
alike) and survives joints being added or removed; a full pose also keeps the root translation.
:func:`apply_pose` blends from the current pose towards the stored one: rotations by slerp per
joint (:func:`geometry.animation.slerp`, the shortest arc), length factors and translation
linearly; joints the named pose does not hold keep their current values.

Everything here is a frozen dataclass of arrays with ``to_dict``/``from_dict`` round trips
through plain dicts of lists, strings and floats, ready for a project codec.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from geometry.animation import slerp
from geometry.errors import GeometryError
from geometry.rig import STRETCH_RANGE, Pose, Rig
from geometry.types import FloatArray

logger = logging.getLogger(__name__)


@dataclass(frozen=True, eq=False)
class NamedPose:
    """A stored pose of some joints, by joint name.

    Attributes
    ----------
    name : str
        Shown in the library; not empty.
    joints : tuple of str, length k
        Joint names, unique.
    rotations : (k, 4) float64
        Local rotations ``(x, y, z, w)`` of those joints (:attr:`geometry.rig.Pose.rotations`).
    stretch : (k,) float64
        Their bone length factors (:attr:`geometry.rig.Pose.stretch`).
    translation : (3,) float64 or None
        The root translation, for a full pose; None when the pose leaves it alone.

    Raises
    ------
    GeometryError
        For an empty name, repeated joints, shapes that disagree, non-finite or zero
        quaternions, or length factors outside :data:`geometry.rig.STRETCH_RANGE`.
    """

    name: str
    joints: tuple[str, ...]
    rotations: FloatArray
    stretch: FloatArray
    translation: FloatArray | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name.strip():
            raise GeometryError("a named pose needs a name")
        joints = tuple(self.joints)
        if not all(isinstance(j, str) for j in joints) or len(set(joints)) != len(joints):
            raise GeometryError(f"pose {self.name!r}: joint names must be unique strings")
        k = len(joints)
        try:
            checked = Pose(np.asarray(self.rotations, dtype=np.float64).reshape(k, 4),
                           stretch=np.asarray(self.stretch, dtype=np.float64).reshape(k))
        except (ValueError, TypeError) as exc:
            raise GeometryError(
                f"pose {self.name!r}: {k} joints need (k, 4) rotations and (k,) length factors"
            ) from exc
        except GeometryError as exc:
            raise GeometryError(f"pose {self.name!r}: {exc}") from None
        object.__setattr__(self, "joints", joints)
        object.__setattr__(self, "rotations", checked.rotations)
        object.__setattr__(self, "stretch", checked.stretch)
        if self.translation is not None:
            t = np.asarray(self.translation, dtype=np.float64).reshape(-1).copy()
            if t.shape != (3,) or not np.all(np.isfinite(t)):
                raise GeometryError(f"pose {self.name!r}: the translation must be 3 numbers")
            t.flags.writeable = False
            object.__setattr__(self, "translation", t)

    @property
    def n_joints(self) -> int:
        return len(self.joints)

    def renamed(self, name: str) -> NamedPose:
        return NamedPose(name, self.joints, self.rotations, self.stretch, self.translation)

    def to_dict(self) -> dict[str, Any]:
        """Plain data: ``name``, ``joints``, ``rotations`` (lists of 4), ``stretch``,
        ``translation`` (3 numbers or None)."""
        return {
            "name": self.name,
            "joints": list(self.joints),
            "rotations": self.rotations.tolist(),
            "stretch": self.stretch.tolist(),
            "translation": None if self.translation is None else self.translation.tolist(),
        }

    @staticmethod
    def from_dict(data: Mapping[str, Any]) -> NamedPose:
        """The inverse of :meth:`to_dict`.

        Raises
        ------
        GeometryError
            If a key is missing or a value does not fit (as the constructor).
        """
        if not isinstance(data, Mapping):
            raise GeometryError(f"a named pose must be a mapping, got {type(data).__name__}")
        missing = [k for k in ("name", "joints", "rotations", "stretch") if k not in data]
        if missing:
            raise GeometryError(f"a named pose lacks {', '.join(missing)}")
        joints = data["joints"]
        if not isinstance(joints, list | tuple):
            raise GeometryError("a named pose's joints must be a list of names")
        try:
            rotations = np.asarray(data["rotations"], dtype=np.float64)
            stretch = np.asarray(data["stretch"], dtype=np.float64)
            t = data.get("translation")
            translation = None if t is None else np.asarray(t, dtype=np.float64)
        except (ValueError, TypeError) as exc:
            raise GeometryError(f"named pose {data['name']!r}: numbers expected") from exc
        return NamedPose(data["name"], tuple(joints), rotations, stretch, translation)


def capture_pose(
    name: str,
    rig: Rig,
    pose: Pose,
    joints: Iterable[int] | None = None,
    *,
    translation: bool | None = None,
) -> NamedPose:
    """Store a pose, or the joints of a selection, under a name.

    Parameters
    ----------
    name : str
    rig : Rig
    pose : Pose
    joints : iterable of int, optional
        The selected joints (default: all of them).
    translation : bool, optional
        Keep the root translation (default: for a full pose only).

    Returns
    -------
    NamedPose
    """
    if pose.rotations.shape[0] != rig.n_joints:
        raise GeometryError(f"the pose has {pose.rotations.shape[0]} joints, the rig "
                            f"{rig.n_joints}")
    idx = (np.arange(rig.n_joints) if joints is None
           else np.asarray(sorted({int(j) for j in joints}), dtype=np.int64))
    if idx.size and (idx.min() < 0 or idx.max() >= rig.n_joints):
        raise GeometryError("a selected joint is outside the rig")
    keep_t = joints is None if translation is None else translation
    return NamedPose(name, tuple(rig.names[int(j)] for j in idx), pose.rotations[idx],
                     pose.stretch[idx], pose.translation.copy() if keep_t else None)


def apply_pose(rig: Rig, pose: Pose, named: NamedPose, blend: float = 1.0) -> Pose:
    """Blend a named pose into a pose: ``0`` keeps ``pose``, ``1`` takes the named pose's
    joints as stored, in between slerps each joint's rotation (and lerps its length factor and
    the translation) from the current value.

    Parameters
    ----------
    rig : Rig
    pose : Pose
        The current pose.
    named : NamedPose
        Its joints are found by name; those the rig lacks are skipped (logged).
    blend : float
        In ``[0, 1]``.

    Returns
    -------
    Pose
        Only the named pose's joints (and the translation, if it holds one) change.

    Raises
    ------
    GeometryError
        For a blend outside ``[0, 1]``, or a named pose none of whose joints is in the rig.
    """
    s = float(blend)
    if not (math.isfinite(s) and 0.0 <= s <= 1.0):
        raise GeometryError(f"the blend must be within [0, 1], got {blend!r}")
    lookup = {n: i for i, n in enumerate(rig.names)}
    found = [(k, lookup[n]) for k, n in enumerate(named.joints) if n in lookup]
    if named.n_joints and not found:
        raise GeometryError(f"pose {named.name!r}: none of its joints is in this rig")
    if len(found) < named.n_joints:
        logger.info("pose %r: %d of its %d joints are not in the rig, skipped", named.name,
                    named.n_joints - len(found), named.n_joints)
    src = np.asarray([k for k, _ in found], dtype=np.int64)
    dst = np.asarray([j for _, j in found], dtype=np.int64)
    quats = pose.rotations.copy()
    quats[dst] = slerp(pose.rotations[dst], named.rotations[src], s)
    stretch = pose.stretch.copy()
    lo, hi = STRETCH_RANGE
    stretch[dst] = np.clip((1.0 - s) * pose.stretch[dst] + s * named.stretch[src], lo, hi)
    translation = pose.translation
    if named.translation is not None:
        translation = (1.0 - s) * pose.translation + s * named.translation
    return Pose(quats, translation, stretch)


@dataclass(frozen=True, eq=False)
class PoseLibrary:
    """Named poses in the order the user keeps them; names are unique.

    Attributes
    ----------
    poses : tuple of NamedPose
    """

    poses: tuple[NamedPose, ...] = field(default_factory=tuple)

    def __post_init__(self) -> None:
        poses = tuple(self.poses)
        names = [p.name for p in poses]
        if len(set(names)) != len(names):
            raise GeometryError("the pose library's names must be unique")
        object.__setattr__(self, "poses", poses)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.poses)

    def get(self, name: str) -> NamedPose:
        for p in self.poses:
            if p.name == name:
                return p
        raise GeometryError(f"the pose library has no pose named {name!r}")

    def with_pose(self, named: NamedPose) -> PoseLibrary:
        """The library with ``named`` added, or replacing the pose of the same name in place."""
        if named.name in self.names:
            return PoseLibrary(tuple(named if p.name == named.name else p for p in self.poses))
        return PoseLibrary((*self.poses, named))

    def without(self, name: str) -> PoseLibrary:
        self.get(name)
        return PoseLibrary(tuple(p for p in self.poses if p.name != name))

    def renamed(self, old: str, new: str) -> PoseLibrary:
        if new != old and new in self.names:
            raise GeometryError(f"the pose library already has a pose named {new!r}")
        target = self.get(old)
        return PoseLibrary(tuple(target.renamed(new) if p is target else p for p in self.poses))

    def to_dict(self) -> dict[str, Any]:
        """Plain data: ``{"poses": [NamedPose.to_dict(), ...]}``."""
        return {"poses": [p.to_dict() for p in self.poses]}

    @staticmethod
    def from_dict(data: Mapping[str, Any]) -> PoseLibrary:
        """The inverse of :meth:`to_dict` (:class:`GeometryError` for data that does not fit)."""
        if not isinstance(data, Mapping) or not isinstance(data.get("poses", []), list):
            raise GeometryError("a pose library must be a mapping with a list of poses")
        return PoseLibrary(tuple(NamedPose.from_dict(p) for p in data.get("poses", [])))
