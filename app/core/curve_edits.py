"""What the graph editor's and the dope sheet's gestures do to the active action.

Both editors show per-joint timing curves (:func:`geometry.fcurve.timing_curve`: key ``k`` of a
joint's curve sits at ``(frame_k, k)``).  A gesture gives new curves for some joints; this
module turns them into the document fields one undo command sets:

- the graph editor and a dope-sheet edit of single joints' rows shape those joints' timing only
  (:func:`timing_with`): each curve keeps one timing key per key-pose, the rule under which
  :func:`app.core.playback.action_timing` plays stored curves;
- a dope-sheet edit that leaves every shown row with the same keys (a move, scale, duplicate or
  delete on the summary row) moves the key-poses themselves (:func:`rows_edit`): key ``k`` of the
  rows at frame ``f`` makes key-pose ``k`` sit at ``f`` (a copy of it for a duplicated key), and
  the curves are renumbered to the new key-poses; curves that are just the new keys' easings
  are stored as ``()``, the document's rule for "no shaped curve".

Trajectory edits key poses too: a motion trail's point dragged to a place keys the pose whose
joint reaches it at that frame (:func:`trail_edit`, :func:`geometry.trail.drag_trail_point`), and
a stroke drawn on the ground bakes the clip into a key per frame of the range carried along it
(:func:`root_path_edit`, :func:`geometry.root_path.root_path`).  A key added where there was
none makes stored timing curves stop fitting: they give way to the easings' (``()``).

No Qt: the controller (``app/controllers/curves_controller.py``) calls these.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import replace
from typing import Any

import numpy as np

from app.core.playback import (
    action_timing,
    default_timing,
    pose_at_frame,
    sample_action,
    usable_keys,
)
from app.document.document import DEFAULT_EASING, DocumentState, KeyPose
from geometry.errors import GeometryError
from geometry.fcurve import FCurve
from geometry.rig import Pose
from geometry.root_path import root_path
from geometry.sketch import project_to_ground
from geometry.trail import drag_trail_point
from geometry.types import FloatArray

#: below this (quaternion components, stretch, translation) a joint counts as not animated
STILL = 1e-9


def keyed_joints(state: DocumentState) -> tuple[int, ...]:
    """Joints the key-poses animate: whose rotation or stretch (the root's translation too)
    differs between two key-poses; every joint when none does (a single key)."""
    keys = usable_keys(state)
    if not keys or state.rig is None:
        return ()
    poses = [k.pose for _, k in keys]
    rots = np.stack([p.rotations for p in poses])
    rots = np.where(np.sum(rots * rots[:1], axis=2, keepdims=True) < 0, -rots, rots)  # q ~ -q
    moving = (np.ptp(rots, axis=0).max(axis=1) > STILL) | (
        np.ptp(np.stack([p.stretch for p in poses]), axis=0) > STILL)
    if np.ptp(np.stack([p.translation for p in poses]), axis=0).max() > STILL:
        moving[0] = True
    joints = tuple(int(j) for j in np.flatnonzero(moving))
    return joints or tuple(range(state.rig.n_joints))


def joint_timing(state: DocumentState) -> tuple[FCurve, ...]:
    """Every joint's timing curve as the action plays it (the stored one or the easings')."""
    keys = usable_keys(state)
    if not keys or state.rig is None:
        return ()
    return action_timing(keys, state.timing, state.rig.n_joints)


def timing_with(state: DocumentState, curves: Mapping[int, FCurve]) -> tuple[FCurve, ...]:
    """The action's timing with joint ``j`` driven by ``curves[j]``.

    Raises
    ------
    GeometryError
        When a curve does not keep one timing key per key-pose.
    """
    timing = list(joint_timing(state))
    n = len(state.keys)
    for j, c in curves.items():
        if len(c) != n:
            raise GeometryError(
                f"a joint's timing curve keeps one key per key-pose ({n}): add, duplicate or "
                "delete key-poses on the dope sheet's Summary row")
        timing[j] = c
    return tuple(timing)


def _renumbered(curve: FCurve) -> FCurve:
    """``curve`` with key ``i`` at value ``i`` (its handles follow their key)."""
    keys = []
    for i, k in enumerate(curve.keys):
        d = float(i) - k.value
        keys.append(replace(
            k, value=float(i),
            left=None if k.left is None else (k.left[0], k.left[1] + d),
            right=None if k.right is None else (k.right[0], k.right[1] + d)))
    return curve.with_keys(keys)


def _layout(curve: FCurve) -> tuple[tuple[float, float], ...]:
    return tuple((k.frame, k.value) for k in curve.keys)


def rows_edit(state: DocumentState, joints: Sequence[int],
              changed: Mapping[int, FCurve]) -> dict[str, Any]:
    """The fields (``keys``, ``timing``, ``pose``) a dope-sheet gesture sets: ``joints`` are the
    rows shown, ``changed`` the rows the gesture changed (see the module docstring); the pose is
    the in-between at the current frame.

    Raises
    ------
    GeometryError
        When the rows cannot be key-poses (a single row's key deleted or duplicated, a key value
        that is no key-pose).
    """
    keys = state.keys
    current = joint_timing(state)
    rows = {j: changed.get(j, current[j]) for j in joints}
    layouts = {_layout(c) for c in rows.values()}
    old = tuple((float(f), float(i)) for i, (f, _) in enumerate(keys))
    if len(layouts) == 1 and next(iter(layouts)) != old:
        layout = next(iter(layouts))
        new_keys = []
        for frame, value in layout:
            k = round(value)
            if k != value or not 0 <= k < len(keys):
                raise GeometryError(f"the key at frame {frame:g} is no key-pose")
            new_keys.append((round(frame), keys[k][1]))
        new_keys_t = tuple(new_keys)
        plain = default_timing(new_keys_t)
        curves = {j: _renumbered(c) for j, c in rows.items()}
        if not state.timing and all(c == plain for c in curves.values()):
            timing: tuple[FCurve, ...] = ()
        else:
            timing = tuple(curves.get(j, plain) for j in range(len(current)))
        fields: dict[str, Any] = {"keys": new_keys_t, "timing": timing}
    else:
        fields = {"timing": timing_with(state, changed)}
        new_keys_t = keys
    fields["pose"] = pose_at_frame(new_keys_t, fields["timing"], state.timeline.current)
    return fields


def timing_edit(state: DocumentState, changed: Mapping[int, FCurve]) -> dict[str, Any]:
    """The fields (``timing``, ``pose``) a graph-editor gesture sets: joints ``changed`` take
    their new curves; the pose is the in-between at the current frame."""
    timing = timing_with(state, changed)
    return {"timing": timing,
            "pose": pose_at_frame(state.keys, timing, state.timeline.current)}



def _keyed(state: DocumentState, new: dict[int, KeyPose]) -> dict[str, Any]:
    """The fields of ``state``'s keys with ``new`` (frame -> key-pose) set; the timing kept
    when it still fits (no key added), and the pose the in-between at the current frame."""
    keys = tuple(sorted({**dict(state.keys), **new}.items()))
    timing = state.timing if len(keys) == len(state.keys) else ()
    return {"keys": keys, "timing": timing,
            "pose": pose_at_frame(keys, timing, state.timeline.current)}


def trail_edit(state: DocumentState, joint: int, frame: int,
               target: FloatArray) -> dict[str, Any]:
    """The fields (``keys``, ``timing``, ``pose``) of the trail of ``joint`` dragged at
    ``frame`` to ``target`` ``(3,)``: the action's in-between there with the joint's limb
    re-solved to reach it, keyed at ``frame`` (a key there keeps its easing)."""
    keys = usable_keys(state)
    if not keys or state.rig is None:
        raise GeometryError("no keys to edit: key a pose first (I)")
    frame = int(frame)
    pose = drag_trail_point(state.rig, [f for f, _ in keys], [k.pose for _, k in keys],
                            [k.easing for _, k in keys], joint, frame, target,
                            in_between=pose_at_frame(keys, state.timing, frame))
    old = dict(keys).get(frame)
    return _keyed(state, {frame: KeyPose(pose, DEFAULT_EASING if old is None else old.easing)})


def ground_of(state: DocumentState) -> tuple[FloatArray, float]:
    """The ground plane ``up . x = height``: the character's up axis, under its rest mesh."""
    up = np.asarray(state.orientation.up_vector, dtype=np.float64)
    height = 0.0 if state.mesh is None else float((state.mesh.vertices @ up).min())
    return up, height


