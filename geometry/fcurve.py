"""Animation curves (F-curves) as Blender has them, and per-joint timing curves for key-poses.

An :class:`FCurve` is a sorted run of :class:`Key` s, each a ``(frame, value)`` point with a
cubic Bézier handle on either side and the interpolation of the segment that *follows* it
(Blender's habit, as :func:`geometry.animation.sample_keys` takes easings):

- ``"BEZIER"``: the cubic through the key, its right handle, the next key's left handle and the
  next key.  The in-between at a frame solves ``x(t) = frame`` for the Bézier parameter ``t``
  and returns ``y(t)``.  ``x`` is kept monotone the way Blender keeps it: a handle never points
  back past its own key (:func:`_clamp_handle_times`) and never reaches past the other key of
  its segment (:func:`_correct_segment`, Blender's ``BKE_fcurve_correct_bezpart``); with both
  handles' times inside the segment the Bernstein coefficients of ``x'(t)`` cannot make it
  negative, so exactly one ``t`` answers each frame;
- ``"CONSTANT"``, ``"LINEAR"`` and the easing names of :mod:`geometry.easing`
  (``"SINE_IN_OUT"``...): ``v_k + ease(s) (v_{k+1} - v_k)``, which are Blender's Penner easing
  interpolation modes (interpolation ``SINE`` with easing ``EASE_IN_OUT`` is ``"SINE_IN_OUT"``).

Handle types, as Blender's: ``"AUTO_CLAMPED"`` (the default; computed from the neighbours by
Blender's ``calchandleNurb_intern`` for F-curves, flat at a local extremum and at the first and
last keys, and never overshooting a neighbour's value), ``"VECTOR"`` (pointing a third of the
way to the neighbour), ``"FREE"`` and ``"ALIGNED"`` (kept where they are put; an aligned pair
stays on one line through its key when one of them is dragged).  Dragging an auto handle makes
the pair aligned, dragging a vector handle makes it free, as in Blender.

Rotations
---------
Stored rotations stay quaternions (the key-poses of :mod:`geometry.animation`): Euler-angle
curves would gimbal-lock and wrap at ±180°, and a Bézier in three angles is no rotation
interpolation the paper's slerped in-betweens could keep.  So a joint is driven by a *timing
curve* (:func:`timing_curve`): its value at a frame is the progress through the key-poses,
``k + w`` between key ``k`` and key ``k + 1``, and the in-between is
``slerp(q_k, q_{k+1}, w)``, today's easing weight ``w(t)`` (:mod:`geometry.easing`) with its
shape now editable.  The keys of a timing curve sit at ``(frame_k, k)``; its segments take the
key-poses' easing names as interpolation, so the default curve reproduces
:func:`geometry.animation.sample_key_poses` (the paper's slow-in/slow-out ``SINE_IN_OUT``).
Each segment of a timing curve is one weight going from 0 to 1, whose ends are extremes: its
auto-clamped handles are flat at every key (as Blender's at a curve's first and last keys), so a
key turned to ``"BEZIER"`` keeps slow-in/slow-out, close to ``SINE_IN_OUT``.  A timing value
past ``k + 1`` (a free handle's overshoot) simply walks on towards the next key-pose; the
progress is clamped to the keys' range.  Per-joint curves let a joint reach its key earlier or
later than the rest (overlapping action) by moving its timing key only.  Euler angles of the
resulting rotations are derived for display only (:func:`euler_degrees`), unwrapped.

References
----------
Chen, Wu, Lin, Su (2009), section III-C: theta(t) = w(t) theta_b + (1 - w(t)) theta_e with a
slow-in/slow-out weight; Blender's F-curve handles (``source/blender/blenkernel/intern/curve.cc``
``calchandleNurb_intern``, ``fcurve.cc`` ``BKE_fcurve_correct_bezpart``).
"""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from geometry.animation import slerp
from geometry.easing import EASING_NAMES, SLOW_IN_SLOW_OUT, ease
from geometry.errors import GeometryError
from geometry.rig import EULER_ORDER, STRETCH_RANGE, Pose
from geometry.types import FloatArray

logger = logging.getLogger(__name__)

