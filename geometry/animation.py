"""Key-pose interpolation and sampled animation clips.

A key-pose is a :class:`geometry.rig.Pose`.  Between two keys the in-between is
``theta(t) = (1 - w(t)) theta_b + w(t) theta_e`` with ``w`` an easing of
:mod:`geometry.easing` (the paper's slow-in/slow-out by default), applied per joint on the
rotation sphere (quaternion slerp along the shortest arc, so a limb never shrinks mid-way) and
linearly, with the same weight, to the root translation and the bone length factors.  A
:class:`Clip` is a pose per sample time, as BVH files and glTF animations hold them.

References
----------
Chen, Wu, Lin, Su (2009), section III-C: motion interpolation between key-poses.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from geometry.easing import SLOW_IN_SLOW_OUT, check_easing, ease
from geometry.errors import GeometryError
from geometry.rig import Pose
from geometry.types import FloatArray

logger = logging.getLogger(__name__)


@dataclass(frozen=True, eq=False)
class Clip:
    """A sampled animation of one rig.

    Parameters
    ----------
    name : str
        Clip name (glTF animation name, BVH file stem).
    fps : float
        Sample rate, samples per second.
    times : (T,) float64
        Sample times in seconds, increasing.
    rotations : (T, J, 4) float64
        Unit quaternions ``(x, y, z, w)`` of every joint at every sample, in the joint's rest axes
        (as :class:`geometry.rig.Pose`).
    translations : (T, 3) float64
        Root translation at every sample.
    joint_names : tuple of str
        Names of the ``J`` joints (empty when unknown).
    stretches : (T, J) float64, optional
        Bone length factor of every joint at every sample (:attr:`geometry.rig.Pose.stretch`);
        default all ones.
    """

    name: str
    fps: float
    times: FloatArray
    rotations: FloatArray
    translations: FloatArray
    joint_names: tuple[str, ...] = field(default=())
    stretches: FloatArray | None = None

    def __post_init__(self) -> None:
        times = np.asarray(self.times, dtype=np.float64).reshape(-1).copy()
        rot = np.asarray(self.rotations, dtype=np.float64).copy()
        tr = np.asarray(self.translations, dtype=np.float64).copy()
        t = times.shape[0]
        if rot.ndim != 3 or rot.shape[0] != t or rot.shape[2] != 4:
            raise GeometryError(f"clip rotations must be (T={t}, J, 4), got {rot.shape}")
        if tr.shape != (t, 3):
            raise GeometryError(f"clip translations must be (T={t}, 3), got {tr.shape}")
        if not (np.isfinite(self.fps) and self.fps > 0):
            raise GeometryError(f"clip fps must be positive, got {self.fps}")
        if t > 1 and np.any(np.diff(times) <= 0):
            raise GeometryError("clip sample times must be strictly increasing")
        if self.joint_names and len(self.joint_names) != rot.shape[1]:
            raise GeometryError("clip joint_names must have one name per joint")
        norms = np.linalg.norm(rot, axis=2, keepdims=True)
        if np.any(~np.isfinite(rot)) or np.any(norms < 1e-12) or np.any(~np.isfinite(tr)):
            raise GeometryError("clip rotations must be finite non-zero quaternions")
        rot /= norms
        if self.stretches is None:
            st = np.ones(rot.shape[:2])
        else:
            st = np.array(self.stretches, dtype=np.float64)
            if st.shape != rot.shape[:2]:
                raise GeometryError(
                    f"clip stretches must be (T={t}, J={rot.shape[1]}), got {st.shape}"
                )
            if np.any(~np.isfinite(st)) or np.any(st <= 0):
                raise GeometryError("clip stretches must be finite positive length factors")
        for a in (times, rot, tr, st):
            a.flags.writeable = False
        object.__setattr__(self, "stretches", st)
        object.__setattr__(self, "times", times)
        object.__setattr__(self, "rotations", rot)
        object.__setattr__(self, "translations", tr)
        object.__setattr__(self, "joint_names", tuple(self.joint_names))

    @property
    def n_frames(self) -> int:
        return int(self.times.shape[0])

    @property
    def n_joints(self) -> int:
        return int(self.rotations.shape[1])

    @property
    def duration(self) -> float:
        return float(self.times[-1] - self.times[0]) if self.n_frames else 0.0

    @property
    def is_stretched(self) -> bool:
        """Whether any bone length factor of any sample differs from one."""
        return bool(np.any(self.stretches != 1.0))

    def pose(self, i: int) -> Pose:
        """The pose of sample ``i``."""
        return Pose(self.rotations[i], self.translations[i], self.stretches[i])

    def pose_at_time(self, time: float) -> Pose:
        """The pose at ``time`` seconds, slerped between the two nearest samples (clamped)."""
        if self.n_frames == 0:
            raise GeometryError("the clip has no samples")
        k = int(np.searchsorted(self.times, time, side="right")) - 1
        if k < 0:
            return self.pose(0)
        if k >= self.n_frames - 1:
            return self.pose(self.n_frames - 1)
        s = (time - self.times[k]) / (self.times[k + 1] - self.times[k])
        q = slerp(self.rotations[k], self.rotations[k + 1], np.full(self.n_joints, s))
        tr = (1 - s) * self.translations[k] + s * self.translations[k + 1]
        st = (1 - s) * self.stretches[k] + s * self.stretches[k + 1]
        return Pose(q, tr, st)


def slerp(q0: FloatArray, q1: FloatArray, s: FloatArray | float) -> FloatArray:
    """Spherical linear interpolation of unit quaternions along the shortest arc.

    Parameters
    ----------
    q0, q1 : (..., 4) float64
        Unit quaternions ``(x, y, z, w)``.
    s : (...) float64 or float
        Interpolation parameter, ``0`` gives ``q0``, ``1`` gives ``q1`` (or ``-q1``, the same
        rotation, when that is nearer to ``q0``).

    Returns
    -------
    (..., 4) float64
        Unit quaternions ``(x, y, z, w)``.

    References
    ----------
    Shoemake (1985), "Animating rotation with quaternion curves".
    """
    q0 = np.asarray(q0, dtype=np.float64)
    q1 = np.asarray(q1, dtype=np.float64)
    s = np.asarray(s, dtype=np.float64)[..., None]
    dot = np.sum(q0 * q1, axis=-1, keepdims=True)
    # q and -q are one rotation: flip to the near hemisphere so the arc is the short one.
    q1 = np.where(dot < 0, -q1, q1)
    dot = np.abs(dot)
    omega = np.arccos(np.clip(dot, -1.0, 1.0))
    sin_omega = np.sin(omega)
    near = sin_omega < 1e-9
    safe = np.where(near, 1.0, sin_omega)
    a = np.where(near, 1.0 - s, np.sin((1.0 - s) * omega) / safe)
    b = np.where(near, s, np.sin(s * omega) / safe)
    out = a * q0 + b * q1
    return out / np.linalg.norm(out, axis=-1, keepdims=True)


def _check_keys(
    frames: Sequence[float], key_poses: Sequence[Pose], easings: Sequence[str] | None
) -> tuple[FloatArray, list[str]]:
    f = np.asarray(frames, dtype=np.float64).reshape(-1)
    if f.size == 0:
        raise GeometryError("no key-poses to interpolate: set a key first")
    if len(key_poses) != f.size:
        raise GeometryError(f"{f.size} key frames but {len(key_poses)} key-poses")
    if f.size > 1 and np.any(np.diff(f) <= 0):
        raise GeometryError("key frames must be distinct and sorted")
    n = key_poses[0].rotations.shape[0]
    if any(p.rotations.shape[0] != n for p in key_poses):
        raise GeometryError("every key-pose must have the same number of joints")
    eas = [SLOW_IN_SLOW_OUT] * f.size if easings is None else [check_easing(e) for e in easings]
    if len(eas) != f.size:
        raise GeometryError(f"{f.size} key frames but {len(eas)} easings")
    return f, eas


def _sample(
    frames: Sequence[float],
    key_poses: Sequence[Pose],
    easings: Sequence[str] | None,
    at: FloatArray | Sequence[float],
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Rotations ``(F, J, 4)``, translations ``(F, 3)`` and stretches ``(F, J)`` at ``at``."""
    f, eas = _check_keys(frames, key_poses, easings)
    at = np.asarray(at, dtype=np.float64).reshape(-1)
    rots = np.stack([p.rotations for p in key_poses])  # (K, J, 4)
    trs = np.stack([p.translation for p in key_poses])  # (K, 3)
    sts = np.stack([p.stretch for p in key_poses])  # (K, J)
    k = np.clip(np.searchsorted(f, at, side="right") - 1, 0, f.size - 1)
    out_q = rots[k].copy()
    out_t = trs[k].copy()
    out_s = sts[k].copy()
    inside = (at > f[0]) & (at < f[-1]) & (at != f[k])
    if np.any(inside):
        ki = k[inside]
        s = (at[inside] - f[ki]) / (f[ki + 1] - f[ki])
        w = np.empty_like(s)
        for name in set(eas[i] for i in ki):
            sel = np.array([eas[i] == name for i in ki])
            w[sel] = ease(name, s[sel])
        j = rots.shape[1]
        out_q[inside] = slerp(rots[ki], rots[ki + 1], np.repeat(w[:, None], j, axis=1))
        out_t[inside] = (1.0 - w)[:, None] * trs[ki] + w[:, None] * trs[ki + 1]
        out_s[inside] = (1.0 - w)[:, None] * sts[ki] + w[:, None] * sts[ki + 1]
    last = at >= f[-1]
    out_q[last] = rots[-1]
    out_t[last] = trs[-1]
    out_s[last] = sts[-1]
    return out_q, out_t, out_s


