"""Key-pose interpolation: keys exact, in-betweens on the formula, limbs never shrink."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from geometry.animation import Clip, keys_to_clip, pose_at, sample_keys, slerp
from geometry.easing import ease
from geometry.errors import GeometryError
from geometry.rig import Pose, Rig, forward_kinematics, frames_from_positions


def _random_pose(rng: np.random.Generator, n: int) -> Pose:
    return Pose(Rotation.random(n, random_state=rng).as_quat(), rng.normal(size=3))


def _chain_rig(n: int = 5) -> Rig:
    pos = np.zeros((n, 3))
    pos[:, 1] = np.arange(n)
    return Rig(tuple(f"j{i}" for i in range(n)), np.arange(n) - 1, frames_from_positions(pos))


def test_keys_reproduced_exactly() -> None:
    rng = np.random.default_rng(0)
    frames = [1, 10, 25, 40]
    poses = [_random_pose(rng, 7) for _ in frames]
    easings = ["SINE_IN_OUT", "LINEAR", "CUBIC_IN", "CONSTANT"]
    for f, p in zip(frames, poses):
        got = pose_at(frames, poses, easings, f)
        assert np.array_equal(got.rotations, p.rotations)
        assert np.array_equal(got.translation, p.translation)
    q, t = sample_keys(frames, poses, easings, np.array(frames, dtype=float))
    for i, p in enumerate(poses):
        assert np.array_equal(q[i], p.rotations) and np.array_equal(t[i], p.translation)


def test_in_between_follows_formula() -> None:
    rng = np.random.default_rng(1)
    a, b = _random_pose(rng, 4), _random_pose(rng, 4)
    for easing in ("SINE_IN_OUT", "LINEAR", "CUBIC_OUT"):
        for frame in (12.0, 17.5, 23.0):
            s = (frame - 10.0) / 20.0
            w = float(ease(easing, s))
            got = pose_at([10, 30], [a, b], [easing, "LINEAR"], frame)
            # Translation: (1 - w) t_b + w t_e exactly as the paper's formula.
            np.testing.assert_allclose(got.translation, (1 - w) * a.translation + w * b.translation)
            # Rotation: the geodesic fraction w of the way from a to b, per joint.
            ra, rb, rg = (Rotation.from_quat(p.rotations) for p in (a, b, got))
            total = (ra.inv() * rb).magnitude()
            np.testing.assert_allclose((ra.inv() * rg).magnitude(), w * total, atol=1e-9)
            np.testing.assert_allclose((rg.inv() * rb).magnitude(), (1 - w) * total, atol=1e-9)


def test_holds_outside_key_range() -> None:
    rng = np.random.default_rng(2)
    a, b = _random_pose(rng, 3), _random_pose(rng, 3)
    assert pose_at([5, 9], [a, b], None, 0).equals(a, atol=1e-12)
    assert pose_at([5, 9], [a, b], None, 100).equals(b, atol=1e-12)


def test_slerp_takes_short_arc_and_keeps_unit_length() -> None:
    q0 = Rotation.from_euler("z", 10, degrees=True).as_quat()
    q1 = -Rotation.from_euler("z", 30, degrees=True).as_quat()  # same rotation, far hemisphere
    mid = slerp(q0, q1, 0.5)
    assert Rotation.from_quat(mid).as_euler("xyz", degrees=True)[2] == pytest.approx(20.0)
    np.testing.assert_allclose(np.linalg.norm(mid), 1.0)


def test_limbs_do_not_shrink() -> None:
    rig = _chain_rig()
    rng = np.random.default_rng(3)
    a, b = Pose.identity(5), Pose(Rotation.random(5, random_state=rng).as_quat())
    q, t = sample_keys([0, 10], [a, b], ["LINEAR", "LINEAR"], np.linspace(0, 10, 11))
    rest_len = np.linalg.norm(np.diff(rig.positions, axis=0), axis=1)
    for i in range(q.shape[0]):
        pos = forward_kinematics(rig, Pose(q[i], t[i]))[:, :3, 3]
        np.testing.assert_allclose(np.linalg.norm(np.diff(pos, axis=0), axis=1), rest_len)


def test_keys_to_clip_samples_every_frame() -> None:
    rng = np.random.default_rng(4)
    a, b = _random_pose(rng, 3), _random_pose(rng, 3)
    clip = keys_to_clip([1, 11], [a, b], None, start=1, end=21, fps=24.0, name="walk")
    assert clip.n_frames == 21 and clip.n_joints == 3
    np.testing.assert_allclose(clip.times, np.arange(21) / 24.0)
    assert all(clip.pose(i).equals(p, atol=1e-12) for i, p in ((0, a), (10, b), (20, b)))
    mid = clip.pose_at_time(5 / 24.0)
    assert mid.equals(pose_at([1, 11], [a, b], None, 6), atol=1e-12)


def test_bad_keys_are_clear_errors() -> None:
    p = Pose.identity(2)
    with pytest.raises(GeometryError, match="sorted"):
        pose_at([3, 1], [p, p], None, 2)
    with pytest.raises(GeometryError, match="no key-poses"):
        pose_at([], [], None, 2)
    with pytest.raises(GeometryError, match="same number of joints"):
        pose_at([1, 2], [p, Pose.identity(3)], None, 1.5)
    with pytest.raises(GeometryError, match="strictly increasing"):
        Clip("x", 24.0, [0.0, 0.0], np.tile([0, 0, 0, 1.0], (2, 1, 1)), np.zeros((2, 3)))
