"""Stroke checks, chain fitting with preserved lengths, prediction, depth from the shadow."""

from __future__ import annotations

import numpy as np
import pytest

from geometry.errors import GeometryError
from geometry.polyline import polyline_length, resample_polyline
from geometry.sketch import (
    bone_rotations,
    check_stroke,
    fit_chain_to_curve,
    pick_on_screen,
    predict_chain,
    project_to_ground,
    reconstruct_from_shadow,
    smooth_polyline,
    stroke_pivot,
)


def straight_chain(k: int = 4, length: float = 1.0) -> np.ndarray:
    return np.column_stack([np.linspace(0, length, k), np.zeros(k), np.zeros(k)])


def test_stroke_pivot_is_the_last_pivot_joint_at_or_above_the_press() -> None:
    line = np.array([[0.0, 0.0], [0.0, 10.0], [0.0, 20.0], [0.0, 30.0], [0.0, 40.0]])
    every = np.ones(5, dtype=bool)
    start_only = np.array([True, False, False, True, True])

    def pivot(y: float, pivots: np.ndarray) -> int:
        pick = pick_on_screen([line], np.array([1.0, y]), radius=5.0)
        return stroke_pivot(line, pick, pivots, snap=2.0)

    assert pivot(17.0, every) == 1  # the bone's upper joint, not the nearer lower one
    assert pivot(19.0, every) == 2  # within the snap of a joint: on it
    assert pivot(17.0, start_only) == 0  # sub-joints 1 and 2 are skipped up to the start
    assert pivot(29.0, start_only) == 3
    assert pivot(40.0, every) == 3  # never the tip


def test_resample_is_even_and_keeps_ends() -> None:
    pts = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 3.0]])
    out = resample_polyline(pts, 9)
    steps = np.linalg.norm(np.diff(out, axis=0), axis=1)
    assert out[0].tolist() == [0.0, 0.0] and out[-1].tolist() == [1.0, 3.0]
    assert np.allclose(steps, 0.5)


def test_smoothing_reduces_jitter_and_keeps_ends() -> None:
    rng = np.random.default_rng(1)
    x = np.linspace(0, 10, 50)
    noisy = np.column_stack([x, rng.normal(0, 0.2, 50)])
    out = smooth_polyline(noisy, iterations=5)
    assert np.allclose(out[[0, -1]], noisy[[0, -1]])
    assert np.abs(out[1:-1, 1]).mean() < 0.6 * np.abs(noisy[1:-1, 1]).mean()


@pytest.mark.parametrize(
    ("pixels", "ok", "word"),
    [
        (np.array([[10.0, 10.0], [12.0, 11.0]]), False, "click"),
        (np.array([[0.0, 0.0], [100.0, 0.0], [5.0, 1.0]]), False, "doubles back"),
        (np.column_stack([np.linspace(0, 200, 40), 20 * np.sin(np.linspace(0, 3, 40))]), True, ""),
    ],
)
def test_check_stroke(pixels: np.ndarray, ok: bool, word: str) -> None:
    res = check_stroke(pixels)
    assert res.ok is ok
    assert word in res.reason


def test_fit_preserves_bone_lengths_on_a_quarter_circle() -> None:
    chain = straight_chain(5, 1.0)
    theta = np.linspace(0, np.pi / 2, 200)
    radius = 2.0 / np.pi * 1.2  # arc longer than the limb
    curve = np.column_stack([radius * np.sin(theta), radius * (1 - np.cos(theta)), 0 * theta])
    out = fit_chain_to_curve(chain, curve)
    assert np.allclose(np.linalg.norm(np.diff(out, axis=0), axis=1), 0.25, atol=1e-9)
    # every joint lies on the circle
    centre = np.array([0.0, radius, 0.0])
    assert np.allclose(np.linalg.norm(out - centre, axis=1), radius, atol=2e-4)


