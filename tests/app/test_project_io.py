"""Project files: identical round trip, atomic save that survives SIGKILL, clear errors."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
import zipfile
from dataclasses import fields, replace
from pathlib import Path

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.spatial.transform import Rotation

from app.document.document import DocumentState, KeyPose, SmoothingSettings, Timeline
from app.document.project_io import (
    STORED_FIELDS,
    ProjectError,
    discard_recovery,
    find_recovery,
    load_project,
    recovery_path,
    save_project,
    save_recovery,
    states_equal,
)
from geometry.deform import Method
from geometry.mesh import TriMesh
from geometry.orientation import Orientation, detect_orientation
from geometry.repair import RepairRecord
from geometry.rig import Pose, Rig
from geometry.skeleton import Skeleton
from geometry.skeleton.graph import Linkage, NodeKind
from geometry.validate import validate_mesh

REPO = Path(__file__).resolve().parents[2]


def make_state(n_grid: int = 6, seed: int = 0) -> DocumentState:
    rng = np.random.default_rng(seed)
    # A closed box-ish grid mesh: a cylinder of n_grid rings.
    ring = 8
    ang = np.linspace(0, 2 * np.pi, ring, endpoint=False)
    verts = np.concatenate([np.c_[np.cos(ang), np.full(ring, y), np.sin(ang)]
                            for y in np.linspace(0, 3, n_grid)])
    faces = []
    for k in range(n_grid - 1):
        for i in range(ring):
            a, b = k * ring + i, k * ring + (i + 1) % ring
            faces += [[a, b + ring, b], [a, a + ring, b + ring]]
    mesh = TriMesh(verts + rng.normal(scale=1e-3, size=verts.shape), np.array(faces), "tube")
    n = mesh.n_vertices
    nodes = np.array([[0, 0, 0], [0, 1.5, 0], [0, 3, 0.0]])
    links = (Linkage(0, 1, np.linspace(nodes[0], nodes[1], 5)),
             Linkage(1, 2, np.linspace(nodes[1], nodes[2], 4)))
    skel = Skeleton(nodes, np.array([NodeKind.END, NodeKind.CONNECTION, NodeKind.END]), links, 1,
                    (np.arange(n) >= n // 2).astype(np.int64), rng.random(n) / 3.0,
                    ("made for a test",))
    frames = np.tile(np.eye(4), (3, 1, 1))
    frames[:, :3, :3] = Rotation.random(3, random_state=rng).as_matrix()
    frames[:, :3, 3] = nodes
    dense = rng.random((n, 3)) * (rng.random((n, 3)) > 0.3)
    dense[:, 0] += 0.01
    rig = Rig(("root", "mid", "tip"), np.array([-1, 0, 1]), frames,
              sp.csr_array(dense / dense.sum(axis=1, keepdims=True)))

    def pose() -> Pose:
        return Pose(Rotation.random(3, random_state=rng).as_quat(), rng.normal(size=3))

    return DocumentState(
        source_path=Path("/data/tube.obj"), mesh=mesh, report=validate_mesh(mesh),
        repairs=(RepairRecord("weld", 12, "welded 12 duplicate vertices"),),
        skeleton=skel, rig=rig, pose=pose(),
        keys=((1, KeyPose(pose(), "SINE_IN_OUT")), (12, KeyPose(pose(), "LINEAR")),
              (30, KeyPose(pose(), "CUBIC_OUT"))),
        timeline=Timeline(start=1, end=48, fps=30.0, current=7, loop=False),
        smoothing=SmoothingSettings(method="DUAL_RESOLUTION", iterations=4, lam=0.6, mu=-0.63,
                                    coarse_fraction=0.1, rebuild="displacement",
                                    keep_volume=False),
        view=((1.0, 2.0, 3.5), (0.0, 1.5, 0.0), (0.0, 1.0, 0.0)),
        orientation=Orientation("-x", "+y"),
    )


def test_every_document_field_is_stored() -> None:
    assert {f.name for f in fields(DocumentState)} == set(STORED_FIELDS)


def test_round_trip_is_identical(tmp_path: Path) -> None:
    state = make_state()
    out = save_project(tmp_path / "a", state)
    assert out.name == "a.dualpose"
    back = load_project(out)
    assert states_equal(state, back)
    # Spot checks that states_equal really looks at the content.
    assert back.report == state.report and back.repairs == state.repairs
    assert back.keys[2][1].easing == "CUBIC_OUT" and back.timeline == state.timeline
    assert back.skeleton.notes == ("made for a test",)
    assert not states_equal(state, replace(state, view=((0, 0, 0.0),) * 3))
    assert not states_equal(state, replace(state, keys=state.keys[:2]))
    moved = state.mesh.vertices.copy()
    moved[0, 0] += 1e-12
    assert not states_equal(state, replace(state, mesh=state.mesh.with_vertices(moved)))
    # No pickle anywhere: every array loads with allow_pickle=False (load_project did), and
    # the manifest is plain JSON with the format and version.
    with zipfile.ZipFile(out) as zf:
        m = json.loads(zf.read("manifest.json"))
        assert m["format"] == "dualpose-project" and m["version"] == 5
        assert all(n == "manifest.json" or n.endswith(".npy") for n in zf.namelist())


def test_empty_state_round_trip(tmp_path: Path) -> None:
    state = DocumentState()
    back = load_project(save_project(tmp_path / "e.dualpose", state))
    assert states_equal(state, back) and back.mesh is None and back.keys == ()


def _rewrite(src: Path, dst: Path, *, manifest=None, drop: str | None = None,
             replace_member: tuple[str, bytes] | None = None) -> Path:
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for item in zin.namelist():
            if item == drop:
                continue
            data = zin.read(item)
            if item == "manifest.json" and manifest is not None:
                m = json.loads(data)
                manifest(m)
                data = json.dumps(m).encode()
            if replace_member and item == replace_member[0]:
                data = replace_member[1]
            zout.writestr(item, data)
    return dst


def _npy(a: np.ndarray) -> bytes:
    import io

    buf = io.BytesIO()
    np.save(buf, a)
    return buf.getvalue()


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (dict(manifest=lambda m: m.update(version=99)), "newer DualPose"),
        (dict(manifest=lambda m: m.update(format="other")), "not a DualPose project"),
        (dict(manifest=lambda m: m["keys"].update(easings=["SINE_IN_OUT", "BOUNCE", "LINEAR"])),
         "unknown easing 'BOUNCE'"),
        (dict(manifest=lambda m: m["keys"].update(frames=[1, 30, 12])), "sorted"),
        (dict(manifest=lambda m: m["rig"].update(names=["a", "b"])), "rig parents"),
        (dict(manifest=lambda m: m["timeline"].update(fps="fast")), "timeline.fps"),
        (dict(manifest=lambda m: m["smoothing"].update(rebuild="morph")),
         "'smoothing.rebuild' must be one of correction, displacement, got 'morph'"),
        (dict(manifest=lambda m: m.update(view=[[0, 0], [0, 0, 0], [0, 1, 0]])), "view"),
        (dict(manifest=lambda m: m["orientation"].update(forward="+x")), "cannot face"),
        (dict(manifest=lambda m: m.update(orientation="z up")), "orientation"),
        (dict(manifest=lambda m: m["rig"]["weights"].update(shape=[3, 3])), "rows"),
        (dict(drop="arrays/mesh_faces.npy"), "missing"),
        (dict(replace_member=("arrays/mesh_faces.npy", _npy(np.full((80, 3), 10**6)))),
         "do not exist"),
        (dict(replace_member=("arrays/mesh_vertices.npy", _npy(np.zeros((5, 2))))), "shape"),
        (dict(replace_member=("arrays/mesh_faces.npy", _npy(np.zeros((4, 3))))), "integer"),
        (dict(replace_member=("arrays/rig_parents.npy", _npy(np.array([-1, 2, 0])))),
         "parents"),
        (dict(replace_member=("arrays/rig_weights_indices.npy", _npy(np.array([7] * 3)))),
         r"shape|inconsistent"),
        (dict(replace_member=("arrays/key_rotations.npy", _npy(np.zeros((3, 3, 4))))),
         "unit quaternions"),
        (dict(replace_member=("arrays/mesh_vertices.npy", b"\x93NUMPY garbage")),
         "cannot be read"),
        (dict(replace_member=("arrays/mesh_vertices.npy",
                              _npy(np.array([{"a": 1}], dtype=object)))), "cannot be read"),
        (dict(drop="manifest.json"), "no manifest.json"),
        (dict(replace_member=("manifest.json", b"{not json")), "manifest cannot be read"),
    ],
)
def test_corrupt_or_edited_file_is_a_clear_error(tmp_path: Path, edit: dict, message: str) -> None:
    good = save_project(tmp_path / "good.dualpose", make_state())
    bad = _rewrite(good, tmp_path / "bad.dualpose", **edit)
    with pytest.raises(ProjectError, match=message):
        load_project(bad)


def test_truncated_and_garbage_files(tmp_path: Path) -> None:
    good = save_project(tmp_path / "good.dualpose", make_state())
    data = good.read_bytes()
    for cut in (len(data) // 2, 100, 0):
        p = tmp_path / f"cut{cut}.dualpose"
        p.write_bytes(data[:cut])
        with pytest.raises(ProjectError, match=r"truncated|not a DualPose|damaged"):
            load_project(p)
    flipped = bytearray(data)
    flipped[len(data) // 3] ^= 0xFF
    p = tmp_path / "flipped.dualpose"
    p.write_bytes(bytes(flipped))
    with pytest.raises(ProjectError):
        load_project(p)
    with pytest.raises(ProjectError, match="no such project"):
        load_project(tmp_path / "nothing.dualpose")


def test_unwritable_target_leaves_old_file(tmp_path: Path) -> None:
    with pytest.raises(ProjectError, match="does not exist"):
        save_project(tmp_path / "no" / "x.dualpose", make_state())
    (tmp_path / "dir.dualpose").mkdir()
    with pytest.raises(ProjectError, match="cannot save"):
        save_project(tmp_path / "dir.dualpose", make_state())
    assert sorted(p.name for p in tmp_path.iterdir()) == ["dir.dualpose"]


CHILD = r"""
import sys
import numpy as np
from dataclasses import replace
sys.path.insert(0, sys.argv[1])
from tests.app.test_project_io import make_state
from app.document.project_io import save_project
from geometry.mesh import TriMesh
state = make_state()
n = int(sys.argv[3])
big = TriMesh(np.random.default_rng(1).random((n, 3)), np.zeros((0, 3), dtype=np.int64), "big")
state = replace(state, mesh=big, rig=None, pose=None, keys=(), skeleton=None)
print("saving", flush=True)
save_project(sys.argv[2], state)
print("done", flush=True)
"""


def test_killed_save_leaves_previous_project_readable(tmp_path: Path) -> None:
    old = make_state(seed=3)
    target = save_project(tmp_path / "proj.dualpose", old)
    before = target.read_bytes()
    script = tmp_path / "child.py"
    script.write_text(CHILD)
    n = 8_000_000  # 192 MB of vertices: seconds of writing, killed in the middle
    child = subprocess.Popen([sys.executable, str(script), str(REPO), str(target), str(n)],
                             stdout=subprocess.PIPE, text=True)
    killed_mid_write = False
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and child.poll() is None:
            tmps = list(tmp_path.glob(".proj.dualpose.*.tmp"))
            if tmps and tmps[0].stat().st_size > 1_000_000:
                os.kill(child.pid, signal.SIGKILL)
                killed_mid_write = True
                break
            time.sleep(0.001)
    finally:
        if child.poll() is None:
            child.kill()
        child.wait(timeout=30)
        child.stdout.close()
    assert killed_mid_write, "the save finished before it could be killed"
    assert child.returncode == -signal.SIGKILL
    # The half-written temporary is there, the project itself untouched and loadable.
    assert list(tmp_path.glob(".proj.dualpose.*.tmp"))
    assert target.read_bytes() == before
    assert states_equal(load_project(target), old)


def test_recovery_file(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("DUALPOSE_CONFIG_DIR", str(tmp_path / "cfg"))
    assert recovery_path().is_relative_to(tmp_path / "cfg")
    assert find_recovery() is None
    state = make_state()
    save_recovery(state, original=tmp_path / "work.dualpose")
    found = find_recovery()
    assert found is not None
    path, original = found
    assert original == tmp_path / "work.dualpose"
    assert states_equal(load_project(path), state)
    discard_recovery()
    assert find_recovery() is None


def test_full_disk_mid_save_keeps_previous_file(tmp_path: Path,
                                                monkeypatch: pytest.MonkeyPatch) -> None:
    import errno

    old = make_state(seed=4)
    target = save_project(tmp_path / "p.dualpose", old)
    before = target.read_bytes()

    def full(fd: int) -> None:
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(os, "fsync", full)
    with pytest.raises(ProjectError, match=r"No space left on device.*unchanged"):
        save_project(target, make_state(seed=5))
    monkeypatch.undo()
    assert target.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["p.dualpose"]  # temporary removed
    assert states_equal(load_project(target), old)


def test_non_finite_numbers(tmp_path: Path) -> None:
    state = make_state()
    report = replace(state.report, signed_volume=float("nan"), bbox_min=(float("inf"), 0.0, 0.0))
    back = load_project(save_project(tmp_path / "r.dualpose", replace(state, report=report)))
    assert back.report.signed_volume is None and back.report.bbox_min == (None, 0.0, 0.0)
    target = save_project(tmp_path / "v.dualpose", state)
    before = target.read_bytes()
    with pytest.raises(ProjectError, match="NaN or infinite"):
        save_project(target, replace(state, view=((float("nan"), 0.0, 0.0),) * 3))
    assert target.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.dualpose", "v.dualpose"]


def test_a_file_without_the_fine_mesh_rebuild_loads_the_default(tmp_path: Path) -> None:
    good = save_project(tmp_path / "good.dualpose", make_state())
    assert load_project(good).smoothing.rebuild == "displacement"
    older = _rewrite(good, tmp_path / "older.dualpose",
                     manifest=lambda m: m["smoothing"].pop("rebuild"))
    state = load_project(older)
    assert state.smoothing.rebuild == "correction"
    assert state.smoothing.method == Method.DUAL_RESOLUTION and state.smoothing.iterations == 4


def test_a_file_without_the_volume_setting_holds_the_joint_volume(tmp_path: Path) -> None:
    good = save_project(tmp_path / "good.dualpose", make_state())
    assert load_project(good).smoothing.keep_volume is False
    older = _rewrite(good, tmp_path / "older.dualpose",
                     manifest=lambda m: m["smoothing"].pop("keep_volume"))
    assert load_project(older).smoothing.keep_volume is True
    bad = _rewrite(good, tmp_path / "bad.dualpose",
                   manifest=lambda m: m["smoothing"].update(keep_volume="yes"))
    with pytest.raises(ProjectError, match="keep_volume' must be true or false"):
        load_project(bad)


def test_a_file_without_the_orientation_gets_its_mesh_detected_one(tmp_path: Path) -> None:
    state = make_state()
    good = save_project(tmp_path / "good.dualpose", state)
    assert load_project(good).orientation == Orientation("-x", "+y")
    older = _rewrite(good, tmp_path / "older.dualpose",
                     manifest=lambda m: m.pop("orientation"))
    detected = detect_orientation(state.mesh.vertices, state.mesh.faces)
    assert load_project(older).orientation == detected
    empty = _rewrite(save_project(tmp_path / "empty.dualpose", DocumentState()),
                     tmp_path / "empty_old.dualpose", manifest=lambda m: m.pop("orientation"))
    assert load_project(empty).orientation == Orientation()


def test_every_settings_field_is_checked_at_load() -> None:
    """Each stored field of the timeline and the smoothing has its range check."""
    from app.document.project_io import SMOOTHING_FIELDS, TIMELINE_FIELDS

    assert set(TIMELINE_FIELDS) == {f.name for f in fields(Timeline)}
    assert set(SMOOTHING_FIELDS) == {f.name for f in fields(SmoothingSettings)} - {
        "selection", "references"}
