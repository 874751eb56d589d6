"""``dualpose skeleton`` and ``dualpose eval-rig``: outputs, figures, exit 2 on bad input."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from app.cli import main
from geometry.io.rignet import read_rignet, write_rignet
from geometry.mesh import TriMesh
from geometry.rig import Rig, frames_from_positions
from geometry.skeleton import NodeKind, skeleton_from_dict
from tests.geometry.test_skeleton_shapes import plus_mesh


def _write_obj(path: Path, mesh: TriMesh) -> Path:
    lines = [f"v {x:.9g} {y:.9g} {z:.9g}" for x, y, z in mesh.vertices]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in mesh.faces]
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.fixture(scope="module")
def plus_obj(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return _write_obj(tmp_path_factory.mktemp("plus") / "plus.obj", plus_mesh())


def test_skeleton_writes_json_and_rignet_and_prints_a_summary(
    plus_obj: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out, txt = tmp_path / "s.json", tmp_path / "s.txt"
    assert main(["skeleton", str(plus_obj), "-o", str(out), "--rig-txt", str(txt)]) == 0
    line = capsys.readouterr().out.strip()
    assert "\n" not in line
    assert "4 end, 1 joint" in line and "linkages" in line and " s " in line
    sk = skeleton_from_dict(json.loads(out.read_text()))
    assert np.sum(sk.kinds == NodeKind.END) == 4
    rig = read_rignet(txt)
    assert rig.roots.size == 1 and rig.n_joints >= sk.n_nodes


def test_eval_rig_prints_metrics_as_json(
    plus_obj: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "s.json"
    assert main(["skeleton", str(plus_obj), "-o", str(out)]) == 0
    gt_pos = np.array([[0, 0, 0], [1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0]], dtype=float)
    gt = tmp_path / "gt.txt"
    write_rignet(gt, Rig(tuple("cxXyY"), np.array([-1, 0, 0, 0, 0]), frames_from_positions(gt_pos)))
    capsys.readouterr()
    assert main(["eval-rig", str(out), str(gt), "--mesh", str(plus_obj), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    fig = report["skeleton"]
    assert set(fig) >= {"cd_j2j", "cd_j2b", "cd_b2b", "inside_fraction", "topology_is_tree"}
    assert fig["cd_b2b"] < 0.02 and fig["topology_end_points"] == 4
    assert fig["inside_fraction"] >= 0.95
    # the same against itself: zero
    assert main(["eval-rig", str(gt), str(gt), "--mesh", str(plus_obj)]) == 0
    assert "cd_b2b=0.0000" in capsys.readouterr().out


def test_bad_inputs_exit_2_with_one_line(
    plus_obj: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    x, y = np.meshgrid(np.linspace(0, 1, 8), np.linspace(0, 1, 8))
    v = np.column_stack([x.ravel(), y.ravel(), np.zeros(64)])
    i = np.arange(7)
    a = (i[:, None] * 8 + i[None, :]).ravel()
    f = np.vstack([np.column_stack([a, a + 1, a + 9]), np.column_stack([a, a + 9, a + 8])])
    flat = _write_obj(tmp_path / "flat.obj", TriMesh(v, f))
    empty = tmp_path / "empty.obj"
    empty.write_text("")
    bad_json = tmp_path / "bad.json"
    bad_json.write_text('{"format": "something else"}')
    cases = [
        ["skeleton", str(flat), "-o", str(tmp_path / "o.json")],
        ["skeleton", str(empty), "-o", str(tmp_path / "o.json")],
        ["skeleton", str(tmp_path / "missing.obj"), "-o", str(tmp_path / "o.json")],
        ["eval-rig", str(bad_json), str(bad_json), "--mesh", str(plus_obj)],
        ["eval-rig", str(plus_obj), str(plus_obj), "--mesh", str(plus_obj)],
    ]
    for argv in cases:
        capsys.readouterr()
        assert main(argv) == 2, argv
        err = capsys.readouterr().err.strip()
        assert err.startswith(f"dualpose {argv[0]}: error:") and "\n" not in err, err
    assert "flat" in _err_of(["skeleton", str(flat), "-o", str(tmp_path / "o.json")], capsys)


def _err_of(argv: list[str], capsys: pytest.CaptureFixture[str]) -> str:
    capsys.readouterr()
    main(argv)
    return capsys.readouterr().err


@pytest.mark.shared_data
def test_eval_rig_reads_gltf_skins(
    shared_data: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    mesh = shared_data / "meshes" / "m2m_fox.obj"
    out = tmp_path / "fox.json"
    assert main(["skeleton", str(mesh), "-o", str(out)]) == 0
    capsys.readouterr()
    glb = shared_data / "gltf" / "m2m_fox.glb"
    txt = shared_data / "rigs" / "m2m_fox_rig.txt"
    assert main(["eval-rig", str(out), str(glb), "--mesh", str(mesh), "--json"]) == 0
    from_glb = json.loads(capsys.readouterr().out)["skeleton"]
    assert main(["eval-rig", str(out), str(txt), "--mesh", str(mesh), "--json"]) == 0
    from_txt = json.loads(capsys.readouterr().out)["skeleton"]
    # the glb's skin and the RigNet conversion of it are the same rig
    assert from_glb["cd_b2b"] == pytest.approx(from_txt["cd_b2b"], abs=1e-4)
    assert from_txt["cd_b2b"] < 0.035
