"""Child process of :func:`tests.fuzz.harness.run_batch`: runs ``dualpose`` argument lists.

Reads a JSON list of argument lists on stdin and writes, for each, its exit status and what it
wrote on stdout and stderr, as JSON on stdout.  Each case has its own capture of ``sys.stdout`` and
``sys.stderr`` (logging and warnings included) and its own time limit (``SIGALRM``); an exception
that escapes the command line is written on the case's stderr as a traceback, as Python would.
"""

from __future__ import annotations

import contextlib
import io
import json
import logging
import signal
import sys
import traceback
import warnings
from collections.abc import Callable


class _CaseTimeout(BaseException):
    """Raised by the alarm: not an Exception, so that no reader's ``except`` swallows it."""


class _CurrentStderr(io.TextIOBase):
    """A stream that writes to whatever ``sys.stderr`` is now (logging keeps its stream)."""

    def write(self, s: str) -> int:
        return sys.stderr.write(s)


def _alarm(_signum: int, _frame: object) -> None:
    raise _CaseTimeout


def run_case(args: list[str], timeout: float,
             main: Callable[[list[str]], int | None] | None = None) -> dict[str, object]:
    """Run ``main(args)`` (default: the ``dualpose`` entry point) with its own capture."""
    if main is None:
        from app.cli import main

    out, err = io.StringIO(), io.StringIO()
    code = 0
    signal.signal(signal.SIGALRM, _alarm)
    signal.setitimer(signal.ITIMER_REAL, timeout)
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                code = int(main(args) or 0)
            except SystemExit as exc:  # argparse
                code = exc.code if isinstance(exc.code, int) else 1
            except _CaseTimeout:
                code = 124
                print(f"timeout after {timeout:g} s", file=sys.stderr)
            except BaseException:
                code = 1
                traceback.print_exc()
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
    return {"returncode": code, "stdout": out.getvalue(), "stderr": err.getvalue()}


def batch_main() -> int:
    timeout = float(sys.argv[1])
    cases = json.loads(sys.stdin.read())
    warnings.simplefilter("always")  # every case must show its own warnings
    logging.basicConfig(stream=_CurrentStderr(), level=logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    results = [run_case(list(map(str, args)), timeout) for args in cases]
    sys.stdout.write(json.dumps(results))
    return 0


if __name__ == "__main__":
    sys.exit(batch_main())
