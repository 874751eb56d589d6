"""What the window renders and exports: every rendered frame is the fine mesh, a clean render
equals ``dualpose render`` of the same project, the render dialog's choices, and Export glTF
says when it leaves the smoothing out.

The character is the Mixamo-style human of the shared data (``gltf/m2m_human_male.glb``: 7.4k
vertices, 13.8k faces, 66 joints) with two keys on its right arm.
"""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from PySide6.QtCore import QPoint, Qt

from app.cli import main
from app.controllers import deform_controller as deform_module
from app.core.render import FrameRenderer, document_camera, frame_poses
from geometry.deform import deform_solve
from geometry.io.gltf_skin import read_gltf_rig
from geometry.mesh import TriMesh
from tests.app.test_media import decode_video
from tests.gui.harness import activate
from tests.gui.test_deform_gui import choose
from tests.gui.test_project_gui import _with_keys


@pytest.fixture(scope="module")
def human(shared_data: Path):
    return read_gltf_rig(shared_data / "gltf" / "m2m_human_male.glb")


def _image(path: Path) -> np.ndarray:
    return np.asarray(Image.open(path).convert("RGB")).astype(np.int64)


def _off(a: np.ndarray, b: np.ndarray) -> float:
    """The fraction of pixels where two pictures differ by more than OFF_LEVELS."""
    return float((np.abs(a - b).max(axis=2) > OFF_LEVELS).mean())


def _slow_fine_dual(w, human, qtbot, monkeypatch) -> None:
    """Two keys, the dual-resolution method, and a fine mesh measured slower than a frame: the
    condition under which quick successive poses draw the coarse proxy in the viewport."""
    _with_keys(w, human, qtbot)
    w.document.apply(timeline=type(w.document.state.timeline)(1, 10, 24.0, 1, True))
    choose(w, qtbot, "DUAL_RESOLUTION")
    dc = w.deform_controller
    monkeypatch.setattr(deform_module, "REMEASURE_S", 1e12)  # keep the measured figure
    dc.fine_draw_ms = 1e3  # a second a fine frame: far above 1/24 s
    assert dc._fine_too_slow()


def _open_dialog(w, qtbot, key_modifiers):
    """File > Render Animation (Ctrl+F12) or Render Video (Ctrl+Shift+F12) by its shortcut."""
    activate(qtbot, w)
    qtbot.keyClick(w, Qt.Key.Key_F12, key_modifiers)
    qtbot.waitUntil(lambda: w.interchange_controller.render_dialog_box is not None, timeout=3000)
    dialog = w.interchange_controller.render_dialog_box
    qtbot.waitExposed(dialog)
    return dialog


def _render_from(dialog, qtbot, w, output: Path):
    """Type the output into the dialog and press Render; wait for the frames."""
    edit = dialog.output_edit
    qtbot.mouseClick(edit, Qt.MouseButton.LeftButton)
    qtbot.keyClick(edit, Qt.Key.Key_A, Qt.KeyboardModifier.ControlModifier)
    qtbot.keyClicks(edit, str(output))
    qtbot.mouseClick(dialog.render_button, Qt.MouseButton.LeftButton)
    job = w.interchange_controller.render_job
    assert job is not None
    qtbot.waitUntil(lambda: job.done, timeout=120000)
    assert job.error is None and not job.cancelled
    return job


def _pick(qtbot, combo, text: str) -> None:
    """Choose ``text`` in a combo box by the keyboard, as a user would."""
    row = combo.findText(text)
    assert row >= 0, f"{text!r} is not offered"
    activate(qtbot, combo.window())
    combo.setFocus()
    qtbot.keyClick(combo, Qt.Key.Key_Home)
    for _ in range(row):
        qtbot.keyClick(combo, Qt.Key.Key_Down)
    assert combo.currentText() == text


#: A clean frame of the window and the command line's come from the same off-screen set-up
#: (app/core/render.py) with the same pipeline settings, so they may differ only by a rounding of
#: the shading: at most 0.1 % of the pixels may be off by more than OFF_LEVELS grey levels (they
#: are bit-identical on the human; the coarse proxy at the same frame puts 1.6 % of the pixels
#: off, asserted below, so the comparison can fail).
CLEAN_TOLERANCE = 0.001
OFF_LEVELS = 8
#: A video frame against a PNG frame: the H.264 encoder's loss (tests/app/test_cli_render.py)
VIDEO_TOLERANCE = 4.0


