"""Actions and timing curves in the document and in project files (version 5).

The functions of app/document/actions.py, their undo commands, the in-betweens of
app/core/playback.py (the default curves play old projects exactly as their easings did), and
the actions codec: round trips, older files, hostile values.
"""

from __future__ import annotations

import json
import re
import zipfile
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from PySide6.QtGui import QUndoStack

from app.commands.action_commands import (
    DeleteActionCommand,
    DuplicateActionCommand,
    ImportActionsCommand,
    NewActionCommand,
    RenameActionCommand,
    SwitchActionCommand,
)
from app.commands.key_commands import InsertKeyCommand
from app.core.playback import action_timing, pose_at_frame, sample_action
from app.document.actions import (
    action_names,
    all_actions,
    delete_action,
    duplicate_action,
    rename_action,
    switch_action,
)
from app.document.codecs.base import ProjectError
from app.document.document import Action, Actions, Document, DocumentState, KeyPose
from app.document.project_io import load_project, save_project, states_equal
from geometry.animation import pose_at, sample_key_poses
from geometry.errors import GeometryError
from geometry.fcurve import timing_curve
from geometry.rig import Pose
from tests.app.test_project_io import _rewrite, make_state

DATA = Path(__file__).parent / "data"


def _poses(n: int, seed: int) -> list[Pose]:
    rng = np.random.default_rng(seed)
    q = rng.normal(size=(n, 3, 4))
    return [Pose(q[i], rng.normal(size=3)) for i in range(n)]


def three_actions() -> DocumentState:
    """make_state's keys as "Walk" (active, a shaped curve on the tip), plus "Idle" and "Run"."""
    s = make_state()
    frames = [f for f, _ in s.keys]
    shaped = timing_curve(frames, ["BEZIER", "LINEAR", "LINEAR"]).moved([1], 3.0)
    default = timing_curve(frames, [k.easing for _, k in s.keys])
    idle = tuple((f, KeyPose(p, "CUBIC_IN_OUT")) for f, p in zip((1, 40), _poses(2, 3)))
    run = tuple((f, KeyPose(p, "LINEAR")) for f, p in zip((5, 9, 17, 20), _poses(4, 4)))
    run_curve = timing_curve([5, 9, 17, 20], ["SINE_IN", "BEZIER", "LINEAR", "LINEAR"])
    return replace(s, timing=(default, default, shaped),
                   actions=Actions("Walk", (Action("Idle", idle),
                                            Action("Run", run, (run_curve,) * 3)), 1))


# -- the document functions and commands ------------------------------------------------------


def test_switching_keeps_each_actions_keys_and_curves() -> None:
    s = three_actions()
    assert action_names(s) == ("Idle", "Walk", "Run")
    run = switch_action(s, "Run")
    assert run.actions.active == "Run" and [f for f, _ in run.keys] == [5, 9, 17, 20]
    assert len(run.timing) == 3 and action_names(run) == action_names(s)
    back = switch_action(switch_action(run, "Idle"), "Walk")
    assert back.keys is s.keys and back.timing is s.timing and back.actions == s.actions
    with pytest.raises(GeometryError, match="no action named 'Jump'"):
        switch_action(s, "Jump")


def test_duplicate_rename_delete() -> None:
    s = three_actions()
    d = duplicate_action(s)
    assert action_names(d) == ("Idle", "Walk", "Walk.001", "Run")
    assert d.actions.active == "Walk.001" and d.keys is s.keys and d.timing is s.timing
    assert action_names(duplicate_action(d, "Walk")) == (
        "Idle", "Walk", "Walk.002", "Walk.001", "Run")
    r = rename_action(d, "Idle", " Rest ")
    assert action_names(r) == ("Rest", "Walk", "Walk.001", "Run") and r.keys is d.keys
    with pytest.raises(GeometryError, match="already an action named 'Run'"):
        rename_action(d, "Idle", "Run")
    with pytest.raises(GeometryError, match="needs a name"):
        rename_action(d, "Idle", "  ")
    gone = delete_action(d, "Walk.001")  # the active one: its neighbour before takes over
    assert action_names(gone) == ("Idle", "Walk", "Run") and gone.actions.active == "Walk"
    assert gone.keys is s.keys
    first = delete_action(switch_action(s, "Idle"), "Idle")  # no neighbour before: the next
    assert first.actions.active == "Walk" and action_names(first) == ("Walk", "Run")
    only = delete_action(delete_action(s, "Idle"), "Run")
    with pytest.raises(GeometryError, match="last action"):
        delete_action(only, "Walk")


