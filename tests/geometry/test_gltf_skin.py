"""glTF skins and animations of the shared characters read as Rig and Clips."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pygltflib
import pytest
from scipy.spatial.transform import Rotation

from geometry.io.gltf_io import GltfDocument, GltfObject, load_gltf, read_gltf_mesh
from geometry.io.gltf_skin import GltfSkinError, read_gltf_animations, read_gltf_rig
from geometry.io.rignet import read_rignet
from geometry.rig import Pose, Rig
from tests.rigs import dense_lbs, posed_lbs


@pytest.mark.parametrize(
    ("stem", "joints"),
    [("m2m_fox", 49), ("m2m_shark", 33), ("m2m_bird", 55), ("m2m_trex", 57),
     ("m2m_human_male", 66)],
)
def test_rig_of_shared_characters(shared_data: Path, stem: str, joints: int) -> None:
    path = shared_data / "gltf" / f"{stem}.glb"
    mesh, rig = read_gltf_rig(path)
    assert rig.n_joints == joints
    assert mesh.equals(read_gltf_mesh(path))
    w = rig.weights
    assert w.shape == (mesh.n_vertices, joints)
    np.testing.assert_allclose(np.asarray(w.sum(axis=1)).ravel(), 1.0, atol=1e-12)
    assert w.min() >= 0 and np.diff(w.indptr).max() <= 8
    assert np.all(rig.parents[1:] < np.arange(1, joints))
    # Joint positions agree with the ground-truth rig converted from the same file.
    gt = read_rignet(shared_data / "rigs" / f"{stem}_rig.txt")
    assert set(gt.names) == set(rig.names)
    order = [rig.index(n) for n in gt.names]
    diag = mesh.bbox_diagonal
    np.testing.assert_allclose(rig.positions[order], gt.positions, atol=1e-4 * diag)
    gt_parent = {gt.names[c]: gt.names[p] for c, p in enumerate(gt.parents) if p >= 0}
    ours = {rig.names[c]: rig.names[p] for c, p in enumerate(rig.parents) if p >= 0}
    assert ours == gt_parent
    # The rest pose of the rig skins the mesh onto itself.
    np.testing.assert_allclose(posed_lbs(mesh.vertices, rig, Pose.identity(joints)), mesh.vertices,
                               atol=1e-9 * diag)


@pytest.mark.parametrize(
    ("stem", "clips", "fps"),
    [
        ("m2m_fox_animations",
         {"Bark": 84, "Bite": 26, "Death": 35, "Fall": 15, "Fetch": 30, "Howl": 70, "Idle": 40,
          "Idle Alert": 48, "Jump": 66, "Rest Pose": 2, "Run": 14, "Sit": 40, "Sneak": 39,
          "Walk": 30}, 30.0),
        ("m2m_shark_animations",
         {"Bite": 72, "Dead Floating": 80, "Hit": 20, "Idle": 61, "Rest Pose": 2,
          "Swim Horizontal": 33, "Swim Vertical": 80}, 24.0),
        ("m2m_bird", {"Flap": 15, "Glide": 15, "Idle": 30, "Rest Pose": 2, "Walk": 12}, 24.0),
    ],
)
def test_animation_clips(shared_data: Path, stem: str, clips: dict, fps: float) -> None:
    path = shared_data / "gltf" / f"{stem}.glb"
    _, rig = read_gltf_rig(path)
    got = read_gltf_animations(path, rig)
    # Baked clips have a sample per key; "Rest Pose" has 2 keys spanning several frames.
    assert {c.name: c.n_frames for c in got if c.name != "Rest Pose"} == {
        k: v for k, v in clips.items() if k != "Rest Pose"}
    assert set(clips) == {c.name for c in got}
    assert all(c.fps == fps and c.n_joints == rig.n_joints for c in got)
    rest = next(c for c in got if c.name == "Rest Pose")
    assert rest.n_frames >= 2
    np.testing.assert_allclose(np.abs(np.sum(rest.rotations * rest.rotations[:1], axis=2)), 1.0,
                               atol=1e-9)
    assert all(c.joint_names == rig.names for c in got)


def _reference_skin(gltf: GltfDocument, anim: GltfObject, t: float,
                    mesh_vertices: np.ndarray, weights_by_node: np.ndarray, skin_nodes: list[int],
                    ibm: np.ndarray, *, translated: tuple[str, ...] | None) -> np.ndarray:
    """glTF skinning at time t, straight from the file's TRS keys (the spec's formula).

    ``translated``: names of the nodes whose translation channels count (None: all).
    """
    trs = {}
    for i, nd in enumerate(gltf.nodes):
        trs[i] = [np.array(nd.translation or [0, 0, 0.0]), np.array(nd.rotation or [0, 0, 0, 1.0]),
                  np.array(nd.scale or [1, 1, 1.0])]
    from geometry.io.gltf_io import read_accessor

    for ch in anim.channels:
        smp = anim.samplers[ch.sampler]
        times = read_accessor(gltf, smp.input, Path("x")).ravel().astype(float)
        vals = read_accessor(gltf, smp.output, Path("x")).astype(float)
        k = np.flatnonzero(np.isclose(times, t, atol=1e-5))
        if k.size:
            v = vals[k[0]]
        else:
            k0 = max(int(np.searchsorted(times, t)) - 1, 0)
            v = vals[k0]
            if smp.interpolation != "STEP" and k0 + 1 < times.size and t > times[k0]:
                s = (t - times[k0]) / (times[k0 + 1] - times[k0])
                v = (1 - s) * vals[k0] + s * vals[k0 + 1]
        slot = {"translation": 0, "rotation": 1, "scale": 2}[ch.target.path]
        if slot == 0 and translated is not None and gltf.nodes[ch.target.node].name not in (
                translated):
            continue
        trs[ch.target.node][slot] = v
    parent = {c: i for i, nd in enumerate(gltf.nodes) for c in (nd.children or [])}

    def world(i: int) -> np.ndarray:
        m = np.eye(4)
        tt, q, sc = trs[i]
        m[:3, :3] = Rotation.from_quat(q / np.linalg.norm(q)).as_matrix() * sc
        m[:3, 3] = tt
        return m if i not in parent else world(parent[i]) @ m

    skin = np.stack([world(n) @ ibm[k] for k, n in enumerate(skin_nodes)])
    return dense_lbs(mesh_vertices, weights_by_node, skin)


@pytest.fixture(scope="module")
def fox(shared_data: Path):
    path = shared_data / "gltf" / "m2m_fox_animations.glb"
    mesh, rig = read_gltf_rig(path)
    clips = {c.name: c for c in read_gltf_animations(path, rig)}
    gltf = load_gltf(path)
    return path, mesh, rig, clips, gltf


@pytest.mark.parametrize(("clip_name", "frame"), [("Walk", 7), ("Jump", 40), ("Bark", 11)])
def test_animated_frame_matches_gltf_skinning(fox, clip_name: str, frame: int) -> None:
    from geometry.io.gltf_io import read_accessor

    path, mesh, rig, clips, gltf = fox
    clip = clips[clip_name]
    anim = next(a for a in gltf.animations if a.name == clip_name)
    skin = gltf.skins[0]
    ibm = read_accessor(gltf, skin.inverseBindMatrices, path).reshape(-1, 4, 4).transpose(0, 2, 1)
    prim = gltf.meshes[0].primitives[0]
    ji = read_accessor(gltf, prim.attributes.JOINTS_0, path).astype(int)
    wv = read_accessor(gltf, prim.attributes.WEIGHTS_0, path).astype(float)
    dense = np.zeros((mesh.n_vertices, len(skin.joints)))
    np.add.at(dense, (np.repeat(np.arange(mesh.n_vertices), 4), ji.ravel()), wv.ravel())
    dense /= dense.sum(axis=1, keepdims=True)
    t0 = min(float(read_accessor(gltf, s.input, path).min()) for s in anim.samplers)
    t = t0 + clip.times[frame]
    got = posed_lbs(mesh.vertices, rig, clip.pose(frame))
    diag = mesh.bbox_diagonal
    # The pose model keeps bone lengths: the file's rotations and its root and hips translations
    # are reproduced exactly...
    want = _reference_skin(gltf, anim, t, mesh.vertices, dense, list(skin.joints), ibm,
                           translated=("root", "Hips"))
    assert np.abs(got - want).max() / diag < 1e-4
    # ...and the small constant offsets Blender stored on a few inner joints are the only
    # difference from the full glTF result.
    full = _reference_skin(gltf, anim, t, mesh.vertices, dense, list(skin.joints), ibm,
                           translated=None)
    assert np.abs(got - full).max() / diag < 5e-3
    # And the frame is really posed: far from the rest mesh.
    assert np.abs(got - mesh.vertices).max() / diag > 1e-2


def _plain_triangle(path: Path) -> None:
    pts = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], dtype=np.float32)
    blob = pts.tobytes()
    g = pygltflib.GLTF2(
        scene=0, scenes=[pygltflib.Scene(nodes=[0])], nodes=[pygltflib.Node(mesh=0)],
        meshes=[pygltflib.Mesh(primitives=[pygltflib.Primitive(
            attributes=pygltflib.Attributes(POSITION=0))])],
        accessors=[pygltflib.Accessor(bufferView=0, componentType=5126, count=3, type="VEC3",
                                      min=[0, 0, 0], max=[1, 1, 0])],
        bufferViews=[pygltflib.BufferView(buffer=0, byteLength=len(blob))],
        buffers=[pygltflib.Buffer(byteLength=len(blob))],
    )
    g.set_binary_blob(blob)
    g.save_binary(str(path))


def test_no_skin_is_a_clear_error(tmp_path: Path) -> None:
    p = tmp_path / "plain.glb"
    _plain_triangle(p)
    assert read_gltf_mesh(p).n_vertices == 3
    with pytest.raises(GltfSkinError, match="no skin"):
        read_gltf_rig(p)


def test_not_a_gltf_is_a_clear_error(tmp_path: Path) -> None:
    p = tmp_path / "bad.glb"
    p.write_bytes(b"glTF\x02\x00\x00\x00garbage")
    with pytest.raises(GltfSkinError.__mro__[1], match="not a readable glTF"):
        read_gltf_animations(p, Rig(("a",), np.array([-1]), np.eye(4)[None]))


def test_rig_of_another_file_is_refused(shared_data: Path) -> None:
    _, shark = read_gltf_rig(shared_data / "gltf" / "m2m_shark.glb")
    with pytest.raises(GltfSkinError, match="not in this file"):
        read_gltf_animations(shared_data / "gltf" / "m2m_bird.glb", shark)


def test_unskinned_prop_follows_its_parent_joint(tmp_path: Path) -> None:
    """A prop mesh under a joint node (a hat on the head) moves rigidly with that joint."""
    import scipy.sparse as sp

    from geometry.io.gltf_export import export_gltf
    from geometry.mesh import TriMesh
    from geometry.rig import frames_from_positions

    verts = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1.0]])
    mesh = TriMesh(verts, np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]]), "tet")
    rig = Rig(("hip", "head"), np.array([-1, 0]),
              frames_from_positions(np.array([[0, 0, 0], [0, 2, 0.0]])),
              sp.csr_array(np.array([[1, 0], [1, 0], [0, 1], [0.5, 0.5]])))
    src = tmp_path / "a.gltf"
    export_gltf(src, mesh, rig)
    g = pygltflib.GLTF2().load(str(src))
    prim = g.meshes[0].primitives[0]
    g.meshes.append(pygltflib.Mesh(primitives=[pygltflib.Primitive(
        attributes=pygltflib.Attributes(POSITION=prim.attributes.POSITION),
        indices=prim.indices)]))
    g.nodes.append(pygltflib.Node(name="hat", mesh=1, translation=[0.0, 0.5, 0.0]))
    g.nodes[1].children = [len(g.nodes) - 1]  # under the head joint
    g.save(str(tmp_path / "b.gltf"))
    merged, rig2 = read_gltf_rig(tmp_path / "b.gltf")
    assert merged.equals(read_gltf_mesh(tmp_path / "b.gltf")) and merged.n_vertices == 8
    hat = np.flatnonzero(merged.vertices[:, 1] > 2.4)
    body = np.setdiff1d(np.arange(8), hat)
    assert hat.size == 4
    np.testing.assert_allclose(merged.vertices[hat], verts + np.array([0, 2.5, 0]), atol=1e-6)
    w = rig2.weights.toarray()
    np.testing.assert_allclose(w[hat], [[0, 1]] * 4)
    np.testing.assert_allclose(w[body], rig.weights.toarray(), atol=1e-6)
