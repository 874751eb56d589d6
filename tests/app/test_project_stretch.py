"""Project files keep the bone length factors of pose and keys; older files load unstretched."""

from __future__ import annotations

import json
import zipfile
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from app.document.document import KeyPose
from app.document.project_io import (
    VERSION,
    ProjectError,
    load_project,
    save_project,
    states_equal,
)
from tests.app.test_project_io import _npy, _rewrite, make_state


def stretched_state():
    state = make_state()
    pose = state.pose.with_stretch([1.5, 0.75], joints=[1, 2])
    keys = tuple((f, KeyPose(k.pose.with_stretch(1.0 + 0.1 * i, joints=[2]), k.easing))
                 for i, (f, k) in enumerate(state.keys))
    return replace(state, pose=pose, keys=keys)


def test_stretch_round_trip(tmp_path: Path) -> None:
    state = stretched_state()
    back = load_project(save_project(tmp_path / "s", state))
    assert states_equal(state, back)
    np.testing.assert_array_equal(back.pose.stretch, [1.0, 1.5, 0.75])
    assert [float(k.pose.stretch[2]) for _, k in back.keys] == [1.0, 1.1, 1.2]
    # states_equal looks at the factors
    assert not states_equal(state, replace(state, pose=state.pose.with_stretch(1.0)))
    with zipfile.ZipFile(tmp_path / "s.dualpose") as zf:
        assert json.loads(zf.read("manifest.json"))["version"] == VERSION >= 3


def _as_previous_version(m: dict, version: int) -> None:
    m["version"] = version
    del m["pose"]["stretch"]
    del m["keys"]["stretches"]
    for name in ("pose_stretch", "key_stretches"):
        del m["arrays"][name]


@pytest.mark.parametrize("version", [1, 2])
def test_previous_version_files_load_with_rest_lengths(tmp_path: Path, version: int) -> None:
    state = stretched_state()
    src = save_project(tmp_path / "new", state)
    old = _rewrite(src, tmp_path / f"v{version}.dualpose",
                   manifest=lambda m: _as_previous_version(m, version))
    with zipfile.ZipFile(old) as zf:
        m = json.loads(zf.read("manifest.json"))
        assert m["version"] == version and "stretch" not in m["pose"]
    back = load_project(old)
    assert not back.pose.is_stretched and back.pose.stretch.shape == (3,)
    assert all(not k.pose.is_stretched for _, k in back.keys)
    # everything else is what was saved
    np.testing.assert_array_equal(back.pose.rotations, state.pose.rotations)
    unstretched = replace(state, pose=state.pose.with_stretch(1.0),
                          keys=tuple((f, KeyPose(k.pose.with_stretch(1.0), k.easing))
                                     for f, k in state.keys))
    assert states_equal(unstretched, back)


def test_a_bad_stretch_is_a_clear_error(tmp_path: Path) -> None:
    src = save_project(tmp_path / "s", stretched_state())
    bad = _rewrite(src, tmp_path / "bad.dualpose",
                   replace_member=("arrays/pose_stretch.npy", _npy(np.array([1.0, 0.0, 1.0]))))
    with pytest.raises(ProjectError, match="pose: bone length factors"):
        load_project(bad)
    wrong = _rewrite(src, tmp_path / "wrong.dualpose",
                     replace_member=("arrays/key_stretches.npy", _npy(np.ones((3, 2)))))
    with pytest.raises(ProjectError, match="key stretches"):
        load_project(wrong)
