"""Project codecs (app/document/codecs/): the files they write are the ones the single-module
writer before them wrote, byte for byte, and the container saves only the fields with a codec.

``data/project_v4.dualpose`` (every field: mesh, report, repairs, skeleton, weighted rig,
stretched pose and key-poses, timeline, a smoothing selection and reference curve, view,
orientation) and ``data/project_v4_empty.dualpose`` (an empty scene saved as a recovery file)
were written by app/document/project_io.py as of git 937902a.
"""

from __future__ import annotations

import json
import zipfile
from dataclasses import dataclass, fields
from pathlib import Path

import pytest

from app.document import project_io
from app.document.codecs import CODECS
from app.document.document import DocumentState, SmoothingSettings
from app.document.project_io import load_project, read_manifest, save_project, states_equal
from geometry.deform import Method
from geometry.orientation import Orientation
from tests.app.test_project_io import make_state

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
        if n == "manifest.json":
            b = _as_v5(b)
        assert a == b, f"{n} differs"
    assert states_equal(load_project(again), state)


def _as_v5(manifest: bytes) -> bytes:
    """A version 4 manifest as version 5 writes it: the version, and no timing curves and no
    other action (null) before the arrays; every other byte the same."""
    m = json.loads(manifest)
    arrays = m.pop("arrays")
    m.update(version=5, timing=None, actions=None, arrays=arrays)
    return json.dumps(m, indent=1, allow_nan=False).encode()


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


def test_one_codec_per_stored_field_in_manifest_order(tmp_path: Path) -> None:
    names = [c.field for c in CODECS]
    assert len(set(names)) == len(names)
    assert set(names) <= {f.name for f in fields(DocumentState)}
    with zipfile.ZipFile(save_project(tmp_path / "p", make_state())) as zf:
        keys = list(json.loads(zf.read("manifest.json")))
    # an optional codec's entry is left out while its field is empty (files as before it)
    assert keys == ["format", "version", *(c.field for c in CODECS if not c.optional), "arrays"]


@dataclass(frozen=True)
class _WithUnsaved(DocumentState):
    """A state with fields no codec stores (as a selection or view options would be)."""

    hovered: tuple[int, ...] = ()
    wireframe: bool = False


def test_fields_without_a_codec_are_neither_saved_nor_needed(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    base = make_state()
    state = _WithUnsaved(**{f.name: getattr(base, f.name) for f in fields(DocumentState)},
                         hovered=(1, 2), wireframe=True)
    out = save_project(tmp_path / "p", state)
    with zipfile.ZipFile(out) as zf:
        m = json.loads(zf.read("manifest.json"))
    assert "hovered" not in m and "wireframe" not in m
    assert states_equal(load_project(out), base)
    monkeypatch.setattr(project_io, "DocumentState", _WithUnsaved)
    back = load_project(out)
    assert isinstance(back, _WithUnsaved) and back.hovered == () and back.wireframe is False
    assert states_equal(back, base)


def test_the_method_is_stored_by_its_name(tmp_path: Path) -> None:
    """The smoothing method is on disk as ``Method``'s member name, also when the settings hold
    the enum."""
    for method in (Method.DQS, "DQS"):
        state = DocumentState(smoothing=SmoothingSettings(method=method))
        out = save_project(tmp_path / "m", state)
        with zipfile.ZipFile(out) as zf:
            assert json.loads(zf.read("manifest.json"))["smoothing"]["method"] == "DQS"
        assert load_project(out).smoothing.method is Method.DQS
