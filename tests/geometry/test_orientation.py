"""Orientation: detection on every shared mesh as stored and turned Z-up, the Home framing, and
the limb names of a Z-up man."""

from __future__ import annotations

from functools import cache
from pathlib import Path

import numpy as np
import pytest

from geometry.orientation import (
    Orientation,
    axis_vector,
    conventional_forward,
    detect_orientation,
    estimate_orientation,
    facings,
)
from tests.conftest import SHARED_DATA

#: How each shared mesh is stored (SOURCES.md and a look at each): up axis, facing (None: no
#: front to speak of: the hand, Lucy's turned pose, the elephant's twisted pose).  Most are Y-up
#: facing +Z; the dinosaur and the panda are Z-up facing -Y and Lucy is Z-up; the cat faces -X,
#: the diplodocus +X and the cow -Z.
STORED: dict[str, tuple[str, str | None]] = {
    "ant_vtk": ("+y", "+z"), "armadillo_29k": ("+y", "+z"), "blub_fish_low": ("+y", "+z"),
    "camel_cgal": ("+y", "+z"), "cat": ("+y", "-x"), "dino_cgal": ("+z", "-y"),
    "diplodocus_cgal": ("+y", "+x"), "elephant_cgal": ("+y", None),
    "hand_closed": ("+y", None), "human_man_smpl": ("+y", "+z"), "lucy_100k": ("+z", None),
    "m2m_bird": ("+y", "+z"), "m2m_fox": ("+y", "+z"), "m2m_human_male": ("+y", "+z"),
    "m2m_shark": ("+y", "+z"), "m2m_trex": ("+y", "+z"), "panda3d_panda": ("+z", "-y"),
    "scorpion_100k": ("+y", "+z"), "spot": ("+y", "-z"), "teddy_bear_cgal": ("+y", "+z"),
}
#: The up axes detection gets wrong, and why (files are taken as +Y or +Z up:
#: geometry.orientation.DETECTED_UPS).
_RESTS_ON_NOTHING = ("a fish rests on nothing: turned Z-up, its flank stands about as well as its "
                     "belly, and the flank wins")
UP_FAILS: dict[tuple[str, str], str] = {
    ("blub_fish_low", "z_up_facing_-y"): _RESTS_ON_NOTHING,
    ("m2m_shark", "z_up_facing_-y"): _RESTS_ON_NOTHING,
}
_FIN_BEHIND = "no feet, and its top (the dorsal fin) lies behind the middle of the body"
VARIANTS = ("stored", "z_up_facing_-y", "z_up_facing_+x")
_NO_EVIDENCE = "toes and head say little: the Z-up convention (-Y) is taken"
#: The facings detection gets wrong (of meshes whose up it gets), and why.
FACING_FAILS = {
    ("cat", "stored"): "stretching: head down at the front, tail and rump up at the back",
    ("cat", "z_up_facing_+x"): "stretching: head down at the front, tail and rump up at the back",
    ("scorpion_100k", "stored"): "its tail curls over the back: the top lies behind",
    ("scorpion_100k", "z_up_facing_-y"): "its tail curls over the back: the top lies behind",
    ("scorpion_100k", "z_up_facing_+x"): "its tail curls over the back: the top lies behind",
    ("panda3d_panda", "z_up_facing_+x"): "toes and head say little, and the wrong way; the "
                                         "convention (-Y) is its side axis, so they decide",
    ("teddy_bear_cgal", "z_up_facing_+x"): _NO_EVIDENCE,
    ("m2m_shark", "stored"): _FIN_BEHIND,
    ("m2m_shark", "z_up_facing_-y"): "its up is wrong (UP_FAILS)",
    ("m2m_shark", "z_up_facing_+x"): _FIN_BEHIND,
    ("blub_fish_low", "z_up_facing_-y"): "its up is wrong (UP_FAILS)",
    ("blub_fish_low", "z_up_facing_+x"): _FIN_BEHIND,
}


def _rotation(up: str, forward: str | None, variant: str) -> np.ndarray:
    """The rotation taking the stored mesh to the variant (Z up, facing -Y or +X)."""
    if variant == "stored":
        return np.eye(3)
    u = axis_vector(up)
    f = axis_vector(forward) if forward else axis_vector(facings(up)[0])
    target = Orientation("+z", variant[-2:])
    src = np.column_stack([np.cross(u, f), u, f])
    return target.frame() @ src.T


@cache
def _mesh(stem: str) -> tuple[np.ndarray, np.ndarray]:
    from geometry.io.meshio import load_mesh

    assert SHARED_DATA is not None
    m = load_mesh(Path(SHARED_DATA) / "meshes" / f"{stem}.obj")
    return m.vertices, m.faces


def _turned(o: str, r: np.ndarray) -> str:
    v = r @ axis_vector(o)
    i = int(np.argmax(np.abs(v)))
    return ("+" if v[i] > 0 else "-") + "xyz"[i]


def _cases(with_facing: bool) -> list:
    out = []
    for stem, (_up, fwd) in STORED.items():
        if with_facing and fwd is None:
            continue
        for variant in VARIANTS:
            why = (FACING_FAILS if with_facing else UP_FAILS).get((stem, variant))
            marks = [pytest.mark.xfail(strict=True, reason=why)] if why else []
            out.append(pytest.param(stem, variant, marks=marks, id=f"{stem}-{variant}"))
    return out


@pytest.mark.parametrize(("stem", "variant"), _cases(False))
def test_up_axis_of_every_shared_mesh(shared_data, stem: str, variant: str) -> None:
    up, fwd = STORED[stem]
    r = _rotation(up, fwd, variant)
    v, f = _mesh(stem)
    assert detect_orientation(v @ r.T, f).up == _turned(up, r)


