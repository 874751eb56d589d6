"""Qt window fixtures (see tests/gui/harness.py); every test here is a ``gui`` test."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.gui.harness import (  # noqa: F401 - fixtures
    demo_loaded,
    make_window,
    no_leaked_threads,
    test_settings,
    viewport,
    window,
    x_server,
)


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    here = Path(__file__).parent
    for item in items:
        if item.path.is_relative_to(here):  # the hook sees the whole session's items
            item.add_marker(pytest.mark.gui)
