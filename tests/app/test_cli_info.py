"""``dualpose info``: JSON on every shared mesh, one-line errors (exit 2) on bad files."""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from app.cli import info, main
from geometry.io.meshio import load_mesh
from tests.conftest import REPO
from tests.geometry.data.mesh_sources import read_mesh_table

COUNT_KEYS = (
    "n_vertices", "n_faces", "n_edges", "n_components", "component_sizes", "n_boundary_edges",
    "n_holes", "n_nonmanifold_edges", "n_nonmanifold_vertices", "n_degenerate_faces",
    "n_duplicate_faces", "n_duplicate_vertices", "n_nonfinite_vertices", "bbox_min", "bbox_max",
    "bbox_diagonal", "watertight", "consistently_oriented", "outward", "genus", "surface_area",
    "volume", "problems",
)


def run_info(*args: str | Path) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    return subprocess.run(
        [sys.executable, "-m", "app", "info", *map(str, args)],
        capture_output=True, text=True, cwd=REPO, env=env, timeout=120,
    )


def check_report(path: Path, data: dict, facts) -> None:
    for key in COUNT_KEYS:
        assert key in data, (path.name, key)
    assert data["n_vertices"] == facts.n_vertices and data["n_faces"] == facts.n_faces
    assert data["n_components"] == facts.n_components, path.name
    assert data["watertight"] == facts.watertight, path.name
    assert data["consistently_oriented"] == facts.consistent_winding, path.name
    assert sum(data["component_sizes"]) == data["n_faces"]
    assert data["file"] == str(path) and data["bytes"] == path.stat().st_size
    # the counts describe the file: vertex count and box from an independent reading
    lines = path.read_text().splitlines()
    assert data["n_vertices"] == sum(1 for line in lines if line.startswith("v "))
    assert data["n_faces"] == sum(1 for line in lines if line.startswith("f "))
    mesh = load_mesh(path)
    np.testing.assert_allclose(data["bbox_min"], mesh.vertices.min(axis=0))
    assert isinstance(data["repairs_on_open"], list)


def test_json_for_every_shared_mesh_in_one_interpreter(shared_data):
    table = read_mesh_table(shared_data)
    files = sorted((shared_data / "meshes").glob("*.obj"))
    assert len(files) == len(table)
    proc = run_info(*files, "--json")
    assert proc.returncode == 0, proc.stderr
    reports = json.loads(proc.stdout)
    assert [r["file"] for r in reports] == [str(p) for p in files]
    for path, data in zip(files, reports):
        check_report(path, data, table[path.name])


def test_json_for_one_mesh(shared_data):
    name = "scorpion_100k.obj"  # the largest
    path = shared_data / "meshes" / name
    proc = run_info(path, "--json")
    assert proc.returncode == 0, proc.stderr
    check_report(path, json.loads(proc.stdout), read_mesh_table(shared_data)[name])


def test_several_files_with_a_bad_one_exit_2(shared_data, tmp_path, capsys):
    bad = tmp_path / "bad.stl"
    bad.write_bytes(b"solid x\nfacet normal 0 0 1\n")
    good = shared_data / "meshes" / "ant_vtk.obj"
    assert main(["info", str(good), str(bad), "--json"]) == 2
    out, err = capsys.readouterr()
    assert [r["file"] for r in json.loads(out)] == [str(good)]
    assert err.count("\n") == 1 and "bad.stl" in err


def test_table_output_lists_problems(shared_data, capsys):
    assert main(["info", str(shared_data / "meshes" / "m2m_human_male.obj")]) == 0
    out = capsys.readouterr().out
    assert "boundary edges         26" in out
    assert "Problems:" in out and "not closed" in out and "Repairs on open: filled" in out


@pytest.mark.parametrize("kind", ["truncated", "random"])
def test_unreadable_file_exits_2_with_one_line(tmp_path, shared_data, kind):
    if kind == "truncated":
        data = (shared_data / "meshes" / "spot.obj").read_bytes()
        data = data[: int(len(data) * 0.8)]
        data = data if not data.endswith(b"\n") else data[:-3]
        path = tmp_path / "cut.obj"
    else:
        data = np.random.default_rng(0).integers(0, 256, 20000, dtype=np.uint8).tobytes()
        path = tmp_path / "noise.obj"
    path.write_bytes(data)
    proc = run_info(path, "--json")
    assert proc.returncode == 2
    assert proc.stdout == ""
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert "Traceback" not in proc.stderr
    assert lines[0].startswith("dualpose info: error: ") and path.name in lines[0]
    assert ("truncated" if kind == "truncated" else "binary data") in lines[0]


def test_missing_file_exits_2(tmp_path, capsys):
    assert main(["info", str(tmp_path / "nope.ply")]) == 2
    err = capsys.readouterr().err
    assert "nope.ply: no such file" in err and len(err.strip().splitlines()) == 1


def test_collect_and_table_in_process(tmp_path, capsys):
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], dtype=float)
    f = np.array([[0, 2, 1], [0, 1, 3], [1, 2, 3], [0, 3, 2]])
    p = tmp_path / "tet.obj"
    p.write_text("".join(f"v {a} {b} {c}\n" for a, b, c in v)
                 + "".join(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in f))
    assert info.run(argparse.Namespace(mesh=[str(p)], json=False, no_repair_preview=False)) == 0
    out = capsys.readouterr().out
    assert "No problems found." in out and "genus                  0" in out
    data = info.collect(Path(p))
    assert data["volume"] == pytest.approx(1 / 6) and data["repairs_on_open"] == []