BEZIER = "BEZIER"
#: Interpolations of a key's following segment: the easings of :mod:`geometry.easing` and
#: ``"BEZIER"``.
INTERPOLATIONS: tuple[str, ...] = (*EASING_NAMES, BEZIER)
AUTO_CLAMPED = "AUTO_CLAMPED"
VECTOR = "VECTOR"
FREE = "FREE"
ALIGNED = "ALIGNED"
HANDLE_TYPES: tuple[str, ...] = (AUTO_CLAMPED, VECTOR, ALIGNED, FREE)
#: Blender's auto-handle length constant (``calchandleNurb_intern``): an auto handle's time
#: offset is ``2 / (2 * 2.5614)`` = 0.39 of the interval on its side.
_AUTO_LENGTH = 2.5614
_BISECTIONS = 64

Point = tuple[float, float]


@dataclass(frozen=True)
class Key:
    """One key of an :class:`FCurve`.

    Parameters
    ----------
    frame, value : float
        The key's point.
    interpolation : str
        One of :data:`INTERPOLATIONS`: the shape of the segment to the next key.
    handle_type : str
        One of :data:`HANDLE_TYPES`, for both handles.
    left, right : (frame, value) or None
        Absolute handle points; computed by the curve for auto-clamped and vector handles (and
        when None).
    """

    frame: float
    value: float
    interpolation: str = BEZIER
    handle_type: str = AUTO_CLAMPED
    left: Point | None = None
    right: Point | None = None

    def __post_init__(self) -> None:
        if self.interpolation not in INTERPOLATIONS:
            raise GeometryError(f"unknown interpolation {self.interpolation!r}: use one of "
                                f"{', '.join(INTERPOLATIONS)}")
        if self.handle_type not in HANDLE_TYPES:
            raise GeometryError(f"unknown handle type {self.handle_type!r}: use one of "
                                f"{', '.join(HANDLE_TYPES)}")
        if not (np.isfinite(self.frame) and np.isfinite(self.value)):
            raise GeometryError("a key's frame and value must be finite")


