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

No Qt: the controller (``app/controllers/curves_controller.py``) calls these.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import replace
from typing import Any

import numpy as np

from app.core.playback import action_timing, default_timing, pose_at_frame, usable_keys
from app.document.document import DocumentState
from geometry.errors import GeometryError
from geometry.fcurve import FCurve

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