def test_fit_extends_past_a_short_curve_along_its_end_direction() -> None:
    chain = straight_chain(5, 1.0)
    curve = np.array([[0.0, 0.0, 0.0], [0.0, 0.5, 0.0]])
    out = fit_chain_to_curve(chain, curve)
    assert np.allclose(out[:, 0], 0.0) and np.allclose(out[:, 1], [0, 0.25, 0.5, 0.75, 1.0])


def test_fit_with_stretch_takes_the_curve_length() -> None:
    chain = straight_chain(3, 1.0)
    curve = np.array([[0.0, 0.0, 0.0], [0.0, 3.0, 0.0]])
    out = fit_chain_to_curve(chain, curve, stretch=True)
    assert np.allclose(out[:, 1], [0, 1.5, 3.0])
    with pytest.raises(GeometryError):
        fit_chain_to_curve(chain[:1], curve)


def test_bone_rotations_take_old_directions_to_new() -> None:
    old = straight_chain(3, 2.0)
    new = np.array([[0.0, 0, 0], [0, 1, 0], [-1, 1, 0]])
    rot = bone_rotations(old, new)
    dirs = rot.apply(np.tile([1.0, 0, 0], (2, 1)))
    assert np.allclose(dirs, [[0, 1, 0], [-1, 0, 0]], atol=1e-12)
    # shortest arc: no twist about the old bone direction
    assert np.allclose(rot.as_rotvec()[:, 0], 0.0)


def test_prediction_turns_the_unreached_part_rigidly() -> None:
    chain = straight_chain(5, 1.0)
    partial = np.array([[0.0, 0, 0], [0, 0.3, 0]])  # reaches the first joint only
    out = predict_chain(chain, partial)
    assert np.allclose(np.linalg.norm(np.diff(out, axis=0), axis=1), 0.25)
    assert np.allclose(out[:, 0], 0.0, atol=1e-12)
    assert out[-1, 1] == pytest.approx(1.0)


def test_depth_from_shadow_recovers_a_3d_curve() -> None:
    up = np.array([0.0, 1.0, 0.0])
    eye = np.array([0.0, 1.0, 10.0])
    n = 20
    target = np.column_stack([np.linspace(0, 1, n), np.linspace(1, 1.5, n), np.linspace(0, -2, n)])
    # its image on the view plane z = 0 (same rays from the eye)
    d = target - eye
    t = (0.0 - eye[2]) / d[:, 2]
    on_view_plane = eye + d * t[:, None]
    shadow = project_to_ground(target, up=up, height=0.0)
    rebuilt = reconstruct_from_shadow(on_view_plane, eye, shadow, up=up)
    assert np.abs(rebuilt - target).max() < 1e-9
    assert polyline_length(rebuilt) == pytest.approx(polyline_length(target))


# -- limbs, screen picking, whole-chain strokes, depth along the rays --------------------------
T_PARENTS = np.array([-1, 0, 1, 2, 3, 2, 5, 2, 7])  # body 0-1-2, arms 3-4 and 5-6, neck 7-8
T_POSITIONS = np.array(
    [[0, 0, 0], [0, 1, 0], [0, 2, 0], [1, 2, 0], [2, 2, 0], [-1, 2, 0], [-2, 2, 0],
     [0, 2.5, 0], [0, 3, 0]], float,
)


def test_limb_chains_split_at_branching_joints() -> None:
    from geometry.sketch import limb_chains

    limbs = [c.tolist() for c in limb_chains(T_PARENTS)]
    assert limbs == [[0, 1, 2], [3, 4], [5, 6], [7, 8]]
    # each limb is a parent -> child chain
    for c in limb_chains(T_PARENTS):
        assert np.all(T_PARENTS[c[1:]] == c[:-1])


def test_pick_on_screen_snaps_to_the_nearest_polyline() -> None:
    from geometry.sketch import pick_on_screen

    lines = [np.array([[0.0, 0.0], [100.0, 0.0]]), np.array([[0.0, 50.0], [0.0, 150.0]])]
    pick = pick_on_screen(lines, np.array([30.0, 6.0]), radius=10)
    assert pick is not None and pick.index == 0 and pick.segment == 0
    np.testing.assert_allclose(pick.point, [30.0, 0.0])
    assert pick.t == pytest.approx(0.3) and pick.distance == pytest.approx(6.0)
    assert pick.nearest_vertex == 0
    assert pick_on_screen(lines, np.array([60.0, 60.0]), radius=10) is None
    far = pick_on_screen(lines, np.array([4.0, 140.0]), radius=10)
    assert far is not None and far.index == 1 and far.nearest_vertex == 1


