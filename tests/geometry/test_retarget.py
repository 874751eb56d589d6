"""Retargeting CMU BVH motion onto the human characters (GT rig and glTF rig)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from geometry.io.bvh import read_bvh
from geometry.io.gltf_skin import read_gltf_animations, read_gltf_rig
from geometry.io.rignet import read_rignet
from geometry.retarget import (
    RetargetError,
    auto_correspondence,
    in_place_keys,
    prepare_retarget,
    retarget_clip,
    retarget_keys,
    retarget_pose,
)
from geometry.rig import Pose, Rig, forward_kinematics, frames_from_positions

EXPECTED = {
    "cmu_131_01": {"pelvis": "Hips", "thigh_l": "LeftHip", "calf_l": "LeftKnee",
                   "foot_l": "LeftAnkle", "thigh_r": "RightHip", "calf_r": "RightKnee",
                   "upperarm_l": "LeftShoulder", "lowerarm_l": "LeftElbow",
                   "hand_l": "LeftWrist", "upperarm_r": "RightShoulder",
                   "lowerarm_r": "RightElbow", "hand_r": "RightWrist", "head": "Head",
                   "spine_03": "Chest2"},
    "cmu_01_01_30fps": {"pelvis": "Hips", "thigh_l": "LeftUpLeg", "calf_l": "LeftLeg",
                        "foot_l": "LeftFoot", "thigh_r": "RightUpLeg", "calf_r": "RightLeg",
                        "upperarm_l": "LeftArm", "lowerarm_l": "LeftForeArm",
                        "hand_l": "LeftHand", "upperarm_r": "RightArm",
                        "lowerarm_r": "RightForeArm", "hand_r": "RightHand", "head": "Head",
                        "spine_03": "Spine1"},
}
# Bones (joint, child) whose direction we follow.
LIMBS = [("thigh_l", "calf_l"), ("calf_l", "foot_l"), ("thigh_r", "calf_r"),
         ("upperarm_l", "lowerarm_l"), ("lowerarm_l", "hand_l"), ("lowerarm_r", "hand_r")]


@pytest.fixture(scope="module", params=["rignet", "gltf"])
def human(request, shared_data: Path) -> Rig:
    if request.param == "rignet":
        return read_rignet(shared_data / "rigs" / "m2m_human_male_rig.txt")
    return read_gltf_rig(shared_data / "gltf" / "m2m_human_male.glb")[1]


@pytest.fixture(scope="module")
def motions(shared_data: Path) -> dict:
    return {s: read_bvh(shared_data / "motion" / f"{s}.bvh") for s in EXPECTED}


@pytest.mark.parametrize("stem", list(EXPECTED))
def test_correspondence_by_topology_and_direction(human: Rig, motions: dict, stem: str) -> None:
    m = motions[stem]
    mapping = auto_correspondence(m.rig, human, source_end_sites=m.end_sites)
    assert list(mapping) == list(human.names)
    for t, s in EXPECTED[stem].items():
        assert mapping[t] == s, (t, mapping[t], s)
    # Helper joints of the target with nothing like them stay unmapped.
    assert mapping["root"] is None and mapping["thumb_01_l"] is None


def _bone_dirs(rig: Rig, pose: Pose, bones: list[tuple[int, int]]) -> np.ndarray:
    p = forward_kinematics(rig, pose)[:, :3, 3]
    d = np.array([p[b] - p[a] for a, b in bones])
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def _angle(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.degrees(np.arccos(np.clip(np.sum(a * b, axis=-1), -1, 1)))


@pytest.mark.parametrize("stem", list(EXPECTED))
def test_rest_pose_maps_to_rest_pose(human: Rig, motions: dict, stem: str) -> None:
    m = motions[stem]
    rt = prepare_retarget(m.rig, human, source_end_sites=m.end_sites)
    out = retarget_pose(rt, Pose.identity(m.rig.n_joints))
    assert out.equals(Pose.identity(human.n_joints), atol=1e-9)
    np.testing.assert_allclose(forward_kinematics(human, out), human.rest_frames, atol=1e-9)


@pytest.mark.parametrize("stem", list(EXPECTED))
def test_limbs_follow_the_motion(human: Rig, motions: dict, stem: str) -> None:
    m = motions[stem]
    frames = [0, 150, 333, 500]
    tb = [(human.index(a), human.index(b)) for a, b in LIMBS]
    mapping = auto_correspondence(m.rig, human, source_end_sites=m.end_sites)
    sb = [(m.rig.index(mapping[a]), m.rig.index(mapping[b])) for a, b in LIMBS]
    rest_t = _bone_dirs(human, Pose.identity(human.n_joints), tb)
    rest_s = _bone_dirs(m.rig, Pose.identity(m.rig.n_joints), sb)
    rt = prepare_retarget(m.rig, human, mapping, source_end_sites=m.end_sites)
    rtd = prepare_retarget(m.rig, human, mapping, source_end_sites=m.end_sites, mode="direction")
    clip = retarget_clip(rt, m.clip, frames=frames)
    clip_d = retarget_clip(rtd, m.clip, frames=frames)
    assert clip.n_frames == len(frames) and clip.joint_names == human.names
    moved = []
    for i, f in enumerate(frames):
        src = _bone_dirs(m.rig, m.clip.pose(f), sb)
        # "rest": every limb turns away from its rest direction by the source limb's angle.
        tgt = _bone_dirs(human, clip.pose(i), tb)
        np.testing.assert_allclose(_angle(tgt, rest_t), _angle(src, rest_s), atol=1e-3)
        # "direction": every limb points where the source limb points, in the body frame of
        # the target (both are Y-up and face +Z up to a few degrees).
        tgt_d = _bone_dirs(human, clip_d.pose(i), tb)
        assert _angle(tgt_d, src @ rtd.align.T).max() < 1e-3
        assert _angle(tgt_d, src).max() < 15.0
        moved.append(_angle(src, rest_s).max())
    assert max(moved) > 20.0  # the motion really moves the limbs
    # The hips travel like the source's, scaled by leg length.
    hips_t = [forward_kinematics(human, clip.pose(i))[human.index("pelvis"), :3, 3]
              for i in range(len(frames))]
    hips_s = [forward_kinematics(m.rig, m.clip.pose(f))[0, :3, 3] for f in frames]
    ratio = np.linalg.norm(hips_t[-1] - hips_t[0]) / np.linalg.norm(hips_s[-1] - hips_s[0])
    assert ratio == pytest.approx(rt.scale, rel=1e-9)
    assert 0.02 < rt.scale < 0.2  # CMU inches-ish (x 1/0.45 ...) onto a 1.8 m character


def test_keys_on_the_timeline(shared_data: Path, motions: dict) -> None:
    m = motions["cmu_131_01"]
    human = read_rignet(shared_data / "rigs" / "m2m_human_male_rig.txt")
    rt = prepare_retarget(m.rig, human, source_end_sites=m.end_sites)
    keys = retarget_keys(rt, m.clip, [0, 120, 240, 241], timeline_fps=24.0, start=1,
                         anchor=False)
    # 120 fps motion on a 24 fps timeline: samples 240 and 241 land on the same frame.
    assert [f for f, _ in keys] == [1, 25, 49]
    assert keys[0][1].equals(retarget_pose(rt, m.clip.pose(0)), atol=1e-12)


@pytest.mark.parametrize("name", ["cmu_131_01", "cmu_01_01_30fps"])
def test_keys_start_where_the_character_stands(shared_data: Path, motions: dict,
                                               name: str) -> None:
    m = motions[name]
    human = read_rignet(shared_data / "rigs" / "m2m_human_male_rig.txt")
    rt = prepare_retarget(m.rig, human, source_end_sites=m.end_sites)
    frames = list(range(0, m.clip.n_frames, max(1, m.clip.n_frames // 12)))
    free = retarget_keys(rt, m.clip, frames, timeline_fps=24.0, anchor=False)
    keys = retarget_keys(rt, m.clip, frames, timeline_fps=24.0)
    assert [f for f, _ in keys] == [f for f, _ in free]
    up = 1  # the GT rig is Y-up
    rest = human.positions
    pos = np.array([forward_kinematics(human, p)[:, :3, 3] for _, p in keys])
    pos_free = np.array([forward_kinematics(human, p)[:, :3, 3] for _, p in free])
    # Unanchored, the source's hip height comes on top of the character's: it floats.
    assert pos_free[:, :, up].min() - rest[:, up].min() > 0.3
    # Anchored: the first key's lowest joint is at the rest pose's lowest joint ...
    assert pos[0, :, up].min() == pytest.approx(rest[:, up].min(), abs=1e-9)
    # ... its first key's root stands over the rest root ...
    root = human.roots[0]
    ground = [0, 2]
    np.testing.assert_allclose(pos[0, root, ground], rest[root, ground], atol=1e-9)
    # ... and the motion itself (travel, limbs) is unchanged: one offset for every joint.
    shift = pos - pos_free
    np.testing.assert_allclose(shift, np.broadcast_to(shift[0, 0], shift.shape), atol=1e-9)
    for (_, a), (_, b) in zip(keys, free, strict=True):
        np.testing.assert_allclose(a.rotations, b.rotations, rtol=0, atol=1e-15)


def test_a_walk_in_place_keeps_its_bounce_and_turns(shared_data: Path, motions: dict) -> None:
    """cmu_01_01 walks: in place its root's ground travel is gone (from metres to none), its
    height and every rotation (the facing too) are the walk's."""
    m = motions["cmu_01_01_30fps"]
    human = read_rignet(shared_data / "rigs" / "m2m_human_male_rig.txt")
    rt = prepare_retarget(m.rig, human, source_end_sites=m.end_sites)
    keys = retarget_keys(rt, m.clip, list(range(0, m.clip.n_frames, 10)), timeline_fps=24.0)
    still = in_place_keys(keys, up=np.array([0.0, 1.0, 0.0]))
    tr = np.array([p.translation for _, p in keys])
    st = np.array([p.translation for _, p in still])
    assert np.ptp(tr[:, [0, 2]], axis=0).max() > 1.0  # it walks more than a metre
    np.testing.assert_allclose(st[:, [0, 2]], np.broadcast_to(tr[0, [0, 2]], st[:, [0, 2]].shape),
                               atol=1e-12)
    np.testing.assert_allclose(st[:, 1], tr[:, 1], atol=0)
    assert np.ptp(st[:, 1]) > 0.005  # the bounce stays
    for (f, a), (g, b) in zip(keys, still, strict=True):
        assert f == g and np.array_equal(a.rotations, b.rotations)
    z_up = in_place_keys(keys, up=np.array([0.0, 0.0, 1.0]))  # the other plane is the ground
    np.testing.assert_allclose(np.array([p.translation for _, p in z_up])[:, 2], tr[:, 2])