def test_action_commands_are_one_undo_step_each(qapp) -> None:
    doc = Document(three_actions())
    start = doc.state
    stack = QUndoStack()
    stack.push(SwitchActionCommand(doc, "Run"))
    stack.push(InsertKeyCommand(doc, 12, _poses(1, 9)[0]))  # edits the active action: Run
    assert [f for f, _ in doc.state.keys] == [5, 9, 12, 17, 20]
    stack.push(DuplicateActionCommand(doc))
    stack.push(RenameActionCommand(doc, "Run.001", "Sprint"))
    stack.push(NewActionCommand(doc, "Jump"))
    assert action_names(doc.state) == ("Idle", "Walk", "Run", "Sprint", "Jump")
    assert doc.state.keys == () and doc.state.actions.active == "Jump"
    stack.push(DeleteActionCommand(doc, "Idle"))
    assert stack.count() == 6 and action_names(doc.state) == ("Walk", "Run", "Sprint", "Jump")
    sprint = next(a for a in all_actions(doc.state) if a.name == "Sprint")
    assert [f for f, _ in sprint.keys] == [5, 9, 12, 17, 20]
    for _ in range(6):
        stack.undo()
    assert doc.state.keys is start.keys and doc.state.actions == start.actions
    assert doc.state.timing is start.timing
    stack.redo()
    assert doc.state.actions.active == "Run"


def test_imported_clips_replace_an_empty_action_and_grow_the_range(qapp) -> None:
    doc = Document(replace(make_state(), keys=()))
    walk = Action("Walk", tuple((f, KeyPose(p)) for f, p in zip((1, 60), _poses(2, 1))))
    idle = Action("Animation", tuple((f, KeyPose(p)) for f, p in zip((1, 5), _poses(2, 2))))
    stack = QUndoStack()
    stack.push(ImportActionsCommand(doc, [walk, idle], "Import animation"))
    assert action_names(doc.state) == ("Walk", "Animation")
    assert doc.state.actions.active == "Walk" and doc.state.timeline.end == 60
    stack.undo()
    assert doc.state.keys == () and action_names(doc.state) == ("Animation",)
    assert doc.state.timeline.end == 48


# -- playback: the default curves are today's easings ----------------------------------------


def test_an_old_project_plays_as_its_easings_did() -> None:
    s = load_project(DATA / "project_v4.dualpose")
    assert s.timing == () and s.actions == Actions()
    frames = [f for f, _ in s.keys]
    poses = [k.pose for _, k in s.keys]
    easings = [k.easing for _, k in s.keys]
    at = np.linspace(-3.0, 40.0, 517)
    want = sample_key_poses(frames, poses, easings, at)
    got = sample_action(s.keys, s.timing, at)
    for w, g in zip(want, got, strict=True):
        assert np.max(np.abs(w.rotations - g.rotations)) < 1e-9
        assert np.max(np.abs(w.translation - g.translation)) < 1e-9
        assert np.max(np.abs(w.stretch - g.stretch)) < 1e-9
    for f in (1, 12, 30):  # a key frame gives the key itself
        assert pose_at_frame(s.keys, s.timing, f) is pose_at(frames, poses, easings, f)


def test_a_shaped_curve_drives_its_joint_only() -> None:
    s = three_actions()
    assert action_timing(s.keys, s.timing, 3) == s.timing
    at = np.arange(1.0, 31.0)
    shaped = sample_action(s.keys, s.timing, at)
    plain = sample_action(s.keys, (), at)
    for p, q in zip(shaped, plain):
        assert np.array_equal(p.rotations[:2], q.rotations[:2])
        assert np.array_equal(p.translation, q.translation)
    assert max(np.abs(p.rotations[2] - q.rotations[2]).max() for p, q in zip(shaped, plain)) > 0.05
    # a curve of fewer keys than key-poses (a key was inserted since) gives way to the default
    fewer = replace(s, keys=s.keys[:2])
    assert action_timing(fewer.keys, fewer.timing, 3)[2] is not s.timing[2]