@dataclass(frozen=True)
class FCurve:
    """A channel's keys with their handles computed (see the module docstring).

    Parameters
    ----------
    keys : sequence of Key
        Sorted by frame on construction; keys on one frame: the last one given stays.
    timing : bool
        A timing curve (:func:`timing_curve`): auto-clamped handles are flat at every key.
    """

    keys: tuple[Key, ...]
    timing: bool = False
    _frames: FloatArray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        by_frame: dict[float, Key] = {}
        for k in self.keys:
            by_frame[float(k.frame)] = k
        keys = [by_frame[f] for f in sorted(by_frame)]
        keys = _with_handles(keys, self.timing)
        object.__setattr__(self, "keys", tuple(keys))
        frames = np.array([k.frame for k in keys], dtype=np.float64)
        frames.flags.writeable = False
        object.__setattr__(self, "_frames", frames)

    @property
    def frames(self) -> FloatArray:
        """``(K,)`` key frames, increasing."""
        return self._frames

    @property
    def values(self) -> FloatArray:
        """``(K,)`` key values."""
        return np.array([k.value for k in self.keys], dtype=np.float64)

    def __len__(self) -> int:
        return len(self.keys)

    def evaluate(self, at: FloatArray | Sequence[float] | float) -> FloatArray:
        """The curve's value at frames ``at`` (any shape); constant before the first key and
        after the last."""
        a = np.asarray(at, dtype=np.float64)
        if not self.keys:
            raise GeometryError("the curve has no keys")
        flat = a.reshape(-1)
        out = np.full(flat.shape, self.keys[0].value)
        f = self._frames
        out[flat >= f[-1]] = self.keys[-1].value
        seg = np.searchsorted(f, flat, side="right") - 1
        for i in np.unique(seg[(flat > f[0]) & (flat < f[-1])]):
            sel = seg == i
            out[sel] = _segment(self.keys[i], self.keys[i + 1], flat[sel])
        return out.reshape(a.shape)

    def to_dict(self) -> dict[str, Any]:
        """Plain data: ``timing`` and ``keys``, each key ``[frame, value, interpolation,
        handle_type, left, right]`` with the handles as ``[frame, value]`` pairs."""
        return {"timing": self.timing,
                "keys": [[k.frame, k.value, k.interpolation, k.handle_type, list(k.left or ()),
                          list(k.right or ())] for k in self.keys]}

    @staticmethod
    def from_dict(data: Mapping[str, Any]) -> FCurve:
        """The inverse of :meth:`to_dict` (:class:`GeometryError` for data that does not fit;
        auto and vector handles are recomputed)."""
        if not isinstance(data, Mapping) or not isinstance(data.get("keys"), list):
            raise GeometryError("an animation curve must be a mapping with a list of keys")
        keys = []
        for item in data["keys"]:
            try:
                frame, value, interp, kind, left, right = item
                keys.append(Key(float(frame), float(value), str(interp), str(kind),
                                (float(left[0]), float(left[1])),
                                (float(right[0]), float(right[1]))))
            except (TypeError, ValueError, IndexError) as exc:
                raise GeometryError(f"an animation curve key does not fit: {item!r}") from exc
        return FCurve(tuple(keys), bool(data.get("timing", False)))

    def with_keys(self, keys: Sequence[Key]) -> FCurve:
        return FCurve(tuple(keys), self.timing)

    def moved(self, indices: Sequence[int], d_frame: float, d_value: float = 0.0) -> FCurve:
        """Keys ``indices`` (and their handles) moved by ``(d_frame, d_value)``; a moved key
        lands over an unmoved one on the same frame replaces it (Blender's transform)."""
        chosen = set(int(i) for i in indices)
        keys = [k for i, k in enumerate(self.keys) if i not in chosen]
        for i in sorted(chosen):
            keys.append(_shift(self.keys[i], d_frame, d_value))
        return self.with_keys(keys)

    def scaled(self, indices: Sequence[int], pivot: float, factor: float) -> FCurve:
        """Keys ``indices`` moved in time to ``pivot + factor (frame - pivot)``, rounded to whole
        frames."""
        chosen = set(int(i) for i in indices)
        keys = [k for i, k in enumerate(self.keys) if i not in chosen]
        for i in sorted(chosen):
            k = self.keys[i]
            keys.append(_shift(k, round(pivot + factor * (k.frame - pivot)) - k.frame, 0.0))
        return self.with_keys(keys)

    def duplicated(self, indices: Sequence[int], d_frame: float) -> FCurve:
        """Copies of keys ``indices`` added ``d_frame`` later (a copy on a key's frame replaces
        it); the copies are the keys on the frames ``frame + d_frame``."""
        copies = [_shift(self.keys[int(i)], d_frame, 0.0) for i in indices]
        return self.with_keys([*self.keys, *copies])

    def without(self, indices: Sequence[int]) -> FCurve:
        chosen = set(int(i) for i in indices)
        return self.with_keys([k for i, k in enumerate(self.keys) if i not in chosen])

    def with_handle(self, index: int, side: str, point: Point) -> FCurve:
        """Key ``index``'s ``side`` (``"left"``/``"right"``) handle dragged to ``point``.

        The handle's time stays on its side of the key.  An auto-clamped pair becomes aligned,
        a vector pair free (Blender); an aligned pair turns the other handle onto the line
        through the key, keeping its length.
        """
        if side not in ("left", "right"):
            raise GeometryError(f"a handle side is 'left' or 'right', not {side!r}")
        k = self.keys[index]
        x, y = float(point[0]), float(point[1])
        x = min(x, k.frame) if side == "left" else max(x, k.frame)
        kind = {AUTO_CLAMPED: ALIGNED, VECTOR: FREE}.get(k.handle_type, k.handle_type)
        other = "right" if side == "left" else "left"
        handles = {side: (x, y), other: getattr(k, other)}
        if kind == ALIGNED:
            ox, oy = handles[other]
            length = float(np.hypot(ox - k.frame, oy - k.value))
            dx, dy = k.frame - x, k.value - y
            norm = float(np.hypot(dx, dy))
            if norm > 0:
                handles[other] = (k.frame + dx / norm * length, k.value + dy / norm * length)
        new = replace(k, handle_type=kind, left=handles["left"], right=handles["right"])
        return self.with_keys([*self.keys[:index], new, *self.keys[index + 1:]])

    def with_handle_type(self, indices: Sequence[int], handle_type: str) -> FCurve:
        """Keys ``indices`` given ``handle_type`` (auto and vector handles are recomputed)."""
        chosen = set(int(i) for i in indices)
        keys = [replace(k, handle_type=handle_type) if i in chosen else k
                for i, k in enumerate(self.keys)]
        return self.with_keys(keys)

    def with_interpolation(self, indices: Sequence[int], interpolation: str) -> FCurve:
        chosen = set(int(i) for i in indices)
        keys = [replace(k, interpolation=interpolation) if i in chosen else k
                for i, k in enumerate(self.keys)]
        return self.with_keys(keys)