def test_edited_mapping_and_bad_mappings(shared_data: Path, motions: dict) -> None:
    m = motions["cmu_131_01"]
    human = read_rignet(shared_data / "rigs" / "m2m_human_male_rig.txt")
    mapping = auto_correspondence(m.rig, human, source_end_sites=m.end_sites)
    mapping["lowerarm_l"] = None  # the user unmaps the left forearm: it follows the upper arm
    rt = prepare_retarget(m.rig, human, mapping, source_end_sites=m.end_sites)
    out = retarget_pose(rt, m.clip.pose(300))
    assert out.rotations[human.index("lowerarm_l")] == pytest.approx([0, 0, 0, 1], abs=1e-9)
    with pytest.raises(RetargetError, match="'elbow_x'"):
        prepare_retarget(m.rig, human, {"elbow_x": "Hips"})
    with pytest.raises(RetargetError, match="motion 'Nope'"):
        prepare_retarget(m.rig, human, {"pelvis": "Nope"})
    with pytest.raises(RetargetError, match="mode"):
        prepare_retarget(m.rig, human, mapping, mode="mirror")


def test_a_skeleton_without_limbs_is_a_clear_error(motions: dict) -> None:
    chain = Rig(("a", "b", "c"), np.array([-1, 0, 1]),
                frames_from_positions(np.array([[0, 0, 0], [0, 1, 0], [0, 2, 0.0]])))
    m = motions["cmu_131_01"]
    with pytest.raises(RetargetError, match="no limbs"):
        auto_correspondence(m.rig, chain, source_end_sites=m.end_sites)


