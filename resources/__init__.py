"""Bundled resources: the demo character, icons and styles (found through importlib.resources)."""

from __future__ import annotations

import re
from importlib.resources import as_file, files
from pathlib import Path

DEMO_CHARACTER = "demo/human_man_smpl.obj"
#: README's walk-through, bundled for Help (written by ``python -m resources`` from README.md)
WALKTHROUGH = "help/walkthrough.md"
WALKTHROUGH_SECTIONS = ("Pose your first character", "Animate it", "Shape the animation")
#: the mouse in the window, for Help (widgets/viewport.py, widgets/stroke_capture.py,
#: app/controllers/sketch_controller.py, app/controllers/rig_controller.py, widgets/timeline.py)
MOUSE = "help/mouse.md"


def resource_path(relative: str) -> Path:
    """A filesystem path to a bundled resource (the package is installed unzipped)."""
    with as_file(files(__name__).joinpath(relative)) as p:
        return Path(p)


def demo_character_path() -> Path:
    """The bundled demo character: the SMPL template body (CC BY 4.0, see demo/ATTRIBUTION.md)."""
    return resource_path(DEMO_CHARACTER)


_IMAGES_ONLY = re.compile(r"\s*(!\[[^\]]*\]\([^)]*\)\s*)+")


def readme_sections(readme: str, titles: tuple[str, ...] = WALKTHROUGH_SECTIONS) -> str:
    """The ``## title`` sections of a Markdown text, in the given order, without their images.

    A section runs to the next heading of level one or two; lines holding only images (the
    screenshots under docs/, which Help does not bundle) are left out.
    """
    lines = readme.splitlines()
    out: list[str] = []
    for title in titles:
        start = lines.index(f"## {title}")
        end = next((i for i in range(start + 1, len(lines))
                    if re.match(r"#{1,2} ", lines[i])), len(lines))
        body = [ln for ln in lines[start:end] if not _IMAGES_ONLY.fullmatch(ln)]
        while body and not body[-1].strip():
            body.pop()
        out.append("\n".join(body))
    return "\n\n".join(out) + "\n"


def walkthrough_markdown() -> str:
    """The bundled walk-through (Markdown)."""
    return resource_path(WALKTHROUGH).read_text(encoding="utf-8")


def mouse_markdown() -> str:
    """The bundled mouse reference (Markdown)."""
    return resource_path(MOUSE).read_text(encoding="utf-8")
