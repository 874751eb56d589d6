"""Running the command line on hostile input, bounded in time and memory.

Every case of the fuzz tier runs the ``dualpose`` command line under an address-space limit
(``RLIMIT_AS``) and a time limit, and asserts the promise it makes for bad input: exit status 2,
exactly one line on stderr naming the problem, and no Python traceback.  A case that allocates
without bound fails with MemoryError instead of taking the machine down; one that hangs fails on
its time limit.

:func:`run_cli` starts one child process per case (for what only a real process shows: C-level
output, exit paths).  :func:`run_batch` runs many cases in one child (``tests/fuzz/batch.py``),
each with its own stderr capture and time limit, since starting the interpreter with numpy, scipy
and pymeshlab costs about a second a case.
"""

from __future__ import annotations

import json
import os
import resource
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]

#: address space a child may take: far above what a well-behaved reader needs for these small
#: files (the interpreter with numpy, scipy and pymeshlab maps about 1.3 GB of address space)
MEMORY_LIMIT = 3 * 1024**3
#: seconds a child may run
TIME_LIMIT = 60.0


@dataclass(frozen=True)
class Outcome:
    """What a bounded command-line run gave."""

    returncode: int
    stdout: str
    stderr: str

    @property
    def stderr_lines(self) -> list[str]:
        return [ln for ln in self.stderr.splitlines() if ln.strip()]


def limit_memory() -> None:  # runs in the child, before exec
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY_LIMIT, MEMORY_LIMIT))


def _child_env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(REPO), env.get("PYTHONPATH")]))
    env.pop("DISPLAY", None)  # the command line must not need one
    env["PYTHONWARNINGS"] = "default"  # a warning printed on stderr breaks the one-line rule
    return env


def run_cli(args: list[str], *, cwd: Path, timeout: float = TIME_LIMIT) -> Outcome:
    """``dualpose ARGS`` in a child process under :data:`MEMORY_LIMIT` and ``timeout``."""
    proc = subprocess.run(
        [sys.executable, "-m", "app", *args], cwd=cwd, env=_child_env(), capture_output=True,
        text=True, errors="replace", timeout=timeout, preexec_fn=limit_memory, check=False,
    )
    return Outcome(proc.returncode, proc.stdout, proc.stderr)


def run_batch(cases: list[list[str]], *, cwd: Path,
              case_timeout: float = TIME_LIMIT) -> list[Outcome]:
    """Each argument list of ``cases`` as ``dualpose ARGS``, all in one bounded child process.

    A case that runs past ``case_timeout`` seconds ends with status 124 and a ``timeout`` line.
    """
    proc = subprocess.run(
        [sys.executable, "-m", "tests.fuzz.batch", str(case_timeout)], cwd=cwd,
        env=_child_env(), input=json.dumps(cases), capture_output=True, text=True,
        errors="replace", timeout=case_timeout * len(cases) + 120.0, preexec_fn=limit_memory,
        check=False,
    )
    assert proc.returncode == 0, f"the batch runner died ({proc.returncode}): {proc.stderr[-3000:]}"
    return [Outcome(r["returncode"], r["stdout"], r["stderr"]) for r in json.loads(proc.stdout)]


def assert_clean_rejection(out: Outcome, *, mentions: str | None = None) -> None:
    """Exit 2, one stderr line, no traceback, and (optionally) the line mentions ``mentions``."""
    assert "Traceback" not in out.stderr, out.stderr[-3000:]
    assert out.returncode == 2, (out.returncode, out.stderr[-2000:])
    assert len(out.stderr_lines) == 1, out.stderr[-2000:]
    if mentions is not None:
        assert mentions.lower() in out.stderr.lower(), out.stderr