def test_a_biped_motion_onto_a_dinosaur_maps_limbs_by_place(shared_data: Path,
                                                            motions: dict) -> None:
    # The T-rex has a tail and tiny arms, so it is no biped for the landmark rules; its limbs
    # are matched by where their tips lie and where they point.
    m = motions["cmu_131_01"]
    trex = read_rignet(shared_data / "rigs" / "m2m_trex_rig.txt")
    mapping = auto_correspondence(m.rig, trex, source_end_sites=m.end_sites)
    want = {"Hips": "Hips", "Back_Leg_Lower_L": "LeftKnee", "Back_Leg_Lower_R": "RightKnee",
            "Back_Leg_Foot_L": "LeftAnkle", "Hand_L": "LeftWrist", "Hand_R": "RightWrist",
            "Head": "Head"}
    for t, s in want.items():
        assert mapping[t] == s, (t, mapping[t], s)
    assert all(mapping[n] is None for n in trex.names if n.startswith("Tail"))
    rt = prepare_retarget(m.rig, trex, mapping, source_end_sites=m.end_sites)
    assert retarget_pose(rt, Pose.identity(m.rig.n_joints)).equals(
        Pose.identity(trex.n_joints), atol=1e-9)


def test_a_fox_clip_onto_an_extracted_fox_rig(shared_data: Path) -> None:
    from geometry.bones import build_bones
    from geometry.io.meshio import load_mesh
    from geometry.skeleton import extract_skeleton

    path = shared_data / "gltf" / "m2m_fox_animations.glb"
    _, fox = read_gltf_rig(path)
    walk = next(c for c in read_gltf_animations(path, fox) if c.name == "Walk")
    ours = build_bones(extract_skeleton(load_mesh(shared_data / "meshes" / "m2m_fox.obj"))).rig
    mapping = auto_correspondence(fox, ours)
    for side in "lr":
        for end, name in (("front", "Front"), ("back", "Back")):
            lower = [n for n in ours.names if n.startswith(f"leg_{side}_{end}_")][-2]
            assert mapping[lower].startswith(f"{name}_Leg_"), (lower, mapping[lower])
            assert mapping[lower].endswith(f"_{side.upper()}")
    assert mapping["tail_1"].startswith("Tail_") and mapping["root"] == "Hips"
    # In rest mode every mapped leg bone turns from its rest direction as its source does.
    rt = prepare_retarget(fox, ours, mapping)
    clip = retarget_clip(rt, walk)
    bones = [(ours.index(n), int(ours.children(ours.index(n))[0])) for n in ours.names
             if n.startswith("leg_") and not n.endswith("_tip") and mapping[n] is not None
             and ours.children(ours.index(n)).size]
    bones = [(a, b) for a, b in bones
             if np.linalg.norm(ours.positions[b] - ours.positions[a]) > 1e-6]
    src = [(fox.index(mapping[ours.names[a]]), int(fox.children(fox.index(
        mapping[ours.names[a]]))[0])) for a, _ in bones]
    rest_t = _bone_dirs(ours, Pose.identity(ours.n_joints), bones)
    turned = []
    for i in range(0, walk.n_frames, 5):
        t_dirs = _bone_dirs(ours, clip.pose(i), bones)
        s_dirs = _bone_dirs(fox, walk.pose(i), src)
        s_rest = _bone_dirs(fox, Pose.identity(fox.n_joints), src)
        turned.append(_angle(s_dirs, s_rest).max())
        # every mapped leg bone turns by its source bone's angle (within a degree)
        np.testing.assert_allclose(_angle(t_dirs, rest_t), _angle(s_dirs, s_rest), atol=1.0)
    assert max(turned) > 15.0  # the walk really swings the legs


