"""Stroke checks, chain fitting with preserved lengths, prediction, depth from the shadow."""

from __future__ import annotations

import numpy as np
import pytest

from geometry.errors import GeometryError
from geometry.sketch import (
    bone_rotations,
    check_stroke,
    fit_chain_to_curve,
    polyline_length,
    predict_chain,
    project_to_ground,
    reconstruct_from_shadow,
    resample_polyline,
    smooth_polyline,
)


def straight_chain(k: int = 4, length: float = 1.0) -> np.ndarray:
    return np.column_stack([np.linspace(0, length, k), np.zeros(k), np.zeros(k)])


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
