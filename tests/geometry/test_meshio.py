"""Reading meshes: every supported format, and bad files that must raise MeshReadError."""

from __future__ import annotations

import base64
import json
import struct
from pathlib import Path

import numpy as np
import pytest

from geometry.errors import DualPoseError, MeshReadError
from geometry.io.meshio import MESH_SUFFIXES, load_mesh, open_mesh
from geometry.validate import validate_mesh
from tests.geometry.data.mesh_sources import cube, read_mesh_table, torus

# --------------------------------------------------------------------------------------------
# writers for test files (independent of the readers under test)


def obj_text(v: np.ndarray, f: np.ndarray) -> str:
    return "".join(f"v {float(x)!r} {float(y)!r} {float(z)!r}\n" for x, y, z in v) + "".join(
        "f " + " ".join(str(i + 1) for i in face) + "\n" for face in f
    )


def ply_binary(v: np.ndarray, f: np.ndarray) -> bytes:
    head = (
        "ply\nformat binary_little_endian 1.0\n"
        f"element vertex {len(v)}\nproperty float x\nproperty float y\nproperty float z\n"
        f"element face {len(f)}\nproperty list uchar int vertex_indices\nend_header\n"
    ).encode()
    body = v.astype("<f4").tobytes() + b"".join(struct.pack("<B3i", 3, *map(int, t)) for t in f)
    return head + body


def ply_ascii(v: np.ndarray, f: np.ndarray) -> str:
    head = (
        "ply\nformat ascii 1.0\n"
        f"element vertex {len(v)}\nproperty float x\nproperty float y\nproperty float z\n"
        f"element face {len(f)}\nproperty list uchar int vertex_indices\nend_header\n"
    )
    return head + "".join(f"{x} {y} {z}\n" for x, y, z in v) + "".join(
        f"{len(t)} " + " ".join(map(str, t)) + "\n" for t in f
    )


def stl_binary(v: np.ndarray, f: np.ndarray) -> bytes:
    rec = np.zeros(len(f), dtype=[("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")])
    rec["v"] = v[f]
    return b"binary stl".ljust(80, b" ") + struct.pack("<I", len(f)) + rec.tobytes()


def stl_ascii(v: np.ndarray, f: np.ndarray) -> str:
    out = ["solid test"]
    for t in f:
        out += ["facet normal 0 0 0", " outer loop"]
        out += [f"  vertex {x} {y} {z}" for x, y, z in v[t]]
        out += [" endloop", "endfacet"]
    return "\n".join([*out, "endsolid test", ""])


def off_text(v: np.ndarray, f: np.ndarray) -> str:
    return f"OFF\n{len(v)} {len(f)} 0\n" + "".join(f"{x} {y} {z}\n" for x, y, z in v) + "".join(
        f"{len(t)} " + " ".join(map(str, t)) + "\n" for t in f
    )


def write(tmp_path: Path, name: str, data: str | bytes) -> Path:
    p = tmp_path / name
    p.write_bytes(data.encode() if isinstance(data, str) else data)
    return p


def same_surface(a_v, a_f, b_v, b_f) -> bool:
    """Same positions per face corner (vertex numbering may differ)."""
    return bool(np.allclose(a_v[a_f], b_v[b_f]))


# --------------------------------------------------------------------------------------------
# good files

V, F = cube()


@pytest.mark.parametrize(
    ("name", "make"),
    [
        ("c.obj", lambda: obj_text(V, F)),
        ("c.ply", lambda: ply_binary(V, F)),
        ("a.ply", lambda: ply_ascii(V, F)),
        ("c.off", lambda: off_text(V, F)),
    ],
)
def test_indexed_formats_read_exactly(tmp_path, name, make):
    mesh = load_mesh(write(tmp_path, name, make()))
    np.testing.assert_allclose(mesh.vertices, V)
    np.testing.assert_array_equal(mesh.faces, F)
    assert mesh.vertices.dtype == np.float64 and mesh.faces.dtype == np.int64
    assert mesh.name == Path(name).stem