@pytest.mark.parametrize(("stem", "variant"), _cases(True))
def test_facing_of_the_shared_meshes(shared_data, stem: str, variant: str) -> None:
    up, fwd = STORED[stem]
    assert fwd is not None
    r = _rotation(up, fwd, variant)
    v, f = _mesh(stem)
    estimate = estimate_orientation(v @ r.T, f)
    assert estimate.orientation.up == _turned(up, r)
    assert estimate.orientation.forward == _turned(fwd, r)


def test_weak_evidence_falls_back_to_the_conventions() -> None:
    # an ellipsoid rests on a point whichever way it is turned: no evidence either way, so
    # the box decides (Y up, unless Y is thinnest and Z tall: Blender's Z up) and so does the
    # facing's convention
    rng = np.random.default_rng(0)
    sphere = rng.normal(size=(3000, 3))
    sphere /= np.linalg.norm(sphere, axis=1, keepdims=True)
    e = estimate_orientation(sphere * [0.8, 1.8, 0.5])
    assert e.orientation == Orientation("+y", "+z") and e.facing_fallback
    e = estimate_orientation(sphere * [0.8, 0.5, 1.8])
    assert e.orientation == Orientation("+z", "-y") and e.facing_fallback
    # points on a line stand on nothing at all: the box's up, by convention
    assert estimate_orientation(np.zeros((10, 3)) + np.arange(10)[:, None] * [1, 0, 0]
                                ).up_fallback
    assert detect_orientation(np.zeros((0, 3))) == Orientation()
    assert detect_orientation(sphere, up="-x").up == "-x"


def test_orientation_values() -> None:
    o = Orientation("+z", "-y")
    np.testing.assert_array_equal(o.left_vector, [1.0, 0.0, 0.0])  # Blender: left is +X
    np.testing.assert_array_equal(Orientation().left_vector, [1.0, 0.0, 0.0])
    assert facings("+y") == ("+x", "-x", "+z", "-z")
    assert conventional_forward("+z") == "-y" and conventional_forward("-y") == "+z"
    assert o.with_up("+x") == Orientation("+x", "-y")  # the facing still fits: kept
    assert o.with_up("-y") == Orientation("-y", "+z")  # it does not: the convention
    assert o.label() == "Up +Z, facing -Y"
    np.testing.assert_allclose(o.frame() @ o.frame().T, np.eye(3))
    with pytest.raises(ValueError, match="cannot face"):
        Orientation("+y", "-y")
    with pytest.raises(ValueError, match="not an axis"):
        Orientation("up", "+z")


@pytest.mark.parametrize("orientation", [Orientation(), Orientation("+z", "-y"),
                                         Orientation("+z", "+x"), Orientation("-x", "+y")])
@pytest.mark.parametrize("size", [(960, 720), (1600, 400), (300, 900)])
def test_home_view_fits_the_box_in_any_viewport(orientation: Orientation, size) -> None:
    from geometry.camera import CameraState, home_view

    # a tall thin figure standing along the orientation's up, 0.4 wide, 0.25 deep
    lo = -(0.2 * np.abs(orientation.left_vector) + 0.9 * np.abs(orientation.up_vector)
           + 0.125 * np.abs(orientation.forward_vector)) + 3.0
    hi = lo + 2 * (3.0 - lo)
    position, focal, up = home_view(lo, hi, orientation, aspect=size[0] / size[1])
    cam = CameraState(position, focal, up, 30.0, *size)
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                        for z in (lo[2], hi[2])])
    px = cam.project(corners)
    assert np.all((px >= 0) & (px <= size)), px
    assert max(np.ptp(px[:, 0]) / size[0], np.ptp(px[:, 1]) / size[1]) > 0.8  # fitted tight
    # from the front, a little above: the eye stands on the facing side, the up is up
    to_eye = np.subtract(position, focal)
    assert to_eye @ orientation.forward_vector > 0.8 * np.linalg.norm(to_eye)
    assert to_eye @ orientation.up_vector > 0
    assert cam.frame()[1] @ orientation.up_vector > 0.95


@pytest.mark.parametrize("variant", ["z_up_facing_-y", "z_up_facing_+x"])
def test_a_z_up_man_gets_legs_left_and_right(shared_data, variant: str) -> None:
    from geometry.bones import limb_labels, rig_from_skeleton
    from geometry.mesh import TriMesh
    from geometry.skeleton import extract_skeleton

    r = _rotation("+y", "+z", variant)
    v, f = _mesh("human_man_smpl")
    mesh = TriMesh(v @ r.T, f)
    orientation = detect_orientation(mesh.vertices, mesh.faces)
    assert orientation == Orientation("+z", variant[-2:])
    skeleton = extract_skeleton(mesh)
    assert sorted(set(limb_labels(skeleton, orientation))) == [
        "arm_l", "arm_r", "head", "leg_l", "leg_r", "spine"]
    rig = rig_from_skeleton(skeleton, orientation=orientation)
    legs = [n for n in rig.names if n.startswith("leg_")]
    assert legs and not any("front" in n or "back" in n for n in rig.names)
    assert {n[:5] for n in legs} == {"leg_l", "leg_r"}
    # his left is up x forward: the left foot and hand lie on that side
    side = {n: float(p @ orientation.left_vector) for n, p in zip(rig.names, rig.positions)}
    assert side["leg_l_tip"] > 0.05 > -0.05 > side["leg_r_tip"]
    assert side["arm_l_tip"] > 0.5 > -0.5 > side["arm_r_tip"]
