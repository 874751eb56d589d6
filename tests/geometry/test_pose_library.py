"""The pose library (:mod:`geometry.pose_library`): storing full and partial poses by joint name,
applying them with a blend, and round trips through plain dicts."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from geometry.errors import GeometryError
from geometry.pose_library import NamedPose, PoseLibrary, apply_pose, capture_pose
from geometry.rig import Pose, Rig, frames_from_positions


@pytest.fixture
def rig() -> Rig:
    pos = np.array([[0, 0, 0], [0, 1, 0], [0, 2, 0], [1, 2, 0], [2, 2, 0], [-1, 2, 0]], float)
    return Rig(("hips", "spine", "chest", "arm_l", "hand_l", "arm_r"),
               np.array([-1, 0, 1, 2, 3, 2]), frames_from_positions(pos))


def posed(rig: Rig, seed: int) -> Pose:
    rng = np.random.default_rng(seed)
    q = Rotation.from_euler("xyz", rng.normal(0, 40, (rig.n_joints, 3)), degrees=True).as_quat()
    return Pose(q, rng.normal(0, 0.5, 3), rng.uniform(0.7, 1.5, rig.n_joints))


def angles(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return (Rotation.from_quat(a).inv() * Rotation.from_quat(b)).magnitude()


def test_blend_zero_half_and_one(rig: Rig) -> None:
    current, stored = posed(rig, 1), posed(rig, 2)
    named = capture_pose("wave", rig, stored)
    assert named.joints == rig.names and named.translation is not None
    assert apply_pose(rig, current, named, 0.0).equals(current, atol=1e-12)
    assert apply_pose(rig, current, named, 1.0).equals(stored, atol=1e-12)
    half = apply_pose(rig, current, named, 0.5)
    total = angles(current.rotations, stored.rotations)
    assert total.min() > 0.1
    np.testing.assert_allclose(angles(current.rotations, half.rotations), total / 2, atol=1e-9)
    np.testing.assert_allclose(angles(half.rotations, stored.rotations), total / 2, atol=1e-9)
    np.testing.assert_allclose(half.stretch, (current.stretch + stored.stretch) / 2, atol=1e-12)
    np.testing.assert_allclose(half.translation, (current.translation + stored.translation) / 2,
                               atol=1e-12)
    quarter = apply_pose(rig, current, named, 0.25)
    np.testing.assert_allclose(angles(current.rotations, quarter.rotations), total / 4,
                               atol=1e-9)


def test_a_selection_pose_changes_only_its_joints(rig: Rig) -> None:
    current, stored = posed(rig, 3), posed(rig, 4)
    named = capture_pose("fist", rig, stored, [rig.index("arm_l"), rig.index("hand_l")])
    assert named.joints == ("arm_l", "hand_l") and named.translation is None
    out = apply_pose(rig, current, named, 1.0)
    np.testing.assert_allclose(out.rotations[[3, 4]], stored.rotations[[3, 4]], atol=1e-12)
    np.testing.assert_allclose(out.stretch[[3, 4]], stored.stretch[[3, 4]], atol=1e-12)
    np.testing.assert_array_equal(out.rotations[[0, 1, 2, 5]], current.rotations[[0, 1, 2, 5]])
    np.testing.assert_array_equal(out.translation, current.translation)
    with_t = capture_pose("fist", rig, stored, [3], translation=True)
    np.testing.assert_array_equal(apply_pose(rig, current, with_t).translation,
                                  stored.translation)


def test_a_pose_applies_by_name_to_another_rig(rig: Rig) -> None:
    stored = posed(rig, 5)
    named = capture_pose("reach", rig, stored)
    other = Rig(("hips", "arm_l", "tail"), np.array([-1, 0, 0]),
                frames_from_positions(np.eye(3)))
    out = apply_pose(other, Pose.identity(3), named)
    np.testing.assert_allclose(out.rotations[:2], stored.rotations[[0, 3]], atol=1e-12)
    np.testing.assert_array_equal(out.rotations[2], [0, 0, 0, 1])
    lone = Rig(("fin",), np.array([-1]), frames_from_positions(np.zeros((1, 3))))
    with pytest.raises(GeometryError, match="none of its joints"):
        apply_pose(lone, Pose.identity(1), named)


def test_plain_dict_round_trips(rig: Rig) -> None:
    full = capture_pose("wave", rig, posed(rig, 6))
    part = capture_pose("fist", rig, posed(rig, 7), [4])
    library = PoseLibrary().with_pose(full).with_pose(part)
    text = json.dumps(library.to_dict())  # only lists, strings, floats and None
    back = PoseLibrary.from_dict(json.loads(text))
    assert back.names == ("wave", "fist")
    for a, b in zip(library.poses, back.poses, strict=True):
        assert a.joints == b.joints
        np.testing.assert_array_equal(a.rotations, b.rotations)
        np.testing.assert_array_equal(a.stretch, b.stretch)
        assert (a.translation is None) == (b.translation is None)
    np.testing.assert_array_equal(back.get("wave").translation, full.translation)
    assert back.get("fist").translation is None


def test_library_edits(rig: Rig) -> None:
    a = capture_pose("a", rig, posed(rig, 8))
    b = capture_pose("b", rig, posed(rig, 9))
    lib = PoseLibrary((a, b))
    newer = capture_pose("a", rig, posed(rig, 10))
    replaced = lib.with_pose(newer)
    assert replaced.names == ("a", "b") and replaced.get("a") is newer
    assert lib.without("a").names == ("b",)
    assert lib.renamed("b", "c").names == ("a", "c")
    with pytest.raises(GeometryError, match="already has"):
        lib.renamed("a", "b")
    with pytest.raises(GeometryError, match="no pose named"):
        lib.get("z")
    with pytest.raises(GeometryError, match="unique"):
        PoseLibrary((a, a))


def test_bad_input_is_refused(rig: Rig) -> None:
    named = capture_pose("wave", rig, posed(rig, 11))
    for blend in (-0.1, 1.5, float("nan")):
        with pytest.raises(GeometryError, match="blend"):
            apply_pose(rig, Pose.identity(rig.n_joints), named, blend)
    data = named.to_dict()
    with pytest.raises(GeometryError, match="lacks rotations"):
        NamedPose.from_dict({k: v for k, v in data.items() if k != "rotations"})
    with pytest.raises(GeometryError, match=r"\(k, 4\) rotations"):
        NamedPose.from_dict({**data, "rotations": data["rotations"][:-1]})
    with pytest.raises(GeometryError, match="length factors must be"):
        NamedPose.from_dict({**data, "stretch": [100.0] * rig.n_joints})
    with pytest.raises(GeometryError, match="unique"):
        NamedPose.from_dict({**data, "joints": ["hips"] * rig.n_joints})
    with pytest.raises(GeometryError, match="needs a name"):
        NamedPose.from_dict({**data, "name": " "})
    with pytest.raises(GeometryError, match="numbers expected"):
        NamedPose.from_dict({**data, "stretch": ["a"] * rig.n_joints})