def root_path_edit(state: DocumentState, points: FloatArray, *,
                   face_path: bool = True) -> dict[str, Any]:
    """The fields of a root path drawn on the ground (``points`` ``(N, 3)`` world points,
    projected onto it): the clip over the timeline's range, a linear key per frame, each frame's
    in-between carried along the path (facing its tangent with ``face_path``)."""
    keys = usable_keys(state)
    if state.rig is None:
        raise GeometryError("no rig to move: bind a rig first (Rig menu)")
    t = state.timeline
    up, height = ground_of(state)
    path = root_path(project_to_ground(points, up=up, height=height), t.start, t.end, up=up,
                     forward=state.orientation.forward_vector, face_path=face_path)
    if keys:
        poses = sample_action(keys, state.timing, path.frames)
    else:  # no keys yet: the pose shown walks the path
        poses = [state.pose or Pose.identity(state.rig.n_joints)] * len(path.frames)
    new = tuple((int(f), KeyPose(path.pose(state.rig, p, i), "LINEAR"))
                for i, (f, p) in enumerate(zip(path.frames, poses, strict=True)))
    out_of_range = tuple((f, k) for f, k in state.keys if not t.start <= f <= t.end)
    keys_all = tuple(sorted((*out_of_range, *new), key=lambda fk: fk[0]))
    return {"keys": keys_all, "timing": (),
            "pose": pose_at_frame(keys_all, (), t.current)}
