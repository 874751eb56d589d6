"""BVH reading (CMU files), writing, round trips and bad input."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from geometry.animation import Clip
from geometry.io.bvh import BvhError, read_bvh, write_bvh
from geometry.rig import Pose, Rig, forward_kinematics

SMALL = """HIERARCHY\r
ROOT hips\r
{
\tOFFSET 1 2 3\r
\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
\tJOINT spine
\t{
\t\tOFFSET 0 5 0
\t\tCHANNELS 2 Yrotation Xrotation
\t\tEnd Site
\t\t{
\t\t\tOFFSET 0 4 0
\t\t}
\t}
\tJOINT leg
\t{
\t\tOFFSET 2 -1 0
\t\tCHANNELS 1 Xrotation
\t\tEnd Site
\t\t{
\t\t\tOFFSET 0 -6 0
\t\t}
\t}
}
MOTION
Frames: 2\r
Frame Time: 0.0416667
1 2 3 0 0 0 0 0 0
4 5 6 10 20 30 40 50 60
"""


def _write(tmp_path: Path, text: str, name: str = "m.bvh") -> Path:
    p = tmp_path / name
    p.write_bytes(text.encode())
    return p


def test_small_file_channel_orders_and_subsets(tmp_path: Path) -> None:
    m = read_bvh(_write(tmp_path, SMALL))
    assert m.rig.names == ("hips", "spine", "leg")
    assert list(m.rig.parents) == [-1, 0, 0]
    np.testing.assert_allclose(m.rig.positions, [[1, 2, 3], [1, 7, 3], [3, 1, 3]])
    assert m.clip.n_frames == 2 and m.clip.fps == 24.0
    np.testing.assert_allclose(m.clip.times, [0, 1 / 24])
    # Position channels replace the root offset: translation = position - offset.
    np.testing.assert_allclose(m.clip.translations, [[0, 0, 0], [3, 3, 3]])
    want = [
        Rotation.from_euler("ZXY", [10, 20, 30], degrees=True),
        Rotation.from_euler("YX", [40, 50], degrees=True),
        Rotation.from_euler("X", [60], degrees=True),
    ]
    for j, r in enumerate(want):
        assert (Rotation.from_quat(m.clip.rotations[1, j]) * r.inv()).magnitude() < 1e-12
    np.testing.assert_allclose(m.end_sites, [[np.nan] * 3, [0, 4, 0], [0, -6, 0]])
    assert m.channels[2] == ("Xrotation",)


@pytest.mark.parametrize(
    ("stem", "frames", "fps"),
    [("cmu_131_01", 994, 120.0), ("cmu_131_03", 1102, 120.0), ("cmu_01_01_30fps", 688, 30.0)],
)
def test_cmu_files(shared_data: Path, stem: str, frames: int, fps: float) -> None:
    m = read_bvh(shared_data / "motion" / f"{stem}.bvh")
    assert m.rig.n_joints == 31
    assert m.clip.n_frames == frames and m.clip.fps == fps
    assert m.rig.names[0] == "Hips" and m.rig.roots.tolist() == [0]
    # Bone lengths are fixed by the offsets: FK of any frame keeps them.
    rest = m.rig.positions
    par = m.rig.parents
    lengths = np.linalg.norm(rest[1:] - rest[par[1:]], axis=1)
    world = forward_kinematics(m.rig, m.clip.pose(frames // 2))[:, :3, 3]
    np.testing.assert_allclose(np.linalg.norm(world[1:] - world[par[1:]], axis=1), lengths,
                               atol=1e-9)
    # The subject moves: hips translate by more than a bone length over the clip.
    assert np.ptp(m.clip.translations, axis=0).max() > lengths.max()


def test_write_read_round_trip(shared_data: Path, tmp_path: Path) -> None:
    m = read_bvh(shared_data / "motion" / "cmu_131_01.bvh")
    sub = Clip("c", m.clip.fps, m.clip.times[:60], m.clip.rotations[:60],
               m.clip.translations[:60], m.clip.joint_names)
    out = tmp_path / "out.bvh"
    write_bvh(out, m.rig, sub, end_sites=m.end_sites)
    back = read_bvh(out)
    assert back.rig.names == m.rig.names
    np.testing.assert_array_equal(back.rig.parents, m.rig.parents)
    np.testing.assert_allclose(back.rig.rest_frames, m.rig.rest_frames, atol=1e-5)
    np.testing.assert_allclose(back.end_sites, m.end_sites, atol=1e-5, equal_nan=True)
    assert back.clip.n_frames == 60 and back.clip.fps == m.clip.fps
    for t in (0, 31, 59):
        a = forward_kinematics(m.rig, sub.pose(t))[:, :3, 3]
        b = forward_kinematics(back.rig, back.clip.pose(t))[:, :3, 3]
        np.testing.assert_allclose(b, a, atol=1e-4)


def test_write_rig_with_rotated_rest_axes(tmp_path: Path) -> None:
    rng = np.random.default_rng(5)
    frames = np.tile(np.eye(4), (4, 1, 1))
    frames[:, :3, :3] = Rotation.random(4, random_state=rng).as_matrix()
    frames[:, :3, 3] = [[0, 0, 0], [0, 1, 0], [0, 2, 0.5], [1, 1, 0]]
    rig = Rig(("a", "b", "c", "d"), np.array([-1, 0, 1, 0]), frames)
    q = Rotation.random(3 * 4, random_state=rng).as_quat().reshape(3, 4, 4)
    clip = Clip("x", 30.0, np.arange(3) / 30, q, rng.normal(size=(3, 3)))
    out = tmp_path / "r.bvh"
    write_bvh(out, rig, clip, order="XYZ")
    back = read_bvh(out)
    for t in range(3):
        a = forward_kinematics(rig, clip.pose(t))
        b = forward_kinematics(back.rig, back.clip.pose(t))
        np.testing.assert_allclose(b[:, :3, 3], a[:, :3, 3], atol=1e-5)
        # World rotation deltas from rest agree.
        np.testing.assert_allclose(
            b[:, :3, :3], a[:, :3, :3] @ np.transpose(frames[:, :3, :3], (0, 2, 1)), atol=1e-5
        )
    assert Pose(back.clip.rotations[0]).rotations.shape == (4, 4)


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda s: s.replace("Xrotation Yrotation\n", "Xrotation Wrotation\n"),
         "unknown channel 'Wrotation'"),
        (lambda s: s.replace("\t\t}\n\t}\n\tJOINT leg", "\t\t}\n\tJOINT leg"),
         "broken hierarchy"),
        (lambda s: s.replace("}\nMOTION", "}\n}\nMOTION"), "broken hierarchy"),
        (lambda s: s.replace("Frames: 2", "Frames: 3"), "truncated MOTION"),
        (lambda s: s.replace("Frames: 2", "Frames: 1"), "frame count mismatch"),
        (lambda s: s.replace("40 50 60\n", "40 50\n"), "truncated MOTION"),
        (lambda s: s.replace("MOTION", "MOTON"), "no MOTION"),
        (lambda s: s.replace("OFFSET 0 5 0", "OFFSET 0 five 0"), "expected a number"),
        (lambda s: s.replace("\t\tOFFSET 0 5 0\n", ""), "has no OFFSET"),
    ],
)
def test_bad_input_is_a_clear_error(tmp_path: Path, edit, message: str) -> None:
    text = edit(SMALL)
    assert text != SMALL
    with pytest.raises(BvhError, match=message):
        read_bvh(_write(tmp_path, text))


def test_unwritable_path_is_a_clear_error(tmp_path: Path) -> None:
    m = read_bvh(_write(tmp_path, SMALL))
    with pytest.raises(BvhError, match="cannot write"):
        write_bvh(tmp_path / "missing" / "x.bvh", m.rig, m.clip)


def test_sideways_positions_of_inner_joints_keep_only_their_length_with_a_warning(
        tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    text = SMALL.replace("CHANNELS 1 Xrotation", "CHANNELS 4 Xposition Yposition Zposition "
                         "Xrotation").replace("0 0 0 0 0 0\n", "0 0 0 0 0 0 9 9 9\n").replace(
                         "40 50 60\n", "40 50 7 7 7 60\n")
    with caplog.at_level("WARNING", logger="geometry.io.bvh"):
        m = read_bvh(_write(tmp_path, text))
    assert "leg" in caplog.text and "only their length is kept" in caplog.text
    # positions (0, 9, 9) and (7, 7, 7) against the OFFSET (2, -1, 0): the ratio of lengths
    np.testing.assert_allclose(m.clip.stretches[:, 2], np.sqrt([162.0, 147.0]) / np.sqrt(5.0))
    np.testing.assert_array_equal(m.clip.stretches[:, :2], 1.0)
    assert (Rotation.from_quat(m.clip.rotations[1, 2]) * Rotation.from_euler(
        "X", [60], degrees=True).inv()).magnitude() < 1e-12
    np.testing.assert_allclose(m.rig.positions[2], [3, 1, 3])
