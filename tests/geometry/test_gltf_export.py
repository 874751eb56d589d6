"""glTF export: the Khronos validator finds no error; round trips through two readers."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pygltflib
import pytest
import scipy.sparse as sp
from scipy.spatial.transform import Rotation

from geometry.animation import Clip
from geometry.io.gltf_export import ExportError, export_gltf, top_influences
from geometry.io.gltf_io import read_gltf_mesh
from geometry.io.gltf_skin import read_gltf_animations, read_gltf_rig
from geometry.mesh import TriMesh
from geometry.rig import Rig, skinning_matrices
from tests.geometry.gltf_eval import GltfEval, dense_accessor
from tests.rigs import dense_lbs, posed_lbs

REPO = Path(__file__).resolve().parents[2]
VALIDATOR_MODULES = Path(os.environ.get("DUALPOSE_GLTF_VALIDATOR",
                                        REPO / ".tools" / "gltf-validator" / "node_modules"))
VALIDATE_JS = r"""
const fs = require('fs'), path = require('path');
const validator = require('gltf-validator');
const file = process.argv[2];
validator.validateBytes(new Uint8Array(fs.readFileSync(file)), {
  uri: file,
  externalResourceFunction: (uri) => new Promise((resolve, reject) => {
    try { resolve(new Uint8Array(fs.readFileSync(path.join(path.dirname(file),
                                                            decodeURIComponent(uri))))); }
    catch (e) { reject(e.toString()); }
  }),
}).then((r) => console.log(JSON.stringify(r))).catch((e) => { console.error(e); process.exit(3); });
"""


def validate(path: Path, tmp_path: Path) -> dict:
    """The Khronos glTF validator's report of ``path``."""
    node = shutil.which("node")
    if node is None:
        pytest.skip("node is not installed: the Khronos glTF validator (npm gltf-validator) "
                    "cannot run here")
    if not (VALIDATOR_MODULES / "gltf-validator").is_dir():
        pytest.fail(f"the glTF validator is missing from {VALIDATOR_MODULES}: run ./dev.sh test "
                    "(it installs npm gltf-validator into .tools/)")
    script = tmp_path / "validate.js"
    script.write_text(VALIDATE_JS)
    run = subprocess.run([node, str(script), str(path)], capture_output=True, text=True,
                         env={**os.environ, "NODE_PATH": str(VALIDATOR_MODULES)}, timeout=120,
                         check=False)
    assert run.returncode == 0, run.stderr
    return json.loads(run.stdout)


@pytest.fixture(scope="module")
def fox(shared_data: Path):
    path = shared_data / "gltf" / "m2m_fox_animations.glb"
    mesh, rig = read_gltf_rig(path)
    clips = [c for c in read_gltf_animations(path, rig) if c.name in ("Walk", "Jump")]
    return mesh, rig, clips


def _tiny_character() -> tuple[TriMesh, Rig, Clip]:
    """A bent prism with a 3-joint chain; rest frames rotated, 6 influences on some vertices."""
    rng = np.random.default_rng(7)
    ring = np.array([[1, 0, 0], [-0.5, 0, 0.8], [-0.5, 0, -0.8]], dtype=float)
    verts = np.concatenate([ring + np.array([0, y, 0]) for y in range(4)])
    faces = []
    for k in range(3):
        for i in range(3):
            a, b = k * 3 + i, k * 3 + (i + 1) % 3
            faces += [[a, b, b + 3], [a, b + 3, a + 3]]
    faces += [[0, 2, 1], [9, 10, 11]]
    mesh = TriMesh(verts, np.array(faces), "prism")
    frames = np.tile(np.eye(4), (3, 1, 1))
    frames[:, :3, :3] = Rotation.random(3, random_state=rng).as_matrix()
    frames[:, :3, 3] = [[0, 0, 0], [0, 1.5, 0], [0, 3, 0]]
    dense = rng.random((12, 3)) ** 3
    w = sp.csr_array(dense / dense.sum(axis=1, keepdims=True))
    rig = Rig(("base", "mid", "tip"), np.array([-1, 0, 1]), frames, w)
    q = Rotation.random(5 * 3, random_state=rng).as_quat().reshape(5, 3, 4)
    clip = Clip("wiggle", 12.0, np.arange(5) / 12, q, rng.normal(size=(5, 3)) * 0.1, rig.names)
    return mesh, rig, clip


