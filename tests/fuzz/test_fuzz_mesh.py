"""The mesh readers (OBJ, OFF, PLY, STL) on malformed files, through ``dualpose info`` and the API.

Promise checked by every case: a malformed mesh file makes ``dualpose info`` exit 2 with one
line on stderr naming the problem and no traceback, within a time limit and the tier's
address-space limit (``tests/fuzz/harness.py``), and makes :func:`geometry.io.meshio.load_mesh`
raise :class:`geometry.errors.MeshReadError`.  The files are real small meshes of
``../shared/data/meshes`` written in each format and then damaged by seeded mutations that
always leave them malformed, plus hand-listed cases (huge sparse files, a named pipe, absurd
coordinates) whose rejection must be quick and say what is wrong.
"""

from __future__ import annotations

import os
import struct
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from geometry.errors import MeshReadError
from geometry.io.meshio import load_mesh
from geometry.mesh import TriMesh
from tests.fuzz.harness import assert_clean_rejection, run_batch

SMALL_MESHES = ("m2m_fox", "ant_vtk", "m2m_bird")
CASE_TIMEOUT = 20.0


# ------------------------------------------------------------------------------- writers


def obj_bytes(m: TriMesh) -> bytes:
    lines = [f"v {x:.6g} {y:.6g} {z:.6g}" for x, y, z in m.vertices]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in m.faces]
    return ("\n".join(lines) + "\n").encode()


def off_bytes(m: TriMesh) -> bytes:
    lines = ["OFF", f"{m.n_vertices} {m.n_faces} 0"]
    lines += [f"{x:.6g} {y:.6g} {z:.6g}" for x, y, z in m.vertices]
    lines += [f"3 {a} {b} {c}" for a, b, c in m.faces]
    return ("\n".join(lines) + "\n").encode()


def _ply_head(m: TriMesh, fmt: str, n_vertices: int | None = None) -> bytes:
    nv = m.n_vertices if n_vertices is None else n_vertices
    return (f"ply\nformat {fmt} 1.0\nelement vertex {nv}\nproperty float x\n"
            f"property float y\nproperty float z\nelement face {m.n_faces}\n"
            "property list uchar int vertex_indices\nend_header\n").encode()


def ply_ascii_bytes(m: TriMesh) -> bytes:
    body = [f"{x:.6g} {y:.6g} {z:.6g}" for x, y, z in m.vertices]
    body += [f"3 {a} {b} {c}" for a, b, c in m.faces]
    return _ply_head(m, "ascii") + ("\n".join(body) + "\n").encode()


_PLY_FACE = np.dtype([("k", "u1"), ("i", "<i4", (3,))])


def ply_binary_bytes(m: TriMesh) -> bytes:
    faces = np.zeros(m.n_faces, dtype=_PLY_FACE)
    faces["k"], faces["i"] = 3, m.faces
    return (_ply_head(m, "binary_little_endian") + m.vertices.astype("<f4").tobytes()
            + faces.tobytes())


_STL = np.dtype([("n", "<f4", 3), ("v", "<f4", (3, 3)), ("attr", "<u2")])


def stl_binary_bytes(m: TriMesh) -> bytes:
    rec = np.zeros(m.n_faces, dtype=_STL)
    rec["v"] = m.vertices[m.faces]
    return b"\0" * 80 + struct.pack("<I", m.n_faces) + rec.tobytes()


def stl_ascii_bytes(m: TriMesh) -> bytes:
    out = ["solid fuzz"]
    for tri in m.vertices[m.faces]:
        out += ["facet normal 0 0 0", "outer loop"]
        out += [f"vertex {x:.6g} {y:.6g} {z:.6g}" for x, y, z in tri]
        out += ["endloop", "endfacet"]
    out.append("endsolid fuzz")
    return ("\n".join(out) + "\n").encode()


# ------------------------------------------------------------------------------- mutations
# Each takes the valid file's bytes, the mesh and a seeded generator and returns bytes that are
# malformed whatever the draw.

Mutation = Callable[[bytes, TriMesh, np.random.Generator], bytes]


def _lines(data: bytes) -> list[bytes]:
    return data.split(b"\n")[:-1]


def _join(lines: list[bytes]) -> bytes:
    return b"\n".join(lines) + b"\n"


