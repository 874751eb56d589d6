"""Compiled per-frame kernels (numba) of the vertex normals, LBS and the dual-resolution fine level.

Each kernel fuses what the numpy forms do in several passes over whole-mesh temporaries (a
sparse product, a transpose, the arithmetic of each coordinate row) into one pass over the
vertices, split over the cores with ``prange``.  fastmath stays off, so results are the float64
(or float32) arithmetic of the numpy forms, only in another order of summation; the numpy forms
stay as the reference the tests compare with (:class:`geometry.normals.NormalsOperator`
``.reference``, :func:`geometry.skinning.lbs_reference`, :func:`geometry.fine_level.fine_block`).

Compiled code is cached on disk (``cache=True``); :func:`warm_up` compiles (or loads) every
kernel on a tiny input (7.7 s cold on this loaded 2-core machine, 0.7 s from the cache).
:func:`geometry.deform.deform_precompute`, which the application runs in a worker thread,
calls it; until it has run, :func:`ready` is False and the callers take their numpy forms, so
that a frame made in the GUI thread never waits for a compile.

numba's default threading layer runs one parallel region at a time in a process: the calls go
through :data:`_LOCK`, since frames are made in the GUI thread while a precompute runs in a
worker thread.

References
----------
Chen, Wu, Lin, Su (2009), section IV: the deformed mesh is redrawn every frame.
"""

from __future__ import annotations

import os
import threading

import numba
import numpy as np
from numba import njit, prange

from geometry.types import FloatArray, IntArray

if "NUMBA_THREADING_LAYER" not in os.environ:
    # numba's own work queue first: its idle threads sleep, where OpenMP's spin after each
    # region and took the cores from the numpy steps between the kernels on this 2-core machine
    # (the dual-resolution frame measured slower than the numpy form with OpenMP).  TBB last:
    # its probe warns when the installed TBB is older than numba supports.
    numba.config.THREADING_LAYER_PRIORITY = ["workqueue", "omp", "tbb"]

#: Vertices per chunk of a parallel loop that needs a scratch array.
CHUNK = 2048

#: One parallel region at a time (see the module notes).
_LOCK = threading.RLock()

#: Set once :func:`warm_up` has compiled (or loaded) every kernel.
_READY = threading.Event()


def ready() -> bool:
    """Whether the kernels are compiled: until then the callers use their numpy forms."""
    return _READY.is_set()


@njit(cache=True, parallel=True)
def _normals_kernel(vertices: FloatArray, faces: IntArray, vf_indptr: IntArray,
                    vf_faces: IntArray, fill: FloatArray, face_n: FloatArray,
                    out: FloatArray) -> None:
    m = faces.shape[0]
    for f in prange(m):
        a, b, c = faces[f, 0], faces[f, 1], faces[f, 2]
        e1x = vertices[b, 0] - vertices[a, 0]
        e1y = vertices[b, 1] - vertices[a, 1]
        e1z = vertices[b, 2] - vertices[a, 2]
        e2x = vertices[c, 0] - vertices[a, 0]
        e2y = vertices[c, 1] - vertices[a, 1]
        e2z = vertices[c, 2] - vertices[a, 2]
        face_n[f, 0] = e1y * e2z - e1z * e2y
        face_n[f, 1] = e1z * e2x - e1x * e2z
        face_n[f, 2] = e1x * e2y - e1y * e2x
    n = out.shape[0]
    for i in prange(n):
        sx = 0.0
        sy = 0.0
        sz = 0.0
        for p in range(vf_indptr[i], vf_indptr[i + 1]):
            f = vf_faces[p]
            sx += face_n[f, 0]
            sy += face_n[f, 1]
            sz += face_n[f, 2]
        length2 = sx * sx + sy * sy + sz * sz
        if length2 <= 1e-300:
            sx, sy, sz = fill[0], fill[1], fill[2]
            length2 = 1.0
        inv = np.sqrt(length2)
        out[i, 0] = sx / inv
        out[i, 1] = sy / inv
        out[i, 2] = sz / inv


