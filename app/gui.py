"""Starting the GUI: display checks, the main window, and ``--screenshot`` rendering.

``dualpose`` without a display on Linux explains how to get one and exits with status 2 (Qt would
abort).  ``dualpose --screenshot OUT.png`` works without a display: it starts a private Xvfb
server for the one picture when the machine has Xvfb, renders, and stops it.
"""

from __future__ import annotations

import argparse
import logging
import os
import re
import select
import shutil
import subprocess
import sys
import time
from pathlib import Path

logger = logging.getLogger(__name__)

EXIT_OK = 0
EXIT_FAILED = 1
EXIT_USAGE = 2

NO_DISPLAY_HELP = """\
dualpose: no display found (DISPLAY and WAYLAND_DISPLAY are not set, or no X server answers).
DualPose is a desktop application and needs a graphical session. Either
  - start it from a desktop session (or over ssh -X), or
  - run it on a virtual X server:   xvfb-run -a ./dev.sh run
    (Debian/Ubuntu: apt-get install xvfb; ./dev.sh installs it when run as root), or
  - only render a picture of it:     dualpose --screenshot out.png [FILE]
    (starts a private Xvfb by itself)."""

NO_XVFB_HELP = """\
dualpose --screenshot: no display, and Xvfb is not installed to make one.
Install it (Debian/Ubuntu: apt-get install xvfb, or run ./dev.sh setup as root), or run on a
desktop session, or wrap the command:  xvfb-run -a dualpose --screenshot OUT.png"""

#: Qt platforms that draw without a window system.
_HEADLESS_PLATFORMS = ("offscreen", "minimal", "vnc", "linuxfb", "eglfs", "vkkhrdisplay")


def parse_size(text: str) -> tuple[int, int]:
    """``"1280x800"`` -> ``(1280, 800)``; raises ValueError for anything else."""
    m = re.fullmatch(r"\s*(\d+)\s*[xX×]\s*(\d+)\s*", text or "")
    if not m:
        raise ValueError(f"--size must look like 1280x800, got {text!r}")
    w, h = int(m.group(1)), int(m.group(2))
    if not (200 <= w <= 8192 and 150 <= h <= 8192):
        raise ValueError(f"--size {w}x{h} is out of range (200x150 to 8192x8192)")
    return w, h


def _qpa_platform() -> str:
    return os.environ.get("QT_QPA_PLATFORM", "").split(":")[0].strip().lower()


def _x_server_missing(display: str) -> bool:
    """True when ``display`` is a local ``:N`` whose X socket does not exist (a stale DISPLAY)."""
    m = re.fullmatch(r"(?:unix)?:(\d+)(?:\.\d+)?", display.strip())
    return bool(m) and not os.path.exists(f"/tmp/.X11-unix/X{m.group(1)}")


def has_window_system() -> bool:
    """Whether Qt can open windows here (always on Windows/macOS)."""
    if not sys.platform.startswith("linux"):
        return True
    if os.environ.get("WAYLAND_DISPLAY"):
        return True
    display = os.environ.get("DISPLAY", "")
    if not display:
        return False
    if _x_server_missing(display):
        logger.warning("DISPLAY=%s but no X server socket is there", display)
        return False
    return True


def display_available() -> bool:
    """Whether the GUI can start: a window system, or a headless Qt platform asked for."""
    return has_window_system() or _qpa_platform() in _HEADLESS_PLATFORMS


class PrivateXvfb:
    """An Xvfb server for one process: picks a free display itself (``-displayfd``)."""

    def __init__(self, width: int, height: int) -> None:
        self.width, self.height = width, height
        self.proc: subprocess.Popen[bytes] | None = None
        self.display: str | None = None

    def start(self, timeout: float = 15.0) -> str:
        exe = shutil.which("Xvfb")
        if exe is None:
            raise FileNotFoundError("Xvfb")
        rfd, wfd = os.pipe()
        try:
            self.proc = subprocess.Popen(
                [exe, "-displayfd", str(wfd), "-screen", "0",
                 f"{self.width}x{self.height}x24", "-nolisten", "tcp", "-noreset"],
                pass_fds=(wfd,),
                stdout=subprocess.DEVNULL,
                stderr=subprocess.PIPE,
            )
        finally:
            os.close(wfd)
        data = b""
        deadline = time.monotonic() + timeout
        try:
            while not data.endswith(b"\n"):
                left = deadline - time.monotonic()
                if left <= 0 or not select.select([rfd], [], [], left)[0]:
                    break
                chunk = os.read(rfd, 64)
                if not chunk:
                    break
                data += chunk
        finally:
            os.close(rfd)
        if not data.strip().isdigit():
            err = self._stop_and_read_stderr()
            raise RuntimeError(f"Xvfb did not start: {err or 'no display number reported'}")
        self.display = f":{int(data)}"
        logger.info("started private Xvfb on %s (pid %d)", self.display, self.proc.pid)
        return self.display

    def _stop_and_read_stderr(self) -> str:
        if self.proc is None:
            return ""
        self.stop()
        assert self.proc.stderr is not None
        return self.proc.stderr.read().decode(errors="replace").strip()[-500:]

    def stop(self) -> None:
        if self.proc is None or self.proc.poll() is not None:
            return
        self.proc.terminate()
        try:
            self.proc.wait(5)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait(5)
        logger.info("stopped private Xvfb %s", self.display)

    def __enter__(self) -> PrivateXvfb:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()
        if self.proc is not None and self.proc.stderr is not None:
            self.proc.stderr.close()


