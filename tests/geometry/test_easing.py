"""Easing curves: monotone, exact endpoints, slow-in/slow-out flat at the keys."""

from __future__ import annotations

import numpy as np
import pytest

from geometry.easing import (
    EASING_NAMES,
    SLOW_IN_OUT_NAMES,
    SLOW_IN_SLOW_OUT,
    EasingError,
    ease,
    paper_weight,
)

T = np.linspace(0.0, 1.0, 2001)


@pytest.mark.parametrize("name", EASING_NAMES)
def test_endpoints_exact_and_monotone(name: str) -> None:
    w = ease(name, T)
    assert w.shape == T.shape
    assert w[0] == 0.0 and w[-1] == 1.0
    assert np.all(np.diff(w) >= 0.0)
    assert np.all((w >= 0.0) & (w <= 1.0))


@pytest.mark.parametrize("name", [n for n in EASING_NAMES if n != "CONSTANT"])
def test_continuous_and_moves(name: str) -> None:
    w = ease(name, T)
    # No jump bigger than a smooth curve's slope allows (expo is the steepest: ~6.9 at the end).
    assert np.max(np.diff(w)) < 8.0 * (T[1] - T[0])
    assert 0.0 < ease(name, 0.5) < 1.0


def test_constant_holds_first_key() -> None:
    w = ease("CONSTANT", T)
    assert np.all(w[:-1] == 0.0) and w[-1] == 1.0


@pytest.mark.parametrize("name", SLOW_IN_OUT_NAMES)
def test_slow_in_slow_out_zero_derivative_at_keys(name: str) -> None:
    h = 1e-6
    d0 = float(ease(name, h) - ease(name, 0.0)) / h
    d1 = float(ease(name, 1.0) - ease(name, 1.0 - h)) / h
    assert abs(d0) < 1e-4 and abs(d1) < 1e-4
    # Not trivially flat: the middle moves faster than linear.
    mid = float(ease(name, 0.5 + h) - ease(name, 0.5 - h)) / (2 * h)
    assert mid > 1.2


def test_linear_is_not_slow() -> None:
    h = 1e-6
    assert float(ease("LINEAR", h)) / h == pytest.approx(1.0)


def test_default_is_slow_in_slow_out_and_symmetric() -> None:
    assert SLOW_IN_SLOW_OUT in SLOW_IN_OUT_NAMES
    w = ease(SLOW_IN_SLOW_OUT, T)
    np.testing.assert_allclose(w + w[::-1], 1.0, atol=1e-12)
    np.testing.assert_allclose(paper_weight(T), 1.0 - w, atol=0)


def test_in_and_out_mirror() -> None:
    for family in ("SINE", "QUAD", "CUBIC", "EXPO"):
        np.testing.assert_allclose(
            ease(f"{family}_OUT", T), 1.0 - ease(f"{family}_IN", 1.0 - T), atol=1e-12
        )


def test_clamps_outside_unit_interval() -> None:
    assert ease("CUBIC_IN", -0.5) == 0.0 and ease("CUBIC_IN", 1.5) == 1.0


def test_document_names_are_known() -> None:
    from app.document.document import EASINGS

    assert set(EASINGS) <= set(EASING_NAMES)


def test_unknown_name_is_a_clear_error() -> None:
    with pytest.raises(EasingError, match="unknown easing 'BOUNCE'"):
        ease("BOUNCE", 0.5)