def sample_keys(
    frames: Sequence[float],
    key_poses: Sequence[Pose],
    easings: Sequence[str] | None,
    at: FloatArray | Sequence[float],
) -> tuple[FloatArray, FloatArray]:
    """Interpolate key-poses at many frames at once.

    Parameters
    ----------
    frames : (K,) sorted key frame numbers
    key_poses : K poses with the same joint count ``J``
    easings : K easing names or None
        ``easings[k]`` shapes the in-between from key ``k`` to key ``k + 1`` (Blender's habit: a
        key's interpolation applies to the segment that follows it).  ``None``: slow-in/slow-out.
    at : (F,) frames to evaluate (any real numbers; outside the keys the nearest key holds)

    Returns
    -------
    rotations : (F, J, 4) float64
        Per-joint unit quaternions ``(x, y, z, w)``; at a key frame exactly that key's
        quaternions.
    translations : (F, 3) float64

    See Also
    --------
    sample_key_poses : the same as poses, with the bone length factors.

    References
    ----------
    Chen, Wu, Lin, Su (2009), section III-C: theta(t) = w(t) theta_b + (1 - w(t)) theta_e.
    """
    q, t, _ = _sample(frames, key_poses, easings, at)
    return q, t


def sample_key_poses(
    frames: Sequence[float],
    key_poses: Sequence[Pose],
    easings: Sequence[str] | None,
    at: FloatArray | Sequence[float],
) -> list[Pose]:
    """The interpolated poses at many frames (rotations, translation and bone length factors).

    The length factors are blended linearly with the same easing weight ``w(t)`` as the
    rotations, so a key frame gives back its key's factors exactly.  Parameters as
    :func:`sample_keys`.

    References
    ----------
    Chen, Wu, Lin, Su (2009), section III-C.
    """
    q, t, st = _sample(frames, key_poses, easings, at)
    return [Pose(q[i], t[i], st[i]) for i in range(q.shape[0])]


