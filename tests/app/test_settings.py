"""Settings go to DUALPOSE_CONFIG_DIR; recent files are ordered, unique, bounded, existing."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from PySide6.QtCore import QSettings

from app import settings as st


def test_config_dir_redirects_settings_to_an_ini_file(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.setenv(st.CONFIG_DIR_ENV, str(tmp_path / "cfg"))
    store = st.open_settings()
    assert store.format() == QSettings.Format.IniFormat
    assert Path(store.fileName()) == tmp_path / "cfg" / st.SETTINGS_FILE
    store.setValue("probe/value", 42)
    store.sync()
    text = (tmp_path / "cfg" / st.SETTINGS_FILE).read_text()
    assert "value=42" in text


def test_the_test_session_never_uses_the_real_settings() -> None:
    # tests/conftest.py sets the variable for the session; nothing here may bypass it
    folder = os.environ[st.CONFIG_DIR_ENV]
    assert Path(st.open_settings().fileName()).parent == Path(folder)
    assert str(Path.home() / ".config") not in st.open_settings().fileName()


def _files(tmp_path: Path, n: int) -> list[Path]:
    out = []
    for i in range(n):
        p = tmp_path / f"m{i}.obj"
        p.write_text("v 0 0 0\n")
        out.append(p)
    return out


@pytest.fixture
def store(tmp_path: Path) -> QSettings:
    return QSettings(str(tmp_path / "s.ini"), QSettings.Format.IniFormat)


def test_recent_files_newest_first_without_duplicates(store: QSettings, tmp_path: Path) -> None:
    a, b, c = _files(tmp_path, 3)
    for p in (a, b, c, a):
        st.add_recent_file(store, p)
    assert st.recent_files(store) == [a.resolve(), c.resolve(), b.resolve()]


def test_recent_files_are_bounded_and_survive_a_new_settings_object(
    store: QSettings, tmp_path: Path
) -> None:
    files = _files(tmp_path, st.MAX_RECENT + 3)
    for p in files:
        st.add_recent_file(store, p)
    again = QSettings(store.fileName(), QSettings.Format.IniFormat)
    got = st.recent_files(again)
    assert len(got) == st.MAX_RECENT
    assert got[0] == files[-1].resolve() and got[-1] == files[3].resolve()


def test_recent_files_drop_missing_files_and_clear(store: QSettings, tmp_path: Path) -> None:
    a, b = _files(tmp_path, 2)
    st.add_recent_file(store, a)
    st.add_recent_file(store, b)
    b.unlink()
    assert st.recent_files(store) == [a.resolve()]
    st.clear_recent_files(store)
    assert st.recent_files(store) == []


def test_single_recent_file_round_trips(store: QSettings, tmp_path: Path) -> None:
    # INI QSettings gives back a bare string for a one-element list
    (a,) = _files(tmp_path, 1)
    st.add_recent_file(store, a)
    again = QSettings(store.fileName(), QSettings.Format.IniFormat)
    assert st.recent_files(again) == [a.resolve()]


def test_bool_values_read_back_from_ini(store: QSettings) -> None:
    store.setValue("view/grid", False)
    store.sync()
    again = QSettings(store.fileName(), QSettings.Format.IniFormat)
    assert st.bool_value(again, "view/grid", True) is False
    assert st.bool_value(again, "view/missing", True) is True
