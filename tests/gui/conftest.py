"""Window fixtures of the gui tier (tests/gui/harness.py); gui marker: tests/conftest.py."""

from tests.gui.harness import (  # noqa: F401 - fixtures
    demo_loaded,
    make_window,
    mannequin,
    no_leaked_threads,
    test_settings,
    trex,
    viewport,
    window,
    x_server,
)

