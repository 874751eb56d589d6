"""Readers of the API on hostile files, bounded as the command line is (:mod:`tests.fuzz.harness`).

Some readers have no command of their own (BVH motions are imported in the window only), so the
fuzz tier calls them directly: :func:`run_reader_batch` reads each ``(reader, file)`` in one child
process under the tier's memory limit, each with its own time limit and capture
(:func:`tests.fuzz.batch.run_case`).  A reader's :class:`geometry.errors.DualPoseError` becomes
``TypeName: message`` on stderr and status 2, as the command line reports it; any other exception
is a traceback.
"""

from __future__ import annotations

import importlib
import json
import logging
import subprocess
import sys
import warnings
from pathlib import Path

from tests.fuzz.batch import _CurrentStderr, run_case
from tests.fuzz.harness import TIME_LIMIT, Outcome, _child_env, limit_memory

#: reader name -> "module:function" taking a path
READERS = {
    "bvh": "geometry.io.bvh:read_bvh",
    "rignet": "geometry.io.rignet:read_rignet",
    "rig-like": "app.cli.eval_rig:load_rig_like",
}


def read_main(args: list[str]) -> int:
    """``[reader, path]``: read ``path``; 2 and one stderr line on the reader's error."""
    from geometry.errors import DualPoseError

    module, func = READERS[args[0]].split(":")
    reader = getattr(importlib.import_module(module), func)
    try:
        reader(Path(args[1]))
    except DualPoseError as exc:
        print(f"{type(exc).__name__}: {exc}", file=sys.stderr)
        return 2
    return 0


def run_reader_batch(cases: list[tuple[str, Path]], *, cwd: Path,
                     case_timeout: float = TIME_LIMIT) -> list[Outcome]:
    """Each ``(reader, path)`` of ``cases`` read in one bounded child process."""
    payload = json.dumps([[reader, str(path)] for reader, path in cases])
    proc = subprocess.run(
        [sys.executable, "-m", "tests.fuzz.api_batch", str(case_timeout)], cwd=cwd,
        env=_child_env(), input=payload, capture_output=True, text=True, errors="replace",
        timeout=case_timeout * len(cases) + 120.0, preexec_fn=limit_memory, check=False,
    )
    assert proc.returncode == 0, f"the batch runner died ({proc.returncode}): {proc.stderr[-3000:]}"
    return [Outcome(r["returncode"], r["stdout"], r["stderr"]) for r in json.loads(proc.stdout)]


def batch_main() -> int:
    timeout = float(sys.argv[1])
    cases = json.loads(sys.stdin.read())
    warnings.simplefilter("always")
    logging.basicConfig(stream=_CurrentStderr(), level=logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    results = [run_case(list(args), timeout, main=read_main) for args in cases]
    sys.stdout.write(json.dumps(results))
    return 0


if __name__ == "__main__":
    sys.exit(batch_main())
