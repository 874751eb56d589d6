"""Linkage chains through the level-set centroids: resampling, smoothing, centring, keeping them
inside the surface, and where connection points cut them (steps 6 and 7 of :mod:`.extract`).

References
----------
Chen, Wu, Lin, Su (2009), section III-A (the snake that refines a linkage, connection points).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from geometry.polyline import cumulative_length, points_at, segment_lengths
from geometry.types import FloatArray, IntArray


def resample(points: FloatArray, spacing: float) -> FloatArray:
    s = cumulative_length(points)
    if s[-1] <= 0:
        return points[[0, -1]]
    m = max(2, int(np.ceil(s[-1] / spacing)) + 1)
    t = np.linspace(0.0, s[-1], m)
    return points_at(points, s, t)


def smooth(points: FloatArray, iterations: int) -> FloatArray:
    p = points.copy()
    for _ in range(iterations):
        if p.shape[0] < 3:
            break
        p[1:-1] = 0.5 * p[1:-1] + 0.25 * (p[:-2] + p[2:])
    return p


def axes_meeting_point(x0: FloatArray, chains: list[FloatArray], r: float) -> FloatArray:
    """Least-squares meeting point of lines fitted to each chain's first part (from ``r`` to
    ``4 r`` along it), pulled weakly towards ``x0`` so parallel limbs stay put along them."""
    a = 0.1 * len(chains) * np.eye(3)
    b = a @ x0
    for pts in chains:
        s = cumulative_length(pts)
        sel = (s >= r) & (s <= 4.0 * r)
        if sel.sum() < 2:
            continue
        q = pts[sel]
        m = q.mean(axis=0)
        d = np.linalg.svd(q - m, full_matrices=False)[2][0]
        p = np.eye(3) - np.outer(d, d)
        a += p
        b += p @ m
    x = np.linalg.solve(a, b)
    if np.linalg.norm(x - x0) > 2.0 * r:
        return x0
    return x


def component_radius(
    v: FloatArray, node_of: IntArray, body_idx: IntArray, cen: FloatArray, k: int
) -> FloatArray:
    d = np.linalg.norm(v[body_idx] - cen[node_of[body_idx]], axis=1)
    cnt = np.bincount(node_of[body_idx], minlength=k)
    return np.bincount(node_of[body_idx], weights=d, minlength=k) / np.maximum(cnt, 1)


def centre_chain(points: FloatArray, surface: FloatArray, band: float) -> FloatArray:
    """Pull interior chain points towards the centre of their cross-section.

    The external force of the paper's snake: each point moves, perpendicular to the chain, by
    the mean offset of the surface points around it within its cross-section slab.
    """
    if points.shape[0] < 3:
        return points
    p = points.copy()
    tree = cKDTree(surface)
    t = np.gradient(p, axis=0)
    t /= np.maximum(np.linalg.norm(t, axis=1, keepdims=True), 1e-300)
    dist, _ = tree.query(p[1:-1])
    radius = np.maximum(dist * 1.6, band)
    for i, (q, r) in enumerate(zip(p[1:-1], radius), start=1):
        idx = tree.query_ball_point(q, r)
        if len(idx) < 6:
            continue
        s = surface[idx] - q
        along = s @ t[i]
        slab = np.abs(along) < 0.5 * band
        if slab.sum() < 6:
            continue
        off = s[slab].mean(axis=0)
        off -= (off @ t[i]) * t[i]
        if np.linalg.norm(off) < 0.5 * r:
            p[i] = q + 0.5 * off
    return smooth(p, 2)


def thick_smooth(points: FloatArray, tree: cKDTree, factor: float) -> FloatArray:
    """Gaussian smoothing along the chain with a width set by the local thickness.

    Where fronts of the level sets meet inside a thick body the centroid chain wanders by up
    to the body's radius; a kernel of ``factor`` times the inscribed radius removes that and
    leaves a thin limb's bends (small radius, small kernel) as they are.
    """
    m = points.shape[0]
    if m < 4:
        return points
    r, _ = tree.query(points)
    s = cumulative_length(points)
    sigma = np.maximum(factor * r, 1e-12)
    w = np.exp(-0.5 * ((s[:, None] - s[None, :]) / sigma[:, None]) ** 2)
    sm = (w @ points) / w.sum(axis=1, keepdims=True)
    # fade out near the ends, where the kernel is one-sided and would pull them inwards
    alpha = np.clip(np.minimum(s, s[-1] - s) / (2.0 * sigma), 0.0, 1.0)[:, None]
    return points + alpha * (sm - points)


def clean_chain(points: FloatArray, spacing: float) -> FloatArray:
    """Drop repeated points and spikes (a point where the chain turns back by more than
    120 degrees), then resample evenly; the two ends stay where they are."""
    p = points
    for _ in range(8):
        seg = segment_lengths(p)
        keep = np.ones(p.shape[0], dtype=bool)
        keep[1:-1] = seg[:-1] > 1e-9 * max(float(seg.sum()), 1e-300)
        p = p[keep]
        if p.shape[0] < 3:
            break
        d = np.diff(p, axis=0)
        d /= np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-300)
        cos = np.einsum("ij,ij->i", d[1:], d[:-1])
        spikes = np.flatnonzero(cos < -0.5) + 1
        if spikes.size == 0:
            break
        keep = np.ones(p.shape[0], dtype=bool)
        keep[spikes[::2]] = False  # every other one: neighbouring spikes are one fold
        p = p[keep]
    if p.shape[0] < 2:
        p = points[[0, -1]]
    out = smooth(resample(p, spacing), 2)
    out[0], out[-1] = points[0], points[-1]
    return out


def keep_inside(
    links: list[FloatArray], surface: FloatArray, normals: FloatArray, diag: float
) -> tuple[list[FloatArray], int]:
    """Move chain points that lie outside the surface to the medial ball centre nearby.

    Outside = on the outer side of the nearest vertex's normal.  The replacement is the centre
    of the largest ball touching the surface at that vertex and empty of other vertices (the
    shrinking-ball construction, Ma, Bae, Choi 2012), which is inside and centred.
    """
    tree = cKDTree(surface)
    pts = np.concatenate(links)
    _, near = tree.query(pts)
    out = np.einsum("ij,ij->i", pts - surface[near], normals[near]) > 0
    if not np.any(out):
        return links, 0
    q = surface[near[out]]
    n = normals[near[out]]
    r = np.full(q.shape[0], 0.25 * diag)
    for _ in range(24):
        c = q - n * r[:, None]
        d, x = tree.query(c)
        xs = surface[x]
        dq = q - xs
        den = 2.0 * np.einsum("ij,ij->i", dq, n)
        shrink = (d < r * (1 - 1e-6)) & (den > 1e-12 * diag) & (x != near[out])
        if not np.any(shrink):
            break
        r_new = np.einsum("ij,ij->i", dq, dq) / np.where(den > 0, den, 1.0)
        r = np.where(shrink, np.minimum(r, r_new), r)
    pts = pts.copy()
    pts[np.flatnonzero(out)] = q - n * r[:, None]
    split = np.cumsum([p.shape[0] for p in links])[:-1]
    return [p.copy() for p in np.split(pts, split)], int(out.sum())


def keep_inside_smooth(
    links: list[FloatArray], surface: FloatArray, normals: FloatArray, diag: float
) -> tuple[list[FloatArray], int]:
    """:func:`keep_inside`, then smoothing that moved points into the chain, a few rounds
    (a lone point moved to a medial centre would make a spike)."""
    total = 0
    for _ in range(4):
        links, moved = keep_inside(links, surface, normals, diag)
        total += moved
        if not moved:
            break
        links = [smooth(p, 4) for p in links]
    links, moved = keep_inside(links, surface, normals, diag)
    return links, total + moved


def connection_cuts(
    pts: FloatArray,
    chain: list[int],
    cen: FloatArray,
    radius: FloatArray,
    diag: float,
    angle: float,
    split_straight: bool,
    to_end: bool,
) -> list[int]:
    m = pts.shape[0]
    s = cumulative_length(pts)
    length = s[-1]
    if m < 7 or length < 0.08 * diag:
        return []
    # window: a few limb widths, from the cross-section radius along the chain
    r_chain = np.interp(
        np.linspace(0, 1, m), np.linspace(0, 1, len(chain)), radius[np.asarray(chain)]
    )
    win = max(0.03 * diag, float(np.median(r_chain)) * 1.5)
    cuts: list[int] = []
    ang = np.zeros(m)
    for i in range(1, m - 1):
        lo = np.searchsorted(s, s[i] - win)
        hi = np.searchsorted(s, s[i] + win, side="right") - 1
        if lo >= i or hi <= i:
            continue
        a, b = pts[i] - pts[lo], pts[hi] - pts[i]
        na, nb = np.linalg.norm(a), np.linalg.norm(b)
        if na > 0 and nb > 0:
            ang[i] = np.arccos(np.clip(a @ b / (na * nb), -1, 1))
    margin = 0.8 * win
    ok = (s > margin) & (s < length - margin)
    cand = np.flatnonzero(ok & (ang > angle))
    while cand.size:
        i = int(cand[np.argmax(ang[cand])])
        cuts.append(i)
        cand = cand[np.abs(s[cand] - s[i]) > 2 * win]
    in_middle = [c for c in cuts if 0.3 * length < s[c] < 0.7 * length]
    if split_straight and not in_middle and to_end and length > 0.2 * diag:
        # elbow / knee on a long limb with no bend in its middle (a bend at a wrist or ankle
        # does not count)
        # (a knee is narrower than the thigh above and the calf below it: take the local
        # minimum of the cross-section radius nearest the middle, else the middle itself)
        mid = np.flatnonzero((s > 0.3 * length) & (s < 0.7 * length))
        mid = mid[[all(abs(s[m] - s[c]) > win for c in cuts) for m in mid]] if cuts else mid
        if mid.size:
            r = np.convolve(r_chain, np.ones(5) / 5.0, mode="same")
            lm = mid[(mid > 2) & (mid < m - 3)]
            lm = lm[(r[lm] <= r[lm - 2]) & (r[lm] <= r[lm + 2])]
            pick = lm if lm.size else mid
            cuts.append(int(pick[np.argmin(np.abs(s[pick] - 0.5 * length))]))
    return sorted(cuts)