@pytest.mark.parametrize("suffix", [".glb", ".gltf", "_bin.gltf"])
def test_validator_reports_zero_errors(fox, tmp_path: Path, suffix: str) -> None:
    mesh, rig, clips = fox
    out = tmp_path / f"fox{suffix}"
    export_gltf(out, mesh, rig, clips, separate_buffer=suffix == "_bin.gltf")
    if suffix == "_bin.gltf":
        assert (tmp_path / "fox_bin.bin").is_file()
    mesh2, rig2 = read_gltf_rig(out)  # embedded, side .bin and GLB all read back
    assert rig2.names == rig.names and mesh2.n_vertices == mesh.n_vertices
    report = validate(out, tmp_path)
    issues = report["issues"]
    assert issues["numErrors"] == 0, issues["messages"][:5]
    assert issues["numWarnings"] == 0, issues["messages"][:5]
    info = report["info"]
    assert info["animationCount"] == 2 and info["hasSkins"] and info["totalVertexCount"] == (
        mesh.n_vertices)


def test_validator_tiny_character_with_many_influences(tmp_path: Path) -> None:
    mesh, rig, clip = _tiny_character()
    out = tmp_path / "tiny.glb"
    export_gltf(out, mesh, rig, [clip])
    assert validate(out, tmp_path)["issues"]["numErrors"] == 0


