"""Fixtures that own Qt window lifetimes for the widgets, gui and rendering tiers.

Every window is shown at a fixed size (a hidden QtInteractor screenshots at 300x300), closed at
the end of its test (which closes its plotter), and the test fails if it leaves threads behind.
GUI tests must really run: without an X server (pytest-xvfb provides one) they fail, never skip.
"""

from __future__ import annotations

import threading
from collections.abc import Iterator
from pathlib import Path
from typing import TypeVar

import numpy as np
import pytest
from PySide6.QtCore import QSettings
from PySide6.QtGui import QGuiApplication, QImage
from PySide6.QtWidgets import QApplication, QWidget

#: fixed sizes: small enough to render fast in software GL, large enough to see the character
WINDOW_SIZE = (800, 600)
VIEWPORT_SIZE = (480, 360)

W = TypeVar("W", bound=QWidget)


def _require_x_server() -> None:
    platform = QGuiApplication.platformName()
    if platform != "xcb":
        pytest.fail(
            f"GUI tests need Qt's xcb platform on an X server (pytest-xvfb starts Xvfb), "
            f"got {platform!r}: install xvfb (./dev.sh setup) and do not pass --no-xvfb",
            pytrace=False,
        )


@pytest.fixture
def x_server(qapp: QApplication) -> QApplication:
    _require_x_server()
    return qapp


@pytest.fixture
def no_leaked_threads() -> Iterator[None]:
    before = {t.ident for t in threading.enumerate()}
    yield
    leaked = [t for t in threading.enumerate() if t.ident not in before and t.is_alive()]
    assert not leaked, f"test left threads running: {leaked}"


@pytest.fixture(scope="session")
def demo_loaded():
    import resources
    from app.controllers.mesh_controller import read_mesh_file

    return read_mesh_file(resources.demo_character_path())


@pytest.fixture
def test_settings(tmp_path: Path) -> QSettings:
    return QSettings(str(tmp_path / "window.ini"), QSettings.Format.IniFormat)


#: the widget :func:`shown` showed last (qtbot.addWidget keeps no strong reference)
_shown: list[QWidget] = []


def shown(qtbot, widget: W, size: tuple[int, int]) -> W:
    """``widget`` shown at ``size`` and exposed, closed by qtbot at the end of the test."""
    _shown[:] = [widget]
    qtbot.addWidget(widget)
    widget.resize(*size)
    widget.show()
    qtbot.waitExposed(widget)
    return widget


def prepared(qtbot, window, timeout: int = 60000) -> None:
    """Wait until the Deformation dock has prepared its method (a binding turns on the dual
    resolution, prepared in the background behind a progress dialog)."""
    qtbot.waitUntil(lambda: not window.deform_controller.busy, timeout=timeout)
    settle(qtbot)


def settle(qtbot, ms: int = 30) -> None:
    """Let Qt process layout and paint events."""
    qtbot.wait(ms)


def grab(widget: QWidget) -> np.ndarray:
    """A widget's pixels (3D view and overlays included) as ``(h, w, 3) uint8``.

    The 3D views inside are brought to their anti-aliased still frame first, so that the picture
    does not depend on how long the test took.
    """
    from widgets.viewport import Viewport

    views = [widget] if isinstance(widget, Viewport) else widget.findChildren(Viewport)
    for v in views:
        v.render_still()
    img = widget.grab().toImage().convertToFormat(QImage.Format.Format_RGB888)
    w, h = img.width(), img.height()
    buf = np.frombuffer(img.constBits(), dtype=np.uint8, count=img.bytesPerLine() * h)
    return buf.reshape(h, img.bytesPerLine())[:, : 3 * w].reshape(h, w, 3).copy()


@pytest.fixture
def make_window(x_server, qtbot, test_settings, no_leaked_threads):
    """Factory of shown main windows (fixed size, own settings file); all closed at the end."""
    from app.main_window import MainWindow

    windows: list[MainWindow] = []

    def make(*, settings: QSettings | None = None, restore_layout: bool = False,
             size: tuple[int, int] = WINDOW_SIZE) -> MainWindow:
        w = MainWindow(settings=settings or test_settings, restore_layout=restore_layout)
        w.persist_layout = restore_layout
        if not restore_layout:
            w.resize(*size)
        w.show()
        qtbot.waitExposed(w)
        settle(qtbot)
        windows.append(w)
        return w

    yield make
    for w in windows:
        w.close()
        assert getattr(w.viewport.plotter, "_closed", False), "window closed, plotter open"
        w.deleteLater()
    qtbot.wait(1)


@pytest.fixture
def window(make_window, demo_loaded, qtbot):
    """A main window showing the demo character, navigate mode."""
    w = make_window()
    w.mesh_controller.push(demo_loaded)
    w.undo_stack.clear()  # tests start from a clean stack holding the demo
    settle(qtbot)
    return w


@pytest.fixture
def viewport(x_server, qtbot, demo_loaded, no_leaked_threads):
    """A bare Viewport at a fixed size showing the demo character."""
    from widgets.viewport import Viewport

    vp = Viewport()
    vp.resize(*VIEWPORT_SIZE)
    vp.show()
    qtbot.waitExposed(vp)
    vp.set_mesh(demo_loaded.mesh.vertices, demo_loaded.mesh.faces)
    settle(qtbot)
    yield vp
    vp.close_plotter()
    vp.close()
    vp.deleteLater()
    qtbot.wait(1)


def activate(qtbot, window: QWidget) -> None:
    """Give a window keyboard focus, so that its shortcuts fire (no window manager on Xvfb)."""
    window.raise_()
    window.windowHandle().requestActivate()
    qtbot.waitUntil(window.isActiveWindow, timeout=3000)


def bound_window(make_window, qtbot, mesh: Path, rig_txt: Path):
    """A window showing ``mesh`` with the RigNet rig ``rig_txt``, shown by LBS (not bound
    through BindSkinCommand, which turns on the dual resolution: each test chooses its method);
    the undo stack is empty."""
    from geometry.io.rignet import read_rignet
    from geometry.rig import Pose

    w = make_window()
    assert w.open_file(mesh)
    rig = read_rignet(rig_txt, n_vertices=w.document.state.mesh.n_vertices)
    w.document.apply(rig=rig, pose=Pose.identity(rig.n_joints), keys=())
    w.undo_stack.clear()
    settle(qtbot)
    return w


@pytest.fixture
def trex(make_window, shared_data, qtbot):
    """A window with Quaternius' T-rex (shared data, CC0: 3.5k vertices) bound to its artist rig;
    the undo stack is empty."""
    return bound_window(make_window, qtbot, shared_data / "meshes" / "m2m_trex.obj",
                        shared_data / "rigs" / "m2m_trex_rig.txt")


@pytest.fixture
def mannequin(make_window, shared_data, qtbot):
    """A window with the Quaternius male mannequin (shared data ``m2m_human_male``, CC0) bound to
    its artist rig, navigate mode; the undo stack is empty."""
    return bound_window(make_window, qtbot, shared_data / "meshes" / "m2m_human_male.obj",
                        shared_data / "rigs" / "m2m_human_male_rig.txt")