def _shift(k: Key, d_frame: float, d_value: float) -> Key:
    def move(p: Point | None) -> Point | None:
        return None if p is None else (p[0] + d_frame, p[1] + d_value)

    return replace(k, frame=k.frame + d_frame, value=k.value + d_value, left=move(k.left),
                   right=move(k.right))


def _neighbours(p1: Point | None, p2: Point, p3: Point | None) -> tuple[Point, Point]:
    """Both neighbours of key ``p2``, a missing one mirrored through the key (Blender's
    ``calchandleNurb_intern``); ``p1`` and ``p3`` are not both None."""
    if p1 is None:
        assert p3 is not None
        p1 = (2 * p2[0] - p3[0], 2 * p2[1] - p3[1])
    if p3 is None:
        p3 = (2 * p2[0] - p1[0], 2 * p2[1] - p1[1])
    return p1, p3


def _auto_handles(p1: Point, p2: Point, p3: Point, flat: bool) -> tuple[Point, Point]:
    """Blender's auto-clamped handles of key ``p2`` between neighbours ``p1`` and ``p3``
    (``calchandleNurb_intern`` with ``is_fcurve``, no smoothing); an end key or ``flat`` gets
    level handles."""
    dxa, dya = p2[0] - p1[0], p2[1] - p1[1]
    dxb, dyb = p3[0] - p2[0], p3[1] - p2[1]
    len_a = dxa if dxa != 0 else 1.0
    len_b = dxb if dxb != 0 else 1.0
    tx = dxb / len_b + dxa / len_a
    ty = dyb / len_b + dya / len_a
    length = tx * _AUTO_LENGTH
    if length == 0:
        return p2, p2
    len_a = min(len_a, 5.0 * len_b)
    len_b = min(len_b, 5.0 * len_a)
    left = (p2[0] - tx * len_a / length, p2[1] - ty * len_a / length)
    right = (p2[0] + tx * len_b / length, p2[1] + ty * len_b / length)
    ydiff1, ydiff2 = p1[1] - p2[1], p3[1] - p2[1]
    if flat or (ydiff1 <= 0 and ydiff2 <= 0) or (ydiff1 >= 0 and ydiff2 >= 0):
        return (left[0], p2[1]), (right[0], p2[1])
    return _clamped(p1, p2, p3, left, right)


def _clamped(p1: Point, p2: Point, p3: Point, left: Point, right: Point,
             ) -> tuple[Point, Point]:
    """Auto handles of a key between a lower and a higher neighbour: a handle beyond its
    neighbour's value is cut back to it, and the other one turned to stay on the line through
    the key (Blender's ``leftviolate`` / ``rightviolate``)."""
    up = p3[1] > p2[1]  # the values rise through the key (p1 is then below it)
    left_violate = p1[1] > left[1] if up else p1[1] < left[1]
    right_violate = p3[1] < right[1] if up else p3[1] > right[1]
    h1x, h2x = left[0] - p2[0], p2[0] - right[0]
    if left_violate:
        return (left[0], p1[1]), (right[0], p2[1] + (p2[1] - p1[1]) / h1x * h2x)
    if right_violate:
        return (left[0], p2[1] + (p2[1] - p3[1]) / h2x * h1x), (right[0], p3[1])
    return left, right


def _vector_handles(p1: Point, p2: Point, p3: Point) -> tuple[Point, Point]:
    """Handles pointing a third of the way to each neighbour."""
    return ((p2[0] - (p2[0] - p1[0]) / 3, p2[1] - (p2[1] - p1[1]) / 3),
            (p2[0] + (p3[0] - p2[0]) / 3, p2[1] + (p3[1] - p2[1]) / 3))


def _with_handles(keys: list[Key], timing: bool) -> list[Key]:
    out: list[Key] = []
    n = len(keys)
    for i, k in enumerate(keys):
        p2 = (float(k.frame), float(k.value))
        if n == 1:
            auto = (p2[0] - 1.0, p2[1]), (p2[0] + 1.0, p2[1])
            computed = auto
        else:
            p1, p3 = _neighbours((keys[i - 1].frame, keys[i - 1].value)
                                 if i > 0 else None, p2,
                                 (keys[i + 1].frame, keys[i + 1].value) if i + 1 < n else None)
            auto = _auto_handles(p1, p2, p3, timing or i == 0 or i == n - 1)
            computed = _vector_handles(p1, p2, p3) if k.handle_type == VECTOR else auto
        if k.handle_type in (AUTO_CLAMPED, VECTOR):
            left, right = computed
        else:
            left = auto[0] if k.left is None else k.left
            right = auto[1] if k.right is None else k.right
        left, right = _clamp_handle_times(p2, left, right)
        out.append(replace(k, frame=p2[0], value=p2[1], left=left, right=right))
    return out


