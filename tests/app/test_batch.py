"""``dualpose batch`` / :func:`app.core.batch.rig_library` on a local Dask cluster of processes.

Tiny meshes of ../shared/data (about a thousand vertices each) and broken ones made here: a
corrupt file, a flat square whose skeleton extraction raises.  A worker is SIGKILLed while it
rigs a mesh, and a batch run as ``dualpose batch`` is interrupted and resumed.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import distributed
import numpy as np
import pytest

from app.cli.eval_rig import BLOCKS, Inputs, load_rig_like
from app.core.batch import MANIFEST, BatchOptions, read_manifest, rig_library, summary_table
from geometry.io.gltf_skin import read_gltf_rig
from geometry.io.meshio import load_mesh
from geometry.io.rignet import read_rignet

REPO = Path(__file__).resolve().parents[2]
GOOD = ("m2m_bird", "panda3d_panda", "blub_fish_low")
pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def cluster() -> Iterator[distributed.LocalCluster]:
    """Two worker processes of one thread, as ``dualpose batch --workers 2`` starts."""
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  memory_limit="2GiB", dashboard_address=None) as c:
        yield c


@pytest.fixture
def library(tmp_path: Path, shared_data: Path) -> Path:
    src = tmp_path / "src"
    src.mkdir()
    for name in GOOD:
        shutil.copy(shared_data / "meshes" / f"{name}.obj", src)
    return src


def _temporaries(folder: Path) -> list[Path]:
    return [p for p in folder.rglob(".*") if ".tmp" in p.name]


def _manifest_lines(out: Path) -> list[dict]:
    return [json.loads(line) for line in (out / MANIFEST).read_text().splitlines()]


def test_rows_hold_real_counts_and_metrics_and_bad_meshes_fail_alone(
        cluster: distributed.LocalCluster, library: Path, tmp_path: Path,
        shared_data: Path) -> None:
    (library / "corrupt.obj").write_bytes(b"v 0 0\nf 1 2 3\n\x00\xff garbage")
    (library / "flat.obj").write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3\nf 1 3 4\n")
    out = tmp_path / "out"
    rows = rig_library(library, out, scheduler=cluster.scheduler_address,
                       options=BatchOptions(ground_truth=str(shared_data / "rigs")))
    by = {r["mesh"]: r for r in rows}
    assert sorted(by) == sorted([f"{n}.obj" for n in GOOD] + ["corrupt.obj", "flat.obj"])
    # the manifest holds the same rows, one whole JSON line each, one per mesh
    assert {r["mesh"]: r for r in _manifest_lines(out)} == by
    assert by["corrupt.obj"]["status"] == "failed" and by["corrupt.obj"]["stage"] == "load"
    assert "corrupt.obj" in by["corrupt.obj"]["error"]
    assert by["flat.obj"]["status"] == "failed" and by["flat.obj"]["stage"] == "skeleton"
    assert by["flat.obj"]["error"] == ("the mesh has only 2 triangle(s): a skeleton needs a "
                                       "solid shape")
    assert (by["flat.obj"]["vertices"], by["flat.obj"]["faces"]) == (4, 2)
    assert not (out / "flat.glb").exists() and not (out / "corrupt_rig.txt").exists()
    for name in GOOD:
        row = by[f"{name}.obj"]
        assert row["status"] == "ok", row
        mesh = load_mesh(library / f"{name}.obj")
        assert (row["vertices"], row["faces"]) == (mesh.n_vertices, mesh.n_faces)
        rig = read_rignet(row["outputs"]["txt"], n_vertices=mesh.n_vertices)
        assert row["joints"] == rig.n_joints > 5
        glb_mesh, glb_rig = read_gltf_rig(row["outputs"]["glb"])
        assert glb_mesh.n_vertices == mesh.n_vertices and glb_rig.n_joints == rig.n_joints
        times = row["times"]
        assert set(times) == {"load", "validate", "skeleton", "bind", "write", "total"} | (
            {"evaluate"} if row["ground_truth"] else set())
        assert all(t > 0 for t in times.values()) and times["total"] >= times["skeleton"]
        assert 0 < row["cpu_seconds"] < 2 * times["total"] + 1
        assert row["validation"]["n_components"] >= 1
    # a ground truth only for the bird and the panda; the figures are eval-rig's, recomputed
    # here from the written rig (8 digits in the RigNet text)
    assert by["blub_fish_low.obj"]["metrics"] is None
    for name in ("m2m_bird", "panda3d_panda"):
        row = by[f"{name}.obj"]
        mesh = load_mesh(library / f"{name}.obj")
        inp = Inputs(read_rignet(row["outputs"]["txt"], n_vertices=mesh.n_vertices),
                     load_rig_like(shared_data / "rigs" / f"{name}_rig.txt",
                                   n_vertices=mesh.n_vertices), mesh)
        want = {k: block(inp) for k, block in BLOCKS.items()}
        for block in ("skeleton", "skin"):
            for key in ("cd_j2j", "cd_j2b", "cd_b2b") if block == "skeleton" else (
                    "precision", "recall"):
                got = row["metrics"][block][key]
                assert isinstance(got, float) and 0 < got < 1
                assert got == pytest.approx(want[block][key], rel=1e-5)
    table = summary_table(rows)
    assert "3 of 5 meshes rigged, 2 failed" in table
    assert f"{by['m2m_bird.obj']['metrics']['skeleton']['cd_j2j']:.4f}" in table
    assert not _temporaries(out)


def test_a_worker_killed_mid_task_has_its_mesh_rigged_elsewhere(
        cluster: distributed.LocalCluster, library: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    killed: list[int] = []

    def kill_the_birds_worker() -> None:
        with distributed.Client(cluster.scheduler_address) as watcher:
            deadline = time.monotonic() + 60
            while time.monotonic() < deadline:
                for addr, keys in watcher.processing().items():
                    if any(str(k).startswith("rig-m2m_bird.obj-") for k in keys):
                        time.sleep(0.3)  # into its work (skeleton extraction takes seconds)
                        pid = watcher.run(os.getpid, workers=[addr])[addr]
                        os.kill(pid, signal.SIGKILL)
                        killed.append(pid)
                        return
                time.sleep(0.05)

    watcher = threading.Thread(target=kill_the_birds_worker)
    watcher.start()
    rows = rig_library(library, out, scheduler=cluster.scheduler_address,
                       options=BatchOptions(export="glb"))
    watcher.join()
    assert len(killed) == 1
    by = {r["mesh"]: r for r in rows}
    assert all(r["status"] == "ok" for r in rows), rows
    bird = by["m2m_bird.obj"]
    assert int(bird["worker"].rsplit(":", 1)[1]) != killed[0]
    assert len(_manifest_lines(out)) == len(GOOD)  # one row each, the retried one included
    mesh, rig = read_gltf_rig(out / "m2m_bird.glb")
    assert mesh.n_vertices == bird["vertices"] and rig.n_joints == bird["joints"]
    assert not _temporaries(out)
    assert sorted(p.name for p in out.iterdir()) == sorted(
        [MANIFEST] + [f"{n}.glb" for n in GOOD])


def test_an_interrupted_batch_resumes_without_rigging_anything_twice(
        cluster: distributed.LocalCluster, library: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(REPO), *sys.path[1:]])}
    proc = subprocess.Popen(
        [sys.executable, "-m", "app", "batch", str(library), "-o", str(out), "--workers", "1",
         "--export", "txt", "--no-progress"],
        cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
        start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and not (
                (out / MANIFEST).is_file() and (out / MANIFEST).read_text().count("\n") >= 1):
            assert proc.poll() is None, proc.communicate()
            time.sleep(0.05)
        os.killpg(proc.pid, signal.SIGINT)  # Ctrl-C in the terminal
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert proc.returncode == 130, err
    first = read_manifest(out / MANIFEST)
    assert 1 <= len(first) < len(GOOD) and all(r["status"] == "ok" for r in first.values())
    stamps = {k: Path(r["outputs"]["txt"]).stat().st_mtime_ns for k, r in first.items()}

    rows = rig_library(library, out, scheduler=cluster.scheduler_address,
                       options=BatchOptions(export="txt"), resume=True)
    assert [r["status"] for r in rows] == ["ok"] * len(GOOD)
    for key, row in first.items():  # kept as it was, not rigged again
        assert {r["mesh"]: r for r in rows}[key] == row
        assert Path(row["outputs"]["txt"]).stat().st_mtime_ns == stamps[key]
    lines = _manifest_lines(out)
    assert sorted(r["mesh"] for r in lines) == sorted(f"{n}.obj" for n in GOOD)
    assert not _temporaries(out)
    for row in rows:
        rig = read_rignet(row["outputs"]["txt"], n_vertices=row["vertices"])
        assert rig.n_joints == row["joints"]
        assert np.allclose(np.asarray(rig.weights.sum(axis=1)).ravel(), 1.0, atol=1e-6)


def test_command_line_runs_a_local_cluster_and_prints_the_summary(
        library: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from app.cli import main

    for p in list(library.iterdir())[1:]:
        p.unlink()
    (library / "corrupt.obj").write_text("v 1 2\n")
    out = tmp_path / "out"
    code = main(["batch", str(library), "-o", str(out), "--workers", "1", "--export", "txt",
                 "--memory-limit", "1.5GiB", "--no-progress", "--dashboard-address", ":0"])
    assert code == 1  # one mesh failed
    rows = _manifest_lines(out)
    assert sorted(r["status"] for r in rows) == ["failed", "ok"]
    printed = capsys.readouterr()
    assert "1 worker, memory limit 1.5 GiB each; dashboard http://" in printed.err
    assert printed.out.splitlines()[-1] == "1 of 2 meshes rigged, 1 failed"
    ok = next(r for r in rows if r["status"] == "ok")
    assert f"{ok['mesh']}  ok" in printed.out and str(ok["vertices"]) in printed.out


def test_repair_rigs_the_repaired_mesh_and_keeps_the_report_of_the_file(
        cluster: distributed.LocalCluster, library: Path, tmp_path: Path) -> None:
    for p in library.iterdir():
        if p.name != "blub_fish_low.obj":
            p.unlink()
    mesh = library / "blub_fish_low.obj"
    mesh.write_text(mesh.read_text() + "v 9 9 9\n")  # a vertex of no face
    n = load_mesh(mesh).n_vertices
    [row] = rig_library(library, tmp_path / "out", scheduler=cluster.scheduler_address,
                        options=BatchOptions(repair=True, export="txt"))
    assert row["status"] == "ok" and set(row["times"]) >= {"validate", "repair"}
    assert "1 vertex belongs to no face: repair drops them." in row["validation"]["problems"]
    assert row["repairs"] == ["dropped 1 unreferenced vertex"]
    assert row["vertices"] == n - 1
    rig = read_rignet(row["outputs"]["txt"], n_vertices=n - 1)
    assert rig.weights.shape == (n - 1, row["joints"])


def test_a_scheduler_address_that_is_none_is_one_error_line(library: Path,
                                                           tmp_path: Path) -> None:
    from geometry.errors import DualPoseError

    with pytest.raises(DualPoseError, match=r"^cannot reach the Dask scheduler nonsense: "
                       r"ValueError: missing port number"):
        rig_library(library, tmp_path / "out", scheduler="nonsense")


@pytest.mark.parametrize(("extra", "message"), [
    (["--memory-limit", "lots"], "--memory-limit 'lots' is not a size"),
    (["--workers", "0"], "--workers must be at least 1"),
    (["--scheduler", "tcp://127.0.0.1:8786", "--workers", "2"], "are for a local cluster"),
])
def test_bad_options_are_one_line_before_any_work(
        library: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str], extra: list[str],
        message: str) -> None:
    from app.cli import main

    assert main(["batch", str(library), "-o", str(tmp_path / "out"), *extra]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("dualpose batch: error: ") and message in err[0]
    assert not (tmp_path / "out").exists()
