"""Arc length along polylines and points at arc-length parameters (geometry/polyline.py)."""

from __future__ import annotations

import numpy as np
import pytest

from geometry.polyline import (
    arc_fractions,
    cumulative_length,
    points_at,
    polyline_length,
    resample_polyline,
    segment_lengths,
)

L_SHAPE = np.array([[0.0, 0.0, 0.0], [3.0, 4.0, 0.0], [3.0, 4.0, 0.0], [3.0, 4.0, 2.0]])


def test_lengths_of_an_l_shaped_polyline_with_a_repeated_point() -> None:
    np.testing.assert_array_equal(segment_lengths(L_SHAPE), [5.0, 0.0, 2.0])
    np.testing.assert_array_equal(cumulative_length(L_SHAPE), [0.0, 5.0, 5.0, 7.0])
    np.testing.assert_allclose(arc_fractions(L_SHAPE), [0.0, 5 / 7, 5 / 7, 1.0])
    assert polyline_length(L_SHAPE) == 7.0


@pytest.mark.parametrize("points", [np.zeros((0, 2)), np.array([[1.0, 2.0]])])
def test_fewer_than_two_points_have_no_length(points: np.ndarray) -> None:
    assert polyline_length(points) == 0.0


def test_a_polyline_without_length_has_zero_fractions() -> None:
    np.testing.assert_array_equal(arc_fractions(np.ones((3, 3))), [0.0, 0.0, 0.0])
    np.testing.assert_array_equal(resample_polyline(np.ones((3, 2)), 4), np.ones((4, 2)))


def test_points_at_arc_lengths_hold_the_ends_outside() -> None:
    s = cumulative_length(L_SHAPE)
    keep = np.concatenate([[True], np.diff(s) > 0])
    got = points_at(L_SHAPE[keep], s[keep], np.array([-1.0, 2.5, 6.0, 9.0]))
    np.testing.assert_allclose(got, [[0, 0, 0], [1.5, 2.0, 0], [3, 4, 1.0], [3, 4, 2.0]])


def test_resampling_spaces_points_evenly_and_keeps_the_ends() -> None:
    out = resample_polyline(L_SHAPE, 8)
    np.testing.assert_allclose(segment_lengths(out), 1.0)
    np.testing.assert_array_equal(out[[0, -1]], L_SHAPE[[0, -1]])
    with pytest.raises(ValueError, match="at least two"):
        resample_polyline(L_SHAPE, 1)