def test_a_z_up_quadruped_takes_the_motion_turned_into_its_orientation(shared_data: Path) -> None:
    from geometry.bones import build_bones
    from geometry.io.meshio import load_mesh
    from geometry.orientation import Orientation
    from geometry.skeleton import extract_skeleton

    path = shared_data / "gltf" / "m2m_fox_animations.glb"
    _, fox = read_gltf_rig(path)
    walk = next(c for c in read_gltf_animations(path, fox) if c.name == "Walk")
    ours = build_bones(extract_skeleton(load_mesh(shared_data / "meshes" / "m2m_fox.obj"))).rig
    # the same rig turned Z-up, facing -Y (Blender's frame)
    z_up = Orientation("+z", "-y")
    turn = z_up.frame()
    frames = ours.rest_frames.copy()
    frames[:, :3, :] = np.einsum("ij,kjl->kil", turn, frames[:, :3, :])
    turned = Rig(ours.names, ours.parents, frames)
    mapping = auto_correspondence(fox, ours)
    assert auto_correspondence(fox, turned, target_orientation=z_up) == mapping
    rt = prepare_retarget(fox, ours, mapping)
    rt_z = prepare_retarget(fox, turned, mapping, target_orientation=z_up)
    np.testing.assert_allclose(rt_z.target_up, [0.0, 0.0, 1.0])
    legs = [(ours.index(n), int(ours.children(ours.index(n))[0])) for n in ours.names
            if n.startswith("leg_") and mapping[n] is not None
            and ours.children(ours.index(n)).size]
    legs = [(a, b) for a, b in legs if np.linalg.norm(ours.positions[b] - ours.positions[a]) > 1e-6]
    rest = _bone_dirs(turned, Pose.identity(turned.n_joints), legs)
    for i in (0, 7, 15):
        p, p_z = retarget_pose(rt, walk.pose(i)), retarget_pose(rt_z, walk.pose(i))
        # the body travels the same way, turned into the character's frame
        np.testing.assert_allclose(p_z.translation, turn @ p.translation, atol=1e-9)
        # and each leg bone turns from its rest direction as it does standing Y-up
        np.testing.assert_allclose(_angle(_bone_dirs(turned, p_z, legs), rest),
                                   _angle(_bone_dirs(ours, p, legs), _bone_dirs(
                                       ours, Pose.identity(ours.n_joints), legs)), atol=1.0)
