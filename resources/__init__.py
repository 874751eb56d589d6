"""Bundled resources: the demo character, icons and styles (found through importlib.resources)."""

from __future__ import annotations

from importlib.resources import as_file, files
from pathlib import Path

DEMO_CHARACTER = "demo/human_man_smpl.obj"


def resource_path(relative: str) -> Path:
    """A filesystem path to a bundled resource (the package is installed unzipped)."""
    with as_file(files(__name__).joinpath(relative)) as p:
        return Path(p)


def demo_character_path() -> Path:
    """The bundled demo character: the SMPL template body (CC BY 4.0, see demo/ATTRIBUTION.md)."""
    return resource_path(DEMO_CHARACTER)