def _clamp_handle_times(p: Point, left: Point, right: Point) -> tuple[Point, Point]:
    """A handle's time stays on its side of the key (Blender's
    ``BKE_fcurve_handles_recalc``)."""
    return (min(left[0], p[0]), left[1]), (max(right[0], p[0]), right[1])


def _correct_segment(v1: Point, v2: Point, v3: Point, v4: Point) -> tuple[Point, Point]:
    """Blender's ``BKE_fcurve_correct_bezpart``: a handle reaching past the segment's other key
    is shortened along itself to the segment's length, so ``x(t)`` stays monotone."""
    span = v4[0] - v1[0]
    h1 = (v1[0] - v2[0], v1[1] - v2[1])
    h2 = (v4[0] - v3[0], v4[1] - v3[1])
    len1, len2 = abs(h1[0]), abs(h2[0])
    if len1 + len2 == 0:
        return v2, v3
    if len1 > span:
        fac = span / len1
        v2 = (v1[0] - fac * h1[0], v1[1] - fac * h1[1])
    if len2 > span:
        fac = span / len2
        v3 = (v4[0] - fac * h2[0], v4[1] - fac * h2[1])
    return v2, v3


def bezier_points(k0: Key, k1: Key) -> FloatArray:
    """``(4, 2)`` control points of the Bézier segment from ``k0`` to ``k1`` as evaluated
    (handles corrected to keep time monotone)."""
    v1 = (k0.frame, k0.value)
    v4 = (k1.frame, k1.value)
    assert k0.right is not None and k1.left is not None
    v2, v3 = _correct_segment(v1, k0.right, k1.left, v4)
    return np.array([v1, v2, v3, v4], dtype=np.float64)


def bezier(ctrl: FloatArray, t: FloatArray) -> FloatArray:
    """Points ``(n, 2)`` of the cubic Bézier ``ctrl (4, 2)`` at parameters ``t (n,)``."""
    t = np.asarray(t, dtype=np.float64)[..., None]
    u = 1.0 - t
    return u**3 * ctrl[0] + 3 * u * u * t * ctrl[1] + 3 * u * t * t * ctrl[2] + t**3 * ctrl[3]


def solve_bezier_time(ctrl: FloatArray, frames: FloatArray) -> FloatArray:
    """Parameters ``t (n,)`` with ``x(t) = frames`` on a segment whose ``x`` is monotone
    (bisection to machine precision)."""
    x = ctrl[:, 0]
    lo = np.zeros(np.shape(frames))
    hi = np.ones(np.shape(frames))
    for _ in range(_BISECTIONS):
        mid = 0.5 * (lo + hi)
        u = 1.0 - mid
        xm = u**3 * x[0] + 3 * u * u * mid * x[1] + 3 * u * mid * mid * x[2] + mid**3 * x[3]
        below = xm < frames
        lo = np.where(below, mid, lo)
        hi = np.where(below, hi, mid)
    return 0.5 * (lo + hi)


def _segment(k0: Key, k1: Key, at: FloatArray) -> FloatArray:
    if k0.interpolation == BEZIER:
        ctrl = bezier_points(k0, k1)
        return bezier(ctrl, solve_bezier_time(ctrl, at))[:, 1]
    s = (at - k0.frame) / (k1.frame - k0.frame)
    return k0.value + ease(k0.interpolation, s) * (k1.value - k0.value)


def value_curve(frames: Sequence[float], values: Sequence[float],
                easings: Sequence[str] | None = None) -> FCurve:
    """A value channel through ``(frames[k], values[k])`` whose segments take the easings
    (default slow-in/slow-out), e.g. a root translation coordinate of the key-poses."""
    eas = [SLOW_IN_SLOW_OUT] * len(frames) if easings is None else list(easings)
    return FCurve(tuple(Key(float(f), float(v), e) for f, v, e in zip(frames, values, eas)))