@pytest.mark.parametrize(("name", "make"), [("b.stl", stl_binary), ("a.stl", stl_ascii)])
def test_stl_merges_equal_corners_in_first_occurrence_order(tmp_path, name, make):
    mesh = load_mesh(write(tmp_path, name, make(V, F)))
    assert mesh.n_vertices == 8 and mesh.n_faces == 12
    assert same_surface(mesh.vertices, mesh.faces, V, F)
    # first occurrence order: the corners of face 0 come first
    np.testing.assert_array_equal(mesh.faces[0], [0, 1, 2])
    assert validate_mesh(mesh).watertight


def test_obj_polygons_slashes_comments_crlf_and_extra_records(tmp_path):
    text = (
        "# a square pyramid written the way exporters do\r\n"
        "mtllib x.mtl\r\no pyramid\r\n"
        "v 0 0 0\r\n\tv 1 0 0 0.5 0.5 0.5\r\n  v 1 1 0\r\nv 0 1 0 \\\r\n\r\n"
        "v 0.5 0.5 1 # apex\r\n"
        "vt 0 0\r\nvn 0 0 1\r\ng base\r\nusemtl m\r\ns off\r\n"
        "f 1/1/1 4/1/1 3//1 2/1\r\n"  # a quad with every index style
        "f 1 2 5\r\nf 2 3 5\r\nf 3 4 5\r\nf 4 1 5\r\nl 1 2\r\n"
    )
    mesh = load_mesh(write(tmp_path, "p.obj", text))
    assert mesh.n_vertices == 5
    np.testing.assert_array_equal(mesh.vertices[1], [1, 0, 0])
    np.testing.assert_array_equal(mesh.faces[:2], [[0, 3, 2], [0, 2, 1]])
    r = validate_mesh(mesh)
    assert r.watertight and r.consistently_oriented and r.n_faces == 6


def test_obj_with_byte_order_mark(tmp_path):
    mesh = load_mesh(write(tmp_path, "bom.obj", b"\xef\xbb\xbf" + obj_text(V, F).encode()))
    assert mesh.n_vertices == 8 and mesh.n_faces == 12


def test_obj_negative_indices_are_relative_to_the_vertices_so_far(tmp_path):
    text = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf -3 -2 -1\nv 5 5 5\nv 6 5 5\nf -5 -1 -2\nf 1 -3 5\n"
    mesh = load_mesh(write(tmp_path, "n.obj", text))
    np.testing.assert_array_equal(mesh.faces, [[0, 1, 2], [0, 4, 3], [0, 2, 4]])


def test_obj_pentagon_is_fan_triangulated(tmp_path):
    ang = np.linspace(0, 2 * np.pi, 5, endpoint=False)
    v = np.stack([np.cos(ang), np.sin(ang), np.zeros(5)], 1)
    text = obj_text(v, np.zeros((0, 3), int)) + "f 1 2 3 4 5\nf 1 2 3\n"
    mesh = load_mesh(write(tmp_path, "pent.obj", text))
    np.testing.assert_array_equal(mesh.faces, [[0, 1, 2], [0, 2, 3], [0, 3, 4], [0, 1, 2]])


def test_off_polygons_and_colour_columns(tmp_path):
    text = "NCOFF\n# comment\n4 1 0\n0 0 0 255 0 0 255\n1 0 0 0 255 0 255\n1 1 0 0 0 255 255\n" \
        "0 1 0 9 9 9 255\n4 0 1 2 3 0.5 0.5 0.5\n"
    mesh = load_mesh(write(tmp_path, "q.off", text))
    np.testing.assert_array_equal(mesh.faces, [[0, 1, 2], [0, 2, 3]])
    np.testing.assert_array_equal(mesh.vertices[2], [1, 1, 0])


