"""Easing curves for the in-betweens of key-poses, with Blender's names.

Each easing is a vectorized map ``w: [0, 1] -> [0, 1]``, monotone non-decreasing, with exact
endpoints ``w(0) = 0`` and ``w(1) = 1`` (``CONSTANT`` holds the first key: ``w(t) = 0`` for
``t < 1``).  The in-between from key ``b`` to key ``e`` at normalized time ``t`` is
``theta(t) = (1 - w(t)) theta_b + w(t) theta_e``; the paper writes the same thing with the weight
of the *first* key, ``w_paper(t) = 1 - w(t)`` (:func:`paper_weight`).

The paper's default is slow-in/slow-out: a weight with zero derivative at both keys, so a motion
starts and stops smoothly.  Here it is ``SINE_IN_OUT``, ``w(t) = (1 - cos(pi t)) / 2``.

References
----------
Chen, Wu, Lin, Su (2009), section III-C: theta(t) = w(t) theta_b + (1 - w(t)) theta_e with a
normalized slow-in/slow-out weight.
"""

from __future__ import annotations

import logging
from collections.abc import Callable

import numpy as np

from geometry.errors import DualPoseError
from geometry.types import FloatArray

logger = logging.getLogger(__name__)

_EXPO = 2.0**10 - 1.0


def _constant(t: FloatArray) -> FloatArray:
    return np.where(t >= 1.0, 1.0, 0.0)


def _linear(t: FloatArray) -> FloatArray:
    return t.copy()


def _sine_in(t: FloatArray) -> FloatArray:
    return 1.0 - np.cos(0.5 * np.pi * t)


def _sine_out(t: FloatArray) -> FloatArray:
    return np.sin(0.5 * np.pi * t)


def _sine_in_out(t: FloatArray) -> FloatArray:
    return 0.5 * (1.0 - np.cos(np.pi * t))


def _quad_in(t: FloatArray) -> FloatArray:
    return t * t


def _quad_out(t: FloatArray) -> FloatArray:
    return 1.0 - (1.0 - t) ** 2


def _quad_in_out(t: FloatArray) -> FloatArray:
    return np.where(t < 0.5, 2.0 * t * t, 1.0 - 2.0 * (1.0 - t) ** 2)


def _cubic_in(t: FloatArray) -> FloatArray:
    return t**3


def _cubic_out(t: FloatArray) -> FloatArray:
    return 1.0 - (1.0 - t) ** 3


def _cubic_in_out(t: FloatArray) -> FloatArray:
    return np.where(t < 0.5, 4.0 * t**3, 1.0 - 4.0 * (1.0 - t) ** 3)


# Blender's exponential easing does not reach 0 and 1 exactly (2^-10 off); rescaling it makes
# the endpoints exact, which the keys need.
def _expo_in(t: FloatArray) -> FloatArray:
    return (np.exp2(10.0 * t) - 1.0) / _EXPO


def _expo_out(t: FloatArray) -> FloatArray:
    return 1.0 - _expo_in(1.0 - t)


def _expo_in_out(t: FloatArray) -> FloatArray:
    return np.where(t < 0.5, 0.5 * _expo_in(2.0 * t), 1.0 - 0.5 * _expo_in(2.0 - 2.0 * t))


_FUNCTIONS: dict[str, Callable[[FloatArray], FloatArray]] = {
    "CONSTANT": _constant,
    "LINEAR": _linear,
    "SINE_IN": _sine_in,
    "SINE_OUT": _sine_out,
    "SINE_IN_OUT": _sine_in_out,
    "QUAD_IN": _quad_in,
    "QUAD_OUT": _quad_out,
    "QUAD_IN_OUT": _quad_in_out,
    "CUBIC_IN": _cubic_in,
    "CUBIC_OUT": _cubic_out,
    "CUBIC_IN_OUT": _cubic_in_out,
    "EXPO_IN": _expo_in,
    "EXPO_OUT": _expo_out,
    "EXPO_IN_OUT": _expo_in_out,
}

#: Every easing name this module knows, in menu order.
EASING_NAMES: tuple[str, ...] = tuple(_FUNCTIONS)
#: The paper's slow-in/slow-out default (zero derivative at both keys).
SLOW_IN_SLOW_OUT = "SINE_IN_OUT"
#: Easings whose derivative is zero at both keys.
SLOW_IN_OUT_NAMES: tuple[str, ...] = ("SINE_IN_OUT", "QUAD_IN_OUT", "CUBIC_IN_OUT")


class EasingError(DualPoseError):
    """An easing name is not known."""


def check_easing(name: str) -> str:
    """Return ``name`` if it is a known easing; raise :class:`EasingError` otherwise."""
    if name not in _FUNCTIONS:
        raise EasingError(
            f"unknown easing {name!r}: use one of {', '.join(EASING_NAMES)}"
        )
    return name


def ease(name: str, t: FloatArray | float) -> FloatArray:
    """Evaluate easing ``name`` at normalized times ``t``.

    Parameters
    ----------
    name : str
        One of :data:`EASING_NAMES` (Blender's names, e.g. ``"SINE_IN_OUT"``).
    t : array_like of float
        Normalized times; values outside ``[0, 1]`` are clamped.

    Returns
    -------
    ndarray of float64, shape of ``t``
        ``w(t)`` in ``[0, 1]``, ``w(0) = 0``, ``w(1) = 1``, monotone non-decreasing.

    References
    ----------
    Chen, Wu, Lin, Su (2009), section III-C (slow-in/slow-out weight).

    Examples
    --------
    >>> ease("CUBIC_IN", [0.0, 0.5, 1.0]).tolist()
    [0.0, 0.125, 1.0]
    """
    f = _FUNCTIONS[check_easing(name)]
    tt = np.clip(np.asarray(t, dtype=np.float64), 0.0, 1.0)
    w = f(tt)
    # Pin the endpoints exactly: rounding in cos/exp2 must not leave a key 1e-17 off.
    w = np.where(tt <= 0.0, 0.0, np.where(tt >= 1.0, 1.0, np.clip(w, 0.0, 1.0)))
    return w


def paper_weight(t: FloatArray | float, *, easing: str = SLOW_IN_SLOW_OUT) -> FloatArray:
    """The paper's weight of the *first* key, ``w_paper(t) = 1 - ease(t)``.

    With it, ``theta(t) = w_paper(t) theta_b + (1 - w_paper(t)) theta_e``.

    References
    ----------
    Chen, Wu, Lin, Su (2009), section III-C.
    """
    return 1.0 - ease(easing, t)