def pose_at(
    frames: Sequence[float],
    key_poses: Sequence[Pose],
    easings: Sequence[str] | None,
    frame: float,
) -> Pose:
    """The interpolated pose at one frame (see :func:`sample_key_poses`).

    A key frame gives back its key-pose exactly; before the first key the first pose holds, after
    the last the last.

    References
    ----------
    Chen, Wu, Lin, Su (2009), section III-C.
    """
    f, _ = _check_keys(frames, key_poses, easings)
    hit = np.flatnonzero(f == frame)
    if hit.size:
        return key_poses[int(hit[0])]
    return sample_key_poses(frames, key_poses, easings, [frame])[0]


def keys_to_clip(
    frames: Sequence[float],
    key_poses: Sequence[Pose],
    easings: Sequence[str] | None,
    *,
    start: int,
    end: int,
    fps: float,
    name: str = "Animation",
    joint_names: tuple[str, ...] = (),
) -> Clip:
    """Sample the interpolated key-poses at every integer frame of ``[start, end]`` into a clip.

    Frame ``start`` is time 0; frame ``f`` is at ``(f - start) / fps`` seconds.

    References
    ----------
    Chen, Wu, Lin, Su (2009), section III-C.
    """
    if end < start:
        raise GeometryError(f"the frame range {start}..{end} is empty")
    at = np.arange(start, end + 1, dtype=np.float64)
    q, t, st = _sample(frames, key_poses, easings, at)
    return Clip(name, float(fps), (at - start) / float(fps), q, t, joint_names, st)