def test_ply_layouts(tmp_path):
    # big-endian doubles with normals, faces with a uint8 index list and a trailing property,
    # triangles and a quad mixed (the record-by-record path)
    head = (
        b"ply\nformat binary_big_endian 1.0\ncomment made by a test\n"
        b"element vertex 4\nproperty double x\nproperty double y\nproperty double z\n"
        b"property float nx\nproperty float ny\nproperty float nz\n"
        b"element face 2\nproperty list uchar uchar vertex_indices\nproperty int flags\n"
        b"element extra 1\nproperty short s\nend_header\n"
    )
    quad = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], dtype=float)
    body = b"".join(struct.pack(">3d3f", *p, 0, 0, 1) for p in quad)
    body += struct.pack(">B4Bi", 4, 0, 1, 2, 3, 7) + struct.pack(">B3Bi", 3, 0, 2, 3, 7)
    body += struct.pack(">h", 5)
    mesh = load_mesh(write(tmp_path, "be.ply", head + body))
    np.testing.assert_array_equal(mesh.vertices, quad)
    np.testing.assert_array_equal(mesh.faces, [[0, 1, 2], [0, 2, 3], [0, 2, 3]])


def test_ply_ascii_with_extra_properties(tmp_path):
    text = (
        "ply\nformat ascii 1.0\nelement vertex 3\nproperty float nx\nproperty float x\n"
        "property float y\nproperty float z\nproperty uchar red\n"
        "element face 1\nproperty uchar flags\nproperty list uchar int vertex_index\n"
        "end_header\n0 1 2 3 255\n0 4 5 6 255\n0 7 8 9 255\n9 3 2 1 0\n"
    )
    mesh = load_mesh(write(tmp_path, "x.ply", text))
    np.testing.assert_array_equal(mesh.vertices, [[1, 2, 3], [4, 5, 6], [7, 8, 9]])
    np.testing.assert_array_equal(mesh.faces, [[2, 1, 0]])


def test_content_wins_over_a_wrong_suffix(tmp_path):
    mesh = load_mesh(write(tmp_path, "really_ply.stl", ply_binary(V, F)))
    np.testing.assert_array_equal(mesh.faces, F)


def test_shared_meshes_match_sources_table(shared_data):
    table = read_mesh_table(shared_data)
    files = sorted((shared_data / "meshes").glob("*.obj"))
    assert {p.name for p in files} == set(table)
    for p in files:
        mesh = load_mesh(p)
        assert (mesh.n_vertices, mesh.n_faces) == (table[p.name].n_vertices,
                                                   table[p.name].n_faces), p.name


def test_obj_reader_agrees_with_pymeshlab(shared_data):
    import pymeshlab

    for name in ("m2m_human_male.obj", "elephant_cgal.obj"):
        ms = pymeshlab.MeshSet()
        ms.load_new_mesh(str(shared_data / "meshes" / name))
        mesh = load_mesh(shared_data / "meshes" / name)
        np.testing.assert_allclose(mesh.vertices, ms.current_mesh().vertex_matrix(), rtol=1e-7)
        np.testing.assert_array_equal(mesh.faces, ms.current_mesh().face_matrix())


def test_glb_merges_primitives_and_welds_to_the_shared_obj(shared_data):
    # SOURCES: the OBJ is the glb's bind-pose positions with seam duplicates welded 7399 -> 7011
    glb = open_mesh(shared_data / "gltf" / "m2m_human_male.glb", fill_holes_max_edges=0)
    obj = load_mesh(shared_data / "meshes" / "m2m_human_male.obj")
    assert glb.report.n_vertices == 7399
    assert glb.mesh.n_vertices == obj.n_vertices
    weld = [r for r in glb.repairs if r.name == "weld"]
    assert weld and weld[0].count == 7399 - 7011
    # same surface: every welded triangle corner sits where the OBJ's does
    assert same_surface(glb.mesh.vertices, glb.mesh.faces[: obj.n_faces], obj.vertices,
                        obj.faces)


def test_glb_with_several_primitives(shared_data):
    table = read_mesh_table(shared_data)
    mesh = load_mesh(shared_data / "gltf" / "m2m_trex.glb")  # 3 primitives per SOURCES
    assert mesh.n_faces == table["m2m_trex.obj"].n_faces


