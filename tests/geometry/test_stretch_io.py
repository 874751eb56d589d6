"""Stretched bones in interchange files: glTF (validator, our reader, pygltflib) and BVH."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pygltflib
import pytest
from scipy.spatial.transform import Rotation

from geometry.animation import Clip
from geometry.io.bvh import bvh_text, read_bvh, write_bvh
from geometry.io.gltf_export import export_gltf
from geometry.io.gltf_skin import read_gltf_animations, read_gltf_rig
from geometry.rig import Rig, forward_kinematics, skinning_matrices
from tests.geometry.gltf_eval import GltfEval
from tests.geometry.test_gltf_export import _tiny_character, validate
from tests.rigs import dense_lbs

#: length factors of the tiny character's joints per sample (root, mid, tip)
STRETCHES = np.array([[1.0, 1.0, 1.0], [1.0, 1.6, 1.0], [1.0, 2.0, 0.5], [1.0, 1.3, 0.8],
                      [1.0, 1.0, 1.0]])


def _stretched_character():
    mesh, rig, clip = _tiny_character()
    clip = Clip(clip.name, clip.fps, clip.times, clip.rotations, clip.translations,
                clip.joint_names, STRETCHES)
    return mesh, rig, clip


def _translation_nodes(g: pygltflib.GLTF2) -> list[int]:
    return sorted(ch.target.node for ch in g.animations[0].channels
                  if ch.target.path == "translation")


def test_gltf_export_of_a_stretched_clip_is_valid_and_reads_back(tmp_path: Path) -> None:
    mesh, rig, clip = _stretched_character()
    out = tmp_path / "stretched.glb"
    export_gltf(out, mesh, rig, [clip])
    issues = validate(out, tmp_path)["issues"]
    assert issues["numErrors"] == 0, issues["messages"][:5]
    assert issues["numWarnings"] == 0, issues["messages"][:5]
    mesh2, rig2 = read_gltf_rig(out)
    (back,) = read_gltf_animations(out, rig2)
    np.testing.assert_allclose(back.stretches, STRETCHES, atol=1e-6)
    dense = rig.weights.toarray()
    for k in range(clip.n_frames):
        a = forward_kinematics(rig, clip.pose(k))[:, :3, 3]
        b = forward_kinematics(rig2, back.pose(k))[:, :3, 3]
        np.testing.assert_allclose(b, a, atol=1e-5)
        va = dense_lbs(mesh.vertices, dense, skinning_matrices(rig, clip.pose(k)))
        vb = dense_lbs(mesh2.vertices, rig2.weights.toarray(),
                       skinning_matrices(rig2, back.pose(k)))
        assert np.abs(va - vb).max() < 1e-5
    # sample 2 read back: the mid bone twice its rest length, the tip bone half of it
    p = forward_kinematics(rig2, back.pose(2))[:, :3, 3]
    rest = rig.positions
    assert np.linalg.norm(p[1] - p[0]) == pytest.approx(
        2.0 * np.linalg.norm(rest[1] - rest[0]), rel=1e-5)
    assert np.linalg.norm(p[2] - p[1]) == pytest.approx(
        0.5 * np.linalg.norm(rest[2] - rest[1]), rel=1e-5)


def test_gltf_stretch_channels_evaluated_by_pygltflib(tmp_path: Path) -> None:
    mesh, rig, clip = _stretched_character()
    out = tmp_path / "stretched.gltf"
    export_gltf(out, mesh, rig, [clip])
    g = pygltflib.GLTF2().load(str(out))
    assert _translation_nodes(g) == [0, 1, 2]  # the root, and the two stretched joints
    f = GltfEval(out)
    for k in (1, 2, 3):
        trs = f.node_trs(k)
        # the node translation of a stretched joint is its factor times the rest translation
        for j in (1, 2):
            rest_t = np.array(g.nodes[j].translation)
            np.testing.assert_allclose(trs[j][0], STRETCHES[k, j] * rest_t, rtol=1e-6)
        ours_pos = forward_kinematics(rig, clip.pose(k))[:, :3, 3]
        np.testing.assert_allclose(f.world(k)[:, :3, 3], ours_pos, atol=1e-5)
        ours = dense_lbs(mesh.vertices, f.weights, skinning_matrices(rig, clip.pose(k)))
        theirs = f.vertices(k)
        assert np.abs(ours - theirs).max() < 1e-5


def test_gltf_unstretched_clip_has_root_translations_only(tmp_path: Path) -> None:
    mesh, rig, clip = _tiny_character()
    out = tmp_path / "plain.gltf"
    export_gltf(out, mesh, rig, [clip])
    assert _translation_nodes(pygltflib.GLTF2().load(str(out))) == [0]
    (back,) = read_gltf_animations(out, read_gltf_rig(out)[1])
    assert not back.is_stretched


def _rotated_rig() -> Rig:
    rng = np.random.default_rng(5)
    frames = np.tile(np.eye(4), (4, 1, 1))
    frames[:, :3, :3] = Rotation.random(4, random_state=rng).as_matrix()
    frames[:, :3, 3] = [[0, 0, 0], [0, 1, 0], [0, 2, 0.5], [1, 1, 0]]
    return Rig(("a", "b", "c", "d"), np.array([-1, 0, 1, 0]), frames)


def test_bvh_round_trip_of_a_stretched_animation(tmp_path: Path) -> None:
    rig = _rotated_rig()
    rng = np.random.default_rng(9)
    q = Rotation.random(3 * 4, random_state=rng).as_quat().reshape(3, 4, 4)
    stretch = np.ones((3, 4))
    stretch[:, 2] = [1.0, 1.5, 0.75]  # joint c stretches, b and d do not
    clip = Clip("s", 30.0, np.arange(3) / 30, q, rng.normal(size=(3, 3)), rig.names, stretch)
    out = tmp_path / "s.bvh"
    write_bvh(out, rig, clip)
    text = out.read_text()
    channels = [ln.strip() for ln in text.splitlines() if "CHANNELS" in ln]
    assert [c.split()[1] for c in channels] == ["6", "3", "6", "3"]  # a, b, c, d (file order)
    assert channels[2].startswith("CHANNELS 6 Xposition Yposition Zposition")
    back = read_bvh(out)
    np.testing.assert_allclose(back.clip.stretches, stretch, atol=1e-5)
    for t in range(3):
        a = forward_kinematics(rig, clip.pose(t))[:, :3, 3]
        b = forward_kinematics(back.rig, back.clip.pose(t))[:, :3, 3]
        np.testing.assert_allclose(b, a, atol=1e-5)
    # the unstretched animation is written as before: positions on the root only
    plain = Clip("s", 30.0, clip.times, q, clip.translations, rig.names)
    text0 = bvh_text(rig, plain)
    assert text0.count("Xposition") == 1
    assert text0 == bvh_text(rig, Clip("s", 30.0, clip.times, q, clip.translations, rig.names,
                                       np.ones((3, 4))))
    assert not read_bvh(_write(tmp_path, text0)).clip.is_stretched


def _write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "plain.bvh"
    p.write_text(text)
    return p
