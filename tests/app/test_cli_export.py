"""``dualpose export``: projects with keys, bare meshes rigged automatically, clear errors."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pygltflib
import pytest

from app.cli import main
from app.core.export import document_clips
from app.document.project_io import save_project
from geometry.animation import pose_at
from geometry.io.gltf_skin import read_gltf_animations, read_gltf_rig
from geometry.io.meshio import load_mesh
from tests.app.test_project_actions import three_actions
from tests.app.test_project_io import make_state
from tests.geometry.gltf_eval import dense_accessor
from tests.geometry.test_gltf_export import validate
from tests.rigs import posed_lbs


def test_project_exports_rig_and_keys(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    state = make_state()
    proj = save_project(tmp_path / "walk.dualpose", state)
    out = tmp_path / "walk.glb"
    assert main(["export", str(proj), "-o", str(out)]) == 0
    assert "3 joints, 1 clip (48 frames)" in capsys.readouterr().out
    assert validate(out, tmp_path)["issues"]["numErrors"] == 0
    mesh, rig = read_gltf_rig(out)
    (clip,) = read_gltf_animations(out, rig)
    tl = state.timeline
    assert clip.n_frames == tl.end - tl.start + 1 and clip.fps == tl.fps
    frames = [f for f, _ in state.keys]
    poses = [k.pose for _, k in state.keys]
    easings = [k.easing for _, k in state.keys]
    diag = state.mesh.bbox_diagonal
    for f in (1, 12, 20, 30, 40):  # keys and in-betweens, as the timeline shows them
        want = posed_lbs(state.mesh.vertices, state.rig, pose_at(frames, poses, easings, f))
        got = posed_lbs(mesh.vertices, rig, clip.pose(f - tl.start))
        assert np.abs(got - want).max() < 1e-5 * diag


def test_bare_mesh_is_rigged_automatically(shared_data: Path, tmp_path: Path) -> None:
    src = shared_data / "meshes" / "m2m_fox.obj"
    out = tmp_path / "fox.gltf"
    assert main(["export", str(src), "-o", str(out)]) == 0
    assert validate(out, tmp_path)["issues"]["numErrors"] == 0
    mesh, rig = read_gltf_rig(out)
    np.testing.assert_allclose(mesh.vertices, load_mesh(src).vertices, atol=1e-5)
    assert rig.n_joints > 10
    np.testing.assert_allclose(np.asarray(rig.weights.sum(axis=1)).ravel(), 1.0, atol=1e-6)
    assert read_gltf_animations(out, rig) == []  # the rest pose only


def test_single_joint_fallback(shared_data: Path, tmp_path: Path) -> None:
    out = tmp_path / "spot.glb"
    assert main(["export", str(shared_data / "meshes" / "spot.obj"), "-o", str(out),
                 "--rig", "none"]) == 0
    mesh, rig = read_gltf_rig(out)
    assert rig.n_joints == 1 and rig.weights.shape == (mesh.n_vertices, 1)


@pytest.mark.parametrize(
    ("output", "message"),
    [("x.fbx", "must end in .glb or .gltf"), ("missing/x.glb", "does not exist")],
)
def test_bad_output_is_a_clear_error(tmp_path: Path, capsys: pytest.CaptureFixture,
                                     output: str, message: str) -> None:
    proj = save_project(tmp_path / "p.dualpose", make_state())
    assert main(["export", str(proj), "-o", str(tmp_path / output)]) == 2
    assert message in capsys.readouterr().err


def test_corrupt_project_is_a_clear_error(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    bad = tmp_path / "bad.dualpose"
    bad.write_bytes(b"PK\x03\x04 not really")
    assert main(["export", str(bad), "-o", str(tmp_path / "x.glb")]) == 2
    err = capsys.readouterr().err
    assert "dualpose export: error:" in err and "bad.dualpose" in err
    assert not (tmp_path / "x.glb").exists()


def test_rigged_gltf_keeps_its_skin_and_clips(shared_data: Path, tmp_path: Path) -> None:
    src = shared_data / "gltf" / "m2m_bird.glb"
    out = tmp_path / "bird.glb"
    assert main(["export", str(src), "-o", str(out)]) == 0
    report = validate(out, tmp_path)
    assert report["issues"]["numErrors"] == 0
    mesh0, rig0 = read_gltf_rig(src)
    mesh, rig = read_gltf_rig(out)
    assert rig.names == rig0.names and rig.n_joints == 55
    clips0 = {c.name: c for c in read_gltf_animations(src, rig0)}
    clips = {c.name: c for c in read_gltf_animations(out, rig)}
    assert {k: c.n_frames for k, c in clips.items()} == {k: c.n_frames for k, c in clips0.items()}
    f = clips["Flap"].n_frames // 2
    a = posed_lbs(mesh0.vertices, rig0, clips0["Flap"].pose(f))
    b = posed_lbs(mesh.vertices, rig, clips["Flap"].pose(f))
    assert np.abs(a - b).max() < 1e-5 * mesh0.bbox_diagonal


def test_corrective_shapes_bake_the_projects_smoothing(tmp_path: Path,
                                                      capsys: pytest.CaptureFixture) -> None:
    import dataclasses

    from app.core.pipeline import prepare_state
    from geometry.deform import deform_solve
    from tests.geometry.gltf_eval import GltfEval

    state = make_state()
    proj = save_project(tmp_path / "tube.dualpose", state)
    out = tmp_path / "tube.glb"
    assert main(["export", str(proj), "-o", str(out), "--corrective", "--method",
                 "TAUBIN_FULL"]) == 0
    assert "(48 frames, 3 corrective shapes)" in capsys.readouterr().out
    assert validate(out, tmp_path)["issues"]["numErrors"] == 0
    f = GltfEval(out)
    ((_, times, weights),) = f.channels("weights")
    keys = [k for k, _ in state.keys]  # 1, 12, 30 in the range 1..48
    np.testing.assert_allclose(times, (np.array(keys) - 1) / state.timeline.fps, atol=1e-6)
    smooth = prepare_state(dataclasses.replace(
        state, smoothing=dataclasses.replace(state.smoothing, method="TAUBIN_FULL")))
    diag = state.mesh.bbox_diagonal
    for s, (frame, key) in enumerate(state.keys):
        exact = deform_solve(smooth.data, key.pose, with_normals=False).vertices
        got = f.vertices(frame - 1, weights.reshape(len(keys), -1)[s])
        assert np.abs(got - exact).max() < 1e-4 * diag
        assert np.abs(f.vertices(frame - 1) - exact).max() > 1e-3 * diag  # plain LBS is off


def test_corrective_shapes_need_a_project_and_a_smoothing(shared_data: Path, tmp_path: Path,
                                                         capsys: pytest.CaptureFixture) -> None:
    proj = save_project(tmp_path / "tube.dualpose", make_state())
    out = tmp_path / "x.glb"
    assert main(["export", str(proj), "-o", str(out), "--corrective", "--method", "LBS"]) == 2
    assert "no smoothing to bake" in capsys.readouterr().err
    mesh = shared_data / "meshes" / "m2m_fox.obj"
    assert main(["export", str(mesh), "-o", str(out), "--corrective"]) == 2
    assert "--corrective needs a project" in capsys.readouterr().err
    assert not out.exists()


def test_every_action_is_an_animation(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    """A project with three actions (one with a shaped timing curve, one moving its root)
    exports a .glb of three animations that the validator accepts and that reads back, through
    our reader and pygltflib, with the same key times and values."""
    state = three_actions()
    proj = save_project(tmp_path / "acts.dualpose", state)
    out = tmp_path / "acts.glb"
    assert main(["export", str(proj), "-o", str(out)]) == 0
    assert "3 clips (48 frames)" in capsys.readouterr().out
    report = validate(out, tmp_path)
    assert report["issues"]["numErrors"] == 0, report["issues"]["messages"][:5]
    want = document_clips(state)
    assert [c.name for c in want] == ["Walk", "Idle", "Run"]
    assert [c.n_frames for c in want] == [48, 40, 16]
    _, rig = read_gltf_rig(out)
    got = read_gltf_animations(out, rig, fps=state.timeline.fps)
    assert [c.name for c in got] == ["Walk", "Idle", "Run"]
    for w, g in zip(want, got, strict=True):
        assert np.allclose(g.times, w.times, atol=1e-6, rtol=0)
        dots = np.abs(np.sum(g.rotations * w.rotations, axis=-1))  # q and -q: one rotation
        assert np.all(dots > 1 - 1e-6)
        assert np.allclose(g.translations, w.translations, atol=1e-6, rtol=0)
    # pygltflib: the animations' names, and each one's root translation channel's samples
    gltf = pygltflib.GLTF2().load(str(out))
    assert [a.name for a in gltf.animations] == ["Walk", "Idle", "Run"]
    root = next(i for i, n in enumerate(gltf.nodes) if n.name == "root")
    for anim, w in zip(gltf.animations, want, strict=True):
        ch = next(c for c in anim.channels
                  if c.target.node == root and c.target.path == "translation")
        sampler = anim.samplers[ch.sampler]
        times = dense_accessor(gltf, sampler.input)
        values = dense_accessor(gltf, sampler.output)
        assert np.allclose(times.reshape(-1), w.times, atol=1e-6, rtol=0)
        rest = np.array(gltf.nodes[root].translation)
        assert np.allclose(values - rest, w.translations, atol=1e-6, rtol=0)
