"""Motion trails: where a joint goes over the frames, and a trail point dragged to a new place.

A trail is the joint's world position at every frame of the interpolated key-poses.  Dragging
the trail at a frame poses the character at that frame with the joint on the dragged point: the
in-between at the frame, re-solved by inverse kinematics (:func:`geometry.ik.solve_ik`, the
limb from where it leaves the body), is the pose to key there.

References
----------
Chen, Wu, Lin, Su (2009), section III-C (in-betweens of key-poses) and section VII, trajectory
editing as future work.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence

import numpy as np

from geometry.animation import pose_at, sample_key_poses
from geometry.ik import solve_ik
from geometry.rig import Pose, Rig, forward_kinematics
from geometry.types import FloatArray

logger = logging.getLogger(__name__)


def joint_trail(rig: Rig, frames: Sequence[float], key_poses: Sequence[Pose],
                easings: Sequence[str] | None, joint: int,
                at: FloatArray | Sequence[float]) -> FloatArray:
    """``(F, 3)`` world positions of ``joint`` at frames ``at`` (see
    :func:`geometry.animation.sample_key_poses`)."""
    poses = sample_key_poses(frames, key_poses, easings, at)
    return np.array([forward_kinematics(rig, p)[joint, :3, 3] for p in poses])


def drag_trail_point(
    rig: Rig,
    frames: Sequence[float],
    key_poses: Sequence[Pose],
    easings: Sequence[str] | None,
    joint: int,
    frame: float,
    target: FloatArray,
    *,
    start: int | None = None,
    stretch: bool = False,
    in_between: Pose | None = None,
) -> Pose:
    """The pose to key at ``frame`` so that ``joint`` reaches ``target``.

    Parameters
    ----------
    rig : Rig
    frames, key_poses, easings
        The keys, as :func:`geometry.animation.pose_at`.
    joint : int
        The joint whose trail is dragged (the end of the IK chain).
    frame : float
        The trail point's frame.
    target : (3,) float64
        Where the point was dragged, in world coordinates.
    start : int, optional
        First joint of the chain (default :func:`geometry.ik.limb_start`).
    stretch : bool
        Lengthen the bones to reach a target out of reach.
    in_between : Pose, optional
        The pose at ``frame`` to start from, when the keys are played otherwise than by their
        easings (per-joint timing curves, :func:`geometry.fcurve.sample_timed_poses`); default
        :func:`geometry.animation.pose_at` of the keys.

    Returns
    -------
    Pose
        The in-between at ``frame`` with the chain re-solved; only the chain's joints change.
    """
    pose = pose_at(frames, key_poses, easings, frame) if in_between is None else in_between
    return solve_ik(rig, pose, joint, np.asarray(target, dtype=np.float64), start=start,
                    stretch=stretch)