@pytest.mark.parametrize(("side", "child"), [(1.0, [3, 4]), (-1.0, [5, 6])])
def test_a_stroke_past_the_body_continues_into_the_arm_it_follows(side: float, child) -> None:
    from geometry.sketch import extend_chain, limb_chains

    limbs = limb_chains(T_PARENTS)
    # up the body, then off to one side, as far as the arm reaches
    curve = np.array([[0.0, 0, 0], [0, 2, 0], [side * 2.0, 2.0, 0]])
    out = extend_chain(np.array([0, 1, 2]), T_POSITIONS, T_PARENTS, limbs, curve,
                       normal=np.array([0.0, 0, -1]))
    assert out.tolist() == [0, 1, 2, *child]
    # a stroke that ends at the chest does not grow
    short = extend_chain(np.array([0, 1, 2]), T_POSITIONS, T_PARENTS, limbs, curve[:2],
                         normal=np.array([0.0, 0, -1]))
    assert short.tolist() == [0, 1, 2]


def test_a_raised_arm_is_told_from_the_neck_by_its_length() -> None:
    from geometry.sketch import extend_chain, limb_chains

    limbs = limb_chains(T_PARENTS)
    # body, then up and to the right for two units: the arm raised at 60 degrees
    d = np.array([np.cos(np.radians(60)), np.sin(np.radians(60)), 0.0])
    curve = np.array([[0.0, 0, 0], [0, 2, 0], [0, 2, 0] + 2.0 * d])
    out = extend_chain(np.array([0, 1, 2]), T_POSITIONS, T_PARENTS, limbs, curve,
                       normal=np.array([0.0, 0, -1]))
    assert out.tolist() == [0, 1, 2, 3, 4]


def test_fit_points_the_first_unreached_joint_at_the_curve_end() -> None:
    chain = straight_chain(3, 2.0)
    # the last short segment points away from where the curve ends up
    curve = np.array([[0.0, 0, 0], [0, 1.0, 0], [0.3, 1.4, 0], [0.31, 1.39, 0]])
    out = fit_chain_to_curve(chain, curve)
    assert np.allclose(np.linalg.norm(np.diff(out, axis=0), axis=1), 1.0)
    direction = (out[2] - out[1]) / np.linalg.norm(out[2] - out[1])
    to_end = (curve[-1] - out[1]) / np.linalg.norm(curve[-1] - out[1])
    np.testing.assert_allclose(direction, to_end, atol=1e-12)


def test_depth_along_rays_is_exact_where_arc_fractions_are_not() -> None:
    up = np.array([0.0, 1.0, 0.0])
    eye = np.array([3.0, 4.0, 8.0])
    # a bent limb whose depth changes unevenly along it: its image and shadow are
    # foreshortened differently, so equal arc fractions do not correspond
    target = np.concatenate([
        np.column_stack([np.linspace(0, 1, 15), np.full(15, 1.5), np.linspace(0, -0.1, 15)]),
        np.column_stack([np.full(15, 1.0), np.full(15, 1.5), np.linspace(-0.1, -2.0, 15)])[1:],
    ])
    d = target - eye
    on_plane = eye + d * ((0.0 - eye[2]) / d[:, 2])[:, None]
    shadow = project_to_ground(target, up=up, height=0.0)
    by_fraction = reconstruct_from_shadow(on_plane, eye, shadow, up=up)
    by_rays = reconstruct_from_shadow(on_plane, eye, shadow, up=up, along_rays=True)
    assert np.abs(by_rays - target).max() < 1e-9
    assert np.abs(by_fraction - target).max() > 0.05
