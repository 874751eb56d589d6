"""Persistent settings (QSettings): window layout, recent files, view toggles.

``DUALPOSE_CONFIG_DIR`` redirects everything to an INI file in that folder — the tests set it, so
they never read or write a user's real settings.
"""

from __future__ import annotations

import logging
import os
from pathlib import Path

from PySide6.QtCore import QSettings

logger = logging.getLogger(__name__)

ORGANIZATION = "DualPose"
APPLICATION = "DualPose"
CONFIG_DIR_ENV = "DUALPOSE_CONFIG_DIR"
SETTINGS_FILE = "dualpose.ini"
MAX_RECENT = 10

KEY_GEOMETRY = "window/geometry"
KEY_STATE = "window/state"
KEY_RECENT = "files/recent"
KEY_LAST_DIR = "files/last_dir"  # the last folder a file was opened from
KEY_LAST_SAVE_DIR = "files/last_save_dir"  # the last folder saved or exported to
KEY_GRID = "view/grid"
KEY_AXES = "view/axes"
#: the user asked not to be told again that a plain glTF leaves the smoothing out
KEY_PLAIN_GLTF_NO_ASK = "export/plain_gltf_no_ask"


def settings_path() -> Path | None:
    """The INI file used when ``DUALPOSE_CONFIG_DIR`` is set, else None (the platform default)."""
    folder = os.environ.get(CONFIG_DIR_ENV)
    return Path(folder) / SETTINGS_FILE if folder else None


def open_settings() -> QSettings:
    """The application's settings store (honours ``DUALPOSE_CONFIG_DIR``)."""
    path = settings_path()
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        return QSettings(str(path), QSettings.Format.IniFormat)
    return QSettings(
        QSettings.Format.IniFormat, QSettings.Scope.UserScope, ORGANIZATION, APPLICATION
    )


def _as_list(value: object) -> list[str]:
    # QSettings returns a str for a one-element list and None for a missing key (INI format).
    if value is None:
        return []
    if isinstance(value, str):
        return [value] if value else []
    return [str(v) for v in value]  # type: ignore[union-attr]


def recent_files(store: QSettings) -> list[Path]:
    """Recent files, newest first, those that still exist."""
    return [Path(p) for p in _as_list(store.value(KEY_RECENT)) if Path(p).is_file()]


def add_recent_file(store: QSettings, path: str | Path) -> list[Path]:
    """Put ``path`` first in the recent files (no duplicates, at most :data:`MAX_RECENT`)."""
    p = str(Path(path).resolve())
    files = [p] + [f for f in _as_list(store.value(KEY_RECENT)) if f != p]
    store.setValue(KEY_RECENT, files[:MAX_RECENT])
    store.sync()
    return [Path(f) for f in files[:MAX_RECENT]]


def clear_recent_files(store: QSettings) -> None:
    store.remove(KEY_RECENT)
    store.sync()


def bool_value(store: QSettings, key: str, default: bool) -> bool:
    v = store.value(key)
    if v is None:
        return default
    if isinstance(v, str):
        return v.lower() in ("1", "true", "yes", "on")
    return bool(v)
