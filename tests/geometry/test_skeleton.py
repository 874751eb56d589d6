"""Skeleton extraction on synthetic shapes with a known skeleton, and its error cases."""

from __future__ import annotations

import numpy as np
import pytest

from geometry.errors import CancelledError, GeometryError
from geometry.mesh import TriMesh
from geometry.metrics.rig_metrics import inside_fraction, rig_metrics, topology_metrics
from geometry.rig import Rig, frames_from_positions
from geometry.skeleton import NodeKind, SkeletonOptions, extract_skeleton
from tests.geometry.test_skeleton_shapes import eared_body, plus_mesh


@pytest.fixture(scope="module")
def plus() -> TriMesh:
    return plus_mesh()


@pytest.fixture(scope="module")
def plus_skeleton(plus: TriMesh):
    return extract_skeleton(plus)


def _plus_gt() -> Rig:
    pos = np.array([[0, 0, 0], [1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0]], dtype=float)
    return Rig(tuple("cxXyY"), np.array([-1, 0, 0, 0, 0]), frames_from_positions(pos))


def test_plus_has_four_ends_and_one_joint(plus_skeleton) -> None:
    sk = plus_skeleton
    assert np.sum(sk.kinds == NodeKind.END) == 4
    assert np.sum(sk.kinds == NodeKind.JOINT) == 1
    topo = topology_metrics(sk)
    assert topo["is_tree"] and topo["cycles"] == 0
    joint = sk.nodes[sk.kinds == NodeKind.JOINT][0]
    assert np.linalg.norm(joint) < 0.1  # arms are 0.3 wide, 1 long
    ends = sk.nodes[sk.kinds == NodeKind.END]
    tips = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0]], dtype=float)
    d = np.linalg.norm(ends[:, None] - tips[None], axis=2)
    assert np.all(d.min(axis=0) < 0.12)  # every arm tip has an end point
    assert sk.root == int(np.flatnonzero(sk.kinds == NodeKind.JOINT)[0])


def test_plus_is_close_to_the_true_skeleton_and_inside(plus, plus_skeleton) -> None:
    m = rig_metrics(plus_skeleton, _plus_gt(), plus)
    # lengths are relative to the longest side (2): 0.02 = 4% of an arm.  J2B is looser: the
    # GT tips sit on the surface, our end points a band inside the tip.
    assert m["cd_b2b"] < 0.02
    assert m["cd_j2b"] < 0.03
    frac, _ = inside_fraction(plus_skeleton, plus)
    assert frac >= 0.98


def test_plus_vertex_correspondence_follows_the_arms(plus, plus_skeleton) -> None:
    sk = plus_skeleton
    assert sk.vertex_linkage.shape == (plus.n_vertices,)
    assert sk.vertex_param.shape == (plus.n_vertices,)
    assert np.all(sk.vertex_linkage >= 0)
    assert np.all((sk.vertex_param >= 0) & (sk.vertex_param <= 1))
    # a vertex far out on an arm maps to a linkage passing near it
    for tip in ([0.8, 0, 0], [0, -0.8, 0]):
        vi = int(np.argmin(np.linalg.norm(plus.vertices - tip, axis=1)))
        lk = sk.linkages[sk.vertex_linkage[vi]]
        s = np.concatenate([[0], np.cumsum(np.linalg.norm(np.diff(lk.points, axis=0), axis=1))])
        p = np.array([np.interp(sk.vertex_param[vi] * s[-1], s, lk.points[:, c]) for c in range(3)])
        assert np.linalg.norm(p - plus.vertices[vi]) < 0.3


def test_input_mesh_unchanged_and_inward_facing_mesh_gives_the_same_topology(plus) -> None:
    before = plus.vertices.copy()
    flipped = TriMesh(plus.vertices, plus.faces[:, ::-1])
    sk = extract_skeleton(flipped)
    assert np.array_equal(plus.vertices, before)
    assert np.sum(sk.kinds == NodeKind.END) == 4
    assert inside_fraction(sk, plus)[0] >= 0.98


def test_separate_small_part_is_ignored_and_mapped(plus) -> None:
    # a small closed "eye" far from the body: skeletonized body unchanged, eye mapped
    eye = plus_mesh(arm=0.05, half_width=0.04, edge=0.02)
    off = np.array([0.0, 0.0, 0.6])
    mesh = TriMesh(
        np.vstack([plus.vertices, eye.vertices + off]),
        np.vstack([plus.faces, eye.faces + plus.n_vertices]),
    )
    sk = extract_skeleton(mesh)
    assert np.sum(sk.kinds == NodeKind.END) == 4
    assert any("ignored" in n for n in sk.notes)
    assert np.all(sk.vertex_linkage[plus.n_vertices :] >= 0)


