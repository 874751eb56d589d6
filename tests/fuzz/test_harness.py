"""The fuzz tier's runner itself: it sees a clean rejection, a traceback, a hang and a bomb."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.fuzz.batch import run_case
from tests.fuzz.harness import (
    MEMORY_LIMIT,
    Outcome,
    assert_clean_rejection,
    limit_memory,
    run_batch,
    run_cli,
)


def test_a_missing_file_is_a_clean_rejection_in_a_process_and_in_a_batch(tmp_path: Path) -> None:
    missing = str(tmp_path / "none.obj")
    assert_clean_rejection(run_cli(["info", missing], cwd=tmp_path), mentions="none.obj")
    (batched,) = run_batch([["info", missing]], cwd=tmp_path)
    assert_clean_rejection(batched, mentions="none.obj")


def test_several_stderr_lines_fail_the_check_and_a_usage_error_is_one(tmp_path: Path) -> None:
    def chatty(_args: list[str]) -> int:
        print("warning: something\ndualpose info: error: boom", file=sys.stderr)
        return 2

    result = run_case([], 5.0, main=chatty)
    with pytest.raises(AssertionError):
        assert_clean_rejection(Outcome(int(result["returncode"]), "", str(result["stderr"])))
    (usage,) = run_batch([["info"]], cwd=tmp_path)
    assert_clean_rejection(usage, mentions="(see dualpose info --help)")


def test_a_case_that_hangs_ends_on_its_time_limit() -> None:
    def hang(_args: list[str]) -> int:
        while True:
            pass

    t = time.perf_counter()
    result = run_case([], 0.2, main=hang)
    assert result["returncode"] == 124 and "timeout" in str(result["stderr"])
    assert time.perf_counter() - t < 5.0


def test_an_escaping_exception_is_a_traceback_and_fails_the_check() -> None:
    def broken(_args: list[str]) -> int:
        raise ValueError("boom")

    result = run_case([], 5.0, main=broken)
    out = Outcome(int(result["returncode"]), "", str(result["stderr"]))
    assert out.returncode == 1 and "Traceback" in out.stderr and "boom" in out.stderr
    with pytest.raises(AssertionError):
        assert_clean_rejection(out)


def test_memory_beyond_the_limit_fails_instead_of_swapping(tmp_path: Path) -> None:
    code = "import numpy as np; np.ones(MEMORY_LIMIT // 8 + 1)".replace(
        "MEMORY_LIMIT", str(MEMORY_LIMIT))
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          preexec_fn=limit_memory, check=False, timeout=60)
    assert proc.returncode != 0 and "MemoryError" in proc.stderr
