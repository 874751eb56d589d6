"""The in-betweens of the active action: what the window plays, renders and exports.

One function, :func:`sample_action`, gives the pose at any frames from the key-poses and the
per-joint timing curves (:func:`geometry.fcurve.sample_timed_poses`, paper III-C with the
weight's shape editable): the animation controller's interpolated pose, the motion trail, the
off-screen render and the exported clip (:func:`app.core.export.document_clip`) all call it.
A joint without a stored curve that fits the keys (one timing key per key-pose) takes the
curve the keys' easings give (:func:`geometry.fcurve.timing_curve`), which reproduces the
eased in-betweens of :func:`geometry.animation.sample_key_poses`, so projects saved before
timing curves existed play as they did.  The root's translation follows the root joint's
timing curve, like its rotation (the facing).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from app.document.document import DocumentState, KeyPose
from geometry.fcurve import FCurve, sample_timed_poses, timing_curve
from geometry.rig import Pose
from geometry.types import FloatArray

Keys = tuple[tuple[int, KeyPose], ...]


#: the last keys' default curve: playback asks for the same keys' curve at every frame
_last_default: list[tuple[Keys, FCurve]] = []


def default_timing(keys: Keys) -> FCurve:
    """The timing curve the keys' easings give (shared by every joint without its own)."""
    if _last_default and _last_default[0][0] is keys:
        return _last_default[0][1]
    curve = timing_curve([f for f, _ in keys], [k.easing for _, k in keys])
    _last_default[:] = [(keys, curve)]
    return curve


def action_timing(keys: Keys, timing: Sequence[FCurve], n_joints: int) -> tuple[FCurve, ...]:
    """One timing curve per joint: the stored one when it fits the keys (as many timing keys as
    key-poses), else the keys' default curve (one object for all of them)."""
    if timing_fits(keys, timing, n_joints):
        return tuple(timing)
    return (default_timing(keys),) * n_joints


def timing_fits(keys: Keys, timing: Sequence[FCurve], n_joints: int) -> bool:
    """Whether stored curves drive the keys: one per joint, each a timing key per key-pose."""
    return len(timing) == n_joints and all(len(c) == len(keys) for c in timing)


def sample_action(keys: Keys, timing: Sequence[FCurve],
                  at: FloatArray | Sequence[float]) -> list[Pose]:
    """The poses of an action's key-poses and curves at frames ``at`` (a key frame gives its
    key-pose's numbers when the curve has its key there)."""
    poses = [k.pose for _, k in keys]
    curves = action_timing(keys, timing, poses[0].rotations.shape[0])
    return sample_timed_poses(poses, curves, np.asarray(at, dtype=np.float64))


def pose_at_frame(keys: Keys, timing: Sequence[FCurve], frame: float) -> Pose:
    """The in-between at one frame (:func:`sample_action`); on a key frame, with the default
    curves, that key's own pose (as :func:`geometry.animation.pose_at`)."""
    if not timing_fits(keys, timing, keys[0][1].pose.rotations.shape[0]):
        for f, k in keys:
            if f == frame:
                return k.pose
    return sample_action(keys, timing, [frame])[0]


def usable_keys(state: DocumentState) -> Keys:
    """The active action's keys when they fit the rig (``()`` without a rig, or for keys of
    another rig after it was rebuilt)."""
    rig = state.rig
    if rig is None or any(k.pose.rotations.shape[0] != rig.n_joints for _, k in state.keys):
        return ()
    return state.keys