def _application() -> object:
    from PySide6.QtWidgets import QApplication

    app = QApplication.instance()
    if app is None:
        app = QApplication([sys.argv[0] if sys.argv else "dualpose"])
    app.setApplicationName("DualPose")
    app.setOrganizationName("DualPose")
    app.setApplicationDisplayName("DualPose")
    return app


def _initial_path(args: argparse.Namespace) -> Path | None:
    if args.file:
        return Path(args.file)
    if getattr(args, "no_demo", False):
        return None
    import resources

    return resources.demo_character_path()


def run_gui(args: argparse.Namespace) -> int:
    """Start the main window (or render it to ``args.screenshot``); the process exit status."""
    try:
        size = parse_size(args.size)
    except ValueError as exc:
        print(f"dualpose: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    if args.screenshot:
        return run_screenshot(args, size)
    if not display_available():
        print(NO_DISPLAY_HELP, file=sys.stderr)
        return EXIT_USAGE

    from app import settings as st
    from app.main_window import MainWindow

    app = _application()
    window = MainWindow()
    if not window.settings.contains(st.KEY_GEOMETRY):
        window.resize(*size)
    window.show()
    path = _initial_path(args)
    if path is not None:
        window.open_file(path, background=True)
    return int(app.exec())  # type: ignore[attr-defined]


def run_screenshot(args: argparse.Namespace, size: tuple[int, int]) -> int:
    """Render the main window at ``size`` with the demo character (or ``args.file``) to a PNG."""
    out = Path(args.screenshot)
    if out.suffix.lower() != ".png":
        print(f"dualpose: error: --screenshot needs a .png file name, got {out}", file=sys.stderr)
        return EXIT_USAGE
    from app.controllers.mesh_controller import read_mesh_file
    from geometry.errors import DualPoseError

    path = _initial_path(args)
    loaded = None
    if path is not None:
        try:  # before any X server or window: a bad file fails fast
            loaded = read_mesh_file(path)
        except DualPoseError as exc:
            print(f"dualpose --screenshot: error: {exc}", file=sys.stderr)
            return EXIT_USAGE
    xvfb: PrivateXvfb | None = None
    if sys.platform.startswith("linux") and (
        not has_window_system() or _qpa_platform() in _HEADLESS_PLATFORMS
    ):
        # The VTK viewport needs GL on a real X server; Qt's offscreen platform renders blank.
        if not has_window_system() or not os.environ.get("DISPLAY"):
            if shutil.which("Xvfb") is None:
                print(NO_XVFB_HELP, file=sys.stderr)
                return EXIT_USAGE
            xvfb = PrivateXvfb(max(size[0] + 64, 1024), max(size[1] + 64, 768))
            try:
                os.environ["DISPLAY"] = xvfb.start()
            except (OSError, RuntimeError) as exc:
                print(f"dualpose --screenshot: {exc}", file=sys.stderr)
                return EXIT_FAILED
        os.environ["QT_QPA_PLATFORM"] = "xcb"
    try:
        return _render_screenshot(loaded, size, out)
    finally:
        if xvfb is not None:
            xvfb.__exit__()


def _render_screenshot(loaded: object, size: tuple[int, int], out: Path) -> int:
    import numpy as np

    from app.main_window import MainWindow

    app = _application()
    window = MainWindow(restore_layout=False)
    try:
        window.resize(*size)
        window.show()
        if loaded is not None:
            window.mesh_controller.push(loaded)  # type: ignore[arg-type]
        image = grab_window(window)
        if image.width() != size[0] or image.height() != size[1]:
            logger.warning(
                "window is %dx%d, not the requested %dx%d (screen too small?)",
                image.width(), image.height(), *size,
            )
        from PySide6.QtCore import QBuffer, QByteArray, QIODevice

        from geometry.atomic import write_atomic
        from geometry.errors import DualPoseError

        data = QByteArray()
        buf = QBuffer(data)
        buf.open(QIODevice.OpenModeFlag.WriteOnly)
        try:
            if not image.save(buf, "PNG"):
                raise DualPoseError(f"cannot encode {out}")
            out.parent.mkdir(parents=True, exist_ok=True)
            write_atomic(out, bytes(data.data()))
        except (DualPoseError, OSError) as exc:
            print(f"dualpose --screenshot: cannot write {out}: {exc}", file=sys.stderr)
            return EXIT_FAILED
        vp = window.viewport.screenshot()
        if loaded is not None and float(np.std(vp)) < 1.0:
            print(f"dualpose --screenshot: the 3D view rendered blank ({out})", file=sys.stderr)
            return EXIT_FAILED
        print(f"wrote {out} ({image.width()}x{image.height()})")
        return EXIT_OK
    finally:
        window.close()
        app.processEvents()  # type: ignore[attr-defined]


def grab_window(window: object, *, settle_ms: int = 50) -> object:
    """Render a shown window (3D view included) to a QImage, after its layout settled."""
    from PySide6.QtCore import QCoreApplication, QElapsedTimer

    timer = QElapsedTimer()
    timer.start()
    while timer.elapsed() < settle_ms:
        QCoreApplication.processEvents()
    window.viewport.render_still()  # type: ignore[attr-defined]
    QCoreApplication.processEvents()
    return window.grab().toImage()  # type: ignore[attr-defined]