def test_dual_resolution_render_from_the_dialog_equals_the_command_line(
        make_window, human, qtbot, tmp_path, monkeypatch) -> None:
    w = make_window()
    _slow_fine_dual(w, human, qtbot, monkeypatch)
    pc, dc = w.project_controller, w.deform_controller
    proj = tmp_path / "arm.dualpose"
    assert pc.save_to(proj)  # the same project, camera included, for the command line
    dialog = _open_dialog(w, qtbot, Qt.KeyboardModifier.ControlModifier)
    cam = w.viewport.camera_state()
    # a clean render at the viewport's size from the current view by default
    assert dialog.size_choice.currentText() == f"Viewport ({cam.width} × {cam.height})"
    assert dialog.camera.currentText() == "Current view" and not dialog.overlays.isChecked()
    assert (dialog.start_spin.value(), dialog.end_spin.value()) == (1, 10)
    out = tmp_path / "new" / "frames"  # a folder that does not exist yet is made
    _render_from(dialog, qtbot, w, out)
    files = sorted(out.glob("frame_*.png"))
    assert len(files) == 10
    size = f"{cam.width}x{cam.height}"
    assert main(["render", str(proj), "-o", str(tmp_path / "cli"), "--size", size]) == 0
    cli = sorted((tmp_path / "cli").glob("frame_*.png"))
    assert [f.name for f in cli] == [f.name for f in files]
    diffs = [_off(_image(a), _image(b)) for a, b in zip(files, cli, strict=True)]
    assert max(diffs) < CLEAN_TOLERANCE, diffs
    # the test can fail: the coarse proxy at the same frame, camera and size is far off
    s = w.document.state
    coarse = dc.prepared.coarse
    pose = frame_poses(s, np.array([10.0]))[0]
    proxy = deform_solve(dc.prepared.data, pose).coarse_vertices
    with FrameRenderer(replace(s, mesh=TriMesh(proxy, coarse.faces), rig=None),
                       document_camera(s, (cam.width, cam.height))) as r:
        seen = r.draw(proxy).astype(np.int64)
    assert _off(seen, _image(cli[-1])) > 10 * CLEAN_TOLERANCE
    # Render Video at a preset size: each frame is the command line's, up to the codec
    dialog = _open_dialog(w, qtbot, Qt.KeyboardModifier.ControlModifier
                          | Qt.KeyboardModifier.ShiftModifier)
    _pick(qtbot, dialog.size_choice, "1280 × 720 (HD)")
    assert (dialog.width_spin.value(), dialog.height_spin.value()) == (1280, 720)
    video = tmp_path / "films" / "arm.mp4"
    job = _render_from(dialog, qtbot, w, video)
    assert job.written == [video]
    meta, frames = decode_video(video)
    assert meta["size"] == (1280, 720) and len(frames) == 10
    assert main(["render", str(proj), "-o", str(tmp_path / "hd"), "--size", "1280x720"]) == 0
    hd = sorted((tmp_path / "hd").glob("frame_*.png"))
    for frame, png in zip(frames, hd, strict=True):
        assert np.abs(frame.astype(np.int64) - _image(png)).mean() < VIDEO_TOLERANCE
    assert not dc.showing_coarse