def test_the_exported_clip_is_what_the_window_plays() -> None:
    """app.core.export.document_clip samples the active action through its shaped curves,
    as the window's playback does (app.core.playback), frame for frame."""
    from app.core.export import document_clip

    s = three_actions()
    clip = document_clip(s)
    assert clip.name == "Walk" and clip.n_frames == 48
    played = [pose_at_frame(s.keys, s.timing, f) for f in range(1, 49)]
    # (a clip normalizes its quaternions again: an ulp)
    assert np.allclose(clip.rotations, np.stack([p.rotations for p in played]), atol=1e-12)
    assert np.array_equal(clip.translations, np.stack([p.translation for p in played]))


def test_the_root_translation_follows_the_roots_curve() -> None:
    s = make_state()
    at = np.array([4.5, 20.0])
    got = sample_action(s.keys, (), at)
    want = sample_key_poses([f for f, _ in s.keys], [k.pose for _, k in s.keys],
                            [k.easing for _, k in s.keys], at)
    assert np.allclose([p.translation for p in got], [p.translation for p in want], atol=1e-12)
    assert not np.allclose(got[0].translation, s.keys[0][1].pose.translation)


# -- project files ----------------------------------------------------------------------------


def test_actions_and_curves_round_trip(tmp_path: Path) -> None:
    s = three_actions()
    back = load_project(save_project(tmp_path / "a", s))
    assert states_equal(s, back)
    assert back.timing == s.timing and back.timing[0] is back.timing[1]  # stored once
    assert action_names(back) == ("Idle", "Walk", "Run")
    assert not states_equal(s, replace(s, actions=replace(s.actions, index=0)))
    assert not states_equal(s, switch_action(s, "Run"))
    with zipfile.ZipFile(tmp_path / "a.dualpose") as zf:
        m = json.loads(zf.read("manifest.json"))
    assert m["version"] == 5 and m["timing"]["joints"] == [0, 0, 1]
    assert "action1_key_rotations" in m["arrays"]


def _curve_key(m: dict) -> list:
    return m["timing"]["curves"][1]["keys"][0]


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda m: m["timing"].update(joints=[0, 0]), "'timing.joints' must give a curve"),
        (lambda m: m["timing"].update(joints=[0, 0, 7]), "'timing.joints' must lie in 0..1"),
        (lambda m: m["timing"]["curves"][0].update(timing=False), "'timing.curves[0].timing'"),
        (lambda m: m["timing"]["curves"][0].update(keys=[]), "'timing.curves[0].keys'"),
        (lambda m: _curve_key(m).__setitem__(0, 1e300), "timing.curves[1].keys frame"),
        (lambda m: _curve_key(m).__setitem__(1, "one"), "timing.curves[1].keys value"),
        (lambda m: _curve_key(m).__setitem__(2, "BOUNCE"), "unknown interpolation 'BOUNCE'"),
        (lambda m: _curve_key(m).__setitem__(3, "AUTO"), "unknown handle type 'AUTO'"),
        (lambda m: _curve_key(m).__setitem__(4, [1.0]), "left handle must be"),
        (lambda m: _curve_key(m)[5].__setitem__(1, float("nan")), "right handle"),
        (lambda m: _curve_key(m).pop(), "each key must be"),
        (lambda m: m["timing"]["curves"][1].update(keys=[[1, 0, "LINEAR", "FREE", [0, 0],
                                                          [0, 0]]] * 200_001),
         "more than 200000 keys"),
        (lambda m: m["actions"].update(active=""), "'actions.active' must be a name"),
        (lambda m: m["actions"].update(active="x" * 201), "'actions.active' must be a name"),
        (lambda m: m["actions"].update(active="Run"), "two actions have the same name"),
        (lambda m: m["actions"].update(index=3), "'actions.index' must lie in 0..2"),
        (lambda m: m["actions"].update(others={}), "'actions.others' must be a list"),
        (lambda m: m["actions"].update(others=[{"name": f"a{i}"} for i in range(1000)]),
         "fewer than 1000 actions"),
        (lambda m: m["actions"]["others"][0].update(name=7), "'actions.others[0].name'"),
        (lambda m: m["actions"]["others"][1]["keys"].update(frames=[5, 9, 9, 20]),
         "'actions.others[1].keys.frames' must be sorted"),
        (lambda m: m["actions"]["others"][1]["timing"].update(joints=[0]),
         "'actions.others[1].timing.joints'"),
        (lambda m: m["arrays"]["action1_key_rotations"].update(shape=[4, 2, 4]),
         "actions.others[1].keys key rotations: shape"),
    ],
)
def test_hostile_actions_are_a_clear_error(tmp_path: Path, edit, message: str) -> None:
    good = save_project(tmp_path / "good.dualpose", three_actions())
    bad = _rewrite(good, tmp_path / "bad.dualpose", manifest=edit)
    with pytest.raises(ProjectError, match=re.escape(message)):
        load_project(bad)


