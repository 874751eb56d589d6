"""A path drawn on the ground turned into the root's motion: translation keys and facing.

The stroke is a polyline in world coordinates on (or projected onto) the ground plane, the
plane through its first point normal to the character's up axis.  It is parametrized by arc
length and walked at constant speed over the frame range, one key per whole frame, so a path
of length ``L`` moves the root by ``L`` over the clip (the chord error of sampling a polyline at
its own vertices' arc lengths is nil; a curved stroke loses only the corners' cut between two
frames).  The root keeps its own offset: the translation is the path's displacement from its
first point.  Unless turned off, the character turns about the up axis to face along the path's
tangent (its forward axis onto the tangent), the way Blender's Follow Path constraint does;
the angle is unwrapped so a loop turns on instead of spinning back.

References
----------
Chen, Wu, Lin, Su (2009), section VII names trajectory editing among future work; the root
translation and rotation are :class:`geometry.rig.Pose`'s.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from geometry.errors import GeometryError
from geometry.fcurve import FCurve, Key
from geometry.rig import Pose, Rig
from geometry.types import FloatArray

logger = logging.getLogger(__name__)


@dataclass(frozen=True, eq=False)
class RootPath:
    """The root's motion along a path, one sample per whole frame.

    Parameters
    ----------
    frames : (F,) float64
        ``start, start + 1, ..., end``.
    offsets : (F, 3) float64
        World displacement of the root from the path's first point.
    yaw : (F,) float64
        Turn about the up axis (radians, right-handed), unwrapped; zeros when facing is off.
    up : (3,) float64
        Unit up axis.
    """

    frames: FloatArray
    offsets: FloatArray
    yaw: FloatArray
    up: FloatArray

    def translation_curves(self, base: FloatArray | None = None) -> tuple[FCurve, ...]:
        """Three value curves (x, y, z) of the root translation ``base + offsets``, a linear
        key per frame (for :func:`geometry.fcurve.sample_timed_poses`)."""
        b = np.zeros(3) if base is None else np.asarray(base, dtype=np.float64)
        return tuple(
            FCurve(tuple(Key(float(f), float(b[i] + o), "LINEAR")
                         for f, o in zip(self.frames, self.offsets[:, i])))
            for i in range(3)
        )

    def pose(self, rig: Rig, pose: Pose, i: int) -> Pose:
        """``pose`` moved to sample ``i``: the translation plus the offset, each root turned by
        the yaw about the up axis (in world space, about the root itself)."""
        q = pose.rotations.copy()
        turn = Rotation.from_rotvec(self.up * self.yaw[i])
        for r in rig.roots:
            rest = Rotation.from_matrix(rig.rest_frames[r, :3, :3])
            # World rotation D R becomes Y D R: the local one is D^-1 Y D R.
            q[r] = (rest.inv() * turn * rest * Rotation.from_quat(q[r])).as_quat()
        return Pose(q, pose.translation + self.offsets[i], pose.stretch)


def path_length(points: FloatArray) -> float:
    """Length of a ``(N, 3)`` polyline."""
    p = np.asarray(points, dtype=np.float64)
    return float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum())


def _on_ground(points: FloatArray, up: FloatArray) -> FloatArray:
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    return p - np.outer((p - p[0]) @ up, up)


def root_path(
    points: FloatArray,
    start: int,
    end: int,
    *,
    up: FloatArray = (0.0, 1.0, 0.0),
    forward: FloatArray = (0.0, 0.0, 1.0),
    face_path: bool = True,
) -> RootPath:
    """The root's motion along a ground stroke over frames ``start..end``.

    Parameters
    ----------
    points : (N, 3) float64
        The stroke in world coordinates, N >= 2, not all at one point.
    start, end : int
        Frame range, ``end > start``; the root is at the stroke's start at ``start`` and at its
        end at ``end``, at constant speed.
    up, forward : (3,) float64
        The character's up axis and the direction it faces in its rest pose
        (:class:`geometry.orientation.Orientation`).
    face_path : bool
        Turn the root about ``up`` to face along the path's tangent.

    Returns
    -------
    RootPath
    """
    if end <= start:
        raise GeometryError(f"the frame range {start}..{end} is empty")
    u = np.asarray(up, dtype=np.float64)
    u = u / np.linalg.norm(u)
    p = _on_ground(points, u)
    seg = np.linalg.norm(np.diff(p, axis=0), axis=1)
    keep = np.concatenate([[True], seg > 1e-12])
    p, seg = p[keep], seg[seg > 1e-12]
    if p.shape[0] < 2:
        raise GeometryError("the path has no length: draw a stroke along the ground")
    s = np.concatenate([[0.0], np.cumsum(seg)])
    frames = np.arange(start, end + 1, dtype=np.float64)
    at = (frames - start) / (end - start) * s[-1]
    pos = np.stack([np.interp(at, s, p[:, i]) for i in range(3)], axis=1)
    yaw = np.zeros(frames.size)
    if face_path:
        yaw = _facing(p, s, at, u, np.asarray(forward, dtype=np.float64))
    logger.debug("root path of length %.4g over frames %d..%d", s[-1], start, end)
    return RootPath(frames, pos - p[0], yaw, u)


def _facing(p: FloatArray, s: FloatArray, at: FloatArray, up: FloatArray,
            forward: FloatArray) -> FloatArray:
    """Unwrapped angles about ``up`` from ``forward`` to the path's tangent at arc lengths ``at``
    (a segment's direction; on a vertex, the mean of its two segments)."""
    d = np.diff(p, axis=0)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    i = np.clip(np.searchsorted(s, at, side="right") - 1, 0, d.shape[0] - 1)
    t = d[i].copy()
    on_vertex = np.isclose(at, s[i]) & (i > 0)
    t[on_vertex] += d[i[on_vertex] - 1]
    f = forward - (forward @ up) * up
    f /= np.linalg.norm(f)
    side = np.cross(up, f)
    ang = np.arctan2(t @ side, t @ f)
    return np.unwrap(ang)
