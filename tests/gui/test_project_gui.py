"""Project files in the window (save, open, modified marker, unsaved-work prompt, autosave and
recovery, bad files) and motion interchange (BVH import through the mapping dialog, glTF
animation import, glTF export)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from PySide6.QtCore import Qt, QTimer
from PySide6.QtWidgets import QApplication, QMessageBox

import resources
from app.document import project_io
from geometry.io.gltf_skin import read_gltf_animations, read_gltf_rig
from geometry.io.meshio import load_mesh
from geometry.io.rignet import read_rignet
from geometry.retarget import prepare_retarget, retarget_pose
from geometry.rig import Pose, forward_kinematics
from tests.gui.harness import activate, settle
from tests.rigs import rigged


@pytest.fixture(scope="module")
def human(shared_data: Path):
    return read_gltf_rig(shared_data / "gltf" / "m2m_human_male.glb")


def _with_keys(w, human, qtbot):
    mesh, rig = human
    w.document.apply(mesh=mesh, rig=rig, pose=Pose.identity(rig.n_joints))
    w.undo_stack.clear()
    ac = w.animation_controller
    for frame, deg in ((1, 0.0), (12, 40.0)):
        ac.go_to(frame)
        pose = Pose.identity(rig.n_joints).with_rotation(
            rig.index("upperarm_r"), [0.0, 0.0, np.sin(np.radians(deg) / 2), np.cos(
                np.radians(deg) / 2)])
        w.document.apply(pose=pose)
        ac.insert_key()
    ac.set_easing("EXPO_IN_OUT", 12)
    settle(qtbot)


def _answer_prompt(pc, button: QMessageBox.StandardButton, log: list[str]) -> None:
    """Click ``button`` of the unsaved-work prompt as soon as it is up (it runs a local loop)."""

    def click() -> None:
        box = pc.prompt_box
        if box is None or not box.isVisible():
            QTimer.singleShot(10, click)
            return
        log.append(box.text())
        box.button(button).click()

    QTimer.singleShot(10, click)


def test_save_and_open_round_trip_with_title_marker(make_window, human, qtbot, tmp_path) -> None:
    w = make_window()
    _with_keys(w, human, qtbot)
    pc = w.project_controller
    assert w.isWindowModified()
    rig = w.document.state.rig
    odd = Pose.identity(rig.n_joints).with_rotation(rig.index("head"), [0.0, 0.3, 0.0, 0.95])
    w.document.apply(pose=odd)  # posed but not keyed: the project keeps it
    default = np.array(w.viewport.camera_state().position)
    w.viewport.plotter.camera.azimuth = 40.0  # a view of the user's own
    assert np.linalg.norm(np.array(w.viewport.camera_state().position) - default) > 0.1
    assert pc.save_as(tmp_path / "walk")  # the dialog-free path of File > Save As
    path = tmp_path / "walk.dualpose"
    assert path.is_file() and pc.path == path
    assert not w.isWindowModified() and w.windowTitle().startswith("walk.dualpose[*]")
    from app import settings as st

    assert st.recent_files(w.settings)[0] == path  # File > Open Recent lists it
    w.animation_controller.delete_key(12)
    assert w.isWindowModified()
    w.undo_stack.undo()
    assert not w.isWindowModified()  # back at the saved state

    w2 = make_window()
    assert w2.open_file(path)  # the shell's File > Open hands projects to the project controller
    assert project_io.states_equal(w2.document.state, w.document.state)
    assert w2.document.state.key_frames() == (1, 12)
    assert w2.document.state.pose.equals(odd, atol=1e-12)  # the saved pose, not re-posed
    assert w2.document.state.keys[1][1].easing == "EXPO_IN_OUT"
    assert w2.windowTitle().startswith("walk.dualpose") and not w2.isWindowModified()
    assert w2.undo_stack.count() == 0
    # the view is saved with the project and restored
    cam1, cam2 = w.viewport.camera_state(), w2.viewport.camera_state()
    assert w.document.state.view is not None
    np.testing.assert_allclose(cam2.position, cam1.position, rtol=1e-9)
    np.testing.assert_allclose(cam2.focal_point, cam1.focal_point, rtol=1e-9)
    # the opened keys drive the skin: frame 12 shows the key's pose
    w2.animation_controller.go_to(5)
    w2.animation_controller.go_to(12)
    assert w2.document.state.pose.equals(w.document.state.keys[1][1].pose)
    # Ctrl+S saves to the same file again
    w2.animation_controller.insert_key()
    assert w2.isWindowModified() and w2.project_controller.save()
    assert not w2.isWindowModified()
    assert project_io.load_project(path).key_frames() == (1, 12)


def test_close_prompt_cancel_keeps_the_window_and_discard_closes(make_window, human, qtbot) -> None:
    w = make_window()
    _with_keys(w, human, qtbot)
    pc = w.project_controller
    log: list[str] = []
    _answer_prompt(pc, QMessageBox.StandardButton.Cancel, log)
    w.act_quit.trigger()  # File > Quit
    assert log and "unsaved changes" in log[0]
    assert w.isVisible() and w.document.state.key_frames() == (1, 12)
    _answer_prompt(pc, QMessageBox.StandardButton.Discard, log)
    w.act_quit.trigger()
    assert len(log) == 2 and not w.isVisible()


def test_opening_over_unsaved_work_asks_and_cancel_keeps_it(make_window, human, qtbot,
                                                            tmp_path) -> None:
    w = make_window()
    _with_keys(w, human, qtbot)
    project_io.save_project(tmp_path / "other.dualpose", project_io.DocumentState())
    before = w.document.state
    log: list[str] = []
    _answer_prompt(w.project_controller, QMessageBox.StandardButton.Cancel, log)
    assert not w.project_controller.open_project(tmp_path / "other.dualpose")
    assert log and w.document.state is before
    # dropped on the 3D view, a project opens (after the same question: Discard this time)
    from tests.gui.test_main_window import _drop

    _answer_prompt(w.project_controller, QMessageBox.StandardButton.Discard, log)
    assert _drop(w.viewport.strokes, tmp_path / "other.dualpose") == (True, True)
    qtbot.waitUntil(lambda: w.project_controller.path == tmp_path / "other.dualpose",
                    timeout=5000)
    assert len(log) == 2 and w.document.state.mesh is None and not w.isWindowModified()


def test_corrupt_or_unwritable_project_shows_an_error_and_keeps_everything(
        make_window, human, qtbot, tmp_path) -> None:
    w = make_window()
    _with_keys(w, human, qtbot)
    before, count = w.document.state, w.undo_stack.count()
    bad = tmp_path / "broken.dualpose"
    bad.write_bytes(b"PK\x03\x04 this is not a zip at all")
    w.undo_stack.setClean()  # nothing unsaved: no prompt before opening
    messages: list[str] = []
    w.error_shown.connect(messages.append)
    assert not w.open_file(bad)
    assert messages and "broken.dualpose" in messages[-1]
    assert w.error_box is not None and w.error_box.isVisible()
    w.error_box.done(0)
    assert w.document.state is before and w.undo_stack.count() == count
    # a save into a missing folder: a dialog, the work is still unsaved
    w.animation_controller.delete_key(12)
    assert not w.project_controller.save_as(tmp_path / "nope" / "x.dualpose")
    assert "does not exist" in messages[-1] and w.isWindowModified()
    w.error_box.done(0)


def test_autosave_and_recovery_offer(make_window, human, qtbot, tmp_path) -> None:
    w = make_window()
    _with_keys(w, human, qtbot)
    pc = w.project_controller
    assert pc.autosave_timer.isActive() and pc.autosave_timer.interval() >= 60_000
    rec = pc.autosave()
    try:
        assert rec == project_io.recovery_path() and rec.is_file()
        assert str(rec).startswith(str(project_io.config_dir()))  # the tests' folder
        assert pc.autosave() is None  # nothing new since
        saved_state = w.document.state
        # a new window (next start after a crash) offers it; Restore brings the work back
        w2 = make_window()
        qtbot.waitUntil(lambda: w2.project_controller.recovery_box is not None, timeout=3000)
        box = w2.project_controller.recovery_box
        assert "unsaved work" in box.text()
        w2.project_controller.restore_button.click()
        settle(qtbot)
        assert project_io.states_equal(w2.document.state, saved_state)
        assert w2.isWindowModified()  # restored work is unsaved until saved
        assert project_io.find_recovery() is None
    finally:
        project_io.discard_recovery()
    # a clean close removes the window's own recovery file
    w.project_controller.autosave()
    assert project_io.recovery_path().is_file()
    w.close()
    assert not project_io.recovery_path().exists()


def test_bvh_import_through_the_mapping_dialog(make_window, shared_data, qtbot) -> None:
    w = make_window()
    mesh, rig = rigged(shared_data, "m2m_human_male")
    w.document.apply(mesh=mesh, rig=rig, pose=Pose.identity(rig.n_joints))
    w.undo_stack.clear()
    pc = w.interchange_controller
    motion_path = shared_data / "motion" / "cmu_01_01_30fps.bvh"
    dialog = pc.import_bvh(motion_path)
    assert dialog is not None and dialog.isVisible()
    mapping = dialog.mapping()
    assert mapping["thigh_l"] == "LeftUpLeg" and mapping["head"] == "Head"  # automatic
    dialog.set_source("head", None)  # an edit in the dialog
    assert dialog.mode == "rest"
    dialog.step_spin.setValue(6)
    dialog.buttons.button(dialog.buttons.StandardButton.Ok).click()
    settle(qtbot)
    s = w.document.state
    assert w.undo_stack.undoText() == "Import motion cmu_01_01_30fps.bvh"
    from geometry.io.bvh import read_bvh

    motion = read_bvh(motion_path)
    frames = s.key_frames()
    n_expected = int(motion.clip.duration * s.timeline.fps) // 6 + 1
    assert abs(len(frames) - n_expected) <= 1 and frames[0] == 1
    assert np.all(np.diff(frames) <= 6) and s.timeline.end >= frames[-1]
    assert all(k.easing == "LINEAR" for _, k in s.keys)
    # the first key is the motion's first frame retargeted with the edited mapping; in rest
    # mode the motion's rest pose maps onto the rig's rest pose
    edited = dict(mapping, head=None)
    rt = prepare_retarget(motion.rig, rig, edited, source_end_sites=motion.end_sites)
    want = retarget_pose(rt, motion.clip.pose(0))
    first = s.keys[0][1].pose
    np.testing.assert_allclose(first.rotations, want.rotations, atol=1e-9)
    assert retarget_pose(rt, Pose.identity(motion.rig.n_joints)).equals(
        Pose.identity(rig.n_joints), atol=1e-9)
    # "start where the character stands": one offset for all keys puts the first key's feet on
    # the rest pose's ground and its root over the rest root; the travel is the motion's
    rest = rig.rest_frames[:, :3, 3]
    at0 = forward_kinematics(rig, first)[:, :3, 3]
    assert at0[:, 1].min() == pytest.approx(rest[:, 1].min(), abs=1e-9)
    np.testing.assert_allclose(at0[0, [0, 2]], rest[0, [0, 2]], atol=1e-9)
    last = retarget_pose(rt, motion.clip.pose(motion.clip.n_frames - 1))
    np.testing.assert_allclose(s.keys[-1][1].pose.translation - first.translation,
                               last.translation - want.translation, atol=1e-9)
    assert abs(want.translation[1]) > 0.5  # the raw motion floats at its own hip height
    # the head, unmapped, keeps its rest rotation in every key
    h = rig.index("head")
    assert all(np.allclose(np.abs(k.pose.rotations[h]), [0, 0, 0, 1]) for _, k in s.keys)
    w.undo_stack.undo()
    assert w.document.state.keys == ()


def test_bvh_import_without_a_rig_broken_or_onto_a_rig_without_limbs_says_why(
        make_window, shared_data, qtbot, tmp_path) -> None:
    w = make_window()
    messages: list[str] = []
    w.error_shown.connect(messages.append)
    assert w.interchange_controller.import_bvh(shared_data / "motion" / "cmu_131_01.bvh") is None
    assert "no rig" in messages[-1]
    w.error_box.done(0)
    human = read_rignet(shared_data / "rigs" / "m2m_human_male_rig.txt")
    w.document.apply(rig=human, pose=Pose.identity(human.n_joints))
    broken = tmp_path / "broken.bvh"
    broken.write_text("HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0 0\n  CHANNELS 3 Xposition Ypos"
                      "ition Wiggle\n}\nMOTION\nFrames: 1\nFrame Time: 0.1\n0 0 0\n")
    assert w.interchange_controller.import_bvh(broken) is None
    assert "broken.bvh" in messages[-1] and w.document.state.keys == ()
    w.error_box.done(0)
    from geometry.rig import Rig, frames_from_positions

    stick = Rig(("a", "b", "c"), np.array([-1, 0, 1]),
                frames_from_positions(np.array([[0, 0, 0], [0, 1, 0], [0, 2, 0.0]])))
    w.document.apply(rig=stick, pose=Pose.identity(stick.n_joints))
    assert w.interchange_controller.import_bvh(shared_data / "motion" / "cmu_131_01.bvh") is None
    assert "no limbs" in messages[-1] and w.document.state.keys == ()
    w.error_box.done(0)


def test_every_gltf_animation_becomes_an_action_and_exports_again(make_window, shared_data,
                                                                 tmp_path) -> None:
    """The fox's animations become one action each (the empty first action gives way), one
    undo step; File > Import Motion In Place takes the walk's travel out; File > Export glTF
    writes every action as an animation."""
    from app.document.actions import action_names, all_actions

    w = make_window()
    path = shared_data / "gltf" / "m2m_fox_animations.glb"
    mesh, rig = read_gltf_rig(path)
    w.document.apply(mesh=mesh, rig=rig, pose=Pose.identity(rig.n_joints))
    w.undo_stack.clear()
    pc = w.interchange_controller
    fps = w.document.state.timeline.fps
    clips = read_gltf_animations(path, rig, fps=fps)
    names = tuple(c.name for c in clips)
    assert len(names) == 14 and "Walk" in names
    assert pc.import_gltf_animation(path)
    s = w.document.state
    assert action_names(s) == names and s.actions.active == names[0]
    assert w.undo_stack.count() == 1 and w.undo_stack.undoText().startswith("Import 14 anim")
    for act, clip in zip(all_actions(s), clips, strict=True):
        assert len(act.keys) == clip.n_frames and act.keys[2][1].pose.equals(clip.pose(2))
    out = tmp_path / "fox_all.glb"
    assert pc.export_gltf(out)
    assert [c.name for c in read_gltf_animations(out, read_gltf_rig(out)[1])] == list(names)
    w.undo_stack.undo()
    assert action_names(w.document.state) == ("Animation",) and w.document.state.keys == ()
    # in place: the walk's root stays over its first key's ground point
    walk = names.index("Walk")
    pc.act_in_place.trigger()
    assert pc.act_in_place.isChecked()
    assert pc.import_gltf_animation(path, clip_index=walk)
    s = w.document.state
    tr = np.array([k.pose.translation for _, k in s.keys])
    moving = np.array([clips[walk].translations[0], clips[walk].translations[-1]])
    up = s.orientation.up_vector
    ground = np.eye(3)[np.abs(up) < 0.5]
    assert np.ptp(moving @ ground.T, axis=0).max() > 1e-3  # the glTF walk travels
    assert np.ptp(tr @ ground.T, axis=0).max() < 1e-9
    np.testing.assert_allclose(tr @ up, clips[walk].translations[:len(tr)] @ up, atol=1e-9)


def test_gltf_animation_import_and_gltf_export(make_window, shared_data, qtbot,
                                               tmp_path) -> None:
    w = make_window()
    path = shared_data / "gltf" / "m2m_fox_animations.glb"
    mesh, rig = read_gltf_rig(path)
    w.document.apply(mesh=mesh, rig=rig, pose=Pose.identity(rig.n_joints))
    w.undo_stack.clear()
    pc = w.interchange_controller
    clips = read_gltf_animations(path, rig, fps=w.document.state.timeline.fps)
    i = next(k for k, c in enumerate(clips) if c.name == "Walk")
    assert pc.import_gltf_animation(path, clip_index=i)
    s = w.document.state
    walk = clips[i]
    assert len(s.keys) == walk.n_frames and s.key_frames()[0] == s.timeline.start
    assert s.keys[3][1].pose.equals(walk.pose(3))
    assert w.undo_stack.undoText() == "Import animation Walk"
    # File > Export glTF: the keys sampled at every frame of the range
    out = tmp_path / "fox_walk.glb"
    w.document.apply(timeline=type(s.timeline)(s.timeline.start, s.key_frames()[-1],
                                               s.timeline.fps, 1, True))
    assert pc.export_gltf(out)
    back_mesh, back_rig = read_gltf_rig(out)
    assert back_rig.n_joints == rig.n_joints and back_mesh.n_vertices == mesh.n_vertices
    got = read_gltf_animations(out, back_rig)
    assert len(got) == 1 and got[0].n_frames == s.key_frames()[-1] - s.timeline.start + 1
    k = 5
    np.testing.assert_allclose(np.abs(np.sum(got[0].rotations[k] * walk.rotations[k], axis=1)),
                               1.0, atol=1e-5)
    # File > Export BVH of the same animation
    from geometry.io.bvh import read_bvh

    bvh = tmp_path / "fox_walk.bvh"
    assert pc.export_bvh(bvh)
    motion = read_bvh(bvh)
    assert motion.rig.n_joints == rig.n_joints
    assert motion.clip.n_frames == s.key_frames()[-1] - s.timeline.start + 1
    # an unwritable path: a clear dialog
    messages: list[str] = []
    w.error_shown.connect(messages.append)
    assert not pc.export_gltf(tmp_path / "missing" / "x.glb")
    assert messages and w.error_box is not None
    w.error_box.done(0)
    assert w.document.state.keys == s.keys


def test_file_menu_lists_project_and_interchange_actions(make_window, qtbot) -> None:
    w = make_window()
    texts = [a.text() for a in w.menu_named("File").actions() if not a.isSeparator()]
    for t in ("Open &Project…", "&Save Project", "Save Project &As…", "Import BVH &Motion…",
              "Import glTF A&nimation…", "&Export glTF…", "Export &BVH…", "&Quit"):
        assert t in texts
    assert texts[-1] == "&Quit"
    pc = w.project_controller
    assert pc.act_save.shortcut().toString() == "Ctrl+S"
    assert pc.act_save_as.shortcut().toString() == "Ctrl+Shift+S"
    assert not w.interchange_controller.act_import_bvh.isEnabled()  # no rig yet
    assert QApplication.activeModalWidget() is None


def test_render_is_offered_as_soon_as_a_mesh_is_open(make_window, qtbot) -> None:
    # a mesh without a rig can be rendered: File > Render Animation must not wait for a rig
    w = make_window()
    ic = w.interchange_controller
    assert not ic.act_render.isEnabled() and not ic.act_render_video.isEnabled()
    assert w.open_file(resources.demo_character_path())
    assert w.document.state.rig is None
    assert ic.act_render.isEnabled() and ic.act_render_video.isEnabled()
    activate(qtbot, w)
    qtbot.keyClick(w, Qt.Key.Key_F12, Qt.KeyboardModifier.ControlModifier)
    qtbot.waitUntil(lambda: ic.render_dialog_box is not None, timeout=3000)
    assert ic.render_dialog_box.isVisible()
    ic.render_dialog_box.done(0)


def test_render_animation_writes_the_view_of_every_frame(make_window, human, qtbot,
                                                         tmp_path) -> None:
    from PySide6.QtGui import QImage

    w = make_window()
    _with_keys(w, human, qtbot)
    w.animation_controller.go_to(7)
    w.document.apply(timeline=type(w.document.state.timeline)(1, 12, 24.0, 7, True))
    w.animation_controller.go_to(3)
    job = w.interchange_controller.render_animation(tmp_path / "frames", start=7, end=12)
    assert job is not None and job.frames == list(range(7, 13))
    qtbot.waitUntil(lambda: job.done, timeout=30000)
    files = sorted((tmp_path / "frames").glob("*.png"))
    assert [f.name for f in files] == [f"frame_{k:04d}.png" for k in range(7, 13)]
    vp = w.viewport.screenshot()
    imgs = []
    for f in (files[0], files[-1]):
        img = QImage(str(f)).convertToFormat(QImage.Format.Format_RGB888)
        assert (img.width(), img.height()) == (vp.shape[1], vp.shape[0])
        buf = np.frombuffer(img.constBits(), np.uint8).reshape(img.height(), img.bytesPerLine())
        imgs.append(buf[:, : 3 * img.width()].astype(np.int64))
    assert np.abs(imgs[0] - imgs[1]).sum() > 1000  # the arm moved between the keys
    assert w.document.state.timeline.current == 3  # back where the user was
    assert "wrote 6 frames" in w.statusBar().currentMessage()
    # Cancel stops after the current frame
    job = w.interchange_controller.render_animation(tmp_path / "cut", start=1, end=12)
    job.cancel()
    qtbot.waitUntil(lambda: job.done, timeout=10000)
    assert len(list((tmp_path / "cut").glob("*.png"))) < 12 and job.cancelled


def test_render_video_is_the_view_of_every_frame_and_cancel_keeps_the_old_file(
        make_window, human, qtbot, tmp_path) -> None:
    from tests.app.test_media import decode_video

    w = make_window()
    _with_keys(w, human, qtbot)
    w.document.apply(timeline=type(w.document.state.timeline)(1, 12, 12.0, 1, True))
    pc = w.interchange_controller
    assert pc.act_render_video.isEnabled()
    video = tmp_path / "arm.mp4"
    job = pc.render_animation(video, start=3, end=10, overlays=True)  # the viewport itself
    assert job is not None
    qtbot.waitUntil(lambda: job.done, timeout=30000)
    assert job.error is None and job.written == [video]
    meta, frames = decode_video(video)
    vp = w.viewport.screenshot()
    assert meta["fps"] == pytest.approx(12.0)  # the timeline's rate
    assert frames.shape[0] == 8
    assert frames.shape[1:3] == (vp.shape[0] + vp.shape[0] % 2, vp.shape[1] + vp.shape[1] % 2)
    # the last video frame is the view at frame 10, up to the codec's loss
    w.animation_controller.go_to(10)
    view = w.viewport.screenshot().astype(np.int64)
    got = frames[-1][: view.shape[0], : view.shape[1]].astype(np.int64)
    assert np.abs(got - view).mean() < 4.0
    assert np.abs(frames[0].astype(np.int64) - frames[-1]).mean() > 0.2  # the arm moved
    assert "Rendered 8 frames into arm.mp4" in w.statusBar().currentMessage()
    # A cancelled render leaves the previous video as it was, and no temporary file.
    before = video.read_bytes()
    job = pc.render_animation(video, start=1, end=12)
    job.cancel()
    qtbot.waitUntil(lambda: job.done, timeout=10000)
    assert job.cancelled and video.read_bytes() == before
    # (window.ini is the test's settings file: the render remembers where it saved)
    assert sorted(p.name for p in tmp_path.iterdir() if p.name != "window.ini") == ["arm.mp4"]
    assert "nothing was written" in w.statusBar().currentMessage()
    # An output folder that cannot exist is a message, not a crash.
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    assert pc.render_animation(blocker / "sub" / "x.mp4") is None
    assert "cannot create the folder" in w.error_box.text()
    w.error_box.done(0)


def test_export_with_corrective_shapes_bakes_the_smoothed_keys(make_window, human, qtbot,
                                                               tmp_path) -> None:
    from geometry.deform import deform_solve
    from geometry.io.gltf_export import top_influences
    from geometry.io.gltf_io import load_gltf, read_accessor
    from geometry.rig import skinning_matrices
    from tests.gui.test_deform_gui import choose

    w = make_window()
    _with_keys(w, human, qtbot)
    pc, dc = w.interchange_controller, w.deform_controller
    errors: list[str] = []
    w.error_shown.connect(errors.append)
    out = tmp_path / "smooth.glb"
    # With plain LBS there is nothing to bake: a message, no file.
    assert not pc.export_gltf(out, corrective=True)
    assert "choose a smoothing method" in errors[-1] and not out.exists()
    choose(w, qtbot, "TAUBIN_FULL")
    assert pc.act_export_corrected.isEnabled()
    assert pc.export_gltf(out, corrective=True)
    assert "2 corrective shapes" in w.statusBar().currentMessage()
    s = w.document.state
    g = load_gltf(out)
    prim = g.meshes[0].primitives[0]
    assert len(prim.targets) == 2  # one per key (frames 1 and 12)
    weights_ch = [c for c in g.animations[0].channels if c.target.path == "weights"]
    times = read_accessor(g, g.animations[0].samplers[weights_ch[0].sampler].input, out)[:, 0]
    np.testing.assert_allclose(times, [0.0, 11 / s.timeline.fps], atol=1e-6)
    # At the bent key, skinning (with the file's four weights) of rest + shape is what the
    # window shows for that key with full-resolution Taubin.
    shape = read_accessor(g, prim.targets[1]["POSITION"], out).astype(float)
    pose = s.keys[1][1].pose
    exact = deform_solve(dc.prepared.data, pose, with_normals=False).vertices
    joints, values = top_influences(s.rig.weights)
    mats = skinning_matrices(s.rig, pose)
    blend = np.einsum("nk,nkab->nab", values, mats[joints])
    moved = np.einsum("nab,nb->na", blend[:, :3, :3], s.mesh.vertices + shape) + blend[:, :3, 3]
    diag = s.mesh.bbox_diagonal
    assert np.abs(moved - exact).max() < 1e-4 * diag
    plain = np.einsum("nab,nb->na", blend[:, :3, :3], s.mesh.vertices) + blend[:, :3, 3]
    assert np.abs(plain - exact).max() > 1e-3 * diag  # the shape carries a real correction


def test_a_gltf_clip_of_another_skeleton_is_retargeted_through_the_mapping_dialog(
        make_window, shared_data, qtbot) -> None:
    from geometry.binding import bind_skin
    from geometry.bones import build_bones
    from geometry.retarget import auto_correspondence
    from geometry.skeleton import extract_skeleton

    w = make_window()
    mesh = load_mesh(shared_data / "meshes" / "m2m_fox.obj")
    rig = build_bones(extract_skeleton(mesh)).rig
    rig = rig.with_weights(bind_skin(mesh, rig))
    w.document.apply(mesh=mesh, rig=rig, pose=Pose.identity(rig.n_joints))
    w.undo_stack.clear()
    path = shared_data / "gltf" / "m2m_fox_animations.glb"
    _, fox = read_gltf_rig(path)
    clips = read_gltf_animations(path, fox)
    walk = next(i for i, c in enumerate(clips) if c.name == "Walk")
    pc = w.interchange_controller
    assert pc.import_gltf_animation(path, clip_index=walk)  # opens the mapping dialog
    dialog = pc.mapping_dialog
    assert dialog is not None and dialog.isVisible()
    assert dialog.mapping() == auto_correspondence(fox, rig)
    assert dialog.mapping()["leg_l_front_3"] == "Front_Leg_Lower_L"
    dialog.buttons.button(dialog.buttons.StandardButton.Ok).click()
    settle(qtbot)
    s = w.document.state
    assert w.undo_stack.undoText().startswith("Import motion Walk")
    assert len(s.keys) >= 5  # the dialog's default step over a one-second walk
    # the legs swing: the front left lower leg turns by tens of degrees over the walk
    j = rig.index("leg_l_front_3")
    tip = int(rig.children(j)[0])
    rest_dir = rig.positions[tip] - rig.positions[j]
    turns = []
    for _, key in s.keys:
        p = forward_kinematics(rig, key.pose)[:, :3, 3]
        d = p[tip] - p[j]
        cos = d @ rest_dir / np.linalg.norm(d) / np.linalg.norm(rest_dir)
        turns.append(np.degrees(np.arccos(np.clip(cos, -1, 1))))
    assert max(turns) > 10.0
    w.undo_stack.undo()
    assert w.document.state.keys == ()


def _damaged_recovery(kind: str) -> Path:
    from tests.app.test_project_io import _rewrite, make_state

    rec = project_io.save_recovery(make_state())
    if kind == "truncated":
        rec.write_bytes(rec.read_bytes()[:300])
    else:  # the manifest reads, an array does not
        good = rec.with_name("good.dualpose")
        rec.rename(good)
        _rewrite(good, rec, replace_member=("arrays/mesh_vertices.npy", b"\x93NUMPY garbage"))
        good.unlink()
    return rec


@pytest.mark.parametrize("kind", ["truncated", "damaged"])
def test_a_damaged_recovery_file_is_reported_once_and_kept(make_window, qtbot, kind) -> None:
    rec = _damaged_recovery(kind)
    try:
        w = make_window()
        pc = w.project_controller
        if kind == "damaged":  # offered (its manifest is fine); Restore fails
            qtbot.waitUntil(lambda: pc.recovery_box is not None, timeout=3000)
            qtbot.mouseClick(pc.restore_button, Qt.MouseButton.LeftButton)
            settle(qtbot)
        qtbot.waitUntil(lambda: w.error_box is not None and w.error_box.isVisible(),
                        timeout=3000)
        text = w.error_box.text() + w.error_box.informativeText()
        assert "autosave.damaged-" in text, text
        w.error_box.done(0)
        (aside,) = rec.parent.glob("autosave.damaged-*.dualpose")
        assert aside.is_file() and not rec.exists()
        # the next start says nothing more
        w2 = make_window()
        qtbot.wait(200)
        assert w2.project_controller.recovery_box is None
        assert w2.error_box is None or not w2.error_box.isVisible()
    finally:
        for p in rec.parent.glob("autosave*.dualpose"):
            p.unlink()
