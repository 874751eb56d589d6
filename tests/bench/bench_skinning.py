"""Per-frame LBS and DQS times at 100k and 1M vertices (4 influences), against plain numpy forms.

Run: ``python -m tests.bench.bench_skinning [--sizes 100000 1000000] [--repeat 15]``.

Variants (all give the same positions; checked in the run):

- ``loop``: numpy loop over the 4 influence slots, gathering each vertex's matrix (the baseline);
- ``einsum``: gather all slots, blend the matrices per vertex with einsum, apply;
- ``kernel``: :func:`geometry.skinning.lbs_solve` as shipped — one compiled pass over the
  vertices and their influence slots (:func:`geometry.kernels.lbs_kernel`);
- ``csr``: ``lbs_precompute(..., layout="compact")`` — the precomputed ``(n, 4J)`` CSR
  times the ``(4J, 3)`` stack of matrices (the default before the kernel);
- ``csr-stacked``: ``lbs_precompute(..., layout="stacked")`` — the ``(3n, 12J)`` CSR times the
  flattened ``(12J,)`` stack (one mat-vec; 3x the memory);
- ``csr-f32``: the default product in float32.

Times are the minimum and median of ``--repeat`` frames with fresh random poses.  The machine is
shared and noisy: the minimum is the fairer figure of what the code costs; the load average is
printed with each size.  ``copy floor`` is a numpy copy of as many bytes as the kernel reads
(rest positions and influence slots) into a buffer of that size: the memory-bandwidth floor of
a frame.
"""

from __future__ import annotations

import argparse
import os
import time
from collections.abc import Callable

import numpy as np
import scipy.sparse as sp
from scipy.spatial.transform import Rotation

from geometry.skinning import (
    dqs_precompute,
    dqs_solve,
    lbs_precompute,
    lbs_solve,
    matrices_to_dual_quaternions,
    padded_influences,
    stack_matrices,
)

N_JOINTS = 60
K = 4


def synthetic(n: int, rng: np.random.Generator) -> tuple[np.ndarray, sp.csr_array]:
    """Points along a chain of joints, each weighted to 4 consecutive joints (as in a limb)."""
    s = rng.random(n) * (N_JOINTS - K)
    v = np.column_stack([s, rng.normal(size=n) * 0.3, rng.normal(size=n) * 0.3])
    first = np.floor(s).astype(np.int64)
    cols = first[:, None] + np.arange(K)[None, :]
    w = np.exp(-((s[:, None] - cols - 0.5) ** 2))
    w /= w.sum(axis=1, keepdims=True)
    return v, sp.csr_array(
        (w.ravel(), cols.ravel(), np.arange(0, n * K + 1, K)), shape=(n, N_JOINTS)
    )


def random_matrices(rng: np.random.Generator) -> np.ndarray:
    m = np.tile(np.eye(4), (N_JOINTS, 1, 1))
    m[:, :3, :3] = Rotation.from_rotvec(rng.normal(size=(N_JOINTS, 3)) * 0.5).as_matrix()
    m[:, :3, 3] = rng.normal(size=(N_JOINTS, 3))
    return m


def timed(fn: Callable[[np.ndarray], np.ndarray], mats: list[np.ndarray]) -> tuple[float, float]:
    fn(mats[0])  # warm up
    ts = []
    for m in mats:
        t0 = time.perf_counter()
        fn(m)
        ts.append(time.perf_counter() - t0)
    return float(np.min(ts)) * 1e3, float(np.median(ts)) * 1e3


