"""Deformation-stage undo commands: validated smoothing settings, merged drags, refitted weights."""

from __future__ import annotations

import dataclasses
import json
import zipfile

import numpy as np
import pytest
import scipy.sparse as sp
from PySide6.QtGui import QUndoStack

from app.commands.deform_commands import RefitWeightsCommand, SetSmoothingCommand
from app.core.pipeline import MIN_COARSE_FACES, coarse_target, deform_settings, validate_smoothing
from app.document.document import Document, DocumentState, SmoothingSettings
from app.document.project_io import MANIFEST, load_project, save_project
from geometry.deform import Method
from geometry.errors import DualPoseError
from geometry.mesh import TriMesh
from geometry.rig import Pose, Rig, frames_from_positions


def _rigged() -> Document:
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], float)
    f = np.array([[0, 1, 2], [1, 3, 2]])
    w = sp.csr_array(np.array([[1.0, 0.0], [0.5, 0.5], [1.0, 0.0], [0.0, 1.0]]))
    rig = Rig(("a", "b"), np.array([-1, 0]), frames_from_positions(np.array([[0, 0, 0.],
                                                                              [1, 0, 0.]])), w)
    return Document(DocumentState(mesh=TriMesh(v, f), rig=rig, pose=Pose.identity(2)))


@pytest.mark.parametrize(
    ("field", "value", "words"),
    [
        ("mu", -0.4, "pass band"),  # 1/0.5 + 1/(-0.4) < 0
        ("lam", 1.2, "λ"),
        ("mu", 0.3, "μ"),
        ("iterations", -1, "iterations"),
        ("coarse_fraction", 0.0, "coarse size"),
        ("method", "SPLINES", "unknown deformation method"),
    ],
)
def test_bad_settings_raise_a_clear_message_and_push_nothing(qapp, field, value, words) -> None:
    doc = _rigged()
    stack = QUndoStack()
    before = doc.state
    with pytest.raises(DualPoseError, match=words):
        stack.push(SetSmoothingCommand(doc, **{field: value}))
    assert doc.state is before
    assert stack.count() == 0


def test_settings_do_undo_redo_and_drags_merge(qapp) -> None:
    doc = _rigged()
    stack = QUndoStack()
    s0 = doc.state
    for it in (11, 12, 13):
        stack.push(SetSmoothingCommand(doc, gesture=7, iterations=it))
    assert stack.count() == 1
    assert doc.state.smoothing.iterations == 13
    stack.push(SetSmoothingCommand(doc, gesture=8, iterations=20))  # the next drag
    stack.push(SetSmoothingCommand(doc, iterations=21))  # a single edit
    stack.push(SetSmoothingCommand(doc, iterations=22))
    assert stack.count() == 4
    stack.push(SetSmoothingCommand(doc, method="DUAL_RESOLUTION"))
    assert doc.state.smoothing == dataclasses.replace(s0.smoothing, iterations=22,
                                                      method="DUAL_RESOLUTION")
    stack.undo()
    assert doc.state.smoothing.method == Method.LBS
    for _ in range(4):
        stack.undo()
    assert doc.state is s0
    stack.redo()
    assert doc.state.smoothing.iterations == 13
    assert doc.state.rig is s0.rig  # settings leave the rest alone


def test_deform_settings_map_the_document_names() -> None:
    s = SmoothingSettings(method="TAUBIN_FULL", iterations=4, lam=0.4, mu=-0.45)
    d = deform_settings(s)
    assert (d.method, d.iterations, d.lam, d.mu) == (Method.TAUBIN_FULL, 4, 0.4, -0.45)
    validate_smoothing(SmoothingSettings())  # the defaults are the paper's and valid
    with pytest.raises(DualPoseError):
        deform_settings(dataclasses.replace(s, mu=-0.3))
    assert deform_settings(s).rebuild == "correction"
    assert deform_settings(dataclasses.replace(s, rebuild="displacement")).rebuild == (
        "displacement")
    with pytest.raises(DualPoseError, match="fine-mesh rebuild"):
        deform_settings(dataclasses.replace(s, rebuild="morph"))
    assert deform_settings(s).keep_volume == 1.0
    assert deform_settings(dataclasses.replace(s, keep_volume=False)).keep_volume == 0.0


def test_refit_command_replaces_only_the_weights_and_undoes(qapp) -> None:
    doc = _rigged()
    stack = QUndoStack()
    old = doc.state
    new_w = sp.csr_array(np.array([[1.0, 0.0], [0.2, 0.8], [0.9, 0.1], [0.0, 1.0]]))
    stack.push(RefitWeightsCommand(doc, new_w))
    rig = doc.state.rig
    np.testing.assert_array_equal(rig.weights.toarray(), new_w.toarray())
    assert rig.names == old.rig.names
    assert doc.state.pose is old.pose and doc.state.mesh is old.mesh
    stack.undo()
    assert doc.state is old
    with pytest.raises(DualPoseError, match="another mesh"):
        RefitWeightsCommand(doc, sp.csr_array(np.ones((3, 2)) / 2))


def test_coarse_target_keeps_a_floor_and_a_ceiling() -> None:
    assert coarse_target(200_000, 0.04) == 8000
    assert coarse_target(7009, 0.04) == MIN_COARSE_FACES
    assert coarse_target(3000, 0.04) == 1500  # never more than half the faces


def test_the_method_is_a_method_and_the_project_file_keeps_its_name(tmp_path) -> None:
    assert SmoothingSettings().method is Method.LBS
    assert SmoothingSettings(method="DUAL_RESOLUTION").method is Method.DUAL_RESOLUTION
    with pytest.raises(DualPoseError, match="unknown deformation method 'dual_resolution'"):
        SmoothingSettings(method="dual_resolution")  # the name, not the geometry's value
    state = DocumentState(smoothing=SmoothingSettings(method=Method.TAUBIN_FULL))
    out = save_project(tmp_path / "m", state)
    with zipfile.ZipFile(out) as zf:
        assert json.loads(zf.read(MANIFEST))["smoothing"]["method"] == "TAUBIN_FULL"
    assert load_project(out).smoothing.method is Method.TAUBIN_FULL
