"""Taubin λ/μ smoothing and reference-curve constrained smoothing of a deformed mesh.

Linear blend skinning collapses elbows and creases joints.  A Taubin low-pass filter (a
shrinking step ``λ > 0`` followed by an inflating step ``μ < -λ``) removes those high-frequency
artifacts without the shrinkage of plain Laplacian smoothing.  The Laplacian uses weights
proportional to the inverse edge length of the *current* (posed) mesh; the sparsity pattern is
fixed by the connectivity, so it is built once (:func:`taubin_precompute`) and each call only
refreshes the matrix's data array from the current edge lengths (:func:`taubin_solve`).

The constrained variant (:func:`constrained_precompute` / :func:`constrained_solve`) smooths a
limb region while holding it at the radius profile that a user-drawn reference curve sets
around the skeleton curve, keeping the reference curve's silhouette.

References
----------
Chen, Wu, Lin, Su (2009), section IV-B (Taubin smoothing with λ = 0.5, μ = -0.526, Laplacian
weights ∝ 1/edge length; constrained smoothing E = Σ_R L(v) + w_c |d(v, p(v)) - r_p(v)|).
G. Taubin (1995), "A signal processing approach to fair surface design".
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from geometry import kernels
from geometry.errors import GeometryError
from geometry.polyline import cumulative_length
from geometry.types import BoolArray, FloatArray, IntArray, ProgressFn

logger = logging.getLogger(__name__)

#: The paper's parameters (usual sign convention: λ > 0 shrinks, μ < 0 inflates).
PAPER_LAMBDA = 0.5
PAPER_MU = -0.526

NO_VERTEX = "the smoothing region holds no vertex: select some of the surface first"


def mesh_edges(faces: IntArray, n_vertices: int) -> IntArray:
    """Unique undirected edges of a triangle mesh.

    Parameters
    ----------
    faces : (m, 3) int64
    n_vertices : int

    Returns
    -------
    (e, 2) int64
        ``i < j`` in each row, sorted by ``i * n + j``.
    """
    f = np.asarray(faces, dtype=np.int64)
    e = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    e.sort(axis=1)
    key = e[:, 0] * n_vertices + e[:, 1]
    # np.sort + a diff mask: several times faster than np.unique on int64 keys (numpy 2.4).
    key.sort()
    keep = np.ones(key.shape[0], dtype=bool)
    keep[1:] = key[1:] != key[:-1]
    key = key[keep]
    return np.stack([key // n_vertices, key % n_vertices], axis=1)


def pass_band(lam: float, mu: float) -> float:
    """Taubin's pass-band frequency ``k_pb = 1/λ + 1/μ``.

    The filter is a low-pass one only when ``0 < k_pb < 2`` (with λ > 0 > μ); the paper's
    λ = 0.5, μ = -0.526 give ``k_pb ≈ 0.099``.

    References
    ----------
    Chen, Wu, Lin, Su (2009), section IV-B.
    """
    return 1.0 / lam + 1.0 / mu


def check_parameters(lam: float, mu: float, iterations: int) -> None:
    """Raise :class:`GeometryError` unless (λ, μ, N) make a Taubin low-pass filter."""
    if not (0.0 < lam < 1.0):
        raise GeometryError(f"λ must lie in (0, 1), got {lam}")
    if not (mu < -lam):
        raise GeometryError(
            f"μ must be negative with |μ| > λ (e.g. μ = -0.526 for λ = 0.5), got {mu}"
        )
    kpb = pass_band(lam, mu)
    if not (0.0 < kpb < 2.0):
        raise GeometryError(
            f"the pass band 1/λ + 1/μ = {kpb:.3f} must lie in (0, 2); pick |μ| slightly above λ"
        )
    if iterations < 0:
        raise GeometryError(f"the number of iterations must be >= 0, got {iterations}")


@dataclass(frozen=True, eq=False)
class TaubinData:
    """The fixed part of a Taubin smoother: active rows, their Laplacian pattern, fall-off.

    Parameters
    ----------
    n_vertices : int
    active : (a,) int64
        Vertices that move (all of them, or the region plus its fall-off).
    strength : (a,) float64
        Per active vertex factor in ``(0, 1]`` applied to each step (smooth fall-off at the
        region's border).
    matrix : (a, n) scipy.sparse.csr_array
        Pattern of the weight matrix; its data array is overwritten on every solve (a copy is
        made there, this one stays untouched).
    rows, cols : (nnz,) int64
        Row (into ``active``) and column (vertex) of each stored entry, in CSR data order.
    step : (a, n) scipy.sparse.csr_array
        Pattern of one whole λ or μ step ``v_act <- (1 - t s) v_act + t s W v`` (the
        neighbours plus the vertex itself), so that a step is one sparse product.
    step_offdiag, step_diag : int64 arrays
        Positions in ``step``'s data of the entries of ``matrix`` (in its data order) and of the
        diagonal (one per active row).
    edge_a, edge_b : (e,) int64
        The distinct edges among the stored entries (an edge between two active vertices is
        stored twice, once per direction).
    entry_edge : (nnz,) int64
        Edge of each stored entry: edge lengths are computed once per edge.
    """

    n_vertices: int
    active: IntArray
    strength: FloatArray
    matrix: sp.csr_array
    rows: IntArray
    cols: IntArray
    step: sp.csr_array
    step_offdiag: IntArray
    step_diag: IntArray
    edge_a: IntArray | None = None
    edge_b: IntArray | None = None
    entry_edge: IntArray | None = None


def region_falloff(
    faces: IntArray,
    n_vertices: int,
    region: BoolArray | IntArray,
    *,
    rings: int = 3,
) -> FloatArray:
    """Smooth per-vertex weights: 1 on a region, falling to 0 over a few edge rings outside it.

    Parameters
    ----------
    faces : (m, 3) int64
    n_vertices : int
    region : (n,) bool, or (k,) int64 vertex indices
    rings : int
        Width of the fall-off in edge rings (0: a hard border).

    Returns
    -------
    (n,) float64
        Weights in ``[0, 1]``: 1 inside, a smoothstep of the ring distance outside.

    Raises
    ------
    GeometryError
        If the region holds no vertex.
    """
    mask = _as_mask(region, n_vertices)
    if not mask.any():
        raise GeometryError(NO_VERTEX)
    edges = mesh_edges(faces, n_vertices)
    adj = sp.csr_array(
        (np.ones(2 * len(edges)), (edges.ravel(), edges[:, ::-1].ravel())),
        shape=(n_vertices, n_vertices),
    )
    dist = np.full(n_vertices, np.inf)
    dist[mask] = 0.0
    front = mask.copy()
    for k in range(1, rings + 1):
        reached = (adj @ front.astype(np.float64)) > 0
        new = reached & ~np.isfinite(dist)
        dist[new] = k
        front = new
    w = np.zeros(n_vertices)
    w[mask] = 1.0
    ring = np.isfinite(dist) & ~mask
    t = dist[ring] / (rings + 1.0)
    w[ring] = 1.0 - (3 * t * t - 2 * t * t * t)
    return w


def _as_mask(region: BoolArray | IntArray, n_vertices: int) -> BoolArray:
    r = np.asarray(region)
    if r.dtype == bool:
        if r.shape != (n_vertices,):
            raise GeometryError(f"a region mask needs {n_vertices} entries, got {r.shape}")
        return r.copy()
    mask = np.zeros(n_vertices, dtype=bool)
    idx = r.astype(np.int64).ravel()
    if idx.size and (idx.min() < 0 or idx.max() >= n_vertices):
        raise GeometryError("a region vertex index is out of range")
    mask[idx] = True
    return mask


def taubin_precompute(
    faces: IntArray,
    n_vertices: int,
    *,
    weights: FloatArray | None = None,
) -> TaubinData:
    """Build the fixed sparsity pattern of the smoother once per connectivity (and region).

    Parameters
    ----------
    faces : (m, 3) int64
    n_vertices : int
    weights : (n,) float64, optional
        Per-vertex smoothing strength in ``[0, 1]`` (e.g. from :func:`region_falloff`); vertices
        with 0 never move and are left out of the per-frame work.  Default: smooth everything.

    Returns
    -------
    TaubinData

    Raises
    ------
    GeometryError
        If ``weights`` selects no vertex.

    References
    ----------
    Chen, Wu, Lin, Su (2009), section IV-B.
    """
    edges = mesh_edges(faces, n_vertices)
    if weights is None:
        strength_all = np.ones(n_vertices)
    else:
        strength_all = np.clip(np.asarray(weights, dtype=np.float64), 0.0, 1.0)
        if strength_all.shape != (n_vertices,):
            raise GeometryError(f"smoothing weights need {n_vertices} entries")
    active = np.flatnonzero(strength_all > 0)
    if active.size == 0:
        raise GeometryError(NO_VERTEX)
    both_r = np.concatenate([edges[:, 0], edges[:, 1]])
    both_c = np.concatenate([edges[:, 1], edges[:, 0]])
    row_of = np.full(n_vertices, -1, dtype=np.int64)
    row_of[active] = np.arange(active.size)
    keep = row_of[both_r] >= 0
    r = row_of[both_r[keep]]
    c = both_c[keep]
    # Build the CSR directly in (row, col) order so that data[k] belongs to (rows[k], cols[k]).
    order = np.lexsort((c, r))
    r = r[order]
    c = c[order]
    indptr = np.zeros(active.size + 1, dtype=np.int64)
    np.cumsum(np.bincount(r, minlength=active.size), out=indptr[1:])
    mat = sp.csr_array((np.ones(r.size), c, indptr), shape=(active.size, n_vertices))
    # The step pattern: the same entries plus the diagonal, in (row, col) order.
    r2 = np.concatenate([r, np.arange(active.size)])
    c2 = np.concatenate([c, active])
    kind = np.concatenate([np.arange(r.size), -1 - np.arange(active.size)])
    order2 = np.lexsort((c2, r2))
    r2, c2, kind = r2[order2], c2[order2], kind[order2]
    indptr2 = np.zeros(active.size + 1, dtype=np.int64)
    np.cumsum(np.bincount(r2, minlength=active.size), out=indptr2[1:])
    step = sp.csr_array((np.ones(r2.size), c2, indptr2), shape=(active.size, n_vertices))
    pos = np.arange(r2.size)
    offdiag = np.empty(r.size, dtype=np.int64)
    offdiag[kind[kind >= 0]] = pos[kind >= 0]
    diag = np.empty(active.size, dtype=np.int64)
    diag[-1 - kind[kind < 0]] = pos[kind < 0]
    # Each entry's undirected edge, so that a solve measures every edge once.
    va = active[r]
    lo = np.minimum(va, c)
    hi = np.maximum(va, c)
    ukey, entry_edge = np.unique(lo * n_vertices + hi, return_inverse=True)
    edge_a = ukey // n_vertices
    edge_b = ukey % n_vertices
    entry_edge = entry_edge.ravel()
    for a in (active, r, c, offdiag, diag, edge_a, edge_b, entry_edge):
        a.flags.writeable = False
    strength = strength_all[active]
    strength.flags.writeable = False
    return TaubinData(n_vertices, active, strength, mat, r, c, step, offdiag, diag,
                      edge_a, edge_b, entry_edge)


def laplacian_weights(data: TaubinData, vertices: FloatArray) -> sp.csr_array:
    """The row-normalized 1/edge-length weight matrix at the given positions.

    Parameters
    ----------
    data : TaubinData
    vertices : (n, 3) float64

    Returns
    -------
    (a, n) scipy.sparse.csr_array
        ``W[i, j] = (1/|v_i - v_j|) / Σ_k 1/|v_i - v_k|``; ``(W v)_i`` is the weighted mean of
        the neighbours of active vertex ``i``.
    """
    m = data.matrix
    # Same pattern, new data array: no rebuild, no index sorting.
    return sp.csr_array((_weight_data(data, vertices), m.indices, m.indptr), shape=m.shape)


def _weight_data(data: TaubinData, vertices: FloatArray) -> FloatArray:
    """The data array of :func:`laplacian_weights` (in ``data.matrix``'s order)."""
    act = data.active
    if data.entry_edge is None:
        ends = act[data.rows], data.cols
    else:
        ends = data.edge_a, data.edge_b
    # Coordinate rows and np.take: several times faster than gathering (n, 3) rows.
    sq = np.zeros(ends[0].size)
    for row in np.ascontiguousarray(np.asarray(vertices).T):
        d = row.take(ends[0]) - row.take(ends[1])
        sq += d * d
    length = np.sqrt(sq)
    # A zero-length edge (welded duplicates, a collapsed skin) must not make an infinite weight.
    w = 1.0 / np.maximum(length, 1e-12 * (1.0 + float(length.max(initial=0.0))))
    if data.entry_edge is not None:
        w = w[data.entry_edge]
    sums = np.bincount(data.rows, weights=w, minlength=act.size)
    w /= sums[data.rows]
    return w


def _step_matrix(data: TaubinData, w: FloatArray, t: FloatArray) -> sp.csr_array:
    """``(1 - t_i) δ_ij + t_i W_ij`` on the step pattern, ``t`` per active row."""
    vals = np.empty(data.step.nnz)
    vals[data.step_offdiag] = t[data.rows] * w
    vals[data.step_diag] = 1.0 - t
    st = data.step
    return sp.csr_array((vals, st.indices, st.indptr), shape=st.shape)


def taubin_solve(
    data: TaubinData,
    vertices: FloatArray,
    *,
    iterations: int = 10,
    lam: float = PAPER_LAMBDA,
    mu: float = PAPER_MU,
    reference: bool = False,
) -> FloatArray:
    """Run ``iterations`` Taubin λ/μ passes on the current positions.

    Parameters
    ----------
    data : TaubinData
        From :func:`taubin_precompute` for the same connectivity.
    vertices : (n, 3) float64
        Current (e.g. skinned) positions; not modified.
    iterations : int
        Number of λ/μ pairs.
    lam, mu : float
        Step sizes, ``λ > 0 > μ`` with pass band ``1/λ + 1/μ`` in ``(0, 2)``.
    reference : bool
        Make the steps as scipy products even when every vertex is active (the cross-check of
        the compiled steps, :func:`geometry.kernels.alternating_products`).

    The 1/edge-length weights are computed from ``vertices`` (the edge lengths change with the
    pose) and kept for all iterations of one call.

    Returns
    -------
    (n, 3) float64
        Smoothed positions; inactive vertices are returned unchanged.

    Raises
    ------
    GeometryError
        On bad parameters or a vertex count that does not match.

    References
    ----------
    Chen, Wu, Lin, Su (2009), section IV-B; Taubin (1995).
    """
    check_parameters(lam, mu, iterations)
    v = np.array(vertices, dtype=np.float64, copy=True)
    if v.shape != (data.n_vertices, 3):
        raise GeometryError(f"expected ({data.n_vertices}, 3) vertices, got {v.shape}")
    if iterations == 0:
        return v
    w = _weight_data(data, v)
    act = data.active
    # v_i += λ s_i (Σ_j w_ij v_j - v_i), then the same with μ: each step is one product with
    # (1 - t s_i) I + t s_i W, no elementwise passes over the vertices.
    a_lam = _step_matrix(data, w, lam * data.strength)
    a_mu = _step_matrix(data, w, mu * data.strength)
    if act.size == data.n_vertices and not reference and kernels.ready():
        # Every step in one compiled call: no scipy product's set-up per step.
        return kernels.alternating_products(a_lam.indptr, a_lam.indices, a_lam.data,
                                            a_mu.data, v, iterations)
    if act.size == data.n_vertices:
        for _ in range(iterations):
            v = a_mu @ (a_lam @ v)
        return v
    for _ in range(iterations):
        v[act] = a_lam @ v
        v[act] = a_mu @ v
    return v


def laplacian_smooth(
    data: TaubinData, vertices: FloatArray, *, iterations: int = 10, lam: float = PAPER_LAMBDA
) -> FloatArray:
    """Plain (shrinking) Laplacian smoothing with the same weights, for comparison.

    Parameters
    ----------
    data : TaubinData
    vertices : (n, 3) float64
    iterations : int
        Number of λ steps (twice as many steps as a Taubin call with the same ``iterations``).
    lam : float

    Returns
    -------
    (n, 3) float64
    """
    v = np.array(vertices, dtype=np.float64, copy=True)
    w = laplacian_weights(data, v)
    act = data.active
    s = data.strength[:, None] * lam
    for _ in range(2 * iterations):
        va = v[act]
        v[act] = va + s * (w @ v - va)
    return v


# --------------------------------------------------------------------------------------------
# Constrained smoothing with a reference curve
# --------------------------------------------------------------------------------------------


def project_to_polyline(points: FloatArray, polyline: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Closest points of ``points`` on a polyline, with their arc-length fraction.

    Parameters
    ----------
    points : (k, 3) float64
    polyline : (p, 3) float64, p >= 2

    Returns
    -------
    foot : (k, 3) float64
        Closest point on the polyline.
    param : (k,) float64
        Arc-length fraction in ``[0, 1]`` of ``foot`` from the polyline's first point.
    """
    pl = np.asarray(polyline, dtype=np.float64)
    pts = np.asarray(points, dtype=np.float64)
    a = pl[:-1]
    seg = pl[1:] - a
    seg_len2 = np.einsum("ij,ij->i", seg, seg)
    cum = cumulative_length(pl)
    total = max(cum[-1], 1e-300)
    best_d = np.full(pts.shape[0], np.inf)
    foot = np.zeros_like(pts)
    param = np.zeros(pts.shape[0])
    # Loop over segments (a limb curve has tens of points), vectorized over the query points.
    for s in range(a.shape[0]):
        t = ((pts - a[s]) @ seg[s]) / max(seg_len2[s], 1e-300)
        t = np.clip(t, 0.0, 1.0)
        q = a[s] + t[:, None] * seg[s]
        d = np.einsum("ij,ij->i", pts - q, pts - q)
        better = d < best_d
        best_d[better] = d[better]
        foot[better] = q[better]
        param[better] = (cum[s] + t[better] * np.sqrt(seg_len2[s])) / total
    return foot, param


def pick_limb(
    reference_curve: FloatArray, limb_curves: list[FloatArray], *, max_distance: float
) -> int:
    """The limb a reference curve was drawn beside: the one with the smallest median distance.

    Parameters
    ----------
    reference_curve : (q, 3) float64
    limb_curves : list of (p, 3) float64
        Skeleton curves of the limbs (linkage points).
    max_distance : float
        Farther than this from every limb (median over the curve's points) is an error.

    Returns
    -------
    int
        Index into ``limb_curves``.

    Raises
    ------
    GeometryError
        When the curve lies far from every limb.
    """
    ref = np.asarray(reference_curve, dtype=np.float64).reshape(-1, 3)
    if ref.shape[0] < 2 or not limb_curves:
        raise GeometryError("a reference curve needs at least two points and a skeleton")
    med = []
    for curve in limb_curves:
        foot, _ = project_to_polyline(ref, curve)
        med.append(float(np.median(np.linalg.norm(ref - foot, axis=1))))
    best = int(np.argmin(med))
    if med[best] > max_distance:
        raise GeometryError(
            f"the reference curve is far from every limb (nearest {med[best]:.3g}, limit "
            f"{max_distance:.3g}): draw it beside the limb you want to shape"
        )
    return best


@dataclass(frozen=True, eq=False)
class RadiusProfile:
    """Radius around a skeleton curve as a function of arc-length fraction.

    Parameters
    ----------
    params : (k,) float64
        Increasing arc-length fractions covered by the reference curve.
    radii : (k,) float64
        Radius at each fraction.
    """

    params: FloatArray
    radii: FloatArray

    def __call__(self, t: FloatArray) -> FloatArray:
        return np.interp(t, self.params, self.radii)

    @property
    def span(self) -> tuple[float, float]:
        return float(self.params[0]), float(self.params[-1])


def radius_profile(
    reference_curve: FloatArray,
    skeleton_curve: FloatArray,
    *,
    max_distance: float,
    bins: int = 32,
) -> RadiusProfile:
    """The radius profile a user's reference curve sets along a limb.

    Parameters
    ----------
    reference_curve : (q, 3) float64
        Points of the curve the user drew beside the limb (already lifted to 3D).
    skeleton_curve : (p, 3) float64
        The limb's skeleton curve (linkage points), from its start to its end.
    max_distance : float
        A reference point farther than this from the skeleton curve does not belong to the limb;
        when most of them are, the curve is rejected.
    bins : int
        Number of arc-length bins the profile is averaged over (smooths a shaky stroke).

    Returns
    -------
    RadiusProfile

    Raises
    ------
    GeometryError
        If the curve is far from the limb, or covers no length of it.

    References
    ----------
    Chen, Wu, Lin, Su (2009), section IV-B (the reference curve's distance to the skeleton curve
    sets the domain surface's radius).
    """
    ref = np.asarray(reference_curve, dtype=np.float64).reshape(-1, 3)
    skel = np.asarray(skeleton_curve, dtype=np.float64).reshape(-1, 3)
    if ref.shape[0] < 2 or skel.shape[0] < 2:
        raise GeometryError("a reference curve and a limb curve need at least two points each")
    foot, t = project_to_polyline(ref, skel)
    r = np.linalg.norm(ref - foot, axis=1)
    near = r <= max_distance
    if near.sum() < max(2, ref.shape[0] // 2):
        raise GeometryError(
            "the reference curve is too far from the limb "
            f"(median distance {np.median(r):.3g}, limit {max_distance:.3g}): "
            "draw it beside the limb you want to shape"
        )
    t, r = t[near], r[near]
    edges = np.linspace(0.0, 1.0, bins + 1)
    which = np.clip(np.searchsorted(edges, t, side="right") - 1, 0, bins - 1)
    count = np.bincount(which, minlength=bins)
    total = np.bincount(which, weights=r, minlength=bins)
    tsum = np.bincount(which, weights=t, minlength=bins)
    used = count > 0
    if used.sum() < 2 or (t.max() - t.min()) <= 1.0 / bins:
        raise GeometryError(
            "the reference curve covers no length of the limb: draw it along the limb"
        )
    params = tsum[used] / count[used]
    radii = total[used] / count[used]
    return RadiusProfile(params, radii)


@dataclass(frozen=True, eq=False)
class ConstrainedData:
    """A factorized constrained-smoothing system for one region.

    Parameters
    ----------
    n_vertices : int
    region : (k,) int64
        The unknown vertices.
    lap_rr, lap_rf : scipy.sparse.csr_array
        Laplacian rows of the region split into region and fixed columns.
    fixed : (n - k,) int64
    weight : float
        ``w_c``.
    """

    n_vertices: int
    region: IntArray
    fixed: IntArray
    lap_rr: sp.csr_array
    lap_rf: sp.csr_array
    weight: float
    solve_normal: object  # a factorized solver: callable (k,) -> (k,)


def constrained_precompute(
    vertices: FloatArray,
    faces: IntArray,
    region: BoolArray | IntArray,
    *,
    weight: float = 1.0,
) -> ConstrainedData:
    """Factorize ``(L_RRᵀ L_RR + w_c I)`` once for a region.

    Parameters
    ----------
    vertices : (n, 3) float64
        Positions that set the 1/edge-length Laplacian weights (the rest or key pose).
    faces : (m, 3) int64
    region : (n,) bool or (k,) int64
        Vertices to re-shape (e.g. those of one limb near the joint); the others stay fixed and
        act as the boundary condition.
    weight : float
        ``w_c``, the pull towards the radius profile against the smoothness term.

    Returns
    -------
    ConstrainedData

    Raises
    ------
    GeometryError
        If the region is empty or covers the whole mesh.

    References
    ----------
    Chen, Wu, Lin, Su (2009), section IV-B.
    """
    v = np.asarray(vertices, dtype=np.float64)
    n = v.shape[0]
    mask = _as_mask(region, n)
    if not mask.any():
        raise GeometryError("the smoothing region holds no vertex: select some of the limb first")
    if mask.all():
        raise GeometryError("the smoothing region must leave part of the mesh fixed")
    if weight <= 0:
        raise GeometryError(f"the constraint weight must be positive, got {weight}")
    data = taubin_precompute(faces, n)
    w = laplacian_weights(data, v)
    lap = sp.csr_array(sp.eye_array(n, format="csr") - w)
    reg = np.flatnonzero(mask)
    fix = np.flatnonzero(~mask)
    rows = lap[reg]
    lap_rr = sp.csr_array(rows[:, reg])
    lap_rf = sp.csr_array(rows[:, fix])
    a = (lap_rr.T @ lap_rr + weight * sp.eye_array(reg.size)).tocsc()
    solver = spla.factorized(a)
    return ConstrainedData(n, reg, fix, lap_rr, lap_rf, float(weight), solver)


def constrained_solve(
    data: ConstrainedData,
    vertices: FloatArray,
    skeleton_curve: FloatArray,
    profile: RadiusProfile,
    *,
    progress: ProgressFn | None = None,
) -> FloatArray:
    """Smooth the region while holding it at the reference radius around the skeleton curve.

    Minimizes ``Σ_R |L(v)|² + w_c Σ_R |v - (p(v) + r_p(v) u(v))|²`` over the region, the other
    vertices fixed: the radial term ``(d(v, p(v)) - r_p(v))²`` is linearized by taking the
    radial direction ``u(v)`` and the foot point ``p(v)`` from the current positions.  Vertices
    whose foot lies outside the span the reference curve covers are only smoothed (their target
    is their current position).

    Parameters
    ----------
    data : ConstrainedData
        From :func:`constrained_precompute`.
    vertices : (n, 3) float64
        Current positions (e.g. the skinned key pose); not modified.
    skeleton_curve : (p, 3) float64
        The limb's skeleton curve in the same pose.
    profile : RadiusProfile
        From :func:`radius_profile`.
    progress : ProgressFn, optional
        Called once at the start and end; it may raise :class:`CancelledError`.

    Returns
    -------
    (n, 3) float64

    References
    ----------
    Chen, Wu, Lin, Su (2009), section IV-B; Kho & Garland (2005) for the least-squares form.
    """
    v = np.asarray(vertices, dtype=np.float64)
    if v.shape != (data.n_vertices, 3):
        raise GeometryError(f"expected ({data.n_vertices}, 3) vertices, got {v.shape}")
    if progress is not None:
        progress(0.0, "constrained smoothing")
    reg = data.region
    vr = v[reg]
    foot, t = project_to_polyline(vr, skeleton_curve)
    radial = vr - foot
    dist = np.linalg.norm(radial, axis=1, keepdims=True)
    u = np.divide(radial, dist, out=np.zeros_like(radial), where=dist > 0)
    lo, hi = profile.span
    inside = (t >= lo) & (t <= hi) & (dist[:, 0] > 0)
    target = vr.copy()
    target[inside] = foot[inside] + profile(t[inside])[:, None] * u[inside]
    rhs = data.weight * target - data.lap_rr.T @ (data.lap_rf @ v[data.fixed])
    out = v.copy()
    solve = data.solve_normal
    out[reg] = np.column_stack([solve(rhs[:, k]) for k in range(3)])  # type: ignore[operator]
    if progress is not None:
        progress(1.0, "constrained smoothing")
    return out
