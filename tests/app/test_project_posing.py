"""Project files keep the pinned joints and the pose library; files without them load with none,
and bad entries are refused naming the field."""

from __future__ import annotations

import zipfile
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from app.document.project_io import ProjectError, load_project, save_project, states_equal
from geometry.pose_library import PoseLibrary, capture_pose
from tests.app.test_project_io import _rewrite, make_state


def posing_state():
    state = make_state()
    lib = PoseLibrary().with_pose(capture_pose("crouch", state.rig, state.pose))
    lib = lib.with_pose(capture_pose("tip only", state.rig, state.keys[0][1].pose, [2]))
    return replace(state, pins=(0, 2), pose_library=lib)


def test_pins_and_pose_library_round_trip(tmp_path: Path) -> None:
    state = posing_state()
    back = load_project(save_project(tmp_path / "p", state))
    assert states_equal(state, back)
    assert back.pins == (0, 2)
    assert back.pose_library.names == ("crouch", "tip only")
    np.testing.assert_array_equal(back.pose_library.get("crouch").rotations,
                                  state.pose.rotations)
    assert back.pose_library.get("tip only").translation is None
    # states_equal looks at both
    assert not states_equal(state, replace(state, pins=(0,)))
    assert not states_equal(state, replace(state, pose_library=PoseLibrary()))


def test_a_project_without_them_writes_and_loads_as_before(tmp_path: Path) -> None:
    path = save_project(tmp_path / "plain", make_state())
    with zipfile.ZipFile(path) as zf:
        manifest = zf.read("manifest.json").decode()
    assert '"pins"' not in manifest and '"pose_library"' not in manifest
    back = load_project(path)
    assert back.pins == () and back.pose_library.poses == ()


@pytest.mark.parametrize(("edit", "message"), [
    (lambda m: m.update(pins=[0, 7]), "pins"),
    (lambda m: m.update(pins=[1, 1]), "twice"),
    (lambda m: m.update(pins="0"), "pins"),
    (lambda m: m.update(pose_library={"poses": [{"name": "x"}]}), "pose_library"),
    (lambda m: m.update(pose_library=[]), "pose_library"),
])
def test_bad_entries_are_refused(tmp_path: Path, edit, message: str) -> None:
    src = save_project(tmp_path / "p", posing_state())
    bad = _rewrite(src, tmp_path / "bad.dualpose", manifest=edit)
    with pytest.raises(ProjectError, match=message):
        load_project(bad)