def test_progress_reports_steps_and_cancel_propagates(plus) -> None:
    seen: list[float] = []

    def progress(frac: float, _msg: str) -> None:
        seen.append(frac)

    extract_skeleton(plus, progress=progress)
    assert seen == sorted(seen) and seen[0] == 0.0 and seen[-1] == 1.0 and len(seen) >= 9

    def cancel(frac: float, _msg: str) -> None:
        if frac > 0.3:
            raise CancelledError("cancelled")

    with pytest.raises(CancelledError):
        extract_skeleton(plus, progress=cancel)


def _grid_square(n: int = 10) -> TriMesh:
    x, y = np.meshgrid(np.linspace(0, 1, n), np.linspace(0, 1, n))
    v = np.column_stack([x.ravel(), y.ravel(), np.zeros(n * n)])
    i = np.arange(n - 1)
    a = (i[:, None] * n + i[None, :]).ravel()
    f = np.vstack([np.column_stack([a, a + 1, a + n + 1]), np.column_stack([a, a + n + 1, a + n])])
    return TriMesh(v, f)


@pytest.mark.parametrize(
    ("mesh", "words"),
    [
        (TriMesh(np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64)), "empty"),
        (TriMesh(np.eye(3), np.array([[0, 1, 2]])), "triangle"),
        (_grid_square(), "flat"),
    ],
    ids=["empty", "single-triangle", "flat-square"],
)
def test_unfit_meshes_raise_a_clear_error(mesh: TriMesh, words: str) -> None:
    with pytest.raises(GeometryError, match=words):
        extract_skeleton(mesh)


def test_options_and_keyword_overrides_give_the_same_skeleton(plus: TriMesh) -> None:
    # extract_skeleton takes its parameters as a SkeletonOptions, or field by field as keywords
    opts = SkeletonOptions(end_persistence=0.5, split_straight_limbs=False)
    by_options = extract_skeleton(plus, opts)
    by_keywords = extract_skeleton(plus, end_persistence=0.5, split_straight_limbs=False)
    overridden = extract_skeleton(
        plus, SkeletonOptions(end_persistence=0.04), end_persistence=0.5, split_straight_limbs=False
    )
    for sk in (by_keywords, overridden):
        assert np.array_equal(sk.nodes, by_options.nodes)
        assert np.array_equal(sk.vertex_linkage, by_options.vertex_linkage)
        assert sk.notes == by_options.notes
    # a persistence of half the diagonal keeps fewer ends than the plus's four arms
    assert np.sum(by_options.kinds == NodeKind.END) < 4
    with pytest.raises(TypeError, match="no_such_option"):
        extract_skeleton(plus, no_such_option=1.0)


@pytest.fixture(scope="module")
def eared() -> TriMesh:
    return eared_body()


def test_both_short_ears_are_end_points_and_the_bumps_are_not(eared: TriMesh) -> None:
    sk = extract_skeleton(eared, limb_floor=0.01)
    ends = sk.nodes[sk.kinds == NodeKind.END]
    # tail tip, nose, two ear tips: nothing at the bumps
    assert ends.shape[0] == 4
    for ear_tip in ([0.18, 0.44, 0.8], [-0.18, 0.44, 0.8]):
        assert np.linalg.norm(ends - ear_tip, axis=1).min() < 0.08
    for bump in ([0.55, 0.0, 0.0], [-0.2, 0.51, -0.5]):
        assert np.linalg.norm(ends - bump, axis=1).min() > 0.3
    # the ears are shorter than the single threshold: it alone (the default) drops both
    alone = extract_skeleton(eared)
    assert np.sum(alone.kinds == NodeKind.END) == 2


def test_a_limbs_mirror_partner_is_kept_with_it() -> None:
    from geometry.skeleton.levelsets import Branch, Mirror, select_limbs

    diag = 1.0
    # components: 0, 1 tips of a mirrored pair about x = 0, 2 a tip with no mirror image
    tip = np.array([[0.3, 0.5, 0.0], [-0.31, 0.5, 0.01], [0.2, -0.4, 0.3]])
    radius = np.full(3, 0.01)
    tau, floor = 0.04, 0.01

    def branches(p0: float, p1: float, p2: float) -> list[Branch]:
        return [Branch(i, 9, p, [i]) for i, p in enumerate((p0, p1, p2))]

    mirror = Mirror(0, 0.0, 0.0)
    # a limb (0.05) and its short partner (0.012): both; the unmatched 0.03: neither
    keep = select_limbs(branches(0.05, 0.012, 0.03), tip, radius, tau, floor, mirror, diag)
    assert keep.tolist() == [True, True, False]
    # a pair both short, together persistent enough: both; too little: neither
    assert select_limbs(branches(0.02, 0.017, 0.0), tip, radius, tau, floor, mirror,
                        diag)[:2].tolist() == [True, True]
    assert select_limbs(branches(0.015, 0.014, 0.0), tip, radius, tau, floor, mirror,
                        diag)[:2].tolist() == [False, False]
    # no mirror (an asymmetric body): the threshold alone
    assert select_limbs(branches(0.05, 0.012, 0.03), tip, radius, tau, floor, None,
                        diag).tolist() == [True, False, False]
