"""Project files: saving a file written before writes the same members again, byte for byte.

``data/project_v4.dualpose`` (every field: mesh, report, repairs, skeleton, weighted rig,
stretched pose and key-poses, timeline, a smoothing selection and reference curve, view,
orientation) and ``data/project_v4_empty.dualpose`` (an empty scene saved as a recovery file)
were written by app/document/project_io.py as of git 937902a.
"""

from __future__ import annotations

import zipfile
from pathlib import Path

import pytest

from app.document.project_io import load_project, read_manifest, save_project, states_equal
from geometry.orientation import Orientation

DATA = Path(__file__).parent / "data"


def _members(path: Path) -> list[tuple[str, int, bytes]]:
    with zipfile.ZipFile(path) as zf:
        return [(i.filename, i.compress_type, zf.read(i)) for i in zf.infolist()]


@pytest.mark.parametrize("name", ["project_v4.dualpose", "project_v4_empty.dualpose"])
def test_saving_again_writes_the_same_members(tmp_path: Path, name: str) -> None:
    reference = DATA / name
    state = load_project(reference)
    extra = {k: v for k, v in read_manifest(reference).items() if k == "recovery_of"}
    again = save_project(tmp_path / name, state, _extra=extra)
    want, got = _members(reference), _members(again)
    assert [(n, c) for n, c, _ in got] == [(n, c) for n, c, _ in want]
    for (n, _, a), (_, _, b) in zip(got, want, strict=True):
        assert a == b, f"{n} differs"
    assert states_equal(load_project(again), state)


def test_the_reference_file_holds_every_field() -> None:
    state = load_project(DATA / "project_v4.dualpose")
    assert state.mesh.n_vertices == 48 and state.rig.n_joints == 3
    assert state.smoothing.region == "SELECTION" and state.smoothing.selection[:3] == (3, 7, 11)
    assert state.smoothing.references[0].limb == (0, 1, 2)
    assert state.pose.stretch.tolist() == [1.0, 1.5, 0.75]
    assert [f for f, _ in state.keys] == [1, 12, 30]
    assert state.orientation == Orientation("-x", "+y") and state.view[2] == (0.0, 1.0, 0.0)
    empty = load_project(DATA / "project_v4_empty.dualpose")
    assert empty.mesh is None and empty.orientation == Orientation("+z", "-y")
    assert read_manifest(DATA / "project_v4_empty.dualpose")["recovery_of"] == (
        "/home/user/walk.dualpose")