# --------------------------------------------------------------------------------------------
# open_mesh


def test_open_mesh_reports_before_and_after_repair(tmp_path):
    soup = V[F.reshape(-1)]
    p = write(tmp_path, "soup.obj", obj_text(soup, np.arange(36).reshape(-1, 3)))
    opened = open_mesh(p)
    assert opened.report.n_vertices == 36 and not opened.report.watertight
    assert opened.final_report.n_vertices == 8 and opened.final_report.watertight
    assert [r.name for r in opened.repairs] == ["weld"] and opened.repairs[0].count == 28
    np.testing.assert_array_equal(opened.vertex_map[[0, 1, 2]], opened.mesh.faces[0])
    np.testing.assert_allclose(opened.mesh.vertices[opened.vertex_map], soup)
    raw = open_mesh(p, repair=False)
    assert raw.mesh.n_vertices == 36 and raw.repairs == () and raw.final_report is raw.report
    kept = open_mesh(p, weld=False)
    assert kept.mesh.n_vertices == 36 and not any(r.name == "weld" for r in kept.repairs)


# --------------------------------------------------------------------------------------------
# bad files: each must raise MeshReadError naming the file and the problem

GOOD_OBJ = obj_text(V, F)
RANDOM = np.random.default_rng(7).integers(0, 256, 4000, dtype=np.uint8).tobytes()
PNG = b"\x89PNG\r\n\x1a\n" + b"\0\0\0\rIHDR" + RANDOM[:200]

BAD_FILES: list[tuple[str, str | bytes, str]] = [
    # (file name, content, words the message must contain)
    ("empty.obj", b"", "empty"),
    ("blank.obj", "  \n\n \t\n", "empty"),
    ("cut.obj", GOOD_OBJ[: GOOD_OBJ.index("f ") + 6], "truncated"),
    ("cut_vertex.obj", GOOD_OBJ[:23], "truncated"),
    ("two_index_face.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2\n", "at least 3"),
    ("out_of_range.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n", "only 3 vertices"),
    ("index_zero.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n", "index 0"),
    ("relative_too_far.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf -1 -2 -4\n", "relative index -4"),
    ("relative_before_vertex.obj", "v 0 0 0\nv 1 0 0\nf -1 -2 -3\nv 0 1 0\n", "relative"),
    ("nan.obj", "v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n", "NaN"),
    ("inf.obj", "v 0 0 0\nv 1 0 0\nv 0 inf 0\nf 1 2 3\n", "infinite"),
    ("bad_number.obj", "v 0 0 0\nv 1 zero 0\nv 0 1 0\nf 1 2 3\n", "not a number"),
    ("float_index.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3.5\n", "not a valid vertex index"),
    ("short_vertex.obj", "v 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", "3 coordinates"),
    ("points.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\n", "no faces"),
    ("letter.obj", "Dear reader,\nthis is not a mesh.\n", "not an OBJ mesh"),
    ("image.obj", PNG, "PNG image"),
    ("random.obj", RANDOM, "binary data"),
    ("utf16.obj", GOOD_OBJ.encode("utf-16"), "binary data"),
    ("random.ply", RANDOM, "not a PLY file"),
    ("cut.ply", ply_binary(V, F)[:-7], "truncated"),
    ("cut_header.ply", ply_binary(V, F)[:60], "end_header"),
    ("out_of_range.ply", ply_binary(V, np.array([[0, 1, 2], [0, 1, 8]])), "only 8 vertices"),
    ("negative.ply", ply_binary(V, np.array([[0, 1, 2], [0, -1, 1]])), "negative vertex index"),
    ("cut_ascii.ply", ply_ascii(V, F)[:-30], "truncated"),
    ("short_face.ply", ply_ascii(V, F).replace("3 0 2 1\n", "3 0 2\n"), "short line"),
    ("bad_header.ply", b"ply\nformat ascii 1.0\nelement vertex x\nend_header\n", "header"),
    ("bare_property.ply", b"ply\nformat ascii 1.0\nelement vertex 3\nproperty\nend_header\n",
     "bad PLY header line 'property'"),
    ("nan.ply", ply_ascii(np.array([[0, 0, 0], [np.nan, 0, 0], [0, 1, 0]]),
                          np.array([[0, 1, 2]])), "NaN"),
    ("points.ply", ply_ascii(V, np.zeros((0, 3), int)), "no faces"),
    ("random.stl", RANDOM, "not an STL"),
    ("cut.stl", stl_binary(V, F)[:-30], "truncated"),
    ("cut_ascii.stl", stl_ascii(V, F)[:-60], "truncated"),
    ("bad_number.stl", stl_ascii(V, F).replace("vertex 1.0 0.0 0.0", "vertex 1.0 O.0 0.0", 1),
     "not a number"),
    ("cut.off", off_text(V, F)[:-20], "truncated"),
    ("out_of_range.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 3\n", "refers to vertex"),
    ("fraction.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1.5 2\n", "not a whole number"),
    ("nan.off", "OFF\n3 1 0\n0 0 0\n1 0 nan\n0 1 0\n3 0 1 2\n", "NaN"),
    ("no_counts.off", "OFF\n", "count"),
    ("random.off", RANDOM, "binary data"),
    ("random.glb", RANDOM, "glTF"),
    ("letter.gltf", "not json at all", "glTF"),
    ("mesh.xyz", GOOD_OBJ, "unknown mesh type"),
    ("no_suffix", GOOD_OBJ, "unknown mesh type"),
]