def run(n: int, repeat: int, rng: np.random.Generator) -> None:
    v, w = synthetic(n, rng)
    mats = [random_matrices(rng) for _ in range(repeat)]
    joints, values = padded_influences(w)
    vh = np.hstack([v, np.ones((n, 1))])

    def loop(m: np.ndarray) -> np.ndarray:
        out = np.zeros((n, 3))
        for k in range(K):
            mk = m[joints[:, k], :3, :]
            out += values[:, k, None] * np.einsum("nab,nb->na", mk, vh)
        return out

    def einsum(m: np.ndarray) -> np.ndarray:
        blended = np.einsum("nk,nkab->nab", values, m[joints][:, :, :3, :])
        return np.einsum("nab,nb->na", blended, vh)

    t0 = time.perf_counter()
    data = lbs_precompute(v, w, layout="compact")
    t_pre = time.perf_counter() - t0
    t0 = time.perf_counter()
    kdata = lbs_precompute(v, w)
    t_pre_kernel = time.perf_counter() - t0
    t0 = time.perf_counter()
    stacked = lbs_precompute(v, w, layout="stacked")
    t_pre_stacked = time.perf_counter() - t0

    def csr(m: np.ndarray) -> np.ndarray:
        return lbs_solve(data, m)

    def kernel(m: np.ndarray) -> np.ndarray:
        return lbs_solve(kdata, m)

    assert kdata.rest is not None and kdata.joints is not None and kdata.values is not None
    nbytes = kdata.rest.nbytes + kdata.joints.nbytes + kdata.values.nbytes + 3 * 8 * n
    src = np.ones(nbytes // 8)
    dst = np.empty_like(src)

    def copy_floor(m: np.ndarray) -> np.ndarray:
        np.copyto(dst, src)
        return dst

    def csr_stacked(m: np.ndarray) -> np.ndarray:
        return lbs_solve(stacked, m)

    blend32 = data.blend.astype(np.float32)

    def csr32(m: np.ndarray) -> np.ndarray:
        return blend32 @ stack_matrices(m).astype(np.float32)

    ref = loop(mats[0])
    for name, fn in (("einsum", einsum), ("csr", csr), ("csr-stacked", csr_stacked),
                     ("kernel", kernel)):
        err = np.abs(fn(mats[0]) - ref).max()
        assert err < 1e-9, f"{name} disagrees with the loop by {err}"
    assert np.abs(csr32(mats[0]) - ref).max() < 1e-3 * np.abs(ref).max()

    base_min, base_med = timed(loop, mats)
    mb = (data.blend.data.nbytes + data.blend.indices.nbytes) / 2**20
    mbs = (stacked.blend.data.nbytes + stacked.blend.indices.nbytes) / 2**20
    print(
        f"\nLBS, {n:,} vertices, {N_JOINTS} joints, {K} influences (precompute {t_pre:.2f} s, "
        f"{mb:.0f} MB; stacked {t_pre_stacked:.2f} s, {mbs:.0f} MB; kernel "
        f"{t_pre_kernel:.2f} s, {nbytes / 2**20:.0f} MB a frame)"
    )
    print(f"  {'variant':12s} {'min ms':>9s} {'median ms':>10s} {'loop/variant':>13s}")
    print(f"  {'loop':12s} {base_min:9.2f} {base_med:10.2f} {1.0:13.1f}")
    variants = (("einsum", einsum), ("csr", csr), ("csr-stacked", csr_stacked), ("csr-f32", csr32),
                ("kernel", kernel), ("copy floor", copy_floor))
    got = {}
    for name, fn in variants:
        tmin, tmed = timed(fn, mats)
        got[name] = tmin
        print(f"  {name:12s} {tmin:9.2f} {tmed:10.2f} {base_min / tmin:13.1f}")
    print(f"  kernel: {got['csr'] / got['kernel']:.1f}x csr, "
          f"{got['csr-stacked'] / got['kernel']:.1f}x csr-stacked, "
          f"{got['kernel'] / got['copy floor']:.1f}x the copy floor "
          f"({nbytes / got['copy floor'] / 1e6:.1f} GB/s copied); load average "
          f"{os.getloadavg()[0]:.2f}")

    # DQS: slot loop baseline vs the sparse sign-gather form.
    ddata = dqs_precompute(v, w)

    def dqs_loop(m: np.ndarray) -> np.ndarray:
        dq = matrices_to_dual_quaternions(m)
        first = dq[joints[:, 0]]
        acc = np.zeros((n, 8))
        for k in range(K):
            q = dq[joints[:, k]]
            sgn = np.where(np.einsum("ni,ni->n", q[:, :4], first[:, :4]) < 0, -1.0, 1.0)
            acc += (values[:, k] * sgn)[:, None] * q
        acc /= np.linalg.norm(acc[:, :4], axis=1, keepdims=True)
        rv, rw, dv, dw = acc[:, :3], acc[:, 3:4], acc[:, 4:7], acc[:, 7:]  # (x, y, z, w)
        rot = v + 2.0 * np.cross(rv, np.cross(rv, v) + rw * v)
        return rot + 2.0 * (rw * dv - dw * rv + np.cross(rv, dv))

    def dqs(m: np.ndarray) -> np.ndarray:
        return dqs_solve(ddata, m)

    assert np.abs(dqs(mats[0]) - dqs_loop(mats[0])).max() < 1e-9
    dmin, dmed = timed(dqs_loop, mats)
    qmin, qmed = timed(dqs, mats)
    print(f"DQS, {n:,} vertices")
    print(f"  {'loop':12s} {dmin:9.2f} {dmed:10.2f} {1.0:13.1f}")
    print(f"  {'csr-sign':12s} {qmin:9.2f} {qmed:10.2f} {dmin / qmin:13.1f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[100_000, 1_000_000])
    parser.add_argument("--repeat", type=int, default=15)
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    print("targets: LBS positions <= 1.5 ms at 100k, <= 12 ms at 1M (machine shared: noisy)")
    for n in args.sizes:
        run(n, args.repeat, rng)


if __name__ == "__main__":
    main()
