"""Project files keep the smoothing region and the reference curves; version-1 files load with
no region (Everywhere) and no curves."""

from __future__ import annotations

import json
import zipfile
from dataclasses import replace

import pytest

from app.document.document import ReferenceCurve
from app.document.project_io import ProjectError, load_project, save_project, states_equal
from geometry.deform import Method
from tests.app.test_project_io import make_state


def _with_region(state):
    n = state.mesh.n_vertices
    curve = ReferenceCurve(limb=(0, 1), params=(0.1, 0.4, 0.7), radii=(0.9, 1.1, 1.3),
                           points=((1.0, 0.5, 0.0), (1.2, 1.0, 0.1)), anchors=(0, 1))
    sm = replace(state.smoothing, method="DUAL_RESOLUTION", region="SELECTION", falloff=5,
                 selection=tuple(range(3, n, 4)), references=(curve,))
    return replace(state, smoothing=sm)


def _rewrite_manifest(path, edit) -> None:
    with zipfile.ZipFile(path) as zf:
        members = {n: zf.read(n) for n in zf.namelist()}
    m = json.loads(members["manifest.json"])
    edit(m)
    members["manifest.json"] = json.dumps(m).encode()
    with zipfile.ZipFile(path, "w") as zf:
        for name, data in members.items():
            zf.writestr(name, data)


def test_region_and_reference_curves_round_trip(tmp_path) -> None:
    state = _with_region(make_state())
    out = save_project(tmp_path / "p.dualpose", state)
    back = load_project(out)
    assert states_equal(state, back)
    assert back.smoothing == state.smoothing
    assert back.smoothing.references[0].radii == (0.9, 1.1, 1.3)


def test_a_version_1_file_loads_with_no_region(tmp_path) -> None:
    state = _with_region(make_state())
    out = save_project(tmp_path / "old.dualpose", state)

    def as_v1(m) -> None:
        m["version"] = 1
        for k in ("region", "falloff", "selection", "references"):
            del m["smoothing"][k]

    _rewrite_manifest(out, as_v1)
    back = load_project(out)
    assert back.smoothing.region == "EVERYWHERE"
    assert back.smoothing.selection == () and back.smoothing.references == ()
    assert back.smoothing.method == Method.DUAL_RESOLUTION


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda m: m["smoothing"].update(region="NOWHERE"), "'smoothing.region' must be one of"),
        (lambda m: m["smoothing"]["references"][0].update(limb=[0, 99]), "does not fit the rig"),
        (lambda m: m["smoothing"]["references"][0].pop("radii"), "needs limb, params and radii"),
    ],
)
def test_bad_region_records_are_named(tmp_path, edit, message) -> None:
    out = save_project(tmp_path / "bad.dualpose", _with_region(make_state()))
    _rewrite_manifest(out, edit)
    with pytest.raises(ProjectError, match=message):
        load_project(out)
