"""The main window: composition root of document, undo stack, viewport, timeline and controllers."""

from __future__ import annotations

import enum
import logging
from pathlib import Path

from PySide6.QtCore import QByteArray, QSettings, Qt, QTimer, Signal
from PySide6.QtGui import (
    QAction,
    QActionGroup,
    QCloseEvent,
    QDragEnterEvent,
    QDropEvent,
    QKeySequence,
    QShowEvent,
    QUndoStack,
)
from PySide6.QtWidgets import (
    QApplication,
    QFileDialog,
    QLabel,
    QMainWindow,
    QMenu,
    QMessageBox,
    QStyle,
    QToolBar,
    QToolButton,
    QWidget,
)

import resources
from app import __version__
from app import settings as st
from app.controllers.animation_controller import AnimationController
from app.controllers.binding_controller import BindingController
from app.controllers.context import ControllerContext
from app.controllers.curves_controller import CurvesController
from app.controllers.deform_controller import DeformController
from app.controllers.interchange_controller import InterchangeController
from app.controllers.mesh_controller import (
    LoadedMesh,
    MeshController,
    read_mesh_file,
    report_problems,
    report_summary,
)
from app.controllers.orientation_controller import OrientationController
from app.controllers.pose_tools_controller import PoseToolsController
from app.controllers.posing_controller import PosingController
from app.controllers.project_controller import ProjectController
from app.controllers.reference_controller import ReferenceController
from app.controllers.region_controller import RegionController
from app.controllers.skeleton_controller import SkeletonController
from app.controllers.sketch_controller import SketchController
from app.controllers.timeline_controller import TimelineController
from app.controllers.worker import Worker, run_with_progress
from app.document.document import Document
from app.help_text import shortcut_reference
from app.skin_model import SkinModel
from geometry.errors import DualPoseError
from geometry.io.meshio import MESH_SUFFIXES
from widgets import field_input
from widgets.help_dialog import KEYS_TAB, WALKTHROUGH_TAB, HelpDialog
from widgets.pose_panel import PosePanel
from widgets.rig_panel import RigPanel
from widgets.skeleton_view import SkeletonView
from widgets.status_line import StatusMessage
from widgets.timeline import TimelineDock
from widgets.viewport import Viewport

logger = logging.getLogger(__name__)

MESH_FILTER = (
    "Meshes (" + " ".join(f"*{s}" for s in MESH_SUFFIXES) + ");;All files (*)"
)


class Mode(enum.Enum):
    """What a left drag in the viewport does."""

    NAVIGATE = "navigate"
    SKETCH = "sketch"


def _mesh_path_of(urls: list) -> Path | None:
    for url in urls:
        if url.isLocalFile():
            p = Path(url.toLocalFile())
            if p.suffix.lower() in MESH_SUFFIXES and p.is_file():
                return p
    return None


