"""constraints.txt pins every package ./dev.sh installs, and the installed versions are those pins.

The pins make a fresh install on a later day resolve the versions the suite passed with; the
ranges in pyproject.toml stay for installs into other environments.  ``./dev.sh test`` sets
``DUALPOSE_LOCKED`` when it installed from the pins, and only then are the installed versions
compared with them.
"""

from __future__ import annotations

import os
import re
import sys
from importlib import metadata
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
LOCK = REPO / "constraints.txt"


def _canonical(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def _requirement_name(req: str) -> str:
    m = re.match(r"\s*([A-Za-z0-9][A-Za-z0-9._-]*)", req)
    assert m, f"cannot read the requirement {req!r}"
    return _canonical(m.group(1))


def pins() -> dict[str, str]:
    out: dict[str, str] = {}
    for line in LOCK.read_text(encoding="utf-8").splitlines():
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        name, sep, version = line.partition("==")
        assert sep, f"constraints.txt: {line!r} is not an exact pin (NAME==VERSION)"
        out[_canonical(name)] = version.strip()
    return out


def python_range() -> tuple[tuple[int, ...], tuple[int, ...]]:
    m = re.search(r"^# python: (\d+\.\d+)-(\d+\.\d+)$", LOCK.read_text(encoding="utf-8"), re.M)
    assert m, "constraints.txt must name the Python versions it is for ('# python: 3.11-3.13')"
    lo, hi = (tuple(int(x) for x in g.split(".")) for g in m.groups())
    return lo, hi


def test_every_dependency_and_pip_is_pinned() -> None:
    # the installed project's requirements, test extra included (./dev.sh reinstalls it
    # whenever pyproject.toml changes)
    wanted = metadata.requires("dualpose") or []
    assert any("pytest" in r for r in wanted), "the test extra is missing from the metadata"
    pinned = pins()
    missing = sorted({_requirement_name(r) for r in wanted} - set(pinned))
    assert not missing, f"not pinned in constraints.txt (run ./dev.sh lock): {missing}"
    assert "pip" in pinned
    assert "dualpose" not in pinned, "the project itself must not be pinned"
    lo, hi = python_range()
    assert (3, 10) <= lo <= hi <= (3, 13)


@pytest.mark.skipif(not os.environ.get("DUALPOSE_LOCKED"),
                    reason="not installed by ./dev.sh from constraints.txt")
def test_installed_versions_are_the_pinned_ones() -> None:
    lo, hi = python_range()
    assert lo <= sys.version_info[:2] <= hi
    wrong = {}
    for name, version in pins().items():
        try:
            have = metadata.version(name)
        except metadata.PackageNotFoundError:
            have = "missing"
        if have != version:
            wrong[name] = (version, have)
    assert not wrong, f"installed versions differ from constraints.txt (pinned, installed): {wrong}"
