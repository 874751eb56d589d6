"""Readers that take a file whole refuse a pipe, a device or a file past their format's limit
before reading a byte, each with its own error type and a message that says what the path is."""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from pathlib import Path

import pytest

from geometry.bounded import MAX_BINARY_BYTES, MAX_TEXT_BYTES, read_bounded
from geometry.errors import DualPoseError, MeshReadError
from geometry.io.bvh import BvhError, read_bvh
from geometry.io.gltf_io import load_gltf
from geometry.io.rignet import RigReadError, read_rignet

READERS: dict[str, tuple[str, Callable[[Path], object], type[DualPoseError], int]] = {
    "bvh": (".bvh", read_bvh, BvhError, MAX_TEXT_BYTES),
    "rignet": (".txt", read_rignet, RigReadError, MAX_TEXT_BYTES),
    "gltf": (".gltf", load_gltf, MeshReadError, MAX_TEXT_BYTES),
    "glb": (".glb", load_gltf, MeshReadError, MAX_BINARY_BYTES),
}


@pytest.mark.parametrize("reader", list(READERS))
def test_a_file_past_the_limit_is_refused_from_its_size(tmp_path: Path, reader: str) -> None:
    suffix, read, error, limit = READERS[reader]
    huge = tmp_path / f"huge{suffix}"
    with huge.open("wb") as fh:  # sparse: no disk space, no time
        fh.truncate(limit + 1)
    t = time.perf_counter()
    with pytest.raises(error, match=r"more than a .* can need"):
        read(huge)
    assert time.perf_counter() - t < 2.0  # refused from the size, not after reading it


@pytest.mark.parametrize("reader", list(READERS))
def test_a_named_pipe_or_a_folder_is_named_as_such(tmp_path: Path, reader: str) -> None:
    suffix, read, error, _ = READERS[reader]
    fifo = tmp_path / f"pipe{suffix}"
    os.mkfifo(fifo)  # reading it would wait for a writer for ever
    with pytest.raises(error, match="named pipe"):
        read(fifo)
    folder = tmp_path / f"folder{suffix}"
    folder.mkdir()
    with pytest.raises(error, match="is a folder"):
        read(folder)


def test_read_bounded_gives_the_bytes_and_names_a_missing_file(tmp_path: Path) -> None:
    f = tmp_path / "a.txt"
    f.write_bytes(b"x" * 10)
    assert read_bounded(f, limit=10, what="text") == b"x" * 10
    with pytest.raises(DualPoseError, match="more than a text can need"):
        read_bounded(f, limit=9, what="text")
    with pytest.raises(RigReadError, match="no such file"):
        read_bounded(tmp_path / "none.txt", limit=10, what="rig file", error=RigReadError)
