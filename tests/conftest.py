"""Fixtures shared by every test tier.

- ``shared_data``: the real meshes, rigs and motions in ``../shared/data`` (or
  ``$DUALPOSE_SHARED_DATA``); tests that need it skip with a clear reason when it is absent, as in a
  user's clone.
- Qt settings are redirected to a temporary folder for the whole session, so no test reads or
  writes the user's real settings.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent


def _shared_data_dir() -> Path | None:
    env = os.environ.get("DUALPOSE_SHARED_DATA")
    candidates = [Path(env)] if env else []
    candidates.append(REPO.parent / "shared" / "data")
    for c in candidates:
        if (c / "meshes").is_dir():
            return c
    return None


SHARED_DATA = _shared_data_dir()


@pytest.fixture(scope="session")
def shared_data() -> Path:
    """Path of ``shared/data``; skips the test when it is not beside the checkout."""
    if SHARED_DATA is None:
        pytest.skip("../shared/data is absent (set DUALPOSE_SHARED_DATA to its path to run this)")
    return SHARED_DATA


@pytest.fixture(scope="session", autouse=True)
def _isolated_settings(tmp_path_factory: pytest.TempPathFactory) -> None:
    """Point QSettings (and our recovery files) at a temporary folder, never the user's."""
    root = tmp_path_factory.mktemp("settings")
    os.environ["DUALPOSE_CONFIG_DIR"] = str(root)
    os.environ.setdefault("XDG_CONFIG_HOME", str(root / "xdg"))
    try:
        from PySide6.QtCore import QSettings
    except ImportError:  # geometry tier on a machine without Qt
        return
    QSettings.setDefaultFormat(QSettings.Format.IniFormat)
    for scope in (QSettings.Scope.UserScope, QSettings.Scope.SystemScope):
        QSettings.setPath(QSettings.Format.IniFormat, scope, str(root / "qt"))


#: Test folders that need an X server (Xvfb via pytest-xvfb): every test in them is a ``gui`` test.
GUI_TIERS = ("gui", "rendering", "widgets")


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    tiers = [REPO / "tests" / t for t in GUI_TIERS]
    for item in items:
        if any(item.path.is_relative_to(t) for t in tiers):
            item.add_marker(pytest.mark.gui)