def vertex_normals_kernel(
    vertices: FloatArray,
    faces: IntArray,
    vf_indptr: IntArray,
    vf_faces: IntArray,
    fill: FloatArray,
) -> FloatArray:
    """Area-weighted unit vertex normals ``(n, 3)``.

    Parameters
    ----------
    vertices : (n, 3) float64
    faces : (m, 3) int32
    vf_indptr : (n + 1,) int64
        Vertex -> face CSR row pointers.
    vf_faces : (3m,) int32
        The faces of each vertex, in face order (the order the sparse reference sums in).
    fill : (3,) float64
        The normal of a vertex whose area-weighted sum is zero.
    """
    v = np.ascontiguousarray(vertices, dtype=np.float64)
    out = np.empty((vf_indptr.shape[0] - 1, 3))
    face_n = np.empty((faces.shape[0], 3))
    with _LOCK:
        _normals_kernel(v, faces, vf_indptr, vf_faces, fill, face_n, out)
    return out


@njit(cache=True, parallel=True)
def _lbs_kernel(vertices: FloatArray, joints: IntArray, values: FloatArray, mats: FloatArray,
                out: FloatArray) -> None:
    n, k = joints.shape
    for i in prange(n):
        x = vertices[i, 0]
        y = vertices[i, 1]
        z = vertices[i, 2]
        ox = 0.0
        oy = 0.0
        oz = 0.0
        for s in range(k):
            w = values[i, s]
            if w == 0.0:
                continue
            j = joints[i, s]
            ox += w * (mats[j, 0, 0] * x + mats[j, 0, 1] * y + mats[j, 0, 2] * z + mats[j, 0, 3])
            oy += w * (mats[j, 1, 0] * x + mats[j, 1, 1] * y + mats[j, 1, 2] * z + mats[j, 1, 3])
            oz += w * (mats[j, 2, 0] * x + mats[j, 2, 1] * y + mats[j, 2, 2] * z + mats[j, 2, 3])
        out[i, 0] = ox
        out[i, 1] = oy
        out[i, 2] = oz


def lbs_kernel(
    vertices: FloatArray, joints: IntArray, values: FloatArray, matrices: FloatArray
) -> FloatArray:
    """LBS positions ``(n, 3)`` of rest ``vertices`` ``(n, 3)`` with influence slots ``joints``
    ``(n, k)`` int32 and ``values`` ``(n, k)`` float64 (:func:`geometry.skinning.padded_influences`)
    and ``(J, 4, 4)`` skinning matrices."""
    out = np.empty((vertices.shape[0], 3))
    m = np.ascontiguousarray(matrices, dtype=np.float64)
    with _LOCK:
        _lbs_kernel(vertices, joints, values, m, out)
    return out


