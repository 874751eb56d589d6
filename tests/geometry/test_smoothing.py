"""Taubin smoothing and reference-curve constrained smoothing (paper IV-B)."""

from __future__ import annotations

import numpy as np
import pytest

from geometry.errors import GeometryError
from geometry.smoothing import (
    PAPER_LAMBDA,
    PAPER_MU,
    check_parameters,
    constrained_precompute,
    constrained_solve,
    laplacian_smooth,
    mesh_edges,
    pass_band,
    radius_profile,
    region_falloff,
    taubin_precompute,
    taubin_solve,
)


def icosphere(level: int) -> tuple[np.ndarray, np.ndarray]:
    """Unit icosphere by repeated midpoint subdivision and projection."""
    t = (1 + 5**0.5) / 2
    v = np.array(
        [[-1, t, 0], [1, t, 0], [-1, -t, 0], [1, -t, 0], [0, -1, t], [0, 1, t],
         [0, -1, -t], [0, 1, -t], [t, 0, -1], [t, 0, 1], [-t, 0, -1], [-t, 0, 1]], float
    )
    f = np.array(
        [[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9], [5, 11, 4],
         [11, 10, 2], [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8],
         [3, 8, 9], [4, 9, 5], [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1]]
    )
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    for _ in range(level):
        n = v.shape[0]
        e = mesh_edges(f, n)
        key = e[:, 0] * n + e[:, 1]
        mid = v[e[:, 0]] + v[e[:, 1]]
        mid /= np.linalg.norm(mid, axis=1, keepdims=True)

        def eid(a: np.ndarray, b: np.ndarray, n: int = n, key: np.ndarray = key) -> np.ndarray:
            return n + np.searchsorted(key, np.minimum(a, b) * n + np.maximum(a, b))

        a, b, c = f.T
        ab, bc, ca = eid(a, b), eid(b, c), eid(c, a)
        f = np.concatenate(
            [np.c_[a, ab, ca], np.c_[ab, b, bc], np.c_[ca, bc, c], np.c_[ab, bc, ca]]
        )
        v = np.vstack([v, mid])
    return v, f


def cylinder(rings: int = 30, around: int = 24, radius: float = 1.0, length: float = 6.0):
    """An open tube along +x: vertices (rings*around, 3), faces."""
    x = np.linspace(0.0, length, rings)
    ang = np.linspace(0, 2 * np.pi, around, endpoint=False)
    xx, aa = np.meshgrid(x, ang, indexing="ij")
    v = np.stack([xx.ravel(), radius * np.cos(aa).ravel(), radius * np.sin(aa).ravel()], axis=1)
    idx = np.arange(rings * around).reshape(rings, around)
    a = idx[:-1]
    b = np.roll(idx[:-1], -1, axis=1)
    c = idx[1:]
    d = np.roll(idx[1:], -1, axis=1)
    f = np.concatenate(
        [np.stack([a, b, d], -1).reshape(-1, 3), np.stack([a, d, c], -1).reshape(-1, 3)]
    )
    return v, f


def test_paper_parameters_give_a_low_pass_band() -> None:
    kpb = pass_band(PAPER_LAMBDA, PAPER_MU)
    assert kpb == pytest.approx(1 / 0.5 - 1 / 0.526)
    assert 0.0 < kpb < 0.2
    check_parameters(PAPER_LAMBDA, PAPER_MU, 10)


@pytest.mark.parametrize(("lam", "mu"), [(0.5, -0.4), (0.5, 0.5), (1.2, -1.3), (0.5, -0.33)])
def test_bad_parameters_are_refused(lam: float, mu: float) -> None:
    with pytest.raises(GeometryError):
        check_parameters(lam, mu, 10)


def test_taubin_removes_noise_but_keeps_the_sphere_size() -> None:
    v, f = icosphere(3)
    rng = np.random.default_rng(1)
    noisy = v * (1.0 + 0.03 * rng.standard_normal((v.shape[0], 1)))
    data = taubin_precompute(f, v.shape[0])
    taubin = taubin_solve(data, noisy, iterations=20)
    lap = laplacian_smooth(data, noisy, iterations=20)
    r_t = np.linalg.norm(taubin, axis=1)
    r_l = np.linalg.norm(lap, axis=1)
    # Noise: the radius spread drops by a large factor.
    assert r_t.std() < 0.3 * np.linalg.norm(noisy, axis=1).std()
    # Shrinkage: Taubin keeps the radius within 2 %, plain Laplacian loses clearly more.
    assert abs(r_t.mean() - 1.0) < 0.02
    assert (1.0 - r_l.mean()) > 5 * abs(1.0 - r_t.mean())


