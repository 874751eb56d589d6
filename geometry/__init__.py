"""DualPose geometry: pure numpy/scipy functions over arrays, one module per stage of the paper.

Importable on its own: no Qt, VTK, pyvista, ``app`` or ``widgets`` module is loaded by it.
Conventions: vertices ``(n, 3) float64``, faces ``(m, 3) int64``, inputs are
never mutated, options are keyword-only, results are arrays or frozen dataclasses.
"""

from geometry.errors import DualPoseError

__all__ = ["DualPoseError"]
