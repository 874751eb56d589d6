"""Background workers: results on the GUI thread, progress, Cancel, errors; no leaked threads."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest
from PySide6.QtCore import Qt
from PySide6.QtGui import QUndoStack
from PySide6.QtWidgets import QPushButton, QWidget

from app.commands.open_mesh import OpenMeshCommand
from app.controllers.worker import Worker, run_with_progress
from app.document.document import Document
from geometry.errors import DualPoseError
from geometry.mesh import TriMesh


@pytest.fixture(autouse=True)
def _no_leaked_threads():
    before = set(threading.enumerate())
    yield
    deadline = time.monotonic() + 2.0
    while time.monotonic() < deadline:
        leaked = [t for t in threading.enumerate() if t not in before and t.is_alive()]
        if not leaked:
            return
        time.sleep(0.01)
    pytest.fail(f"threads left running: {leaked}")


def _slow_sum(n: int, delay: float = 0.0):
    def job(progress):
        total = 0
        for i in range(n):
            total += i
            progress((i + 1) / n, f"step {i + 1}")
            if delay:
                time.sleep(delay)
        return total, threading.get_ident()

    return job


def test_result_arrives_on_the_gui_thread(qtbot) -> None:
    w = Worker(_slow_sum(200, 0.001), name="sum")
    got: list[tuple[int, int]] = []
    callers: list[int] = []
    w.succeeded.connect(lambda r: (got.append(r), callers.append(threading.get_ident())))
    fractions: list[float] = []
    w.progressed.connect(lambda f, _m: fractions.append(f))
    with qtbot.waitSignal(w.finished, timeout=5000):
        w.start()
    (total, job_thread), = got
    assert total == sum(range(200))
    assert job_thread != threading.get_ident()  # ran in the background ...
    assert callers == [threading.get_ident()]  # ... and came back to the GUI thread
    assert w.outcome == "succeeded"
    assert fractions == sorted(fractions) and fractions[-1] == 1.0
    assert 2 <= len(fractions) < 200  # throttled, yet reported


def test_cancel_stops_at_the_next_progress_call(qtbot) -> None:
    w = Worker(_slow_sum(10_000, 0.001), name="long")
    w.progressed.connect(lambda f, _m: w.cancel() if f > 0.0 else None)
    with qtbot.waitSignal(w.cancelled, timeout=5000), qtbot.assertNotEmitted(w.succeeded):
        w.start()
    assert w.outcome == "cancelled" and "cancelled" in w.error
    assert w.wait(1.0)


def test_user_errors_and_bugs_become_failed(qtbot) -> None:
    def bad_input(progress):
        raise DualPoseError("the mesh is too flat to skeletonize")

    def bug(progress):
        return 1 / 0

    w1 = Worker(bad_input, name="skeleton")
    with qtbot.waitSignal(w1.failed, timeout=5000) as sig:
        w1.start()
    assert sig.args == ["the mesh is too flat to skeletonize"]
    w2 = Worker(bug, name="binding")
    with qtbot.waitSignal(w2.failed, timeout=5000) as sig:
        w2.start()
    assert "binding failed unexpectedly" in sig.args[0] and "ZeroDivisionError" in sig.args[0]


def test_a_worker_runs_once(qtbot) -> None:
    w = Worker(_slow_sum(3), name="once")
    with qtbot.waitSignal(w.finished, timeout=5000):
        w.start()
    with pytest.raises(RuntimeError, match="already started"):
        w.start()


def _tetra() -> TriMesh:
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], float)
    return TriMesh(v, np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]]))


def test_progress_dialog_cancel_leaves_the_document_unchanged(qtbot) -> None:
    parent = QWidget()
    qtbot.addWidget(parent)
    parent.show()
    doc, stack = Document(), QUndoStack()
    before = doc.state

    def push(mesh: TriMesh) -> None:
        stack.push(OpenMeshCommand(doc, None, mesh))

    def job(progress):
        for i in range(2000):
            progress(i / 2000, "working")
            time.sleep(0.002)
        return _tetra()

    errors: list[str] = []
    w = run_with_progress(parent, "Binding", job, on_success=push, on_error=errors.append,
                          min_duration_ms=0)
    dialog = w.dialog
    qtbot.waitUntil(lambda: dialog.value() > 0, timeout=3000)
    assert dialog.isVisible() and "working" in dialog.labelText()
    (button,) = dialog.findChildren(QPushButton)
    assert button.text() == "Cancel"
    with qtbot.waitSignal(w.finished, timeout=5000):
        qtbot.mouseClick(button, Qt.MouseButton.LeftButton)
    assert w.outcome == "cancelled"
    assert doc.state is before and stack.count() == 0 and errors == []
    qtbot.waitUntil(lambda: not dialog.isVisible(), timeout=2000)


def test_progress_dialog_success_pushes_one_command(qtbot) -> None:
    parent = QWidget()
    qtbot.addWidget(parent)
    doc, stack = Document(), QUndoStack()

    def job(progress):
        progress(0.5, "half")
        return _tetra()

    w = run_with_progress(parent, "Open", job,
                          on_success=lambda m: stack.push(OpenMeshCommand(doc, None, m)))
    with qtbot.waitSignal(w.finished, timeout=5000):
        pass
    assert stack.count() == 1 and doc.state.mesh.n_faces == 4


def test_failure_reports_through_on_error(qtbot) -> None:
    parent = QWidget()
    qtbot.addWidget(parent)
    errors: list[str] = []

    def job(progress):
        raise DualPoseError("no skeleton: the mesh has 3 parts")

    w = run_with_progress(parent, "Skeleton", job, on_success=lambda r: None,
                          on_error=errors.append)
    with qtbot.waitSignal(w.finished, timeout=5000):
        pass
    assert errors == ["no skeleton: the mesh has 3 parts"]


def test_cancelling_a_real_geometry_stage(qtbot) -> None:
    # skeleton extraction reports each step to its ProgressFn: Cancel stops it at the next one
    import resources
    from geometry.io.meshio import load_mesh
    from geometry.skeleton import extract_skeleton
    from geometry.skeleton.extract import STEPS

    mesh = load_mesh(resources.demo_character_path())
    messages: list[str] = []
    w = Worker(lambda progress: extract_skeleton(mesh, progress=progress), name="skeleton")

    def on_progress(fraction: float, message: str) -> None:
        messages.append(message)
        if fraction > 0.0:
            w.cancel()

    w.progressed.connect(on_progress)
    with qtbot.waitSignal(w.finished, timeout=20000), qtbot.assertNotEmitted(w.succeeded):
        w.start()
    assert w.outcome == "cancelled"
    assert any(m.split(":")[0] in STEPS for m in messages if m)