def timing_curve(frames: Sequence[float], easings: Sequence[str] | None = None) -> FCurve:
    """The timing curve of key-poses at ``frames``: keys ``(frames[k], k)`` whose segments take
    the easings (default slow-in/slow-out), so that the curve's value minus ``k`` is today's
    easing weight ``w`` (:func:`geometry.animation.sample_key_poses`)."""
    eas = [SLOW_IN_SLOW_OUT] * len(frames) if easings is None else list(easings)
    keys = tuple(Key(float(f), float(i), e) for i, (f, e) in enumerate(zip(frames, eas)))
    return FCurve(keys, timing=True)


def _progress(p: FloatArray, n_keys: int) -> tuple[np.ndarray, FloatArray]:
    """Segment index and weight of timing values ``p``, clamped to the keys' range."""
    p = np.clip(p, 0.0, n_keys - 1.0)
    k = np.clip(np.floor(p).astype(np.int64), 0, max(n_keys - 2, 0))
    return k, p - k


def sample_timed_poses(
    key_poses: Sequence[Pose],
    timing: Sequence[FCurve],
    at: FloatArray | Sequence[float],
    *,
    root_timing: FCurve | None = None,
    translation: Sequence[FCurve] | None = None,
) -> list[Pose]:
    """Poses at frames ``at`` driven by per-joint timing curves.

    Parameters
    ----------
    key_poses : K poses with ``J`` joints
        Key-pose ``k`` is where a timing curve's value is ``k``.
    timing : J timing curves (:func:`timing_curve`)
        Joint ``j``'s rotation is ``slerp(q_k, q_{k+1}, w)`` with ``k + w = timing[j](frame)``;
        its bone length factor is blended with the same weight.
    at : (F,) frames
    root_timing : FCurve, optional
        Timing of the root translation (default ``timing[0]``, joint 0 being a root).
    translation : three FCurves, optional
        Value curves of the root translation's x, y and z (a root path,
        :mod:`geometry.root_path`); they replace the key-poses' translations.

    Returns
    -------
    list of F Pose
    """
    if not key_poses:
        raise GeometryError("no key-poses to interpolate: set a key first")
    rots = np.stack([p.rotations for p in key_poses])  # (K, J, 4)
    trs = np.stack([p.translation for p in key_poses])  # (K, 3)
    sts = np.stack([p.stretch for p in key_poses])  # (K, J)
    n_keys, n_joints = rots.shape[:2]
    if len(timing) != n_joints:
        raise GeometryError(f"{len(timing)} timing curves for {n_joints} joints")
    at = np.asarray(at, dtype=np.float64).reshape(-1)
    cache: dict[int, FloatArray] = {}
    p = np.empty((at.size, n_joints))
    for j, c in enumerate(timing):
        if id(c) not in cache:
            cache[id(c)] = c.evaluate(at)
        p[:, j] = cache[id(c)]
    k, w = _progress(p, n_keys)
    cols = np.arange(n_joints)[None, :]
    k1 = np.minimum(k + 1, n_keys - 1)
    q = slerp(rots[k, cols], rots[k1, cols], w)
    # On a key the key's own quaternion, not its antipode that the short arc may give.
    q = np.where((w <= 0.0)[..., None], rots[k, cols], q)
    q = np.where((w >= 1.0)[..., None], rots[k1, cols], q)
    st = (1.0 - w) * sts[k, cols] + w * sts[k1, cols]
    st = np.clip(st, *STRETCH_RANGE)
    if translation is not None:
        tr = np.stack([c.evaluate(at) for c in translation], axis=1)
    else:
        kr, wr = _progress((root_timing or timing[0]).evaluate(at), n_keys)
        tr = (1.0 - wr)[:, None] * trs[kr] + wr[:, None] * trs[np.minimum(kr + 1, n_keys - 1)]
    return [Pose(q[i], tr[i], st[i]) for i in range(at.size)]


def euler_degrees(rotations: FloatArray) -> FloatArray:
    """Display curves of a joint's rotation: ``(F, 3)`` Euler angles in degrees
    (:data:`geometry.rig.EULER_ORDER`) of ``(F, 4)`` quaternions, unwrapped across frames so a
    turn past 180° does not jump."""
    deg = Rotation.from_quat(np.asarray(rotations, dtype=np.float64)).as_euler(
        EULER_ORDER, degrees=True)
    return np.unwrap(deg, period=360.0, axis=0)