def test_round_trip_through_our_reader(fox, tmp_path: Path) -> None:
    mesh, rig, clips = fox
    out = tmp_path / "fox.glb"
    export_gltf(out, mesh, rig, clips)
    mesh2, rig2 = read_gltf_rig(out)
    diag = mesh.bbox_diagonal
    np.testing.assert_allclose(mesh2.vertices, mesh.vertices, atol=1e-6 * diag)
    np.testing.assert_array_equal(mesh2.faces, mesh.faces)
    assert rig2.names == rig.names
    np.testing.assert_array_equal(rig2.parents, rig.parents)
    np.testing.assert_allclose(rig2.rest_frames, rig.rest_frames, atol=1e-5)
    np.testing.assert_allclose(rig2.weights.toarray(), rig.weights.toarray(), atol=1e-6)
    back = {c.name: c for c in read_gltf_animations(out, rig2)}
    for clip in clips:
        c2 = back[clip.name]
        assert c2.n_frames == clip.n_frames and c2.fps == clip.fps
        for k in (0, clip.n_frames // 2, clip.n_frames - 1):
            a = posed_lbs(mesh.vertices, rig, clip.pose(k))
            b = posed_lbs(mesh2.vertices, rig2, c2.pose(k))
            assert np.abs(a - b).max() < 1e-5 * diag


def test_round_trip_through_pygltflib(tmp_path: Path) -> None:
    mesh, rig, clip = _tiny_character()
    out = tmp_path / "tiny.gltf"
    export_gltf(out, mesh, rig, [clip])
    g = pygltflib.GLTF2().load(str(out))
    skin = g.skins[0]
    assert [g.nodes[j].name for j in skin.joints] == list(rig.names)
    ibm = dense_accessor(g, skin.inverseBindMatrices).reshape(-1, 4, 4).transpose(0, 2, 1)
    np.testing.assert_allclose(ibm, np.linalg.inv(rig.rest_frames), atol=1e-6)
    prim = g.meshes[0].primitives[0]
    pos = dense_accessor(g, prim.attributes.POSITION)
    np.testing.assert_allclose(pos, mesh.vertices, atol=1e-6)
    assert g.accessors[prim.attributes.POSITION].max == pytest.approx(pos.max(axis=0).tolist())
    ji = dense_accessor(g, prim.attributes.JOINTS_0).astype(int)
    wv = dense_accessor(g, prim.attributes.WEIGHTS_0).astype(float)
    np.testing.assert_allclose(wv.sum(axis=1), 1.0, atol=1e-6)
    dense = np.zeros((mesh.n_vertices, rig.n_joints))
    np.add.at(dense, (np.repeat(np.arange(mesh.n_vertices), 4), ji.ravel()), wv.ravel())
    # Only the 4 largest of the 3 weights survive (all here), renormalized.
    _, top = top_influences(rig.weights)
    np.testing.assert_allclose(np.sort(dense, axis=1)[:, ::-1][:, :3], top[:, :3], atol=1e-6)
    # An animated frame, evaluated from the file's node TRS with the glTF formulas.
    k = 3
    ours = dense_lbs(mesh.vertices, dense, skinning_matrices(rig, clip.pose(k)))
    theirs = GltfEval(out).vertices(k)
    assert np.abs(ours - theirs).max() < 1e-5
    assert np.abs(ours - mesh.vertices).max() > 0.1  # really posed


def test_top_influences_keeps_largest_and_normalizes() -> None:
    w = sp.csr_array(np.array([[0.1, 0.3, 0.05, 0.25, 0.2, 0.1], [0, 0, 0, 0, 0, 0.0],
                               [0, 1.0, 0, 0, 0, 0]]))
    joints, values = top_influences(w)
    np.testing.assert_array_equal(joints[0], [1, 3, 4, 0])
    np.testing.assert_allclose(values[0], np.array([0.3, 0.25, 0.2, 0.1]) / 0.85)
    np.testing.assert_allclose(values[1], [1, 0, 0, 0])
    np.testing.assert_allclose(values.sum(axis=1), 1.0)


def test_top_influences_of_read_only_unsorted_weights_leaves_them_as_they_are() -> None:
    """Weights as a loaded project holds them (read-only arrays, column indices in file order,
    a duplicate entry) are read, not sorted in place."""
    indptr = np.array([0, 3, 4])
    indices = np.array([2, 0, 2, 1])
    data = np.array([0.5, 0.2, 0.1, 1.0])
    for a in (indptr, indices, data):
        a.flags.writeable = False
    w = sp.csr_array((data, indices, indptr), shape=(2, 3))
    joints, values = top_influences(w)
    np.testing.assert_array_equal(joints, [[2, 0, 0, 0], [1, 0, 0, 0]])
    np.testing.assert_allclose(values[0, :2], [0.6 / 0.8, 0.2 / 0.8])
    np.testing.assert_allclose(values[1], [1, 0, 0, 0])
    np.testing.assert_array_equal(w.indices, [2, 0, 2, 1])  # the caller's array, untouched


def test_export_overwrites_atomically(tmp_path: Path) -> None:
    mesh, rig, clip = _tiny_character()
    out = tmp_path / "x.glb"
    out.write_bytes(b"old")
    export_gltf(out, mesh, rig, [clip])
    assert read_gltf_mesh(out).n_vertices == mesh.n_vertices
    assert sorted(p.name for p in tmp_path.iterdir()) == ["x.glb"]  # no temporary left


def test_bad_output_is_a_clear_error(tmp_path: Path) -> None:
    mesh, rig, _ = _tiny_character()
    with pytest.raises(ExportError, match="does not exist"):
        export_gltf(tmp_path / "nope" / "x.glb", mesh, rig)
    # A folder where the file should go: the rename fails, and the folder is left as it was.
    (tmp_path / "taken.glb").mkdir()
    (tmp_path / "taken.glb" / "keep.txt").write_text("mine")
    with pytest.raises(ExportError, match="cannot write"):
        export_gltf(tmp_path / "taken.glb", mesh, rig)
    assert (tmp_path / "taken.glb" / "keep.txt").read_text() == "mine"
    with pytest.raises(ExportError, match="no skin weights"):
        export_gltf(tmp_path / "y.glb", mesh, rig.with_weights(None))
    two_joints = np.tile(np.array([0, 0, 0, 1.0]), (1, 2, 1))
    with pytest.raises(ExportError, match="2 joints, the rig 3"):
        export_gltf(tmp_path / "y.glb", mesh, rig, [Clip("bad", 24, [0.0], two_joints,
                                                         np.zeros((1, 3)))])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["taken.glb"]


@pytest.mark.parametrize("where", ["everywhere", "front half"])
def test_corrective_shapes_give_the_exact_smoothed_result_in_any_reader(
        fox, tmp_path: Path, where: str) -> None:
    from geometry.deform import DeformSettings, Method, deform_precompute, deform_solve

    mesh, rig, clips = fox
    walk = next(c for c in clips if c.name == "Walk")
    region = None
    if where == "front half":  # smoothing limited to a region: the rest is plain skinning
        z = mesh.vertices[:, 2]
        region = (z > np.median(z)).astype(float)
    data = deform_precompute(mesh, rig, settings=DeformSettings(method=Method.TAUBIN_FULL),
                             region=region)
    baked = [0, walk.n_frames // 3, walk.n_frames - 1]
    exact = {i: deform_solve(data, walk.pose(i), with_normals=False).vertices for i in baked}
    out = tmp_path / "fox_corrected.glb"
    export_gltf(out, mesh, rig, [walk], morph_frames=list(exact.items()))
    report = validate(out, tmp_path)
    assert report["issues"]["numErrors"] == 0, report["issues"]["messages"][:5]
    assert report["issues"]["numWarnings"] == 0, report["issues"]["messages"][:5]
    # Our reader still reads the character and its clip (the shapes are extra).
    mesh2, rig2 = read_gltf_rig(out)
    assert mesh2.n_vertices == mesh.n_vertices and rig2.names == rig.names
    assert [c.name for c in read_gltf_animations(out, rig2)] == ["Walk"]

    # Evaluate the file with pygltflib and the glTF formulas: morph, then skin.
    f = GltfEval(out)
    assert len(f.prim.targets) == 3 and f.g.meshes[0].weights == [0.0, 0.0, 0.0]
    sparse = [f.g.accessors[t["POSITION"]].sparse for t in f.prim.targets]
    if region is None:
        assert all(s is None for s in sparse)  # every vertex moves: dense shapes
    else:  # only the smoothed half (and its seam) is stored
        assert all(s is not None and 0 < s.count < 0.75 * mesh.n_vertices for s in sparse)
    ((node, w_times, w_vals),) = f.channels("weights")
    assert node == rig.n_joints  # the mesh node
    w_vals = w_vals.reshape(len(w_times), -1)
    np.testing.assert_allclose(w_times, (walk.times - walk.times[0])[baked], atol=1e-6)
    diag = mesh.bbox_diagonal
    for s, k in enumerate(baked):
        got = f.vertices(k, w_vals[s])
        assert np.abs(got - exact[k]).max() < 1e-4 * diag  # float32 file, exact result
        plain = f.vertices(k)
        assert np.abs(plain - exact[k]).max() > 1e-3 * diag  # the shape is what corrects it


def test_corrective_shapes_need_samples_of_the_clip(tmp_path: Path) -> None:
    mesh, rig, clip = _tiny_character()
    good = mesh.vertices + 0.01
    with pytest.raises(ExportError, match="distinct samples"):
        export_gltf(tmp_path / "a.glb", mesh, rig, [clip], morph_frames=[(9, good)])
    with pytest.raises(ExportError, match="need an animation"):
        export_gltf(tmp_path / "a.glb", mesh, rig, [], morph_frames=[(0, good)])
    with pytest.raises(ExportError, match="finite vertex positions"):
        export_gltf(tmp_path / "a.glb", mesh, rig, [clip], morph_frames=[(0, good[:3])])
    assert not (tmp_path / "a.glb").exists()