class MainWindow(QMainWindow):
    """DualPose's main window.

    Parameters
    ----------
    settings : QSettings, optional
        Where layout and recent files live (default: :func:`app.settings.open_settings`).
    restore_layout : bool
        Restore the saved window geometry and dock layout (off for screenshots and tests that
        need a known layout).

    Signals
    -------
    mode_changed(str)
        ``"navigate"`` or ``"sketch"``.
    error_shown(str)
        An error dialog was opened with this message.
    file_opened(str)
        A mesh file became the document (its path).
    """

    mode_changed = Signal(str)
    error_shown = Signal(str)
    file_opened = Signal(str)

    def __init__(
        self,
        *,
        settings: QSettings | None = None,
        restore_layout: bool = True,
        parent: QWidget | None = None,
    ) -> None:
        super().__init__(parent)
        self.setObjectName("DualPoseMainWindow")
        self.settings = settings if settings is not None else st.open_settings()
        self.persist_layout = restore_layout
        self.document = Document()
        self.undo_stack = QUndoStack(self)
        self._mode = Mode.NAVIGATE
        self.error_box: QMessageBox | None = None
        self.info_box: QMessageBox | None = None
        self._shown_once = False
        self._closing = False
        self.open_worker: Worker | None = None

        self.viewport = Viewport(self)
        self.setCentralWidget(self.viewport)
        self.timeline_dock = TimelineDock(self)
        self.addDockWidget(Qt.DockWidgetArea.BottomDockWidgetArea, self.timeline_dock)
        # Enter / Esc in a timeline field: I, Space, ... act on the character again
        self.timeline_dock.timeline.field_left.connect(
            lambda: self.viewport.setFocus(Qt.FocusReason.OtherFocusReason))

        self.mesh_controller = MeshController(self.document, self.undo_stack)
        self.timeline_controller = TimelineController(
            self.document, self.timeline_dock.timeline, self.undo_stack
        )
        self.sketch_controller = SketchController(
            self.viewport.strokes, status=lambda m: self.statusBar().showMessage(m, 4000),
            document=self.document, undo_stack=self.undo_stack, viewport=self.viewport,
        )

        # the posed mesh; it follows a new mesh after the viewport took it (connected first)
        self.document.mesh_changed.connect(self._on_mesh_changed)
        self.skin_model = SkinModel(self.document)
        self.viewport.show_skin(self.skin_model)
        #: what every controller is given instead of the window
        self.context = ControllerContext(
            document=self.document, undo_stack=self.undo_stack, skin=self.skin_model,
            settings=self.settings, reporter=self, host=self, viewport=self.viewport)
        ctx = self.context

        self._make_actions()
        self.orientation_controller = OrientationController(ctx)
        self._make_menus()
        self._make_toolbar()
        self._make_status_bar()

        self.document.orientation_changed.connect(
            lambda: self.viewport.set_orientation(self.document.state.orientation))
        self.undo_stack.cleanChanged.connect(self._on_clean_changed)
        self.setAcceptDrops(True)
        self._update_title()
        self._on_mesh_changed()
        self._make_rig_stage(ctx)
        # keys, playback (Animation menu), project files and motion interchange (File menu)
        self.animation_controller = AnimationController(ctx, self.timeline_dock)
        self._install_menu(self.animation_controller.menu, before=self.rig_menu)
        view_menu = self.menu_named("View")
        assert view_menu is not None
        view_menu.addSeparator()
        for act in self.animation_controller.view_actions:
            view_menu.addAction(act)
        # the Graph Editor and Dope Sheet docks (with the action selector), tabs of the timeline's
        self.curves_controller = CurvesController(ctx, self.timeline_dock)
        anim_menu = self.animation_controller.menu
        anim_menu.addSeparator()
        for act in self.curves_controller.view_actions:
            anim_menu.addAction(act)
        for act in self.curves_controller.edit_actions:
            anim_menu.addAction(act)
        self.curves_controller.trail_provider = self.animation_controller.joint_trail
        self.curves_controller.refresh_trail()
        self._make_file_stage(ctx)
        # the wheel and the keys in combo boxes, spin boxes and sliders, here and in any dialog
        field_input.install()
        if restore_layout:
            self._restore_layout()

    # -- construction ----------------------------------------------------------------------------
    def _make_rig_stage(self, ctx: ControllerContext) -> None:
        """The Rig dock and the skeleton view, the skeleton, binding and posing controllers,
        the Deformation dock's controller and its two tools, and the Rig menu."""
        self.rig_panel = RigPanel(self)
        self.addDockWidget(Qt.DockWidgetArea.RightDockWidgetArea, self.rig_panel)
        # hidden until the rig stage is used (a restored layout may show it), so a window that
        # only views a mesh keeps its whole width for the 3D view
        self.rig_panel.hide()
        self.rig_panel.observe(self.document)
        self.skeleton_view = SkeletonView(self.viewport)
        self.skeleton_controller = SkeletonController(ctx, self.rig_panel, self.skeleton_view)
        self.binding_controller = BindingController(ctx, self.rig_panel)
        self.posing_controller = PosingController(ctx, self.rig_panel, self.skeleton_view)
        self.file_opened.connect(self.binding_controller.on_file_opened)
        # the Rig dock shows the stretch of the selected bone; its Reset Stretch resets its limb
        self.rig_panel.stretch_provider = self.sketch_controller.stretch_of
        self.rig_panel.reset_stretch_requested.connect(
            lambda: self.sketch_controller.reset_stretch())
        # method, Taubin settings, coarse mesh and skin refit (the Deformation dock), its tools
        dc = self.deform_controller = DeformController(ctx, self.rig_panel)
        region = self.region_controller = RegionController(ctx, dc.panel)
        reference = self.reference_controller = ReferenceController(ctx, dc.panel)
        dc.panel.region_tool_toggled.connect(region.set_tool)
        dc.panel.reference_tool_toggled.connect(reference.set_tool)
        region.switched_on.connect(lambda: reference.set_tool(False))
        reference.switched_on.connect(lambda: region.set_tool(False))
        reference.switched_on.connect(lambda: self.set_mode(Mode.SKETCH))
        self.mode_changed.connect(reference.on_mode_changed)
        mode_menu = self.menu_named("Mode")
        assert mode_menu is not None
        mode_menu.addSeparator()
        for act in dc.tool_actions:
            mode_menu.addAction(act)

        sk, bind, pose = self.skeleton_controller, self.binding_controller, self.posing_controller
        menu = QMenu("&Rig", self)
        for act in (sk.act_extract, bind.act_bind, bind.act_import):
            menu.addAction(act)
        menu.addSeparator()
        for act in (*sk.view_actions, *pose.view_actions):
            menu.addAction(act)
        menu.addSeparator()
        for act in sk.edit_actions:
            menu.addAction(act)
        menu.addSeparator()
        rot = menu.addMenu("Rotate Selected &Bone")
        for act in pose.rotate_actions.values():
            rot.addAction(act)
        menu.addAction(pose.act_reset_pose)
        menu.addSeparator()
        menu.addAction(self.rig_panel.toggleViewAction())
        menu.addAction(dc.panel.toggleViewAction())
        self.rig_menu = menu
        self._install_menu(menu, before=self.menu_named("Help"))
        self._make_pose_tools(ctx)

    def _make_pose_tools(self, ctx: ControllerContext) -> None:
        """The Pose dock (a tab behind the Rig dock), the posing tools' controller and the
        Pose menu."""
        self.pose_panel = PosePanel(self)
        self.addDockWidget(Qt.DockWidgetArea.RightDockWidgetArea, self.pose_panel)
        self.tabifyDockWidget(self.rig_panel, self.pose_panel)
        self.pose_panel.hide()
        tools = self.pose_tools_controller = PoseToolsController(ctx, self.pose_panel)
        tools.stretch_provider = lambda: self.sketch_controller.stretch
        # the coarse mesh stands in during a drag (when the fine one is slow), the fine one after
        tools.drag_finished.connect(self.deform_controller.end_motion)
        # presses on joints are the IK handle's in navigate mode (a sketch takes them otherwise)
        tools.act_ik.toggled.connect(lambda on: on and self.set_mode(Mode.NAVIGATE))
        self._install_menu(tools.menu, before=self.menu_named("Help"))

    def _make_file_stage(self, ctx: ControllerContext) -> None:
        """The project and interchange controllers, wired to their neighbours, and their
        entries in the File menu (File > Quit asks about unsaved work through the project's)."""
        pc = self.project_controller = ProjectController(ctx)
        pc.path_changed.connect(self._update_title)
        pc.recent_changed.connect(self.rebuild_recent_menu)
        pc.stop_playback_requested.connect(lambda: self.timeline_dock.timeline.set_playing(False))
        pc.adopt_frame_requested.connect(self.animation_controller.adopt_frame)
        # a mesh opened over a project is an untitled scene (app/commands/open_mesh.py)
        self.mesh_controller.swap_project = pc.swap_path
        self.act_quit.triggered.connect(pc.quit)
        ic = self.interchange_controller = InterchangeController(
            ctx, pc, self.deform_controller.render_pipeline)
        ic.stop_playback_requested.connect(lambda: self.timeline_dock.timeline.set_playing(False))
        ic.go_to_requested.connect(self.animation_controller.go_to)
        ic.hold_fine_requested.connect(self.deform_controller.hold_fine)
        m_file = self.menu_named("File")
        assert m_file is not None
        m_file.insertAction(self.recent_menu.menuAction(), pc.act_open)
        for group in (pc.save_actions, ic.import_actions, ic.export_actions):
            for act in group:
                m_file.insertAction(self.file_tail, act)
            m_file.insertSeparator(self.file_tail)
        m_file.setToolTipsVisible(True)

    def _install_menu(self, menu: QMenu, *, before: QMenu | None) -> None:
        mb = self.menuBar()
        if before is None:
            mb.addMenu(menu)
        else:
            mb.insertMenu(before.menuAction(), menu)

    def menu_named(self, title: str) -> QMenu | None:
        """The menu bar's menu of this title (``&`` ignored)."""
        for act in self.menuBar().actions():
            if act.menu() is not None and act.text().replace("&", "") == title:
                return act.menu()
        return None

    def _make_actions(self) -> None:
        self.act_open = QAction("&Open…", self)
        self.act_open.setShortcut(QKeySequence.StandardKey.Open)
        self.act_open.triggered.connect(self.open_dialog)
        self.act_quit = QAction("&Quit", self)
        self.act_quit.setShortcut(QKeySequence.StandardKey.Quit)
        self.act_quit.setMenuRole(QAction.MenuRole.QuitRole)

        self.act_undo = self.undo_stack.createUndoAction(self, "&Undo")
        self.act_undo.setShortcut(QKeySequence("Ctrl+Z"))
        self.act_redo = self.undo_stack.createRedoAction(self, "&Redo")
        self.act_redo.setShortcuts([QKeySequence("Ctrl+Shift+Z"), QKeySequence("Ctrl+Y")])

        self.act_reset_view = QAction("&Reset View", self)
        self.act_reset_view.setShortcut(QKeySequence("Home"))
        self.act_reset_view.triggered.connect(self.viewport.reset_view)
        self.act_grid = QAction("Show &Grid", self, checkable=True)
        self.act_grid.setShortcut(QKeySequence("G"))
        self.act_grid.setChecked(st.bool_value(self.settings, st.KEY_GRID, True))
        self.act_grid.toggled.connect(self._on_grid_toggled)
        self.act_axes = QAction("Show &Axes", self, checkable=True)
        self.act_axes.setChecked(st.bool_value(self.settings, st.KEY_AXES, True))
        self.act_axes.toggled.connect(self._on_axes_toggled)
        self.viewport.set_grid_visible(self.act_grid.isChecked())
        self.viewport.set_axes_visible(self.act_axes.isChecked())

        self.mode_group = QActionGroup(self)
        self.mode_group.setExclusive(True)
        self.act_navigate = QAction("&Navigate", self, checkable=True)
        self.act_navigate.setShortcut(QKeySequence("Ctrl+1"))
        self.act_navigate.setToolTip("Navigate: drag to orbit, middle-drag to pan, wheel to zoom")
        self.act_sketch = QAction("&Sketch", self, checkable=True)
        self.act_sketch.setShortcut(QKeySequence("Ctrl+2"))
        self.act_sketch.setToolTip("Sketch: left-drag draws a stroke; Esc cancels")
        for a in (self.act_navigate, self.act_sketch):
            self.mode_group.addAction(a)
        self.act_navigate.setChecked(True)
        self.act_navigate.triggered.connect(lambda: self.set_mode(Mode.NAVIGATE))
        self.act_sketch.triggered.connect(lambda: self.set_mode(Mode.SKETCH))

        icon = self.style().standardIcon
        sp = QStyle.StandardPixmap
        self.act_open.setIcon(icon(sp.SP_DialogOpenButton))
        self.act_undo.setIcon(icon(sp.SP_ArrowBack))
        self.act_redo.setIcon(icon(sp.SP_ArrowForward))
        self.act_reset_view.setIcon(icon(sp.SP_BrowserReload))

        self.act_repair = QAction("&Repair", self)
        self.act_repair.setToolTip(
            "Weld split seams, drop degenerate and duplicate faces and unreferenced vertices, "
            "orient the faces and fill small holes (one undo step)"
        )
        self.act_repair.triggered.connect(self.repair_mesh)

        self.act_help_keys = QAction("&Keyboard and Mouse", self)
        self.act_help_keys.setShortcut(QKeySequence.StandardKey.HelpContents)
        self.act_help_keys.triggered.connect(lambda: self.show_help(KEYS_TAB))
        self.act_help_walkthrough = QAction("&Walk-through", self)
        self.act_help_walkthrough.setToolTip("Pose your first character, then animate it")
        self.act_help_walkthrough.triggered.connect(lambda: self.show_help(WALKTHROUGH_TAB))
        self.help_dialog: HelpDialog | None = None

        self.act_about = QAction("&About DualPose", self)
        self.act_about.setMenuRole(QAction.MenuRole.AboutRole)
        self.act_about.triggered.connect(self._about)

    def _make_menus(self) -> None:
        mb = self.menuBar()
        m_file = mb.addMenu("&File")
        m_file.addAction(self.act_open)
        self.recent_menu = QMenu("Open &Recent", self)
        self.recent_menu.aboutToShow.connect(self.rebuild_recent_menu)
        m_file.addMenu(self.recent_menu)
        #: the File menu's entries of the project and interchange go above this separator
        self.file_tail = m_file.addSeparator()
        m_file.addAction(self.act_quit)
        m_edit = mb.addMenu("&Edit")
        m_edit.addAction(self.act_undo)
        m_edit.addAction(self.act_redo)
        m_view = mb.addMenu("&View")
        m_view.addAction(self.act_reset_view)
        m_view.addMenu(self.orientation_controller.up_menu)
        m_view.addMenu(self.orientation_controller.facing_menu)
        m_view.addSeparator()
        m_view.addAction(self.act_grid)
        m_view.addAction(self.act_axes)
        m_view.addSeparator()
        m_view.addAction(self.timeline_dock.toggleViewAction())
        m_mode = mb.addMenu("&Mode")
        m_mode.addAction(self.act_navigate)
        m_mode.addAction(self.act_sketch)
        m_mode.addAction(self.sketch_controller.act_stretch)
        m_mode.addAction(self.sketch_controller.act_reset_stretch)
        m_mesh = mb.addMenu("Mes&h")
        m_mesh.addAction(self.act_repair)
        m_help = mb.addMenu("&Help")
        m_help.addAction(self.act_help_keys)
        m_help.addAction(self.act_help_walkthrough)
        m_help.addSeparator()
        m_help.addAction(self.act_about)
        self.rebuild_recent_menu()

    def _make_toolbar(self) -> None:
        tb = QToolBar("Tools", self)
        tb.setObjectName("ToolsToolBar")
        tb.setMovable(True)
        for act in (self.act_open, self.act_undo, self.act_redo):
            # icon-only: the undo action's text grows with the command's name
            button = QToolButton(tb)
            button.setDefaultAction(act)
            button.setToolButtonStyle(Qt.ToolButtonStyle.ToolButtonIconOnly)
            tb.addWidget(button)
            if act is self.act_open:
                tb.addSeparator()
        tb.addSeparator()
        tb.addAction(self.act_navigate)
        tb.addAction(self.act_sketch)
        tb.addSeparator()
        tb.addAction(self.act_reset_view)
        self.addToolBar(Qt.ToolBarArea.TopToolBarArea, tb)
        self.toolbar = tb

    def _make_status_bar(self) -> None:
        sb = self.statusBar()
        # the message gets the room the short permanent labels leave, and wraps there
        self.status_message = StatusMessage(sb)
        self.counts_label = QLabel(self)
        self.problems_label = QLabel(self)
        self.problems_label.setStyleSheet("color: #d08000;")
        sb.addPermanentWidget(self.problems_label)
        sb.addPermanentWidget(self.counts_label)

    # -- layout persistence ----------------------------------------------------------------------
    def _restore_layout(self) -> None:
        geometry = self.settings.value(st.KEY_GEOMETRY)
        state = self.settings.value(st.KEY_STATE)
        if isinstance(geometry, QByteArray | bytes) and geometry:
            self.restoreGeometry(QByteArray(geometry))
        if isinstance(state, QByteArray | bytes) and state:
            self.restoreState(QByteArray(state))

    def save_layout(self) -> None:
        self.settings.setValue(st.KEY_GEOMETRY, self.saveGeometry())
        self.settings.setValue(st.KEY_STATE, self.saveState())
        self.settings.setValue(st.KEY_GRID, self.act_grid.isChecked())
        self.settings.setValue(st.KEY_AXES, self.act_axes.isChecked())
        self.settings.sync()

    def showEvent(self, event: QShowEvent) -> None:
        super().showEvent(event)
        if not self._shown_once:
            self._shown_once = True
            self.viewport.setFocus(Qt.FocusReason.OtherFocusReason)

    def closeEvent(self, event: QCloseEvent) -> None:
        self._closing = True
        if self.open_worker is not None and self.open_worker.running:
            self.open_worker.cancel()
            self.open_worker.wait(30.0)
        self.timeline_dock.timeline.set_playing(False)
        if self.persist_layout:
            self.save_layout()
        self.viewport.close_plotter()
        self.timeline_controller.disconnect()
        super().closeEvent(event)

    # -- files -----------------------------------------------------------------------------------
    def open_file(self, path: str | Path, *, background: bool = False, ask: bool = True) -> bool:
        """Open a mesh file as one undoable step; on error show a dialog and keep the document.

        Over unsaved work it first asks Save / Discard / Cancel (unless ``ask`` is False), as
        closing does; Cancel, or a save that did not happen, leaves everything as it was and
        returns False.  With ``background`` the file is read in a worker thread behind a
        progress dialog (the window stays responsive for big meshes); the result arrives as
        ``file_opened`` or ``error_shown``, and the return value only says whether reading
        started.
        """
        pc = getattr(self, "project_controller", None)
        if Path(path).suffix.lower() == ".dualpose" and pc is not None:
            return pc.open_project(path, ask=ask)
        if ask and pc is not None and not pc.maybe_save("opening another file"):
            return False
        if background:
            return self._open_in_background(Path(path))
        try:
            loaded = read_mesh_file(path)
        except DualPoseError as exc:
            self.show_error("Cannot open file", str(exc))
            return False
        self._finish_open(loaded)
        return True

    def _open_in_background(self, path: Path) -> bool:
        if self.open_worker is not None and self.open_worker.running:
            self.statusBar().showMessage("Still opening the previous file…", 4000)
            return False
        self.statusBar().showMessage(f"Opening {path.name}…")
        self.open_worker = run_with_progress(
            self,
            f"Opening {path.name}",
            lambda _progress: read_mesh_file(path),
            on_success=self._finish_open,
            on_error=lambda msg: self.show_error("Cannot open file", msg),
            busy=True,
        )
        self.open_worker.cancelled.connect(lambda: self.statusBar().showMessage("Cancelled", 3000))
        return True

    def _finish_open(self, loaded: LoadedMesh) -> None:
        if self._closing:
            return
        self.mesh_controller.push(loaded)
        st.add_recent_file(self.settings, loaded.path)
        self.settings.setValue(st.KEY_LAST_DIR, str(loaded.path.resolve().parent))
        self.rebuild_recent_menu()
        self.statusBar().showMessage(f"Opened {loaded.path.name}", 3000)
        self.file_opened.emit(str(loaded.path))

    def open_dialog(self) -> None:
        start = str(self.settings.value(st.KEY_LAST_DIR) or Path.home())
        path, _ = QFileDialog.getOpenFileName(self, "Open mesh", start, MESH_FILTER)
        if path:
            self.open_file(path, background=True)

    def rebuild_recent_menu(self) -> None:
        self.recent_menu.clear()
        files = st.recent_files(self.settings)
        for i, p in enumerate(files, start=1):
            act = self.recent_menu.addAction(f"&{i % 10} {p.name}")
            act.setToolTip(str(p))
            act.setData(str(p))
            act.triggered.connect(lambda _checked=False, p=p: self.open_file(p, background=True))
        if files:
            self.recent_menu.addSeparator()
            self.recent_menu.addAction("Clear Recent", self._clear_recent)
        else:
            self.recent_menu.addAction("(none)").setEnabled(False)

    def _clear_recent(self) -> None:
        st.clear_recent_files(self.settings)
        self.rebuild_recent_menu()

    def dragEnterEvent(self, event: QDragEnterEvent) -> None:
        if event.mimeData().hasUrls() and _mesh_path_of(event.mimeData().urls()) is not None:
            event.acceptProposedAction()
        else:
            event.ignore()

    def dropEvent(self, event: QDropEvent) -> None:
        path = _mesh_path_of(event.mimeData().urls()) if event.mimeData().hasUrls() else None
        if path is None:
            event.ignore()
            return
        event.acceptProposedAction()
        # not inside the drop: opening may ask about unsaved work first
        QTimer.singleShot(0, lambda: self.open_file(path, background=True))

    def status(self, message: str, ms: int = 6000) -> None:
        """A message in the status bar for ``ms`` milliseconds (0: until the next one)."""
        self.statusBar().showMessage(message, ms)

    def show_error(self, title: str, message: str) -> None:
        """A window-modal error dialog that does not block the caller."""
        logger.warning("%s: %s", title, message)
        box = QMessageBox(QMessageBox.Icon.Warning, title, message, QMessageBox.StandardButton.Ok,
                          self)
        box.setWindowModality(Qt.WindowModality.WindowModal)
        box.setAttribute(Qt.WidgetAttribute.WA_DeleteOnClose)
        box.open()
        self.error_box = box
        box.finished.connect(self._forget_error_box)
        self.error_shown.emit(message)

    def _forget_error_box(self) -> None:
        self.error_box = None

    def show_info(self, title: str, message: str) -> None:
        """A window-modal information dialog that does not block the caller."""
        box = QMessageBox(QMessageBox.Icon.Information, title, message,
                          QMessageBox.StandardButton.Ok, self)
        box.setWindowModality(Qt.WindowModality.WindowModal)
        box.setAttribute(Qt.WidgetAttribute.WA_DeleteOnClose)
        box.open()
        self.info_box = box
        box.finished.connect(self._forget_info_box)

    def _forget_info_box(self) -> None:
        self.info_box = None

    # -- mesh ------------------------------------------------------------------------------------
    def repair_mesh(self) -> None:
        """Mesh > Repair: one undo step, and a dialog saying what was repaired (or that nothing
        needed it)."""
        if self.document.state.mesh is None:
            self.show_error("Cannot repair the mesh", "Open a mesh first (File > Open).")
            return
        QApplication.setOverrideCursor(Qt.CursorShape.WaitCursor)
        try:
            records = self.mesh_controller.repair()
        finally:
            QApplication.restoreOverrideCursor()
        if not records:
            message = ("Nothing to repair: no split seams, degenerate or duplicate faces, "
                       "unreferenced vertices, badly oriented faces or small holes. The mesh is "
                       "unchanged.")
            if report_problems(self.document.state.report):
                message += " The problems left (hover the ⚠ label) need a modeling tool."
        else:
            message = ("Repaired the mesh: " + "; ".join(r.message for r in records)
                       + ". Ctrl+Z undoes it.")
        self.statusBar().showMessage(message, 10000)
        self.show_info("Repair mesh", message)

    # -- view ------------------------------------------------------------------------------------
    def _on_mesh_changed(self) -> None:
        s = self.document.state
        mesh = s.mesh
        self.viewport.set_mesh(
            None if mesh is None else mesh.vertices, None if mesh is None else mesh.faces,
            s.orientation,
        )
        if mesh is None:
            self.counts_label.setText("No mesh")
            self.counts_label.setToolTip("")
            self.problems_label.clear()
            self.problems_label.setToolTip("")
        else:
            # short: the message beside it needs the room; the whole summary is on hover
            self.counts_label.setText(f"{mesh.n_vertices:,} vertices, {mesh.n_faces:,} faces")
            repaired = [str(getattr(r, "message", r)) for r in s.repairs]
            tip = [report_summary(s.report)]
            if repaired:
                tip.append("Repairs made (on loading, Mesh > Repair):\n" + "\n".join(repaired))
            self.counts_label.setToolTip("\n\n".join(t for t in tip if t))
            if repaired:
                self.statusBar().showMessage("Repaired on loading: " + "; ".join(repaired), 10000)
            problems = report_problems(s.report)
            if problems:
                n = len(problems)
                self.problems_label.setText(f"⚠ {n} mesh problem{'s' if n > 1 else ''}")
                self.problems_label.setToolTip("\n\n".join(problems))
                self.statusBar().showMessage(problems[0], 15000)
            else:
                self.problems_label.clear()
                self.problems_label.setToolTip("")
        self._update_title()

    def _on_clean_changed(self, clean: bool) -> None:
        self.setWindowModified(not clean)

    def _update_title(self) -> None:
        p = self.document.state.source_path
        name = p.name if p is not None else "untitled"
        project = getattr(getattr(self, "project_controller", None), "path", None)
        if project is not None:
            name = project.name
        self.setWindowTitle(f"{name}[*] — DualPose")

    def _on_grid_toggled(self, on: bool) -> None:
        self.viewport.set_grid_visible(on)

    def _on_axes_toggled(self, on: bool) -> None:
        self.viewport.set_axes_visible(on)

    # -- modes -----------------------------------------------------------------------------------
    @property
    def mode(self) -> Mode:
        return self._mode

    def set_mode(self, mode: Mode) -> None:
        if mode == self._mode:
            return
        self._mode = mode
        (self.act_sketch if mode is Mode.SKETCH else self.act_navigate).setChecked(True)
        self.viewport.set_sketch_mode(mode is Mode.SKETCH)
        self.sketch_controller.set_active(mode is Mode.SKETCH)
        self.mode_changed.emit(mode.value)


    def show_help(self, tab: int = KEYS_TAB) -> HelpDialog:
        """Help: the keys (made from the actions now, so they are the window's) and the mouse,
        or the walk-through bundled from README.md (resources/help/)."""
        keys = shortcut_reference(self)
        if self.help_dialog is None:
            self.help_dialog = HelpDialog(keys, resources.walkthrough_markdown(), self)
        else:
            self.help_dialog.set_keys(keys)
        self.help_dialog.show_tab(tab)
        return self.help_dialog

    def _about(self) -> None:
        QMessageBox.about(
            self,
            "About DualPose",
            f"<b>DualPose {__version__}</b><p>Pose and animate a 3D character by drawing.<br>"
            "After Chen, Wu, Lin, Su (2009), <i>Skeleton Constrained Dual-Resolution Modeling "
            "for Sketch-Based Deformation</i>.</p>",
        )
