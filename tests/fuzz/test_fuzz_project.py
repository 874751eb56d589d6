"""Project files (``.dualpose``) on hostile input, through ``dualpose export`` and the API.

The promise checked: a malformed project (zip bombs, lying ``.npy`` headers, encrypted or
strangely compressed entries, a deeply nested manifest, fields out of range, truncated or
flipped bytes) is refused with exit status 2 and one stderr line naming the problem, with no
traceback, within the tier's memory and time limits (tests/fuzz/harness.py); through the API it
is a :class:`ProjectError`.  A file that is still a valid project loads and exports (exit 0).
"""

from __future__ import annotations

import io
import json
import struct
import zipfile
import zlib
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from app.document.project_io import ProjectError, load_project, save_project
from tests.app.test_project_io import make_state
from tests.fuzz.harness import assert_clean_rejection, run_batch

SEED = 2009


# --------------------------------------------------------------------------- building files

def _entries(path: Path) -> dict[str, bytes]:
    with zipfile.ZipFile(path) as zf:
        return {n: zf.read(n) for n in zf.namelist()}


def _write_zip(path: Path, entries: dict[str, bytes]) -> Path:
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for name, data in entries.items():
            zf.writestr(name, data)
    return path


def _raw_zip(path: Path, members: list[tuple[str, int, bytes, int, int, int]]) -> Path:
    """A zip written by hand: ``(name, method, stored bytes, crc, declared size, flags)`` per
    member, so that sizes, methods and flags may lie."""
    out, central = io.BytesIO(), io.BytesIO()
    for name, method, data, crc, size, flags in members:
        offset = out.tell()
        raw = name.encode()
        out.write(struct.pack("<4sHHHHHIIIHH", b"PK\x03\x04", 20, flags, method, 0, 0x21,
                              crc, len(data), size, len(raw), 0) + raw + data)
        central.write(struct.pack("<4sHHHHHHIIIHHHHHII", b"PK\x01\x02", 20, 20, flags, method,
                                  0, 0x21, crc, len(data), size, len(raw), 0, 0, 0, 0, 0,
                                  offset) + raw)
    cd = central.getvalue()
    n = len(members)
    path.write_bytes(out.getvalue() + cd + struct.pack("<4sHHHHIIH", b"PK\x05\x06", 0, 0, n, n,
                                                       len(cd), out.tell(), 0))
    return path