def test_curves_without_a_rig_are_refused(tmp_path: Path) -> None:
    good = save_project(tmp_path / "good.dualpose", three_actions())
    bad = _rewrite(good, tmp_path / "bad.dualpose",
                   manifest=lambda m: m.update(rig=None, pose=None, keys=None, actions=None))
    with pytest.raises(ProjectError, match="'timing' is stored but the project has no rig"):
        load_project(bad)


@pytest.mark.parametrize("version", [1, 2, 3, 4])
def test_older_versions_load_with_one_action(tmp_path: Path, version: int) -> None:
    """A file of each older version (the v4 reference, its version lowered and the entries
    that version lacks removed) loads with one action "Animation" and the default curves."""
    def older(m: dict) -> None:
        m.update(version=version)
        if version < 4:
            m.pop("orientation")
        if version < 3:
            m["pose"].pop("stretch")
            m["keys"].pop("stretches")
            for k in ("rebuild", "keep_volume"):
                m["smoothing"].pop(k)
        if version < 2:
            for k in ("region", "falloff", "selection", "references"):
                m["smoothing"].pop(k)

    path = _rewrite(DATA / "project_v4.dualpose", tmp_path / f"v{version}.dualpose",
                    manifest=older)
    s = load_project(path)
    assert s.timing == () and action_names(s) == ("Animation",)
    assert [f for f, _ in s.keys] == [1, 12, 30]


def test_binding_shows_the_dual_resolution_once_and_drops_the_old_rigs_actions(qapp) -> None:
    """BindSkinCommand: a character bound for the first time on the default LBS shows the dual
    resolution; a bound LBS project re-bound, or another method chosen first, keeps its method;
    the old rig's keys, curves and actions go (undo brings them back)."""
    from app.commands.rig_commands import BindSkinCommand
    from app.document.document import SmoothingSettings
    from geometry.deform import Method

    s = three_actions()
    rig = s.rig
    stack = QUndoStack()
    lbs_project = Document(replace(s, smoothing=SmoothingSettings(method=Method.LBS)))
    stack.push(BindSkinCommand(lbs_project, rig))
    assert lbs_project.state.smoothing.method is Method.LBS
    assert lbs_project.state.keys == () and lbs_project.state.timing == ()
    assert action_names(lbs_project.state) == ("Animation",)
    stack.undo()
    assert action_names(lbs_project.state) == ("Idle", "Walk", "Run")
    fresh = Document(DocumentState(mesh=s.mesh))
    stack.push(BindSkinCommand(fresh, rig))
    assert fresh.state.smoothing.method is Method.DUAL_RESOLUTION
    stack.undo()
    assert fresh.state.smoothing.method is Method.LBS and fresh.state.rig is None
    dqs = Document(DocumentState(mesh=s.mesh, smoothing=SmoothingSettings(method=Method.DQS)))
    stack.push(BindSkinCommand(dqs, rig))
    assert dqs.state.smoothing.method is Method.DQS