def test_weights_are_refreshed_in_place_of_the_pattern() -> None:
    v, f = icosphere(2)
    data = taubin_precompute(f, v.shape[0])
    pattern = data.matrix.copy()
    a = taubin_solve(data, v * np.array([2.0, 1.0, 1.0]), iterations=3)
    b = taubin_solve(data, v * np.array([2.0, 1.0, 1.0]), iterations=3)
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(data.matrix.data, pattern.data)
    np.testing.assert_array_equal(data.matrix.indices, pattern.indices)


def test_input_is_not_modified_and_outside_the_region_nothing_moves() -> None:
    v, f = icosphere(3)
    rng = np.random.default_rng(2)
    noisy = v * (1.0 + 0.03 * rng.standard_normal((v.shape[0], 1)))
    before = noisy.copy()
    region = noisy[:, 2] > 0.5
    w = region_falloff(f, v.shape[0], region, rings=2)
    assert np.all(w[region] == 1.0)
    assert np.all((w >= 0) & (w <= 1))
    ring = (w > 0) & ~region
    assert ring.any() and np.all(w[ring] < 1.0)
    data = taubin_precompute(f, v.shape[0], weights=w)
    out = taubin_solve(data, noisy, iterations=5)
    np.testing.assert_array_equal(noisy, before)
    np.testing.assert_array_equal(out[w == 0], noisy[w == 0])
    assert np.abs(out[region] - noisy[region]).max() > 1e-3


def test_empty_region_is_an_error() -> None:
    v, f = icosphere(1)
    with pytest.raises(GeometryError, match="no vertex"):
        region_falloff(f, v.shape[0], np.zeros(v.shape[0], dtype=bool))
    with pytest.raises(GeometryError, match="no vertex"):
        taubin_precompute(f, v.shape[0], weights=np.zeros(v.shape[0]))


def test_constrained_smoothing_follows_the_reference_radius() -> None:
    v, f = cylinder()
    axis = np.array([[0.0, 0, 0], [6.0, 0, 0]])
    region = (v[:, 0] > 2.0) & (v[:, 0] < 4.0)
    # The user draws a curve 1.5 units from the axis along the middle of the limb.
    ref = np.stack([np.linspace(1.5, 4.5, 20), np.full(20, 1.5), np.zeros(20)], axis=1)
    profile = radius_profile(ref, axis, max_distance=3.0)
    data = constrained_precompute(v, f, region, weight=1.0)
    before = v.copy()
    out = constrained_solve(data, v, axis, profile)
    np.testing.assert_array_equal(v, before)
    r_in = np.linalg.norm(out[region][:, 1:], axis=1)
    r_orig = np.linalg.norm(v[region][:, 1:], axis=1)
    mid = np.abs(out[region][:, 0] - 3.0) < 0.5
    # Held near the reference radius (1.5), not the original one (1.0), in the middle.
    assert np.abs(r_in[mid] - 1.5).max() < 0.15
    assert np.abs(r_orig[mid] - 1.5).min() > 0.4
    np.testing.assert_array_equal(out[~region], v[~region])


def test_reference_curve_far_from_the_limb_is_an_error() -> None:
    axis = np.array([[0.0, 0, 0], [6.0, 0, 0]])
    far = np.stack([np.linspace(0, 6, 10), np.full(10, 50.0), np.zeros(10)], axis=1)
    with pytest.raises(GeometryError, match="too far from the limb"):
        radius_profile(far, axis, max_distance=3.0)


def test_constrained_region_must_hold_vertices() -> None:
    v, f = cylinder()
    with pytest.raises(GeometryError, match="no vertex"):
        constrained_precompute(v, f, np.zeros(v.shape[0], dtype=bool))


def test_the_reference_curve_picks_its_limb_or_is_refused() -> None:
    from geometry.smoothing import pick_limb

    arm = np.array([[0.0, 0, 0], [6.0, 0, 0]])
    leg = np.array([[0.0, 0, 0], [0.0, -6.0, 0]])
    ref = np.stack([np.linspace(1, 5, 10), np.full(10, 1.2), np.zeros(10)], axis=1)
    assert pick_limb(ref, [leg, arm], max_distance=3.0) == 1
    with pytest.raises(GeometryError, match="far from every limb"):
        pick_limb(ref + np.array([0, 40.0, 0]), [leg, arm], max_distance=3.0)