@njit(cache=True, parallel=True)
def _fine_kernel(indptr: IntArray, indices: IntArray, data: FloatArray, fields: FloatArray,
                 rest_rows: FloatArray, rest: FloatArray, normal_rows: FloatArray, dqs: bool,
                 k: int, with_normals: bool, out_v: FloatArray, out_n: FloatArray) -> None:
    n = out_v.shape[0]
    nf = fields.shape[1]
    # Chunks of vertices: one accumulator per chunk, not an allocation per vertex.
    for chunk in prange((n + CHUNK - 1) // CHUNK):
        acc = np.empty(nf, dtype=fields.dtype)
        for i in range(chunk * CHUNK, min(n, (chunk + 1) * CHUNK)):
            _fine_vertex(i, indptr, indices, data, fields, rest_rows, rest, normal_rows, dqs, k,
                         with_normals, out_v, out_n, acc)


@njit(cache=True, inline="always")
def _fine_vertex(i: int, indptr: IntArray, indices: IntArray, data: FloatArray,
                 fields: FloatArray, rest_rows: FloatArray, rest: FloatArray,
                 normal_rows: FloatArray, dqs: bool, k: int, with_normals: bool,
                 out_v: FloatArray, out_n: FloatArray, acc: FloatArray) -> None:
    """Fine vertex ``i`` of :func:`_fine_kernel` (``acc``: its scratch row)."""
    nf = fields.shape[1]
    for q in range(nf):
        acc[q] = 0.0
    for p in range(indptr[i], indptr[i + 1]):
        c = indices[p]
        w = data[p]
        for q in range(nf):
            acc[q] += w * fields[c, q]
    x = rest_rows[0, i]
    y = rest_rows[1, i]
    z = rest_rows[2, i]
    if dqs:
        rx, ry, rz, rw = acc[3], acc[4], acc[5], acc[6]
        dx, dy, dz, dw = acc[7], acc[8], acc[9], acc[10]
        two = 2.0 / (rw * rw + rx * rx + ry * ry + rz * rz)
        cx = ry * z - rz * y + rw * x
        cy = rz * x - rx * z + rw * y
        cz = rx * y - ry * x + rw * z
        mx = two * (ry * cz - rz * cy + rw * dx - dw * rx + ry * dz - rz * dy) + acc[0]
        my = two * (rz * cx - rx * cz + rw * dy - dw * ry + rz * dx - rx * dz) + acc[1]
        mz = two * (rx * cy - ry * cx + rw * dz - dw * rz + rx * dy - ry * dx) + acc[2]
    else:
        mx = (acc[3] - 1.0) * x + acc[4] * y + acc[5] * z + acc[6] + acc[0]
        my = acc[7] * x + (acc[8] - 1.0) * y + acc[9] * z + acc[10] + acc[1]
        mz = acc[11] * x + acc[12] * y + (acc[13] - 1.0) * z + acc[14] + acc[2]
    out_v[i, 0] = rest[i, 0] + mx
    out_v[i, 1] = rest[i, 1] + my
    out_v[i, 2] = rest[i, 2] + mz
    if with_normals:
        p0 = normal_rows[0, i]
        p1 = normal_rows[1, i]
        p2 = normal_rows[2, i]
        nx = acc[k] * p0 + acc[k + 1] * p1 + acc[k + 2] * p2
        ny = acc[k + 3] * p0 + acc[k + 4] * p1 + acc[k + 5] * p2
        nz = acc[k + 6] * p0 + acc[k + 7] * p1 + acc[k + 8] * p2
        inv = 1.0 / np.sqrt(max(nx * nx + ny * ny + nz * nz, 1e-30))
        out_n[i, 0] = nx * inv
        out_n[i, 1] = ny * inv
        out_n[i, 2] = nz * inv


def fine_level_kernel(
    interp: tuple[IntArray, IntArray, FloatArray],
    coarse_fields: FloatArray,
    rest_rows: FloatArray,
    rest: FloatArray,
    normal_rows: FloatArray | None,
    dqs: bool,
    k: int,
    out_v: FloatArray,
    out_n: FloatArray | None,
) -> None:
    """The dual-resolution fine level of :func:`geometry.fine_level.fine_block`, all fine vertices
    in one pass: each fine row of the interpolation times the coarse fields, then the skin's
    displacement and the carried normal of that vertex, written into ``out_v`` (and ``out_n``).

    Parameters
    ----------
    interp : (indptr (nf + 1,), indices (nnz,), data (nnz,))
        The coarse-to-fine interpolation as CSR arrays (``data`` of the fields' dtype).
    coarse_fields : (nc, c) float32
        Correction (3), blend (8 dual-quaternion or 12 matrix entries), then with normals the
        9 entries of the rotation that carries each normal.
    rest_rows : (3, nf) float32
    rest : (nf, 3) float64
    normal_rows : (3, nf) float32 or None
    dqs : bool
    k : int
        Column of the first rotation entry in ``coarse_fields``.
    out_v : (nf, 3) float64
    out_n : (nf, 3) float64 or None
    """
    with_normals = out_n is not None and normal_rows is not None
    nr = normal_rows if with_normals else rest_rows
    on = out_n if with_normals else out_v
    indptr, indices, data = interp
    with _LOCK:
        _fine_kernel(indptr, indices, data, coarse_fields, rest_rows, rest, nr, dqs, k,
                     with_normals, out_v, on)


@njit(cache=True, parallel=True)
def _csr_step(indptr: IntArray, indices: IntArray, data: FloatArray, src: FloatArray,
              dst: FloatArray) -> None:
    for i in prange(dst.shape[0]):
        sx = 0.0
        sy = 0.0
        sz = 0.0
        for p in range(indptr[i], indptr[i + 1]):
            c = indices[p]
            w = data[p]
            sx += w * src[c, 0]
            sy += w * src[c, 1]
            sz += w * src[c, 2]
        dst[i, 0] = sx
        dst[i, 1] = sy
        dst[i, 2] = sz


#: The same step on one core: a mesh this small (a coarse mesh) costs less than the threads'
#: hand-over of 20 parallel regions a frame, which on a loaded machine waits for both cores.
_csr_step_serial = njit(cache=True)(_csr_step.py_func)

#: Rows below which :func:`alternating_products` runs on one core.
PARALLEL_ROWS = 32768


def alternating_products(
    indptr: IntArray, indices: IntArray, first: FloatArray, second: FloatArray,
    vertices: FloatArray, iterations: int,
) -> FloatArray:
    """``(B (A (... B (A v))))``: ``iterations`` pairs of products with two square CSR matrices
    of one pattern (``indptr``, ``indices``; values ``first`` for ``A``, ``second`` for ``B``),
    in one compiled call: the λ and μ steps of :func:`geometry.smoothing.taubin_solve`.

    Parameters
    ----------
    indptr : (n + 1,) int
    indices : (nnz,) int
    first, second : (nnz,) float64
    vertices : (n, 3) float64
    iterations : int

    Returns
    -------
    (n, 3) float64
    """
    v = np.array(vertices, dtype=np.float64, copy=True)
    scratch = np.empty_like(v)
    step = _csr_step if v.shape[0] >= PARALLEL_ROWS else _csr_step_serial
    with _LOCK:
        for _ in range(iterations):
            step(indptr, indices, first, v, scratch)
            step(indptr, indices, second, scratch, v)
    return v


def warm_up() -> None:
    """Compile (or load from the on-disk cache) every kernel, on a two-triangle input; then
    :func:`ready` is True."""
    if _READY.is_set():
        return
    v = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]])
    f = np.array([[0, 1, 2], [1, 3, 2]], dtype=np.int32)
    indptr = np.array([0, 1, 3, 5, 6], dtype=np.int64)
    vf = np.array([0, 0, 1, 0, 1, 1], dtype=np.int32)
    vertex_normals_kernel(v, f, indptr, vf, np.array([0.0, 0.0, 1.0]))
    lbs_kernel(v, np.zeros((4, 1), dtype=np.int32), np.ones((4, 1)), np.eye(4)[None])
    ip = np.arange(5, dtype=np.int32)
    alternating_products(ip, ip[:4], np.ones(4), np.ones(4), v, 1)
    _csr_step(ip, ip[:4], np.ones(4), v, np.empty_like(v))
    rows = np.ascontiguousarray(v.T, dtype=np.float32)
    for dqs, k in ((True, 11), (False, 15)):
        fine_level_kernel((ip, ip[:4], np.ones(4, dtype=np.float32)),
                          np.zeros((4, k + 9), dtype=np.float32), rows, v, rows, dqs, k,
                          np.empty((4, 3)), np.empty((4, 3)))
    _READY.set()
