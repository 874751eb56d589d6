"""``python -m resources``: write the bundled walk-through from the repository's README.md."""

from __future__ import annotations

import logging
from pathlib import Path

from resources import WALKTHROUGH, readme_sections, resource_path

logger = logging.getLogger(__name__)


def main() -> None:
    readme = Path(__file__).resolve().parent.parent / "README.md"
    target = resource_path(WALKTHROUGH)
    target.parent.mkdir(parents=True, exist_ok=True)
    target.write_text(readme_sections(readme.read_text(encoding="utf-8")), encoding="utf-8")
    logging.basicConfig(level=logging.INFO)
    logger.info("wrote %s from %s", target, readme)


if __name__ == "__main__":
    main()
