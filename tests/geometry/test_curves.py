"""NURBS limb curves: exact fits, tangents, arc length, rotation-minimizing frames."""

from __future__ import annotations

import numpy as np
import pytest

from geometry.errors import GeometryError
from geometry.skeleton import Linkage, NodeKind, Skeleton, fit_limb_curve, limb_curves
from geometry.skeleton.curves import LimbCurve, chord_length_params


def _cubic(t: np.ndarray) -> np.ndarray:
    return np.stack([t, t**2 - 0.5 * t**3, 2 * t**3 - t], axis=1)


def _dcubic(t: np.ndarray) -> np.ndarray:
    return np.stack([np.ones_like(t), 2 * t - 1.5 * t**2, 6 * t**2 - 1], axis=1)


def test_fit_is_exact_on_points_of_a_cubic_with_their_parameters() -> None:
    t = np.linspace(0, 1, 30)
    c = fit_limb_curve(_cubic(t), params=t, n_ctrl=4)
    u = np.linspace(0, 1, 101)
    assert np.abs(c(u) - _cubic(u)).max() < 1e-9
    assert np.abs(c.derivative(u) - _dcubic(u)).max() < 1e-8
    tan = _dcubic(u) / np.linalg.norm(_dcubic(u), axis=1, keepdims=True)
    assert np.abs(c.tangent(u) - tan).max() < 1e-8
    # more control points than needed still reproduce the cubic (it lies in the spline space)
    c8 = fit_limb_curve(_cubic(t), params=t, n_ctrl=8)
    assert np.abs(c8(u) - _cubic(u)).max() < 1e-8
    assert np.allclose(c.weights, 1.0)


def test_chord_length_fit_of_a_uniform_line_is_exact_and_arc_length_linear() -> None:
    p = np.linspace([0, 0, 0], [3, 4, 0], 11)
    c = fit_limb_curve(p)
    assert np.allclose(chord_length_params(p), np.linspace(0, 1, 11))
    assert c.length == pytest.approx(5.0, rel=1e-9)
    assert np.allclose(c(np.linspace(0, 1, 11)), p, atol=1e-9)
    s = np.array([0.0, 1.0, 2.5, 5.0])
    assert np.allclose(c.arc_length(c.param_at_length(s)), s, atol=1e-9)
    assert np.allclose(c(c.param_at_length(2.5)), [1.5, 2.0, 0.0], atol=1e-9)


def test_arc_length_of_a_fitted_circle_arc() -> None:
    a = np.linspace(0, np.pi / 2, 60)
    p = np.stack([np.cos(a), np.sin(a), np.zeros_like(a)], axis=1)
    c = fit_limb_curve(p, n_ctrl=8)
    assert c.length == pytest.approx(np.pi / 2, rel=1e-4)
    q = c.sample(9)  # equal arc length: equal angles on the circle
    ang = np.arctan2(q[:, 1], q[:, 0])
    assert np.allclose(np.diff(ang), np.pi / 16, atol=2e-3)
    s = np.linspace(0, c.length, 7)
    assert np.allclose(c.arc_length(c.param_at_length(s)), s, atol=1e-7)
    # end points kept exactly
    assert np.allclose(c(0.0), p[0]) and np.allclose(c(1.0), p[-1])


def test_frames_are_orthonormal_and_rotation_minimizing() -> None:
    # planar curve: the rotation-minimizing normal stays the plane normal (no roll)
    a = np.linspace(0, np.pi, 50)
    p = np.stack([np.cos(a), np.sin(a), np.zeros_like(a)], axis=1)
    c = fit_limb_curve(p, n_ctrl=10)
    u = np.linspace(0, 1, 200)
    f = c.frames(u, normal0=np.array([0.0, 0.0, 1.0]))
    assert np.allclose(np.einsum("mji,mjk->mik", f, f), np.eye(3), atol=1e-9)
    assert np.allclose(np.linalg.det(f), 1.0)
    assert np.allclose(f[:, :, 0], c.tangent(u), atol=1e-9)
    assert np.allclose(f[:, :, 1], [0, 0, 1], atol=1e-6)
    # helix: frames stay orthonormal; the roll change between samples is small (stable)
    t = np.linspace(0, 4 * np.pi, 200)
    h = np.stack([np.cos(t), np.sin(t), 0.3 * t], axis=1)
    ch = fit_limb_curve(h, n_ctrl=30)
    fh = ch.frames(np.linspace(0, 1, 400))
    assert np.allclose(np.einsum("mji,mjk->mik", fh, fh), np.eye(3), atol=1e-9)
    step = np.arccos(np.clip(np.einsum("mi,mi->m", fh[1:, :, 1], fh[:-1, :, 1]), -1, 1))
    assert step.max() < 0.1


def test_control_point_count_grows_with_length_and_bad_input_raises() -> None:
    short = np.linspace([0, 0, 0], [1, 0, 0], 40)
    long = np.linspace([0, 0, 0], [4, 0, 0], 160)
    a = fit_limb_curve(short, ctrl_spacing=0.25)
    b = fit_limb_curve(long, ctrl_spacing=0.25)
    assert b.control_points.shape[0] > a.control_points.shape[0]
    with pytest.raises(GeometryError):
        fit_limb_curve(np.zeros((1, 3)))
    with pytest.raises(GeometryError):
        fit_limb_curve(np.zeros((5, 3)))
    with pytest.raises(GeometryError):
        LimbCurve(np.zeros(3), np.zeros((4, 3)), np.ones(4), 3)
    two = fit_limb_curve(np.array([[0, 0, 0], [1.0, 0, 0]]))
    assert two.degree == 1 and two.length == pytest.approx(1.0)


def test_limb_curves_follow_each_linkage() -> None:
    pts = np.stack([np.linspace(0, 1, 20), np.zeros(20), np.linspace(0, 1, 20) ** 2], axis=1)
    sk = Skeleton(
        np.array([pts[0], pts[-1]]),
        np.array([NodeKind.END, NodeKind.END]),
        (Linkage(0, 1, pts),),
        0,
    )
    (c,) = limb_curves(sk)
    assert np.allclose(c(0.0), pts[0]) and np.allclose(c(1.0), pts[-1])
    q = c(np.linspace(0, 1, 50))
    assert np.abs(q[:, 2] - q[:, 0] ** 2).max() < 2e-3  # on the parabola z = x^2
    assert np.abs(q[:, 1]).max() < 1e-12


def test_default_fit_of_a_jittered_chain_with_repeats_does_not_overshoot() -> None:
    rng = np.random.default_rng(3)
    base = np.linspace([0, 0, 0], [1, 0, 0], 12)
    pts = base + rng.normal(scale=0.03, size=base.shape)
    pts = np.repeat(pts, 2, axis=0)[1:]  # every point twice (as a chain with pile-ups)
    c = fit_limb_curve(pts)
    poly = np.linalg.norm(np.diff(pts, axis=0), axis=1).sum()
    q = c.sample(200)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    slack = 0.05 * np.linalg.norm(hi - lo)
    assert c.length <= 1.1 * poly
    assert np.all(q >= lo - slack) and np.all(q <= hi + slack)
    assert c.control_points.shape[0] <= 6  # a least-squares fit, not an interpolation