def _cut_mid_line(data: bytes, _m: TriMesh, rng: np.random.Generator) -> bytes:
    """Cut inside a record line (not at its end): the file ends without a line break."""
    body = data.rstrip(b"\n")
    pos = int(rng.integers(len(body) // 2, len(body)))
    while pos > 0 and body[pos - 1:pos] in (b"\n", b" "):
        pos -= 1
    return body[:pos]


def _nul_byte(data: bytes, _m: TriMesh, rng: np.random.Generator) -> bytes:
    pos = int(rng.integers(0, len(data)))
    return data[:pos] + b"\x00" + data[pos:]


def _replace_line(pick: Callable[[bytes], bool],
                  make: Callable[[TriMesh, np.random.Generator], bytes]) -> Mutation:
    def mutate(data: bytes, m: TriMesh, rng: np.random.Generator) -> bytes:
        lines = _lines(data)
        rows = [i for i, ln in enumerate(lines) if pick(ln)]
        lines[rows[int(rng.integers(0, len(rows)))]] = make(m, rng)
        return _join(lines)
    return mutate


def _obj_v(ln: bytes) -> bool:
    return ln.startswith(b"v ")


def _obj_f(ln: bytes) -> bool:
    return ln.startswith(b"f ")


def _off_v(ln: bytes) -> bool:
    return len(ln.split()) == 3 and not ln.startswith(b"3 ")


def _off_f(ln: bytes) -> bool:
    return ln.startswith(b"3 ")


OBJ_MUTATIONS: dict[str, Mutation] = {
    "cut mid-line": _cut_mid_line,
    "NUL byte": _nul_byte,
    "index past the end": _replace_line(
        _obj_f, lambda m, r: f"f 1 2 {m.n_vertices + int(r.integers(1, 10**6))}".encode()),
    "index 0": _replace_line(_obj_f, lambda m, r: b"f 0 1 2"),
    "relative index before the start": _replace_line(
        _obj_f, lambda m, r: f"f 1 2 -{m.n_vertices + int(r.integers(1, 99))}".encode()),
    "huge index": _replace_line(_obj_f, lambda m, r: b"f 1 2 99999999999999999999999999"),
    "two-vertex face": _replace_line(_obj_f, lambda m, r: b"f 1 2"),
    "word in a face": _replace_line(_obj_f, lambda m, r: b"f 1 two 3"),
    "nan coordinate": _replace_line(_obj_v, lambda m, r: b"v 0 nan 0"),
    "inf coordinate": _replace_line(_obj_v, lambda m, r: b"v inf 0 0"),
    "1e300 coordinate": _replace_line(
        _obj_v, lambda m, r: f"v {r.uniform(1, 9):.3f}e300 0 0".encode()),
    "two coordinates": _replace_line(_obj_v, lambda m, r: b"v 0.5 0.5"),
    "word in a vertex": _replace_line(_obj_v, lambda m, r: b"v 0.5 x 0.5"),
    "no faces": lambda d, m, r: _join([ln for ln in _lines(d) if not _obj_f(ln)]),
    "no records": lambda d, m, r: b"lorem ipsum\n" * int(r.integers(1, 50)),
}

OFF_MUTATIONS: dict[str, Mutation] = {
    "cut mid-line": _cut_mid_line,
    "NUL byte": _nul_byte,
    "counts too large": lambda d, m, r: d.replace(
        f"{m.n_vertices} {m.n_faces} 0".encode(),
        f"{m.n_vertices} {m.n_faces + int(r.integers(1, 10**9))} 0".encode(), 1),
    "negative count": lambda d, m, r: d.replace(
        f"{m.n_vertices} {m.n_faces} 0".encode(), f"-{m.n_vertices} {m.n_faces} 0".encode(), 1),
    "no count line": lambda d, m, r: d.replace(f"{m.n_vertices} {m.n_faces} 0\n".encode(), b"", 1),
    "index past the end": _replace_line(
        _off_f, lambda m, r: f"3 0 1 {m.n_vertices + int(r.integers(0, 99))}".encode()),
    "two-vertex face": _replace_line(_off_f, lambda m, r: b"2 0 1"),
    "huge face size": _replace_line(_off_f, lambda m, r: b"4000000000 0 1 2"),
    "nan coordinate": _replace_line(_off_v, lambda m, r: b"0 nan 0"),
    "1e300 coordinate": _replace_line(_off_v, lambda m, r: b"1e300 0 0"),
    "short vertex": _replace_line(_off_v, lambda m, r: b"0.5 0.5"),
    "4D": lambda d, m, r: b"4" + d,
}


def _ply_body_start(data: bytes) -> int:
    return data.index(b"end_header\n") + len(b"end_header\n")


def _ply_ascii_f(ln: bytes) -> bool:
    return ln.startswith(b"3 ") and len(ln.split()) == 4


def _ply_ascii_v(ln: bytes) -> bool:
    return len(ln.split()) == 3 and not ln.startswith((b"element", b"property", b"format"))


PLY_ASCII_MUTATIONS: dict[str, Mutation] = {
    "NUL byte in the body": lambda d, m, r: d[:_ply_body_start(d)] + _nul_byte(
        d[_ply_body_start(d):], m, r),
    "no end_header": lambda d, m, r: d.replace(b"end_header\n", b""),
    "more vertices declared": lambda d, m, r: d.replace(
        f"element vertex {m.n_vertices}".encode(),
        f"element vertex {m.n_vertices + int(r.integers(10**6, 10**12))}".encode()),
    "unknown format": lambda d, m, r: d.replace(b"format ascii", b"format utf16"),
    "bad property type": lambda d, m, r: d.replace(b"property float x", b"property quaternion x"),
    "two-vertex face": _replace_line(_ply_ascii_f, lambda m, r: b"2 0 1"),
    "word in a face": _replace_line(_ply_ascii_f, lambda m, r: b"3 0 one 2"),
    "nan vertex": _replace_line(_ply_ascii_v, lambda m, r: b"nan 0 0"),
    "1e300 vertex": _replace_line(_ply_ascii_v, lambda m, r: b"0 -1e300 0"),
    "body cut in half": lambda d, m, r: d[
        : _ply_body_start(d) + (len(d) - _ply_body_start(d)) // 3],
    "no face element": lambda d, m, r: d.replace(f"element face {m.n_faces}".encode(),
                                                 b"element face 0"),
    "no x property": lambda d, m, r: d.replace(b"property float x", b"property float w"),
}


def _patch(data: bytes, offset: int, raw: bytes) -> bytes:
    return data[:offset] + raw + data[offset + len(raw):]


def _ply_vertex_offset(d: bytes, m: TriMesh, r: np.random.Generator) -> int:
    return _ply_body_start(d) + 12 * int(r.integers(0, m.n_vertices))


def _ply_face_offset(d: bytes, m: TriMesh, r: np.random.Generator) -> int:
    return _ply_body_start(d) + 12 * m.n_vertices + 13 * int(r.integers(0, m.n_faces))


PLY_BINARY_MUTATIONS: dict[str, Mutation] = {
    "truncated body": lambda d, m, r: d[: int(r.integers(_ply_body_start(d), len(d) - 1))],
    "more faces declared": lambda d, m, r: d.replace(
        f"element face {m.n_faces}".encode(),
        f"element face {m.n_faces + int(r.integers(1, 10**9))}".encode()),
    "huge vertex count": lambda d, m, r: d.replace(
        f"element vertex {m.n_vertices}".encode(), b"element vertex 999999999999999"),
    "two-vertex face": lambda d, m, r: _patch(d, _ply_face_offset(d, m, r), b"\x02"),
    "index past the end": lambda d, m, r: _patch(
        d, _ply_face_offset(d, m, r) + 1, struct.pack("<i", m.n_vertices + int(r.integers(0, 99)))),
    "negative index": lambda d, m, r: _patch(d, _ply_face_offset(d, m, r) + 5,
                                             struct.pack("<i", -int(r.integers(1, 99)))),
    "nan vertex": lambda d, m, r: _patch(d, _ply_vertex_offset(d, m, r), struct.pack("<f", np.nan)),
    "inf vertex": lambda d, m, r: _patch(d, _ply_vertex_offset(d, m, r), struct.pack("<f", np.inf)),
    "big-endian claim": lambda d, m, r: d.replace(b"binary_little_endian", b"binary_big_endian"),
}


def _stl_record(m: TriMesh, r: np.random.Generator) -> int:
    return 84 + 50 * int(r.integers(0, m.n_faces)) + 12


STL_BINARY_MUTATIONS: dict[str, Mutation] = {
    "truncated": lambda d, m, r: d[: int(r.integers(85, len(d) - 1))],
    "count too large": lambda d, m, r: _patch(
        d, 80, struct.pack("<I", m.n_faces + int(r.integers(1, 10**6)))),
    "count too small": lambda d, m, r: _patch(
        d, 80, struct.pack("<I", int(r.integers(1, m.n_faces)))),
    "nan corner": lambda d, m, r: _patch(d, _stl_record(m, r), struct.pack("<f", np.nan)),
    "inf corner": lambda d, m, r: _patch(d, _stl_record(m, r) + 4, struct.pack("<f", -np.inf)),
    "header only": lambda d, m, r: d[:84],
    "short": lambda d, m, r: d[: int(r.integers(1, 84))],
}

STL_ASCII_MUTATIONS: dict[str, Mutation] = {
    "no endsolid": lambda d, m, r: d.replace(b"endsolid fuzz\n", b""),
    "facet with two vertices": lambda d, m, r: _join(_lines(d)[:3] + _lines(d)[4:]),
    "nan vertex": _replace_line(lambda ln: ln.startswith(b"vertex"),
                                lambda m, r: b"vertex nan 0 0"),
    "NUL byte": _nul_byte,
    "word in a vertex": _replace_line(lambda ln: ln.startswith(b"vertex"),
                                      lambda m, r: b"vertex 1 two 3"),
}

FORMATS: dict[str, tuple[str, Callable[[TriMesh], bytes], dict[str, Mutation]]] = {
    "obj": (".obj", obj_bytes, OBJ_MUTATIONS),
    "off": (".off", off_bytes, OFF_MUTATIONS),
    "ply-ascii": (".ply", ply_ascii_bytes, PLY_ASCII_MUTATIONS),
    "ply-binary": (".ply", ply_binary_bytes, PLY_BINARY_MUTATIONS),
    "stl-binary": (".stl", stl_binary_bytes, STL_BINARY_MUTATIONS),
    "stl-ascii": (".stl", stl_ascii_bytes, STL_ASCII_MUTATIONS),
}


def generated_cases(shared_data: Path, folder: Path) -> list[tuple[str, Path]]:
    """Every mutation of every format of every small mesh, one seeded draw each."""
    cases = []
    for mi, name in enumerate(SMALL_MESHES):
        mesh = load_mesh(shared_data / "meshes" / f"{name}.obj")
        for fmt, (suffix, write, mutations) in FORMATS.items():
            valid = write(mesh)
            for k, (label, mutate) in enumerate(mutations.items()):
                rng = np.random.default_rng([mi, k, len(fmt)])
                path = folder / f"{name}-{fmt}-{k}{suffix}"
                path.write_bytes(mutate(valid, mesh, rng))
                cases.append((f"{name} {fmt}: {label}", path))
    return cases


def test_every_generated_malformed_mesh_is_a_clean_rejection(shared_data: Path,
                                                             tmp_path: Path) -> None:
    cases = generated_cases(shared_data, tmp_path)
    assert len(cases) >= 150
    outcomes = run_batch([["info", str(p)] for _, p in cases], cwd=tmp_path,
                         case_timeout=CASE_TIMEOUT)
    failures = []
    for (label, path), out in zip(cases, outcomes, strict=True):
        try:
            assert_clean_rejection(out, mentions=path.name)
        except AssertionError as exc:
            failures.append(f"{label}: {exc}")
        try:
            load_mesh(path)
            failures.append(f"{label}: load_mesh accepted it")
        except MeshReadError:
            pass
    assert not failures, "\n".join(failures[:20])


def test_the_valid_files_the_mutations_start_from_are_read(shared_data: Path,
                                                           tmp_path: Path) -> None:
    mesh = load_mesh(shared_data / "meshes" / "m2m_fox.obj")
    for fmt, (suffix, write, _) in FORMATS.items():
        path = tmp_path / f"fox-{fmt}{suffix}"
        path.write_bytes(write(mesh))
        read = load_mesh(path)
        assert read.n_faces == mesh.n_faces, fmt
        np.testing.assert_allclose(read.vertices[read.faces], mesh.vertices[mesh.faces],
                                   rtol=1e-5, atol=1e-6)


# ------------------------------------------------------------------------------- hand-listed


def _sparse(path: Path, size: int, head: bytes = b"") -> Path:
    with path.open("wb") as fh:
        fh.write(head)
        fh.truncate(size)
    return path


def hand_cases(folder: Path) -> list[tuple[list[str], str]]:
    """(``dualpose`` arguments, text the one line must hold)."""
    cube_v = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\n"
    tet_f = "f 1 2 3\nf 1 2 4\nf 2 3 4\nf 1 3 4\n"
    files: dict[str, bytes] = {
        "empty.obj": b"",
        "blank.obj": b" \n\t\n\r\n",
        "png.obj": b"\x89PNG\r\n\x1a\n" + b"\0" * 64,
        "zip.stl": b"PK\x03\x04" + b"\0" * 200,
        "huge.obj": ("v 1e300 0 0\nv 0 1e300 0\nv 0 0 1e300\nv 1e300 1e300 1e300\n"
                     + tet_f).encode(),
        "huge.off": b"OFF\n4 4 0\n1e300 0 0\n0 1e300 0\n0 0 1e300\n1 1 1\n"
                    b"3 0 1 2\n3 0 1 3\n3 1 2 3\n3 0 2 3\n",
        "tet.xyz": (cube_v + tet_f).encode(),
        "noext": (cube_v + tet_f).encode(),
    }
    for name, data in files.items():
        (folder / name).write_bytes(data)
    os.mkfifo(folder / "pipe.obj")
    (folder / "folder.obj").mkdir()
    gib = 1024**3
    _sparse(folder / "zeros.obj", 2 * gib)
    _sparse(folder / "zeros.stl", 2 * gib)
    _sparse(folder / "zeros.ply", 2 * gib)
    _sparse(folder / "zeros.off", 2 * gib)
    _sparse(folder / "sparse8g.obj", 8 * gib)
    # a valid head, then 2.5 GB: too large to read under the tier's 3 GB limit
    _sparse(folder / "long.obj", int(2.5 * gib), (cube_v + tet_f).encode() * 2000)
    _sparse(folder / "long.ply", int(2.5 * gib),
            b"ply\nformat binary_little_endian 1.0\nelement vertex 4\nproperty float x\n"
            b"property float y\nproperty float z\nelement face 4\n"
            b"property list uchar int vertex_indices\nend_header\n")
    f = str
    return [
        (["info", f(folder / "empty.obj")], "empty"),
        (["info", f(folder / "blank.obj")], "empty"),
        (["info", f(folder / "png.obj")], "PNG image"),
        (["info", f(folder / "zip.stl")], "ZIP archive"),
        (["info", f(folder / "huge.obj")], "coordinates beyond"),
        (["info", f(folder / "huge.off")], "coordinates beyond"),
        (["info", f(folder / "tet.xyz")], "unknown mesh type"),
        (["info", f(folder / "noext")], "unknown mesh type"),
        (["info", f(folder / "pipe.obj")], "named pipe"),
        (["info", f(folder / "folder.obj")], "folder"),
        (["info", f(folder / "missing.obj")], "no such file"),
        (["info", f(folder / "zeros.obj")], "binary data at byte 0"),
        (["info", f(folder / "zeros.off")], "binary data at byte 0"),
        (["info", f(folder / "zeros.stl")], "does not match"),
        (["info", f(folder / "zeros.ply")], "not a PLY file"),
        (["info", f(folder / "sparse8g.obj")], "binary data at byte 0"),
        (["info", f(folder / "long.obj")], "larger than DualPose reads"),
        (["info", f(folder / "long.ply")], "larger than DualPose reads"),
        (["skeleton", f(folder / "huge.obj"), "-o", f(folder / "s.json")],
         "coordinates beyond"),
        (["rig", f(folder / "huge.obj"), "-o", f(folder / "r.txt")], "coordinates beyond"),
    ]


def test_hand_listed_files_are_rejected_quickly_in_one_line_that_says_why(
        tmp_path: Path) -> None:
    """Huge sparse files are rejected from their first bytes or their size, never read whole
    (the original read an 8 GB file into memory and said "cannot be read (MemoryError: )"); a
    named pipe is not "no such file"; coordinates of 1e300 are named, not "the mesh is empty",
    and no numpy warning line comes before the message."""
    cases = hand_cases(tmp_path)
    outcomes = run_batch([args for args, _ in cases], cwd=tmp_path, case_timeout=CASE_TIMEOUT)
    failures = []
    for (args, mentions), out in zip(cases, outcomes, strict=True):
        try:
            assert_clean_rejection(out, mentions=mentions)
            assert "MemoryError" not in out.stderr, out.stderr
        except AssertionError as exc:
            failures.append(f"{' '.join(args[:2])}: {exc}")
    assert not failures, "\n".join(failures)


# In this process (no address-space limit): only files that no reader could load whole.
@pytest.mark.parametrize("name", ["pipe.obj", "huge.obj", "huge.off", "png.obj"])
def test_load_mesh_raises_its_own_error_for_the_hand_listed_files(tmp_path: Path,
                                                                  name: str) -> None:
    hand_cases(tmp_path)
    with pytest.raises(MeshReadError) as err:
        load_mesh(tmp_path / name)
    assert name in str(err.value) and "MemoryError" not in str(err.value)
