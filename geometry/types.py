"""Array aliases used in signatures across :mod:`geometry`."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import numpy.typing as npt

#: ``(n, 3) float64`` points, or any float64 array where the docstring gives the shape.
FloatArray = npt.NDArray[np.float64]
#: ``(m, 3) int64`` triangles, or any int64 array where the docstring gives the shape.
IntArray = npt.NDArray[np.int64]
#: boolean masks.
BoolArray = npt.NDArray[np.bool_]

#: Progress callback of long computations: ``progress(fraction_done, message)``.  To cancel, the
#: caller's callback raises :class:`geometry.errors.CancelledError`; the functions that take one are
#: pure, so aborting them half-way leaves nothing changed.
ProgressFn = Callable[[float, str], None]
