"""`dualpose rig`: a RigNet rig with valid weights; eval-rig scores its skin; clear errors."""

from __future__ import annotations

import json

import numpy as np
import pytest

from app.cli import main
from geometry.io.meshio import load_mesh
from geometry.io.rignet import read_rignet

pytestmark = pytest.mark.shared_data


@pytest.mark.parametrize("method", ["domain", "heat"])
def test_rig_on_the_gt_skeleton_writes_valid_weights(shared_data, tmp_path, capsys, method) -> None:
    mesh_path = shared_data / "meshes" / "m2m_fox.obj"
    gt_path = shared_data / "rigs" / "m2m_fox_rig.txt"
    out = tmp_path / "fox.txt"
    argv = [
        "rig",
        str(mesh_path),
        "-o",
        str(out),
        "--skeleton",
        str(gt_path),
        "--method",
        method,
        "--max-influences",
        "3",
    ]
    assert main(argv) == 0
    assert "separate parts" in capsys.readouterr().out
    mesh = load_mesh(mesh_path)
    rig = read_rignet(out, n_vertices=mesh.n_vertices)
    gt = read_rignet(gt_path, n_vertices=mesh.n_vertices)
    assert rig.names == gt.names
    w = rig.weights
    assert np.diff(w.indptr).min() >= 1 and np.diff(w.indptr).max() <= 3
    assert np.abs(np.asarray(w.sum(axis=1)).ravel() - 1).max() < 1e-5  # 6 digits in the file
    # The root on the floor carries no weight in the GT, so it gets none here either.
    assert w[:, [rig.index("root")]].nnz == 0

    assert main(["eval-rig", str(out), str(gt_path), "--mesh", str(mesh_path), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["skin"]["precision"] >= 0.7 and report["skin"]["recall"] >= 0.6
    assert report["skin"]["joint_mapping"] == 1.0


def test_rig_errors_exit_2_with_a_message(shared_data, tmp_path, capsys) -> None:
    mesh_path = shared_data / "meshes" / "m2m_fox.obj"
    out = tmp_path / "x.txt"
    assert main(["rig", str(mesh_path), "-o", str(out), "--max-influences", "0"]) == 2
    assert "--max-influences" in capsys.readouterr().err
    far = tmp_path / "far.txt"
    far.write_text("joints a 100 100 100\njoints b 101 100 100\nroot a\nhier a b\n")
    assert main(["rig", str(mesh_path), "-o", str(out), "--skeleton", str(far)]) == 2
    assert "outside the mesh" in capsys.readouterr().err
    assert not out.exists()


def test_eval_rig_scores_a_rig_the_same_with_and_without_its_weights(
    shared_data, tmp_path, capsys
) -> None:
    """A rig made by ``dualpose rig`` has weightless tips; they are still its bones."""
    mesh_path = shared_data / "meshes" / "m2m_fox.obj"
    gt_path = shared_data / "rigs" / "m2m_fox_rig.txt"
    weighted = tmp_path / "fox.txt"
    assert main(["rig", str(mesh_path), "-o", str(weighted)]) == 0
    mesh = load_mesh(mesh_path)
    rig = read_rignet(weighted, n_vertices=mesh.n_vertices)
    col = np.asarray(rig.weights.sum(axis=0)).ravel()
    assert np.any(col == 0)  # the case: joints without weight (the limbs' tips)
    bare = tmp_path / "fox_bare.txt"
    lines = weighted.read_text().splitlines()
    bare.write_text("\n".join(ln for ln in lines if not ln.startswith("skin")) + "\n")
    scores = []
    for pred in (weighted, bare):
        capsys.readouterr()
        assert main(["eval-rig", str(pred), str(gt_path), "--mesh", str(mesh_path), "--json"]) == 0
        scores.append(json.loads(capsys.readouterr().out)["skeleton"])
    for key in ("cd_j2j", "cd_j2b", "cd_b2b", "pred_joints"):
        assert scores[0][key] == pytest.approx(scores[1][key], abs=1e-12), key
    assert scores[0]["pred_joints"] == rig.n_joints