def test_render_with_overlays_draws_the_fine_mesh_at_every_frame(make_window, human, qtbot,
                                                                  tmp_path, monkeypatch) -> None:
    w = make_window()
    _slow_fine_dual(w, human, qtbot, monkeypatch)
    dialog = _open_dialog(w, qtbot, Qt.KeyboardModifier.ControlModifier)
    qtbot.mouseClick(dialog.overlays, Qt.MouseButton.LeftButton,
                     pos=QPoint(6, dialog.overlays.height() // 2))  # on the box itself
    assert dialog.overlays.isChecked()
    _render_from(dialog, qtbot, w, tmp_path / "frames")
    files = sorted((tmp_path / "frames").glob("*.png"))
    assert len(files) == 10
    assert not w.deform_controller.showing_coarse and not w.deform_controller._hold_fine
    for k, f in zip(range(1, 11), files, strict=True):
        w.animation_controller.go_to(k)
        qtbot.wait(deform_module.STILL_MS + 100)  # still: the viewport shows the fine mesh
        assert not w.deform_controller.showing_coarse
        view = w.viewport.screenshot().astype(np.int64)
        got = _image(f)
        assert got.shape == view.shape
        # the same window, camera and mesh: the same picture (the skeleton's X-ray included)
        assert np.abs(got - view).mean() < 0.05, f"frame {k} is not the fine mesh"


def test_framed_camera_ignores_the_zoom_and_overlays_are_off_by_default(
        make_window, human, qtbot, tmp_path) -> None:
    w = make_window()
    _with_keys(w, human, qtbot)
    pc = w.interchange_controller
    cam = w.viewport.camera_state()
    before = pc.render_animation(tmp_path / "before", start=12, end=12)
    qtbot.waitUntil(lambda: before.done, timeout=30000)
    w.viewport.plotter.camera.Dolly(1.8)  # the user zoomed in
    w.viewport.render()
    dialog = _open_dialog(w, qtbot, Qt.KeyboardModifier.ControlModifier)
    _pick(qtbot, dialog.camera, "Framed character")
    _pick(qtbot, dialog.size_choice, "Custom")
    for spin, value in ((dialog.width_spin, cam.width), (dialog.height_spin, cam.height),
                        (dialog.start_spin, 12), (dialog.end_spin, 12)):
        spin.setFocus()
        qtbot.keyClick(spin, Qt.Key.Key_A, Qt.KeyboardModifier.ControlModifier)
        qtbot.keyClicks(spin, str(value))
        qtbot.keyClick(spin, Qt.Key.Key_Tab)
    assert dialog.options().size == (cam.width, cam.height)
    assert (dialog.options().start, dialog.options().end) == (12, 12)
    framed_out = tmp_path / "framed"
    _render_from(dialog, qtbot, w, framed_out)
    framed = sorted(framed_out.glob("*.png"))
    assert [f.name for f in framed] == ["frame_0012.png"]
    plain = _image(tmp_path / "before" / "frame_0012.png")
    # a fresh window's view is the framed character: the zoom does not reach the framed render
    assert _off(_image(framed[0]), plain) < CLEAN_TOLERANCE
    zoomed = pc.render_animation(tmp_path / "zoomed", start=12, end=12)
    qtbot.waitUntil(lambda: zoomed.done, timeout=30000)
    assert _off(_image(tmp_path / "zoomed" / "frame_0012.png"), plain) > 10 * CLEAN_TOLERANCE
    # the clean render has no grid, axes or skeleton: the viewport's own picture differs
    w.viewport.set_camera_state(cam)
    w.animation_controller.go_to(12)
    view = w.viewport.screenshot().astype(np.int64)
    assert _off(view, plain) > 10 * CLEAN_TOLERANCE


def test_plain_gltf_export_says_it_leaves_the_smoothing_out(make_window, human, qtbot, tmp_path,
                                                             monkeypatch) -> None:
    from PySide6.QtWidgets import QMessageBox

    from app.controllers import interchange_controller as pc_module
    from geometry.io.gltf_skin import read_gltf_rig

    w = make_window()
    _with_keys(w, human, qtbot)
    pc = w.interchange_controller
    asked: list[str] = []
    out = tmp_path / "plain.glb"

    def save_name(_parent, title, _start, _filter):
        asked.append(title)
        return str(out), ""

    monkeypatch.setattr(pc_module.QFileDialog, "getSaveFileName", save_name)
    activate(qtbot, w)
    # plain LBS: nothing is left out, so the file chooser comes straight away
    qtbot.keyClick(w, Qt.Key.Key_E, Qt.KeyboardModifier.ControlModifier)
    qtbot.waitUntil(lambda: asked == ["Export glTF"], timeout=3000)
    assert pc.gltf_notice_box is None and out.is_file()
    out.unlink()
    choose(w, qtbot, "DUAL_RESOLUTION")
    activate(qtbot, w)
    qtbot.keyClick(w, Qt.Key.Key_E, Qt.KeyboardModifier.ControlModifier)
    qtbot.waitUntil(lambda: pc.gltf_notice_box is not None, timeout=3000)
    box = pc.gltf_notice_box
    qtbot.waitExposed(box)
    text = box.text()
    assert "linear blend skinning only" in text and "dual resolution" in text
    assert "Export glTF with Corrective Shapes" in text
    assert asked == ["Export glTF"] and not out.exists()  # nothing written before the answer
    # Cancel: no file
    qtbot.mouseClick(box.button(QMessageBox.StandardButton.Cancel), Qt.MouseButton.LeftButton)
    qtbot.waitUntil(lambda: pc.gltf_notice_box is None, timeout=3000)
    assert asked == ["Export glTF"] and not out.exists()
    # The corrective button goes to the export that keeps the smoothing
    activate(qtbot, w)
    qtbot.keyClick(w, Qt.Key.Key_E, Qt.KeyboardModifier.ControlModifier)
    qtbot.waitUntil(lambda: pc.gltf_notice_box is not None, timeout=3000)
    box = pc.gltf_notice_box
    corrective = next(b for b in box.buttons() if b.text() == "Export with Corrective Shapes…")
    qtbot.mouseClick(corrective, Qt.MouseButton.LeftButton)
    qtbot.waitUntil(lambda: out.is_file(), timeout=30000)
    assert asked[-1] == "Export glTF with corrective shapes"
    assert "2 corrective shapes" in w.statusBar().currentMessage()
    out.unlink()
    # Export Plain glTF with "Don't ask again": the plain file, and no note the next time
    activate(qtbot, w)
    qtbot.keyClick(w, Qt.Key.Key_E, Qt.KeyboardModifier.ControlModifier)
    qtbot.waitUntil(lambda: pc.gltf_notice_box is not None, timeout=3000)
    box = pc.gltf_notice_box
    qtbot.mouseClick(box.checkBox(), Qt.MouseButton.LeftButton, pos=QPoint(6, 6))
    plain = next(b for b in box.buttons() if b.text() == "Export Plain glTF")
    qtbot.mouseClick(plain, Qt.MouseButton.LeftButton)
    qtbot.waitUntil(lambda: out.is_file(), timeout=30000)
    assert asked[-1] == "Export glTF"
    _, rig = read_gltf_rig(out)
    assert rig.n_joints == w.document.state.rig.n_joints
    out.unlink()
    activate(qtbot, w)
    qtbot.keyClick(w, Qt.Key.Key_E, Qt.KeyboardModifier.ControlModifier)
    qtbot.waitUntil(lambda: out.is_file(), timeout=30000)
    assert pc.gltf_notice_box is None and len(asked) == 4


def _gltf_content(path: Path) -> tuple[dict, list[np.ndarray]]:
    """A glTF's JSON (every node, skin, mesh, morph target and animation sampler, by index) and
    the numbers of every accessor, decoded independently of our reader (pygltflib)."""
    from tests.geometry.gltf_eval import GltfEval

    f = GltfEval(path)
    return json.loads(f.g.to_json()), [f.read(i) for i in range(len(f.g.accessors))]


def test_window_and_command_line_export_the_same_gltf_of_one_document(
        make_window, human, qtbot, tmp_path) -> None:
    """File > Export glTF (plain and with corrective shapes) and ``dualpose export`` of the
    saved project write the same file: the same JSON and the same accessor data, the clip's
    samplers and the smoothed key shapes included."""
    from tests.geometry.test_gltf_export import validate

    w = make_window()
    _with_keys(w, human, qtbot)
    choose(w, qtbot, "TAUBIN_FULL")
    proj = tmp_path / "arm.dualpose"
    assert w.project_controller.save_to(proj)
    ic = w.interchange_controller
    for corrective in (False, True):
        gui, cli = tmp_path / f"gui_{corrective}.glb", tmp_path / f"cli_{corrective}.glb"
        assert ic.export_gltf(gui, corrective=corrective)
        args = ["export", str(proj), "-o", str(cli)] + (["--corrective"] if corrective else [])
        assert main(args) == 0
        assert validate(gui, tmp_path)["issues"]["numErrors"] == 0
        gui_json, gui_data = _gltf_content(gui)
        cli_json, cli_data = _gltf_content(cli)
        assert gui_json == cli_json
        anim = gui_json["animations"][0]
        assert len(anim["samplers"]) > 0
        prim = gui_json["meshes"][0]["primitives"][0]
        assert len(prim.get("targets", [])) == (2 if corrective else 0)  # keys 1 and 12
        assert len(gui_data) == len(cli_data)
        for i, (a, b) in enumerate(zip(gui_data, cli_data, strict=True)):
            np.testing.assert_array_equal(a, b, err_msg=f"accessor {i}")