@pytest.mark.parametrize(("name", "content", "words"), BAD_FILES, ids=[b[0] for b in BAD_FILES])
def test_bad_file_raises_mesh_read_error(tmp_path, name, content, words):
    p = write(tmp_path, name, content)
    with pytest.raises(MeshReadError) as info:
        load_mesh(p)
    msg = str(info.value)
    assert name in msg
    assert words.lower() in msg.lower(), msg
    assert "\n" not in msg and "Traceback" not in msg
    assert isinstance(info.value, DualPoseError)


def test_missing_file_and_folder(tmp_path):
    with pytest.raises(MeshReadError, match=r"nothere\.obj: no such file"):
        load_mesh(tmp_path / "nothere.obj")
    d = tmp_path / "adir.obj"
    d.mkdir()
    with pytest.raises(MeshReadError, match=r"adir\.obj: is a folder"):
        load_mesh(d)


def test_truncated_glb(shared_data, tmp_path):
    data = (shared_data / "gltf" / "m2m_fox.glb").read_bytes()
    p = write(tmp_path, "cut.glb", data[: len(data) // 2])
    with pytest.raises(MeshReadError, match=r"cut\.glb: "):
        load_mesh(p)


def test_truncated_shared_obj_anywhere(shared_data, tmp_path):
    data = (shared_data / "meshes" / "spot.obj").read_bytes()
    rng = np.random.default_rng(3)
    cuts = rng.integers(100, len(data) - 1, 12)
    cuts = [c for c in cuts if data[c - 1 : c] != b"\n"]
    for c in cuts:
        p = write(tmp_path, f"spot_cut_{c}.obj", data[:c])
        with pytest.raises(MeshReadError, match=rf"spot_cut_{c}\.obj: "):
            load_mesh(p)


def test_suffix_list_is_what_the_docs_promise():
    assert set(MESH_SUFFIXES) == {".obj", ".ply", ".stl", ".off", ".gltf", ".glb"}


# --------------------------------------------------------------------------------------------
# glTF files made here: one triangle, and ways a file can be damaged

_TRI = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], np.float32).tobytes() + np.array(
    [0, 1, 2], np.uint16).tobytes() + b"\0\0"


def gltf_doc(uri: str | None = None, **changes) -> str:
    uri = uri or "data:application/octet-stream;base64," + base64.b64encode(_TRI).decode()
    d = {
        "asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0, "translation": [0, 0, 5]}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1}]}],
        "buffers": [{"byteLength": len(_TRI), "uri": uri}],
        "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": 36},
                        {"buffer": 0, "byteOffset": 36, "byteLength": 6}],
        "accessors": [{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3"},
                      {"bufferView": 1, "componentType": 5123, "count": 3, "type": "SCALAR"}],
    }
    d.update(changes)
    return json.dumps(d)


