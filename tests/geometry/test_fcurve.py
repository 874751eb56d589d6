"""F-curves (:mod:`geometry.fcurve`): Blender's auto-clamped handles, monotone time, the Bézier
in-between at a frame, and timing curves that reproduce today's eased key-pose in-betweens."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from geometry.animation import pose_at, sample_key_poses, slerp
from geometry.easing import EASING_NAMES, ease
from geometry.errors import GeometryError
from geometry.fcurve import (
    ALIGNED,
    BEZIER,
    FREE,
    VECTOR,
    FCurve,
    Key,
    bezier,
    euler_degrees,
    sample_timed_poses,
    timing_curve,
    value_curve,
)
from geometry.rig import Pose

AUTO_X = 2.0 / (2.0 * 2.5614)  # an auto handle's time offset over its interval (Blender)


def _random_pose(rng: np.random.Generator, n: int) -> Pose:
    return Pose(Rotation.random(n, random_state=rng).as_quat(), rng.normal(size=3),
                rng.uniform(0.8, 1.2, size=n))


def _bezier_y_at(ctrl: np.ndarray, frame: float) -> float:
    """The Bézier formula solved independently: the real root in [0, 1] of x(t) = frame."""
    x = ctrl[:, 0]
    # x(t) in the power basis: a t^3 + b t^2 + c t + d.
    a = -x[0] + 3 * x[1] - 3 * x[2] + x[3]
    b = 3 * x[0] - 6 * x[1] + 3 * x[2]
    c = -3 * x[0] + 3 * x[1]
    d = x[0] - frame
    roots = np.roots([a, b, c, d])
    t = [r.real for r in roots if abs(r.imag) < 1e-9 and -1e-12 <= r.real <= 1 + 1e-12]
    assert len(t) >= 1
    tt = t[0]
    y = ctrl[:, 1]
    return float((1 - tt) ** 3 * y[0] + 3 * (1 - tt) ** 2 * tt * y[1]
                 + 3 * (1 - tt) * tt**2 * y[2] + tt**3 * y[3])


def test_auto_clamped_handles_are_blenders() -> None:
    # Blender's default pair of keys 10 frames apart: the first key's handle ends at 4.904.
    c = FCurve((Key(1, 0.0), Key(11, 10.0)))
    assert c.keys[0].right == pytest.approx((1 + 10 * AUTO_X, 0.0), abs=1e-12)
    assert c.keys[1].left == pytest.approx((11 - 10 * AUTO_X, 10.0), abs=1e-12)
    assert 10 * AUTO_X + 1 == pytest.approx(4.90412, abs=1e-5)
    # A peak is flat; a monotone middle key takes the mean slope.
    peak = FCurve((Key(0, 0.0), Key(10, 9.0), Key(20, 0.0)))
    assert peak.keys[1].left[1] == peak.keys[1].right[1] == 9.0
    mono = FCurve((Key(0, 0.0), Key(10, 5.0), Key(20, 20.0)))
    assert mono.keys[1].left == pytest.approx((10 - 10 * AUTO_X, 5 - 10 * AUTO_X), abs=1e-12)
    assert mono.keys[1].right == pytest.approx((10 + 10 * AUTO_X, 5 + 10 * AUTO_X), abs=1e-12)
    # Clamped: the right handle would overshoot the next key's 10; it stops there and the
    # left one turns to stay on its line.
    clamp = FCurve((Key(0, 0.0), Key(10, 9.0), Key(20, 10.0)))
    (lx, ly), (rx, ry) = clamp.keys[1].left, clamp.keys[1].right
    assert ry == pytest.approx(10.0) and ly == pytest.approx(8.0)
    assert (ry - 9.0) / (rx - 10.0) == pytest.approx((9.0 - ly) / (10.0 - lx))
    ys = clamp.evaluate(np.linspace(10, 20, 201))
    assert ys.max() <= 10.0 + 1e-12  # no overshoot


def test_vector_and_aligned_handles() -> None:
    c = FCurve((Key(0, 0.0), Key(9, 3.0, handle_type=VECTOR), Key(18, 0.0)))
    assert c.keys[1].left == pytest.approx((6.0, 2.0)) and c.keys[1].right == pytest.approx(
        (12.0, 2.0))
    # Dragging a vector handle makes it free: the other one stays.
    d = c.with_handle(1, "left", (5.0, 4.0))
    assert d.keys[1].handle_type == FREE and d.keys[1].right == pytest.approx((12.0, 2.0))
    # Dragging an auto handle makes the pair aligned, the other one keeping its length.
    e = FCurve((Key(0, 0.0), Key(10, 5.0), Key(20, 10.0)))
    before = np.hypot(*(np.array(e.keys[1].right) - (10, 5)))
    f = e.with_handle(1, "left", (7.0, 2.0))
    assert f.keys[1].handle_type == ALIGNED
    rx, ry = f.keys[1].right
    assert np.hypot(rx - 10, ry - 5) == pytest.approx(before)
    assert (ry - 5) / (rx - 10) == pytest.approx(1.0)  # on the line through (7, 2) and the key
    # A handle's time cannot pass its key.
    g = e.with_handle(1, "right", (8.0, 6.0))
    assert g.keys[1].right[0] == 10.0


def test_time_stays_monotone_with_wild_handles() -> None:
    c = FCurve((Key(0, 0.0, handle_type=FREE, left=(-1, 0), right=(40, 5)),
                Key(10, 1.0, handle_type=FREE, left=(-30, -4), right=(11, 1))))
    ctrl = np.array([[0, 0], [10, 1.25], [0, -0.25], [10, 1]], float)  # corrected
    at = np.linspace(0, 10, 1001)
    ys = c.evaluate(at)
    assert np.all(np.isfinite(ys))
    # Handles past the other key are shortened along themselves to the segment's length.
    from geometry.fcurve import bezier_points

    got = bezier_points(c.keys[0], c.keys[1])
    np.testing.assert_allclose(got, ctrl, atol=1e-12)
    xs = bezier(got, np.linspace(0, 1, 2001))[:, 0]
    assert np.all(np.diff(xs) >= -1e-12)
    # (Not at frame 5, where x'(t) has a double root and t is only known to 1e-6.)
    for f in (0.5, 3.0, 7.0, 9.9):
        assert c.evaluate(f) == pytest.approx(_bezier_y_at(got, f), abs=1e-9)


def test_handle_drag_changes_middle_in_between_exactly() -> None:
    rng = np.random.default_rng(3)
    a, b = _random_pose(rng, 5), _random_pose(rng, 5)
    timing = timing_curve([10, 30], [BEZIER, BEZIER])
    dragged = timing.with_handle(0, "right", (18.0, 0.6))
    assert dragged.keys[0].right == (18.0, 0.6)
    ctrl = np.array([[10, 0], [18, 0.6], list(dragged.keys[1].left), [30, 1]], float)
    w = _bezier_y_at(ctrl, 20.0)
    assert dragged.evaluate(20.0) == pytest.approx(w, abs=1e-9)
    before = sample_timed_poses([a, b], [timing] * 5, [20.0])[0]
    after = sample_timed_poses([a, b], [dragged] * 5, [20.0])[0]
    want = slerp(a.rotations, b.rotations, np.full(5, w))
    assert np.abs(after.rotations - want).max() < 1e-9
    np.testing.assert_allclose(after.translation, (1 - w) * a.translation + w * b.translation,
                               atol=1e-9)
    assert np.abs(after.rotations - before.rotations).max() > 1e-3  # the drag did something
    # Flat auto-clamped timing handles keep slow-in/slow-out close to SINE_IN_OUT.
    s = np.linspace(0, 1, 41)
    assert np.abs(timing.evaluate(10 + 20 * s) - ease("SINE_IN_OUT", s)).max() < 0.02


def test_default_timing_reproduces_eased_in_betweens() -> None:
    rng = np.random.default_rng(4)
    frames = [1, 9, 20, 21, 40, 55]
    poses = [_random_pose(rng, 6) for _ in frames]
    easings = ["SINE_IN_OUT", "LINEAR", "CUBIC_IN", "CONSTANT", "EXPO_IN_OUT", "QUAD_OUT"]
    at = np.arange(-3, 60, 0.25)
    want = sample_key_poses(frames, poses, easings, at)
    curve = timing_curve(frames, easings)
    got = sample_timed_poses(poses, [curve] * 6, at)
    for g, w in zip(got, want):
        assert np.abs(g.rotations - w.rotations).max() < 1e-9
        assert np.abs(g.translation - w.translation).max() < 1e-9
        assert np.abs(g.stretch - w.stretch).max() < 1e-9
    for f in (1.0, 5.0, 9.0, 20.5, 30.25, 54.0):
        one = pose_at(frames, poses, easings, f)
        (g,) = sample_timed_poses(poses, [curve] * 6, [f])
        assert np.abs(g.rotations - one.rotations).max() < 1e-9
    # Default easing: slow-in/slow-out everywhere.
    want = sample_key_poses(frames, poses, None, at)
    got = sample_timed_poses(poses, [timing_curve(frames)] * 6, at)
    assert max(np.abs(g.rotations - w.rotations).max() for g, w in zip(got, want)) < 1e-9
    # A value curve of the translation reproduces it too.
    tr = [value_curve(frames, [p.translation[i] for p in poses], easings) for i in range(3)]
    got = sample_timed_poses(poses, [curve] * 6, at, translation=tr)
    want = sample_key_poses(frames, poses, easings, at)
    assert max(np.abs(g.translation - w.translation).max() for g, w in zip(got, want)) < 1e-9
    assert set(EASING_NAMES) <= {k.interpolation for k in timing_curve(
        list(range(len(EASING_NAMES))), EASING_NAMES).keys}


def test_one_joint_timing_key_moved_changes_that_joint_only() -> None:
    rng = np.random.default_rng(5)
    a, b = _random_pose(rng, 3), _random_pose(rng, 3)
    base = timing_curve([0, 20])
    late = base.moved([1], 10.0)  # joint 2 reaches key b ten frames later
    assert list(late.frames) == [0.0, 30.0]
    got = sample_timed_poses([a, b], [base, base, late], [10.0, 20.0, 30.0])
    np.testing.assert_allclose(got[1].rotations[:2], b.rotations[:2], atol=1e-12)
    w = float(ease("SINE_IN_OUT", 20 / 30))
    np.testing.assert_allclose(got[1].rotations[2], slerp(a.rotations[2], b.rotations[2], w),
                               atol=1e-12)
    np.testing.assert_allclose(got[2].rotations[2], b.rotations[2], atol=1e-12)


def test_edits_sort_merge_scale_and_delete() -> None:
    c = FCurve((Key(0, 0.0), Key(10, 1.0), Key(20, 2.0)))
    m = c.moved([0], 10.0)  # lands on the key at 10: replaces it
    assert list(m.frames) == [10.0, 20.0] and m.values.tolist() == [0.0, 2.0]
    s = c.scaled([1, 2], 0.0, 1.5)
    assert list(s.frames) == [0.0, 15.0, 30.0]
    assert list(c.without([1]).frames) == [0.0, 20.0]
    lin = c.with_interpolation([0, 1], "LINEAR")
    assert lin.evaluate(5.0) == pytest.approx(0.5) and lin.evaluate(12.5) == pytest.approx(1.25)
    one = FCurve((Key(5, 2.0),))
    assert one.evaluate([0.0, 5.0, 9.0]).tolist() == [2.0, 2.0, 2.0]
    assert one.keys[0].left == (4.0, 2.0) and one.keys[0].right == (6.0, 2.0)
    with pytest.raises(GeometryError, match="interpolation"):
        Key(0, 0, "SMOOTH")


def test_euler_display_curves_unwrap() -> None:
    angles = np.radians(np.linspace(0, 400, 9))
    q = Rotation.from_rotvec(np.outer(angles, [0, 0, 1])).as_quat()
    deg = euler_degrees(q)
    np.testing.assert_allclose(deg[:, 2], np.linspace(0, 400, 9), atol=1e-9)


def test_duplicated_keys_hold_a_timing_value() -> None:
    c = timing_curve([0, 10, 20])
    d = c.duplicated([1], 5.0)
    assert d.frames.tolist() == [0.0, 10.0, 15.0, 20.0]
    assert d.values.tolist() == [0.0, 1.0, 1.0, 2.0]
    assert d.evaluate(12.5) == 1.0  # held between the key and its copy
    assert c.duplicated([1], 0.0) == c


def test_plain_dict_round_trip() -> None:
    c = timing_curve([1, 12, 30], [BEZIER, "LINEAR", BEZIER]).with_handle(0, "right", (5, 0.4))
    c = c.with_handle_type([2], VECTOR)
    back = FCurve.from_dict(c.to_dict())
    assert back == c and back.timing
    assert FCurve.from_dict(json.loads(json.dumps(c.to_dict()))) == c
    with pytest.raises(GeometryError, match="does not fit"):
        FCurve.from_dict({"keys": [[1, 2, "BEZIER"]]})
    with pytest.raises(GeometryError, match="interpolation"):
        FCurve.from_dict({"keys": [[1, 2, "SMOOTH", "FREE", [0, 2], [2, 2]]]})
