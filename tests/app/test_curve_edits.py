"""The dope sheet's and graph editor's gestures as document fields (app/core/curve_edits.py)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from app.core.curve_edits import keyed_joints, rows_edit, timing_edit
from app.core.playback import default_timing, sample_action
from app.document.document import DocumentState, KeyPose, Timeline
from geometry.errors import GeometryError
from geometry.rig import Pose
from tests.rigs import t_rig


def _state() -> DocumentState:
    """The T rig keyed at 1, 11 and 31 (joint 1 turns), frame 6."""
    rig = t_rig()
    keys = tuple((f, KeyPose(Pose.identity(rig.n_joints).with_rotation(
        1, Rotation.from_euler("z", deg, degrees=True).as_quat())))
        for f, deg in zip((1, 11, 31), (0.0, 60.0, -30.0), strict=True))
    return DocumentState(rig=rig, keys=keys, timeline=Timeline(current=6))


def test_keyed_joints_are_the_ones_the_keys_move() -> None:
    assert keyed_joints(_state()) == (1,)


def test_summary_move_duplicate_and_delete_edit_the_key_poses() -> None:
    s = _state()
    row = default_timing(s.keys)
    moved = rows_edit(s, (1,), {1: row.moved([1], 5.0)})
    assert [f for f, _ in moved["keys"]] == [1, 16, 31] and moved["timing"] == ()
    assert moved["keys"][1][1] is s.keys[1][1]
    dup = rows_edit(s, (1,), {1: row.duplicated([1], 30.0)})
    assert [f for f, _ in dup["keys"]] == [1, 11, 31, 41]
    assert dup["keys"][3][1] is s.keys[1][1] and dup["timing"] == ()
    gone = rows_edit(s, (1,), {1: row.without([1])})
    assert [f for f, _ in gone["keys"]] == [1, 31]
    want = sample_action(gone["keys"], (), [6])[0]
    np.testing.assert_array_equal(gone["pose"].rotations, want.rotations)


def test_one_row_of_two_shapes_that_joints_timing_only() -> None:
    s = _state()
    row = default_timing(s.keys)
    late = row.moved([1], 3.0)
    out = rows_edit(s, (1, 2), {1: late})
    assert "keys" not in out and out["timing"][1] == late and out["timing"][2] == row
    with pytest.raises(GeometryError, match="one key per key-pose"):
        rows_edit(s, (1, 2), {1: row.without([1])})
    with pytest.raises(GeometryError, match="one key per key-pose"):
        timing_edit(s, {1: row.without([2])})