def _deflate_bomb(n_bytes: int, fill: bytes = b" ") -> bytes:
    """A raw deflate stream of ``n_bytes`` copies of ``fill``, built without compressing them:
    after the first chunk, every sync-flushed chunk of the same bytes compresses identically."""
    chunk = fill * (1 << 20)
    co = zlib.compressobj(9, zlib.DEFLATED, -15)
    first = co.compress(chunk) + co.flush(zlib.Z_SYNC_FLUSH)
    second = co.compress(chunk) + co.flush(zlib.Z_SYNC_FLUSH)
    third = co.compress(chunk) + co.flush(zlib.Z_SYNC_FLUSH)
    assert second == third
    return first + second * (n_bytes // len(chunk) - 1) + co.flush()


def _npy_header(shape: tuple[int, ...], descr: str = "<f8", fortran: bool = False) -> bytes:
    buf = io.BytesIO()
    np.lib.format.write_array_header_1_0(
        buf, {"descr": descr, "fortran_order": fortran, "shape": shape})
    return buf.getvalue()


def _npy(a: np.ndarray) -> bytes:
    buf = io.BytesIO()
    np.save(buf, a)
    return buf.getvalue()


def _edit_manifest(entries: dict[str, bytes], edit: Callable[[dict], Any]) -> dict[str, bytes]:
    m = json.loads(entries["manifest.json"])
    edit(m)
    return {**entries, "manifest.json": json.dumps(m).encode()}


def _set(path: tuple, value: Any) -> Callable[[dict], None]:
    def edit(m: dict) -> None:
        d = m
        for k in path[:-1]:
            d = d[k]
        d[path[-1]] = value
    return edit


def _weights_scaled(factor: float) -> Callable[[dict[str, bytes]], dict[str, bytes]]:
    def edit(e: dict[str, bytes]) -> dict[str, bytes]:
        data = np.load(io.BytesIO(e["arrays/rig_weights_data.npy"]))
        return {**e, "arrays/rig_weights_data.npy": _npy(data * factor)}
    return edit


def _deep(depth: int) -> bytes:
    return b'{"format": "dualpose-project", "version": 3, "view": ' + b"[" * depth + \
        b"]" * depth + b"}"


# --------------------------------------------------------------------------- the cases

#: hand-listed: (id, edit of the entries or a whole-file builder, what the message names)
Edit = Callable[[dict[str, bytes]], dict[str, bytes]]
FIELD_CASES: list[tuple[str, Edit, str]] = [
    ("method-magic", lambda e: _edit_manifest(e, _set(("smoothing", "method"), "MAGIC")),
     "smoothing.method"),
    ("iterations-negative", lambda e: _edit_manifest(e, _set(("smoothing", "iterations"), -5)),
     "smoothing.iterations"),
    ("iterations-1e9", lambda e: _edit_manifest(e, _set(("smoothing", "iterations"), 10**9)),
     "smoothing.iterations"),
    ("coarse-5", lambda e: _edit_manifest(e, _set(("smoothing", "coarse_fraction"), 5.0)),
     "smoothing.coarse_fraction"),
    ("coarse-0", lambda e: _edit_manifest(e, _set(("smoothing", "coarse_fraction"), 0.0)),
     "smoothing.coarse_fraction"),
    ("lam-2", lambda e: _edit_manifest(e, _set(("smoothing", "lam"), 2.0)), "smoothing.lam"),
    ("mu-positive", lambda e: _edit_manifest(e, _set(("smoothing", "mu"), 0.7)), "smoothing.mu"),
    ("falloff-huge", lambda e: _edit_manifest(e, _set(("smoothing", "falloff"), 10**6)),
     "smoothing.falloff"),
    ("region-bad", lambda e: _edit_manifest(e, _set(("smoothing", "region"), "ARMS")),
     "smoothing.region"),
    ("weights-sum-0", _weights_scaled(0.0), "rig weights"),
    ("weights-sum-1e300", _weights_scaled(1e300), "rig weights"),
    ("fps-1e9", lambda e: _edit_manifest(e, _set(("timeline", "fps"), 1e9)), "timeline.fps"),
    ("fps-1e-300", lambda e: _edit_manifest(e, _set(("timeline", "fps"), 1e-300)),
     "timeline.fps"),
    ("fps-0", lambda e: _edit_manifest(e, _set(("timeline", "fps"), 0)), "timeline.fps"),
    ("end-2e9", lambda e: _edit_manifest(e, _set(("timeline", "end"), 2 * 10**9)),
     "timeline.end"),
    ("start-after-end", lambda e: _edit_manifest(e, _set(("timeline", "start"), 100)),
     "timeline"),
    ("current-outside", lambda e: _edit_manifest(e, _set(("timeline", "current"), -10**7)),
     "timeline.current"),
    ("key-frame-1e12", lambda e: _edit_manifest(e, _set(("keys", "frames"), [1, 12, 10**12])),
     "keys.frames"),
    ("view-up-zero", lambda e: _edit_manifest(e, _set(("view",), [[1, 2, 3], [0, 0, 0],
                                                                  [0, 0, 0]])), "view"),
    ("view-up-along-sight", lambda e: _edit_manifest(e, _set(("view",), [[0, 5, 0], [0, 0, 0],
                                                                         [0, 1, 0]])), "view"),
    ("view-no-distance", lambda e: _edit_manifest(e, _set(("view",), [[1, 1, 1], [1, 1, 1],
                                                                      [0, 1, 0]])), "view"),
    ("view-1e300", lambda e: _edit_manifest(e, _set(("view",), [[1e300, 0, 0], [0, 0, 0],
                                                                [0, 1, 0]])), "view"),
    ("zero-faces", lambda e: {**e, "arrays/mesh_faces.npy": _npy(np.zeros((0, 3), np.int64))},
     "mesh faces"),
    ("one-vertex", lambda e: {**e, "arrays/mesh_vertices.npy": _npy(np.zeros((1, 3)))},
     "mesh vertices"),
    ("vertices-1e300", lambda e: {**e, "arrays/mesh_vertices.npy": _npy(
        np.load(io.BytesIO(e["arrays/mesh_vertices.npy"])) * 1e300)}, "mesh vertices"),
    ("translation-1e300", lambda e: _edit_manifest(e, _set(("pose", "translation"),
                                                           [1e300, 0, 0])), "pose.translation"),
    ("repair-count-negative", lambda e: _edit_manifest(e, _set(("repairs",), [
        {"name": "weld", "count": -3, "message": "m"}])), "repairs"),
    ("reference-radius-negative", lambda e: _edit_manifest(e, _set(("smoothing", "references"), [
        {"limb": [0, 1], "params": [0.0, 1.0], "radii": [-1.0, 0.5]}])), "reference"),
    ("reference-params-outside", lambda e: _edit_manifest(e, _set(("smoothing", "references"), [
        {"limb": [0, 1], "params": [0.0, 7.0], "radii": [1.0, 0.5]}])), "reference"),
    ("names-empty", lambda e: _edit_manifest(e, _set(("rig", "names"), [])), "rig"),
    ("source-path-number", lambda e: _edit_manifest(e, _set(("source_path",), 7)),
     "source_path"),
    ("easing-list", lambda e: _edit_manifest(e, _set(("keys", "easings"), [[], [], []])),
     "easing"),
    ("array-meta-lies", lambda e: _edit_manifest(e, _set(("arrays", "mesh_vertices"), {
        "dtype": "<f8", "shape": [10**11, 3]})), "mesh vertices"),
]

#: (id, entries edit, what the message names) for lying .npy headers
NPY_CASES: list[tuple[str, Edit, str]] = [
    ("npy-vertices-1e11", lambda e: {**e, "arrays/mesh_vertices.npy": _npy_header(
        (10**11, 3))}, "mesh vertices"),
    ("npy-faces-1e11", lambda e: {**e, "arrays/mesh_faces.npy": _npy_header(
        (10**11, 3), "<i8")}, "mesh faces"),
    ("npy-weights-1e12", lambda e: {**e, "arrays/rig_weights_data.npy": _npy_header(
        (10**12,))}, "rig weights"),
    ("npy-keys-huge", lambda e: {**e, "arrays/key_rotations.npy": _npy_header(
        (10**6, 10**6, 4))}, "key rotations"),
    ("npy-fortran", lambda e: {**e, "arrays/mesh_vertices.npy": _npy_header(
        (48, 3), fortran=True) + bytes(48 * 3 * 8)}, "mesh vertices"),
    ("npy-strings", lambda e: {**e, "arrays/mesh_vertices.npy": _npy(
        np.full((48, 3), "abc"))}, "mesh vertices"),
    ("npy-trailing-bytes", lambda e: {**e, "arrays/rig_parents.npy": _npy(
        np.array([-1, 0, 1])) + bytes(1000)}, "rig parents"),
    ("npy-short-data", lambda e: {**e, "arrays/mesh_vertices.npy": _npy(
        np.zeros((48, 3)))[:-100]}, "mesh vertices"),
    ("npy-header-garbage", lambda e: {**e, "arrays/mesh_faces.npy": b"\x93NUMPY\x01\x00\x10\x00"
                                      + b"{'descr': 1}    "}, "mesh faces"),
]


def _good(tmp_path: Path) -> Path:
    return save_project(tmp_path / "good.dualpose", make_state())


def _container_cases(tmp_path: Path, good: Path) -> list[tuple[str, Path, str]]:
    """Zip bombs, encrypted and strangely compressed entries, deep nesting."""
    e = _entries(good)
    manifest = e["manifest.json"]
    crc = zlib.crc32(manifest)
    rest = [(n, 0, d, zlib.crc32(d), len(d), 0) for n, d in e.items() if n != "manifest.json"]
    bomb = _deflate_bomb(3_600_000_000)  # 3.5 MB of deflate, 3.6 GB once expanded
    small_bomb = _deflate_bomb(200_000_000)
    out = []

    def raw(name: str, members: list) -> None:
        out.append((name, _raw_zip(tmp_path / f"{name}.dualpose", members)))

    raw("bomb-manifest", [("manifest.json", 8, bomb, 0, 3_600_000_000, 0), *rest])
    vertices = next(m for m in rest if m[0] == "arrays/mesh_vertices.npy")
    others = [m for m in rest if m[0] != vertices[0]]
    man = ("manifest.json", 0, manifest, crc, len(manifest), 0)
    raw("bomb-array", [man, *others, (vertices[0], 8, bomb, 0, 3_600_000_000, 0)])
    raw("bomb-array-declared-small", [man, *others, (vertices[0], 8, small_bomb, 0, 4000, 0)])
    raw("bomb-ratio", [man, *others, (vertices[0], 8, small_bomb[:50_000], 0, 200_000_000, 0)])
    raw("encrypted-manifest", [("manifest.json", 0, manifest, crc, len(manifest), 1), *rest])
    raw("encrypted-array", [man, *others, (*vertices[:5], 1)])
    for method in (12, 14, 99, 1):  # bzip2, lzma, unknown, shrunk
        raw(f"method-{method}", [man, *others, (vertices[0], method, vertices[2], vertices[3],
                                                vertices[4], 0)])
    raw("method-bzip2-manifest", [("manifest.json", 12, b"BZh9" + bytes(100), crc,
                                   len(manifest), 0), *rest])
    out.append(("deep-manifest", _write_zip(tmp_path / "deep.dualpose",
                                            {**e, "manifest.json": _deep(200_000)})))
    out.append(("deep-field", _write_zip(tmp_path / "deepf.dualpose", _edit_manifest(
        e, _set(("skeleton", "nodes"), json.loads("[" * 500 + "]" * 500))))))
    out.append(("manifest-not-utf8", _write_zip(tmp_path / "latin.dualpose",
                                                {**e, "manifest.json": b"\xff\xfe{}"})))
    out.append(("manifest-huge-int", _write_zip(tmp_path / "bigint.dualpose", {
        **e, "manifest.json": manifest.replace(b'"iterations": 4', b'"iterations": '
                                               + b"9" * 5000)})))
    return [(n, p, "") for n, p in out]


def hand_cases(tmp_path: Path) -> list[tuple[str, Path, str]]:
    good = _good(tmp_path)
    e = _entries(good)
    cases = _container_cases(tmp_path, good)
    for name, edit, mentions in FIELD_CASES + NPY_CASES:
        cases.append((name, _write_zip(tmp_path / f"{name}.dualpose", edit(e)), mentions))
    return cases


def _leaves(d: Any, path: tuple = ()) -> list[tuple]:
    if isinstance(d, dict):
        return [p for k, v in d.items() for p in _leaves(v, (*path, k))] + ([path] if path else [])
    if isinstance(d, list) and d and len(d) < 8:
        return [p for i, v in enumerate(d) for p in _leaves(v, (*path, i))] + [path]
    return [path]


HOSTILE: list[Any] = [None, -1, 0, 1e308, -1e308, 2**70, "x", "", [], {}, True, [[]] * 3,
                      [1e300] * 3, -0.0, "NaN", [None], {"a": [1, {"b": None}]}]


def generated_cases(tmp_path: Path) -> list[tuple[str, Path, bool]]:
    """Seeded mutations: a manifest leaf set to a hostile value, an .npy header's shape
    changed, the file cut or one byte flipped.  ``True``: the result must be a rejection."""
    rng = np.random.default_rng(SEED)
    good = _good(tmp_path)
    e = _entries(good)
    m = json.loads(e["manifest.json"])
    leaves = [p for p in _leaves(m) if p and p[0] not in ("format", "version")]
    out: list[tuple[str, Path, bool]] = []
    for i in range(70):
        path = leaves[rng.integers(len(leaves))]
        value = HOSTILE[rng.integers(len(HOSTILE))]
        p = _write_zip(tmp_path / f"leaf{i}.dualpose", _edit_manifest(e, _set(path, value)))
        out.append((f"leaf {'.'.join(map(str, path))}={value!r:.30}", p, False))
    arrays = sorted(n for n in e if n.endswith(".npy"))
    for i, name in enumerate(arrays):
        a = np.load(io.BytesIO(e[name]))
        shape = tuple(int(s) * int(rng.integers(10**6, 10**9)) + 1 for s in a.shape) or (10**9,)
        p = _write_zip(tmp_path / f"hdr{i}.dualpose",
                       {**e, name: _npy_header(shape, a.dtype.str) + e[name][128:]})
        out.append((f"header {name} {shape}", p, True))
    data = good.read_bytes()
    for i in range(15):
        cut = int(rng.integers(0, len(data)))
        p = tmp_path / f"cut{i}.dualpose"
        p.write_bytes(data[:cut])
        out.append((f"cut at {cut}", p, True))
    for i in range(25):
        flipped = bytearray(data)
        pos = int(rng.integers(0, len(data)))
        flipped[pos] ^= 1 << int(rng.integers(8))
        p = tmp_path / f"flip{i}.dualpose"
        p.write_bytes(bytes(flipped))
        out.append((f"flip at {pos}", p, False))
    return out


def _export(p: Path, tmp_path: Path) -> list[str]:
    return ["export", str(p), "-o", str(tmp_path / "out.glb")]


def test_hand_listed_hostile_projects_are_clean_rejections(tmp_path: Path) -> None:
    """Each case of the fault list: exit 2, one line naming the problem, within the limits."""
    cases = hand_cases(tmp_path)
    outcomes = run_batch([_export(p, tmp_path) for _, p, _ in cases], cwd=tmp_path,
                         case_timeout=20.0)
    bad = []
    for (name, _p, mentions), out in zip(cases, outcomes, strict=True):
        try:
            assert_clean_rejection(out, mentions=mentions or None)
        except AssertionError as exc:
            bad.append(f"{name}: {str(exc)[-400:]}")
    assert not bad, "\n".join(bad)
    assert not (tmp_path / "out.glb").exists()


def test_generated_hostile_projects_never_escape(tmp_path: Path) -> None:
    """Seeded mutations: a clean rejection, or (for a mutation that leaves a valid project) a
    normal export; never a traceback, a hang or a bomb."""
    cases = generated_cases(tmp_path)
    assert len(cases) >= 100
    outcomes = run_batch([_export(p, tmp_path) for _, p, _ in cases], cwd=tmp_path,
                         case_timeout=20.0)
    bad = []
    for (name, _p, must_reject), out in zip(cases, outcomes, strict=True):
        try:
            if must_reject or out.returncode != 0:
                assert_clean_rejection(out)
            else:
                assert out.stderr_lines == [], out.stderr
        except AssertionError as exc:
            bad.append(f"{name}: {str(exc)[-400:]}")
    assert not bad, "\n".join(bad)


@pytest.mark.parametrize("name", [c[0] for c in FIELD_CASES + NPY_CASES])
def test_the_api_raises_project_error_naming_the_field(tmp_path: Path, name: str) -> None:
    _, edit, mentions = next(c for c in FIELD_CASES + NPY_CASES if c[0] == name)
    p = _write_zip(tmp_path / "bad.dualpose", edit(_entries(_good(tmp_path))))
    with pytest.raises(ProjectError) as info:
        load_project(p)
    assert mentions.lower() in str(info.value).lower()
    assert "\n" not in str(info.value)


def test_the_valid_base_project_exports(tmp_path: Path) -> None:
    (out,) = run_batch([_export(_good(tmp_path), tmp_path)], cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    assert (tmp_path / "out.glb").read_bytes()[:4] == b"glTF"
