"""The fine level of dual resolution in numpy: the reference form of the compiled pass.

``geometry.deform`` carries the smoothed coarse mesh's correction, its per-vertex skin blend and
its normal rotations to the fine vertices with one interpolation product per block of fine
vertices (paper IV-D; ``docs/ARCHITECTURE.md``, "Data flow of one frame"); this module is the
arithmetic of one block.  :func:`geometry.kernels.fine_level_kernel` does the same in one compiled
pass over all fine vertices, and the tests compare the two.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from geometry.types import FloatArray

#: Rows per chunk of the transpose of a block's product (:func:`fine_block`).
TRANSPOSE_CHUNK = 512


def quaternion_matrices(q: FloatArray) -> FloatArray:
    """Rotation matrices ``(k, 9)`` (row-major) of non-zero quaternions ``(k, 4)`` ``(x, y, z, w)``
    (normalized here)."""
    q = q / np.sqrt(np.einsum("ij,ij->i", q, q))[:, None]
    x, y, z, w = q.T
    return np.stack([
        1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),
        2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
        2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y),
    ], axis=1)


def fine_block(
    coarse_fields: FloatArray,
    interp: sp.csr_array,
    rest_rows: FloatArray,
    rest: FloatArray,
    normal_rows: FloatArray | None,
    dqs: bool,
    k: int,
    out_v: FloatArray,
    out_n: FloatArray | None,
) -> None:
    """Fine positions (and carried normals) of one block of fine vertices, written in place."""
    # One float32 product, then coordinate rows: the arithmetic below runs on contiguous rows.
    # The transpose goes by chunks of rows that stay in the first-level cache: twice as fast
    # as transposing the whole block at once.
    product = interp @ coarse_fields
    rows = np.empty((product.shape[1], product.shape[0]), dtype=product.dtype)
    for s in range(0, product.shape[0], TRANSPOSE_CHUNK):
        rows[:, s:s + TRANSPOSE_CHUNK] = product[s:s + TRANSPOSE_CHUNK].T
    x, y, z = rest_rows
    if dqs:
        rx, ry, rz, rw, dx, dy, dz, dw = rows[3:11]  # (x, y, z, w) parts, as skinning makes
        # The motion of a unit dual quaternion minus the identity, as a displacement:
        # 2 rv x (rv x v + rw v) + 2 (rw dv - dw rv + rv x dv), exactly zero at rest.  Every
        # term is quadratic in the blend, so the blend is normalized by one factor 2/|r|² at
        # the end instead of scaling its eight rows.
        two = 2.0 / (rw * rw + rx * rx + ry * ry + rz * rz)
        cx = ry * z - rz * y + rw * x
        cy = rz * x - rx * z + rw * y
        cz = rx * y - ry * x + rw * z
        out_v[:, 0] = rest[:, 0] + (
            two * (ry * cz - rz * cy + rw * dx - dw * rx + ry * dz - rz * dy) + rows[0])
        out_v[:, 1] = rest[:, 1] + (
            two * (rz * cx - rx * cz + rw * dy - dw * ry + rz * dx - rx * dz) + rows[1])
        out_v[:, 2] = rest[:, 2] + (
            two * (rx * cy - ry * cx + rw * dz - dw * rz + rx * dy - ry * dx) + rows[2])
    else:
        # (M - [I | 0]) v: the blended matrix's motion as a displacement.
        r = rows[3:15]
        out_v[:, 0] = rest[:, 0] + ((r[0] - 1.0) * x + r[1] * y + r[2] * z + r[3] + rows[0])
        out_v[:, 1] = rest[:, 1] + (r[4] * x + (r[5] - 1.0) * y + r[6] * z + r[7] + rows[1])
        out_v[:, 2] = rest[:, 2] + (r[8] * x + r[9] * y + (r[10] - 1.0) * z + r[11] + rows[2])
    if out_n is not None and normal_rows is not None:
        m = rows[k:]
        p, q, t = normal_rows
        nx = m[0] * p + m[1] * q + m[2] * t
        ny = m[3] * p + m[4] * q + m[5] * t
        nz = m[6] * p + m[7] * q + m[8] * t
        inv = 1.0 / np.sqrt(np.maximum(nx * nx + ny * ny + nz * nz, 1e-30))
        # Unit length to float32 precision (1e-7), which is what a renderer takes.
        out_n[:, 0] = nx * inv
        out_n[:, 1] = ny * inv
        out_n[:, 2] = nz * inv