def test_gltf_embedded_and_external_buffers(tmp_path):
    mesh = load_mesh(write(tmp_path, "tri.gltf", gltf_doc()))
    np.testing.assert_array_equal(mesh.faces, [[0, 1, 2]])
    np.testing.assert_allclose(mesh.vertices[:, 2], 5.0)  # node translation applied
    write(tmp_path, "tri.bin", _TRI)
    ext = load_mesh(write(tmp_path, "ext.gltf", gltf_doc("tri.bin")))
    np.testing.assert_allclose(ext.vertices, mesh.vertices)


@pytest.mark.parametrize(
    ("name", "doc", "words"),
    [
        ("missing_bin.gltf", gltf_doc("gone.bin"), "gone.bin"),
        ("cycle.gltf", gltf_doc(nodes=[{"mesh": 0, "children": [1]}, {"children": [0]}]),
         "node 0"),
        ("bad_mesh.gltf", gltf_doc(nodes=[{"mesh": 4}]), "missing mesh"),
        ("bad_accessor.gltf", gltf_doc(meshes=[{"primitives": [{"attributes": {"POSITION": 9}}]}]),
         "accessor 9"),
        ("no_triangles.gltf", gltf_doc(meshes=[{"primitives": [
            {"attributes": {"POSITION": 0}, "mode": 0}]}]), "no triangle"),
    ],
    ids=["missing_bin", "cycle", "bad_mesh", "bad_accessor", "no_triangles"],
)
def test_damaged_gltf(tmp_path, name, doc, words):
    with pytest.raises(MeshReadError) as info:
        load_mesh(write(tmp_path, name, doc))
    assert name in str(info.value) and words in str(info.value)


@pytest.mark.parametrize("fmt", ["obj", "ply", "a.ply", "stl", "a.stl", "off", "gltf"])
def test_damaged_files_never_escape_as_other_errors(tmp_path, fmt):
    # seeded random damage: flipped bytes, cuts, inserted noise or tokens; each file either reads
    # as a valid mesh or raises MeshReadError naming it - nothing else
    v, f = torus(6, 5)
    make = {"obj": lambda: obj_text(v, f), "ply": lambda: ply_binary(v, f),
            "a.ply": lambda: ply_ascii(v, f), "stl": lambda: stl_binary(v, f),
            "a.stl": lambda: stl_ascii(v, f), "off": lambda: off_text(v, f),
            "gltf": gltf_doc}[fmt]
    data = make()
    data = data.encode() if isinstance(data, str) else data
    rng = np.random.default_rng(sum(fmt.encode()))
    outcomes = {"read": 0, "error": 0}
    for k in range(30):
        b = bytearray(data)
        op = k % 4
        i = int(rng.integers(len(b)))
        if op == 0:
            for j in rng.integers(0, len(b), 3):
                b[j] = int(rng.integers(256))
        elif op == 1:
            b = b[:i]
        elif op == 2:
            b[i:i] = rng.integers(0, 256, 8, dtype=np.uint8).tobytes()
        else:
            b[i:i] = [b"-1", b"99999", b"nan", b"\n", b"1e400", b"0"][k % 6]
        p = write(tmp_path, f"damaged_{k}.{fmt.split('.')[-1]}", bytes(b))
        try:
            mesh = load_mesh(p)
        except MeshReadError as exc:
            assert p.name in str(exc) and "\n" not in str(exc)
            outcomes["error"] += 1
            continue
        assert mesh.n_faces > 0 and np.isfinite(mesh.vertices).all()
        assert 0 <= mesh.faces.min() and mesh.faces.max() < mesh.n_vertices
        outcomes["read"] += 1
    assert outcomes["error"] >= 10  # the damage is real: most files must be refused
