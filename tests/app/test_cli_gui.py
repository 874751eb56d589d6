"""`dualpose` without a display explains itself; --size parsing; private Xvfb start/stop."""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys

import pytest

from app import gui
from tests.conftest import REPO


def _args(**kw: object) -> argparse.Namespace:
    base = dict(file=None, screenshot=None, size="800x600", no_demo=False, verbose=False)
    base.update(kw)
    return argparse.Namespace(**base)


@pytest.mark.parametrize(
    ("text", "size"),
    [("1280x800", (1280, 800)), ("640X480", (640, 480)), (" 300 x 200 ", (300, 200))],
)
def test_parse_size(text: str, size: tuple[int, int]) -> None:
    assert gui.parse_size(text) == size


@pytest.mark.parametrize("text", ["", "1280", "12x", "axb", "10x10", "99999x100"])
def test_parse_size_rejects(text: str) -> None:
    with pytest.raises(ValueError, match="size"):
        gui.parse_size(text)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="display rules are Linux's")
def test_display_detection(monkeypatch: pytest.MonkeyPatch) -> None:
    for var in ("DISPLAY", "WAYLAND_DISPLAY", "QT_QPA_PLATFORM"):
        monkeypatch.delenv(var, raising=False)
    assert not gui.display_available()
    monkeypatch.setenv("QT_QPA_PLATFORM", "xcb")
    assert not gui.display_available()
    monkeypatch.setenv("QT_QPA_PLATFORM", "offscreen")
    assert gui.display_available()
    monkeypatch.delenv("QT_QPA_PLATFORM")
    monkeypatch.setenv("DISPLAY", ":4711")  # stale: no X server socket there
    assert not gui.display_available()
    monkeypatch.setenv("WAYLAND_DISPLAY", "wayland-0")
    assert gui.display_available()


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="display rules are Linux's")
def test_no_display_prints_help_and_exits_2(capsys, monkeypatch: pytest.MonkeyPatch) -> None:
    for var in ("DISPLAY", "WAYLAND_DISPLAY", "QT_QPA_PLATFORM"):
        monkeypatch.delenv(var, raising=False)
    assert gui.run_gui(_args()) == 2
    err = capsys.readouterr().err
    assert "no display" in err and "xvfb-run -a ./dev.sh run" in err


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="display rules are Linux's")
def test_no_display_in_a_fresh_process_is_not_a_qt_abort() -> None:
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY",
                                                            "QT_QPA_PLATFORM")}
    out = subprocess.run(
        [sys.executable, "-m", "app"], cwd=REPO, env=env, capture_output=True, text=True,
        timeout=60,
    )
    assert out.returncode == 2, out.stderr
    assert "xvfb-run" in out.stderr and "Traceback" not in out.stderr


def test_bad_size_and_bad_screenshot_name_exit_2(capsys) -> None:
    assert gui.run_gui(_args(size="huge")) == 2
    assert gui.run_gui(_args(screenshot="out.jpg")) == 2
    err = capsys.readouterr().err
    assert "--size" in err and ".png" in err


@pytest.mark.skipif(shutil.which("Xvfb") is None, reason="Xvfb is not installed")
def test_private_xvfb_starts_on_a_free_display_and_stops() -> None:
    with gui.PrivateXvfb(320, 240) as x:
        assert x.display is not None and x.display.startswith(":")
        n = int(x.display[1:])
        assert os.path.exists(f"/tmp/.X11-unix/X{n}")
        assert x.proc is not None and x.proc.poll() is None
    assert x.proc.poll() is not None
