"""`dualpose --screenshot` on a machine without a display: a private Xvfb, a real picture."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PySide6.QtGui import QImage

from tests.conftest import REPO

pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(not sys.platform.startswith("linux"), reason="Xvfb is Linux's"),
]


def _no_display_env(tmp_path: Path) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items()
           if k not in ("DISPLAY", "WAYLAND_DISPLAY", "QT_QPA_PLATFORM", "XAUTHORITY")}
    env["DUALPOSE_CONFIG_DIR"] = str(tmp_path / "cfg")
    return env


def _run(args: list[str], tmp_path: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "app", *args], cwd=REPO, env=_no_display_env(tmp_path),
        capture_output=True, text=True, timeout=120,
    )


def test_screenshot_without_a_display_shows_the_demo_character(tmp_path: Path) -> None:
    if shutil.which("Xvfb") is None:
        pytest.fail("Xvfb is not installed: ./dev.sh setup installs it", pytrace=False)
    out = tmp_path / "shot.png"
    res = _run(["-v", "--screenshot", str(out), "--size", "640x480"], tmp_path)
    assert res.returncode == 0, res.stderr
    img = QImage(str(out)).convertToFormat(QImage.Format.Format_RGB888)
    assert (img.width(), img.height()) == (640, 480)
    buf = np.frombuffer(img.constBits(), np.uint8, img.bytesPerLine() * 480)
    px = buf.reshape(480, -1)[:, : 640 * 3].reshape(480, 640, 3).astype(int)
    middle = px[120:360, 220:420]
    clay = (middle[..., 0] - middle[..., 2] > 12) & (middle[..., 0] > 120)
    assert clay.mean() > 0.05, "no character in the middle of the picture"
    assert px.std() > 20
    # a private X server was started and is gone again
    m = re.search(r"started private Xvfb on :\d+ \(pid (\d+)\)", res.stderr)
    assert m, res.stderr
    assert not Path(f"/proc/{m.group(1)}").exists()


def test_screenshot_of_a_broken_file_exits_2_with_the_message(tmp_path: Path) -> None:
    bad = tmp_path / "broken.stl"
    bad.write_bytes(os.urandom(300))
    res = _run(["--screenshot", str(tmp_path / "x.png"), str(bad)], tmp_path)
    assert res.returncode == 2
    assert "broken.stl" in res.stderr and "Traceback" not in res.stderr
    assert not (tmp_path / "x.png").exists()


def test_dualpose_starts_the_window_on_the_demo_character(tmp_path: Path) -> None:
    # the real start-up path (dualpose with no arguments) on the test session's X server
    env = dict(os.environ, DUALPOSE_CONFIG_DIR=str(tmp_path / "cfg"), QT_QPA_PLATFORM="xcb")
    assert env.get("DISPLAY"), "pytest-xvfb provides DISPLAY"
    proc = subprocess.Popen(
        [sys.executable, "-m", "app", "-v"], cwd=REPO, env=env,
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
    )
    lines: list[str] = []
    try:
        assert proc.stderr is not None
        for line in proc.stderr:
            lines.append(line)
            if "opened" in line and "human_man_smpl.obj" in line:
                break
        assert proc.poll() is None, "".join(lines)
    finally:
        proc.terminate()
        proc.wait(10)
        if proc.stderr is not None:
            proc.stderr.close()
    opened = [ln for ln in lines if "opened" in ln and "human_man_smpl.obj" in ln]
    assert opened and "6890 vertices" in opened[0], "".join(lines[-20:])
    assert not any("Traceback" in ln for ln in lines)
