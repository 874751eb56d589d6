"""glTF/GLB files that are damaged or hostile, through ``info``, ``export`` and ``eval-rig``.

The promise checked: a glTF file the readers cannot use makes every command exit 2 with one line
on stderr that names the problem (no traceback, no warning lines), within a few seconds and far
below the fuzz tier's memory limit, and ``export`` writes no output for it; a glTF file never
makes a reader open a file outside the glTF file's own folder.  Both readers are exercised:
``info`` reads meshes (:func:`geometry.io.gltf_io.read_gltf_mesh`), ``export`` and ``eval-rig``
read skins and animations (:mod:`geometry.io.gltf_skin`).
"""

from __future__ import annotations

import copy
import json
import math
import struct
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from tests.fuzz.harness import Outcome, assert_clean_rejection, run_batch
from tests.fuzz.reader_seeds import data_uri, embedded, glb_bytes, gltf_seed, write_gltf

DOC, BLOB = gltf_seed()
CASE_TIMEOUT = 20.0


def changed(doc: Any, path: tuple[Any, ...], value: Any) -> Any:
    """A deep copy of ``doc`` with the item at ``path`` (keys and indices) set to ``value``."""
    out = copy.deepcopy(doc)
    here = out
    for key in path[:-1]:
        here = here[key]
    here[path[-1]] = value
    return out


def blob_with(accessor: int, values: np.ndarray, doc: dict[str, Any] = DOC) -> bytes:
    """:data:`BLOB` with the float32 data of ``accessor`` replaced by ``values``."""
    acc = doc["accessors"][accessor]
    view = doc["bufferViews"][acc["bufferView"]]
    start = view.get("byteOffset", 0) + acc.get("byteOffset", 0)
    data = np.asarray(values, dtype=np.float32).tobytes()
    return BLOB[:start] + data + BLOB[start + len(data):]


def failures(cases: list[tuple[str, list[str], str | None]], outcomes: list[Outcome],
             check: Callable[[Outcome, str | None], None] = assert_clean_rejection) -> list[str]:
    bad = []
    for (name, _args, mentions), out in zip(cases, outcomes):
        try:
            check(out, mentions=mentions)
        except AssertionError as exc:
            bad.append(f"{name}: {exc}"[:400])
    return bad


def check_all(cases: list[tuple[str, list[str], str | None]], cwd: Path,
              check: Callable[[Outcome, str | None], None] = assert_clean_rejection,
              ) -> list[Outcome]:
    """Run the cases' commands in one batch; every outcome must pass ``check``."""
    outcomes = run_batch([args for _, args, _ in cases], cwd=cwd, case_timeout=CASE_TIMEOUT)
    bad = failures(cases, outcomes, check)
    assert not bad, "\n".join(bad)
    return outcomes


def _ibm_accessor() -> int:
    return DOC["skins"][0]["inverseBindMatrices"]


def _position_accessor() -> int:
    return DOC["meshes"][0]["primitives"][0]["attributes"]["POSITION"]


def damaged_documents() -> list[tuple[str, Any, bytes | None, str | None]]:
    """Hand-listed damage: ``(name, document, GLB binary chunk or None, word of the message)``.

    A ``None`` binary means a ``.gltf`` text file whose buffer is a data URI.
    """
    pos = _position_accessor()
    ibm = _ibm_accessor()
    sampler = DOC["animations"][0]["samplers"][0]
    out: list[tuple[str, Any, bytes | None, str | None]] = [
        # the top level is not an object
        ("list", [DOC], BLOB, "object"),
        ("null", None, BLOB, "object"),
        ("number", 7, None, "object"),
        ("string", "\"glTF\"", None, "object"),
        ("arrays_are_objects", changed(DOC, ("nodes",), {"0": DOC["nodes"][0]}), BLOB, "nodes"),
        ("node_is_a_number", changed(DOC, ("nodes", 1), 5), BLOB, "node 1"),
        # node hierarchy
        ("cycle", changed(changed(DOC, ("nodes", 2, "children"), [1]), ("nodes", 0, "children"),
                          []), BLOB, "cycle"),
        ("cycle_in_scene", changed(DOC, ("nodes", 2, "children"), [0]), BLOB, "node"),
        ("self_child", changed(DOC, ("nodes", 1, "children"), [1]), BLOB, "node 1"),
        ("two_parents", changed(DOC, ("nodes", 3, "children"), [2]), BLOB, "node 2"),
        ("child_out_of_range", changed(DOC, ("nodes", 0, "children"), [1, 99]), BLOB, "99"),
        ("child_negative", changed(DOC, ("nodes", 0, "children"), [-1]), BLOB, "-1"),
        ("child_float", changed(DOC, ("nodes", 0, "children"), [1.5]), BLOB, "node 0"),
        ("child_string", changed(DOC, ("nodes", 0, "children"), ["1"]), BLOB, "node 0"),
        ("children_not_a_list", changed(DOC, ("nodes", 0, "children"), 1), BLOB, "node 0"),
        ("scene_out_of_range", changed(DOC, ("scene",), 5), BLOB, "scene 5"),
        ("scene_negative", changed(DOC, ("scene",), -1), BLOB, "scene"),
        ("scene_root_out_of_range", changed(DOC, ("scenes", 0, "nodes"), [3, 99]), BLOB, "99"),
        ("mesh_out_of_range", changed(DOC, ("nodes", 3, "mesh"), 99), BLOB, "mesh 99"),
        ("skin_out_of_range", changed(DOC, ("nodes", 3, "skin"), 99), BLOB, "skin 99"),
        ("skin_joint_out_of_range", changed(DOC, ("skins", 0, "joints"), [0, 1, 99]), BLOB, "99"),
        ("skin_joints_missing", changed(DOC, ("skins", 0, "joints"), None), BLOB, "joints"),
        ("skin_joints_empty", changed(DOC, ("skins", 0, "joints"), []), BLOB, "joints"),
        ("matrix_short", changed(DOC, ("nodes", 1, "matrix"), [1.0] * 15), BLOB, "node 1"),
        ("matrix_nan", changed(DOC, ("nodes", 1, "matrix"), [math.nan] * 16), BLOB, "node 1"),
        ("translation_string", changed(DOC, ("nodes", 1, "translation"), ["a", 0, 0]), BLOB,
         "node 1"),
        ("rotation_zero", changed(DOC, ("nodes", 1, "rotation"), [0, 0, 0, 0]), BLOB, "node 1"),
        ("scale_inf", changed(DOC, ("nodes", 0, "scale"), [1e400, 1, 1]), BLOB, "node 0"),
        # animations
        ("sampler_out_of_range", changed(DOC, ("animations", 0, "channels", 0, "sampler"), 99),
         BLOB, "sampler 99"),
        ("channel_node_out_of_range",
         changed(DOC, ("animations", 0, "channels", 0, "target", "node"), 99), BLOB, "99"),
        ("sampler_input_out_of_range",
         changed(DOC, ("animations", 0, "samplers", 0, "input"), 99), BLOB, "accessor 99"),
        ("sampler_output_out_of_range",
         changed(DOC, ("animations", 0, "samplers", 0, "output"), 99), BLOB, "accessor 99"),
        ("sampler_output_too_short",
         changed(DOC, ("animations", 0, "samplers", 0, "output"), sampler["input"]), BLOB,
         "sampler"),
        ("times_nan", DOC, blob_with(sampler["input"], [0.0, math.nan, 0.2, 0.3]), "time"),
        ("times_backwards", DOC, blob_with(sampler["input"], [0.3, 0.2, 0.1, 0.0]), "time"),
        ("keys_nan", DOC, blob_with(sampler["output"], [math.nan] * 16), "rotation keys"),
        ("unknown_interpolation",
         changed(DOC, ("animations", 0, "samplers", 0, "interpolation"), "BOUNCE"), BLOB,
         "BOUNCE"),
        # accessors and buffer views
        ("count_negative", changed(DOC, ("accessors", pos, "count"), -5), BLOB, "count"),
        ("count_zero", changed(DOC, ("accessors", pos, "count"), 0), BLOB, "count"),
        ("count_huge", changed(DOC, ("accessors", pos, "count"), 10**15), BLOB, "accessor"),
        ("count_float", changed(DOC, ("accessors", pos, "count"), 30.5), BLOB, "count"),
        ("count_string", changed(DOC, ("accessors", pos, "count"), "30"), BLOB, "count"),
        ("count_bool", changed(DOC, ("accessors", pos, "count"), True), BLOB, "count"),
        ("accessor_offset_negative", changed(DOC, ("accessors", pos, "byteOffset"), -12), BLOB,
         "offset"),
        ("accessor_past_view", changed(DOC, ("accessors", pos, "byteOffset"), 12), BLOB,
         "accessor"),
        ("component_type_unknown", changed(DOC, ("accessors", pos, "componentType"), 9999),
         BLOB, "component"),
        ("component_type_float", changed(DOC, ("accessors", pos, "componentType"), 5126.0),
         BLOB, "component"),
        ("position_as_bytes", changed(DOC, ("accessors", pos, "componentType"), 5121), BLOB,
         "POSITION"),
        ("position_as_vec2", changed(DOC, ("accessors", pos, "type"), "VEC2"), BLOB,
         "POSITION"),
        ("type_unknown", changed(DOC, ("accessors", pos, "type"), "VEC7"), BLOB, "type"),
        ("accessor_view_out_of_range", changed(DOC, ("accessors", pos, "bufferView"), 99), BLOB,
         "bufferView 99"),
        ("accessor_view_negative", changed(DOC, ("accessors", pos, "bufferView"), -1), BLOB,
         "bufferView -1"),
        ("attribute_accessor_out_of_range",
         changed(DOC, ("meshes", 0, "primitives", 0, "attributes", "POSITION"), 99), BLOB,
         "accessor 99"),
        ("indices_out_of_range", changed(DOC, ("meshes", 0, "primitives", 0, "indices"), 99),
         BLOB, "accessor 99"),
        ("ibm_out_of_range", changed(DOC, ("skins", 0, "inverseBindMatrices"), 99), BLOB,
         "accessor 99"),
        ("ibm_nan", DOC, blob_with(ibm, np.full(48, math.nan)), "inverse bind"),
        ("ibm_singular", DOC, blob_with(ibm, np.zeros(48)), "inverse bind"),
        ("ibm_not_mat4", changed(DOC, ("accessors", ibm, "type"), "VEC4"), BLOB, "inverse bind"),
        ("stride_too_small", changed(DOC, ("bufferViews", 0, "byteStride"), 2), BLOB, "stride"),
        ("stride_huge", changed(DOC, ("bufferViews", 0, "byteStride"), 2**40), BLOB, "stride"),
        ("view_offset_negative", changed(DOC, ("bufferViews", 0, "byteOffset"), -4), BLOB,
         "offset"),
        ("view_past_buffer", changed(DOC, ("bufferViews", 0, "byteLength"), 10**9), BLOB,
         "bufferView 0"),
        ("view_buffer_out_of_range", changed(DOC, ("bufferViews", 0, "buffer"), 3), BLOB,
         "buffer 3"),
        ("buffer_longer_than_data", changed(DOC, ("buffers", 0, "byteLength"), 10**6), BLOB,
         "buffer 0"),
        ("no_binary_chunk", DOC, None, "buffer 0"),
        ("weights_nan", DOC, blob_with(DOC["meshes"][0]["primitives"][0]["attributes"][
            "WEIGHTS_0"], np.full(120, math.nan)), "WEIGHTS_0"),
        ("weights_negative", DOC, blob_with(DOC["meshes"][0]["primitives"][0]["attributes"][
            "WEIGHTS_0"], np.full(120, -1.0)), "WEIGHTS_0"),
        ("positions_nan", DOC, blob_with(pos, np.full(90, math.nan)), "POSITION"),
        ("positions_huge", DOC, blob_with(pos, np.full(90, 3e38)), None),
    ]
    # A document nested 100,000 deep, and one hiding such nesting in a node's extras.
    deep = "[" * 100_000 + "]" * 100_000
    out.append(("deep_document", deep, BLOB, "nest"))
    nested = json.dumps(changed(DOC, ("nodes", 0, "extras"), "DEEP")).replace(
        '"DEEP"', deep)
    out.append(("deep_extras", nested, BLOB, "nest"))
    return out


#: damage to data that only some commands read: ``info`` reads the mesh, ``eval-rig`` the mesh
#: and its skin, ``export`` also the animations; the other commands may read such a file
SKIN_DATA = {"ibm_nan", "ibm_singular", "ibm_not_mat4", "weights_nan", "weights_negative"}
ANIMATION_DATA = {"sampler_output_too_short", "times_nan", "times_backwards", "keys_nan"}
#: finite data that no reader refuses; what reads it must still end cleanly
FINITE_DATA = {"positions_huge"}


def _must_refuse(name: str, command: str) -> bool:
    if name in FINITE_DATA:
        return False
    if name in ANIMATION_DATA:
        return command == "export"
    return command != "info" or name not in SKIN_DATA


def _write_case(folder: Path, name: str, doc: Any, blob: bytes | None) -> Path:
    """A GLB file, or (a document without a binary chunk) a ``.gltf`` with a data URI."""
    if blob is None and isinstance(doc, dict) and name != "no_binary_chunk":
        return write_gltf(folder / f"{name}.gltf", embedded(doc, BLOB))
    return write_gltf(folder / f"{name}.glb", doc, blob)


def _commands(path: Path, folder: Path, mesh: Path) -> list[tuple[str, list[str]]]:
    return [("info", ["info", str(path)]),
            ("export", ["export", str(path), "-o", str(folder / f"{path.stem}_out.glb")]),
            ("eval-rig", ["eval-rig", str(path), str(path), "--mesh", str(mesh)])]


def _reference_mesh(folder: Path) -> Path:
    good = write_gltf(folder / "good.glb", DOC, BLOB)
    return good


def test_damaged_gltf_files_are_refused_by_every_reader(tmp_path: Path) -> None:
    mesh = _reference_mesh(tmp_path)
    cases: list[tuple[str, list[str], str | None]] = []
    others: list[tuple[str, list[str], str | None]] = []
    for name, doc, blob, word in damaged_documents():
        path = _write_case(tmp_path, name, doc, blob)
        for cmd, args in _commands(path, tmp_path, mesh):
            if _must_refuse(name, cmd):
                cases.append((f"{name} [{cmd}]", args, word))
            else:
                others.append((f"{name} [{cmd}]", args, None))
    outcomes = run_batch([args for _, args, _ in cases + others], cwd=tmp_path,
                         case_timeout=CASE_TIMEOUT)
    bad = failures(cases, outcomes[: len(cases)])
    bad += failures(others, outcomes[len(cases):], _read_or_refused)
    assert not bad, "\n".join(bad)
    written = {p.name for p in tmp_path.glob("*_out.glb")}
    assert written <= {f"{n}_out.glb" for n in FINITE_DATA}, "export wrote a damaged input"


def test_the_seeds_are_read(tmp_path: Path) -> None:
    # The promise's other half: the undamaged seed in every container and both data URI types.
    glb = write_gltf(tmp_path / "seed.glb", DOC, BLOB)
    text = write_gltf(tmp_path / "seed.gltf", embedded(DOC, BLOB))
    gltf_buffer = write_gltf(tmp_path / "mime.gltf",
                             embedded(DOC, BLOB, "application/gltf-buffer"))
    (tmp_path / "seed.bin").write_bytes(BLOB)
    external = write_gltf(tmp_path / "external.gltf",
                          changed(DOC, ("buffers", 0, "uri"), "seed.bin"))
    spaced_dir = tmp_path / "sub dir"
    spaced_dir.mkdir()
    (spaced_dir / "my buffer.bin").write_bytes(BLOB)
    percent = write_gltf(spaced_dir / "percent.gltf",
                         changed(DOC, ("buffers", 0, "uri"), "my%20buffer.bin"))
    files = [glb, text, gltf_buffer, external, percent]
    cases = []
    for f in files:
        cases.append(["info", str(f)])
        cases.append(["export", str(f), "-o", str(tmp_path / f"{f.stem}_out.glb")])
    outcomes = run_batch(cases, cwd=tmp_path, case_timeout=CASE_TIMEOUT)
    for args, out in zip(cases, outcomes):
        assert out.returncode == 0 and out.stderr == "", (args, out.stderr[-2000:])
    for f, info, export in zip(files, outcomes[::2], outcomes[1::2]):
        assert "30 vertices" in export.stdout and "3 joints" in export.stdout, export.stdout
        assert "60" in info.stdout, info.stdout  # the torus's 60 faces
        assert (tmp_path / f"{f.stem}_out.glb").stat().st_size > 0


def test_buffer_uris_outside_the_files_folder_are_refused(tmp_path: Path) -> None:
    # A glTF file's buffers must come from its own folder: "../", absolute paths, percent-encoded
    # escapes, symlinks out of the folder and other URI schemes are refused, and nothing is read.
    outside = tmp_path / "outside"
    outside.mkdir()
    secret = outside / "secret.bin"
    secret.write_bytes(BLOB)
    inside = tmp_path / "model"
    inside.mkdir()
    (inside / "link.bin").symlink_to(secret)
    (inside / "sub").mkdir()
    (inside / "sub" / "ok.bin").write_bytes(BLOB)
    uris = {
        "dotdot": "../outside/secret.bin",
        "dotdot_in_sub": "sub/../../outside/secret.bin",
        "absolute": str(secret),
        "etc_passwd": "/etc/passwd",
        "percent_dotdot": "%2E%2E/outside/secret.bin",
        "percent_slash": "..%2Foutside%2Fsecret.bin",
        "symlink_out": "link.bin",
        "file_scheme": "file://" + str(secret),
        "http": "http://127.0.0.1:9/secret.bin",
        "folder": "sub",
        "backslash_dotdot": "..\\outside\\secret.bin",
    }
    cases: list[tuple[str, list[str], str | None]] = []
    mesh = _reference_mesh(tmp_path)
    for name, uri in uris.items():
        path = write_gltf(inside / f"{name}.gltf", changed(DOC, ("buffers", 0, "uri"), uri))
        for cmd, args in _commands(path, inside, mesh):
            word = "folder" if name != "http" else "http"
            cases.append((f"{name} [{cmd}]", args, word))
    check_all(cases, tmp_path)
    assert not list(inside.glob("*_out.glb"))
    # a buffer in a subfolder is inside
    ok = write_gltf(inside / "sub_ok.gltf", changed(DOC, ("buffers", 0, "uri"), "sub/ok.bin"))
    (res,) = run_batch([["info", str(ok)]], cwd=tmp_path)
    assert res.returncode == 0, res.stderr


def _random_value(rng: np.random.Generator) -> Any:
    pool: list[Any] = [-1, 0, 1, 2, 3, 7, 99, -(2**31), 2**31, 2**63, 10**30, 0.5, -0.0,
                       math.nan, math.inf, -math.inf, 1e308, "", "x", "VEC3", "SCALAR", None,
                       True, False, [], {}, [0], [1, 2], [math.nan] * 4, {"a": 1}, 5126, 5123,
                       5121, 4, 16]
    return pool[int(rng.integers(len(pool)))]


def _random_path(doc: Any, rng: np.random.Generator) -> tuple[Any, ...]:
    path: list[Any] = []
    here = doc
    while isinstance(here, dict | list) and len(here) and (not path or rng.random() < 0.8):
        key = (list(here)[int(rng.integers(len(here)))] if isinstance(here, dict)
               else int(rng.integers(len(here))))
        path.append(key)
        here = here[key]
    return tuple(path)


def generated_documents(n: int, seed: int) -> list[tuple[str, Any]]:
    """``n`` copies of the seed, each with one to three random fields given hostile values."""
    rng = np.random.default_rng(seed)
    out = []
    for k in range(n):
        doc = copy.deepcopy(DOC)
        for _ in range(int(rng.integers(1, 4))):
            path = _random_path(doc, rng)
            if path and path[0] != "asset":
                doc = changed(doc, path, _random_value(rng))
        out.append((f"mutant{k}", doc))
    return out


def _read_or_refused(out: Outcome, mentions: str | None = None) -> None:
    """A mutant may still be a valid file: then the command succeeds with no warning text."""
    assert "Traceback" not in out.stderr, out.stderr[-3000:]
    assert "Warning" not in out.stderr, out.stderr[-3000:]
    if out.returncode != 0:
        assert_clean_rejection(out)


def test_generated_damage_is_read_or_refused_cleanly(tmp_path: Path) -> None:
    mesh = _reference_mesh(tmp_path)
    cases: list[tuple[str, list[str], str | None]] = []
    for name, doc in generated_documents(90, seed=20):
        path = write_gltf(tmp_path / f"{name}.glb", doc, BLOB)
        for cmd, args in _commands(path, tmp_path, mesh):
            cases.append((f"{name} [{cmd}]", args, None))
    # GLB containers cut or with flipped bytes
    raw = glb_bytes(DOC, BLOB)
    rng = np.random.default_rng(21)
    for k in range(30):
        b = bytearray(raw)
        if k % 3 == 0:
            b = b[: int(rng.integers(1, len(b)))]
        else:
            for i in rng.integers(0, len(b), int(rng.integers(1, 8))):
                b[i] = int(rng.integers(256))
        path = tmp_path / f"bytes{k}.glb"
        path.write_bytes(bytes(b))
        for cmd, args in _commands(path, tmp_path, mesh)[:2]:
            cases.append((f"bytes{k} [{cmd}]", args, None))
    outcomes = check_all(cases, tmp_path, _read_or_refused)
    refused = sum(out.returncode == 2 for out in outcomes)
    assert refused >= len(cases) // 4, f"only {refused} of {len(cases)} mutants refused"


def test_shared_characters_survive_mutation(shared_data: Path, tmp_path: Path) -> None:
    # The real characters' documents damaged the same way (the index fields the seed lacks).
    mesh = _reference_mesh(tmp_path)
    cases: list[tuple[str, list[str], str | None]] = []
    rng = np.random.default_rng(22)
    for glb in (shared_data / "gltf" / "m2m_fox.glb", shared_data / "gltf" / "m2m_shark.glb"):
        raw = glb.read_bytes()
        (length,) = struct.unpack_from("<I", raw, 12)
        doc = json.loads(raw[20:20 + length])
        blob_at = 20 + length + 8
        blob = raw[blob_at:]
        for k in range(6):
            mutant = copy.deepcopy(doc)
            path = _random_path(mutant, rng)
            if path and path[0] != "asset":
                mutant = changed(mutant, path, _random_value(rng))
            f = tmp_path / f"{glb.stem}_{k}.glb"
            f.write_bytes(glb_bytes(mutant, blob))
            for cmd, args in _commands(f, tmp_path, mesh)[:2]:
                cases.append((f"{f.name} [{cmd}]", args, None))
    check_all(cases, tmp_path, _read_or_refused)


def test_gltf_buffer_data_uri_is_accepted_by_the_mesh_reader(tmp_path: Path) -> None:
    from geometry.io.gltf_io import read_gltf_mesh

    doc = changed(DOC, ("buffers", 0, "uri"), data_uri(BLOB, "application/gltf-buffer"))
    mesh = read_gltf_mesh(write_gltf(tmp_path / "mime.gltf", doc))
    assert mesh.n_vertices == 30 and mesh.n_faces == 60


def test_a_negative_count_is_not_read_as_the_whole_buffer(shared_data: Path,
                                                          tmp_path: Path) -> None:
    # The fox's POSITION accessor with count -5 was read as the whole buffer (2,487 vertices
    # instead of 833) and exported into a valid-looking GLB.
    raw = (shared_data / "gltf" / "m2m_fox.glb").read_bytes()
    (length,) = struct.unpack_from("<I", raw, 12)
    doc = json.loads(raw[20:20 + length])
    blob = raw[20 + length + 8:]
    pos = doc["meshes"][0]["primitives"][0]["attributes"]["POSITION"]
    fox = tmp_path / "fox_count.glb"
    fox.write_bytes(glb_bytes(changed(doc, ("accessors", pos, "count"), -5), blob))
    out = tmp_path / "fox_out.glb"
    outcomes = run_batch([["info", str(fox)], ["export", str(fox), "-o", str(out)]],
                         cwd=tmp_path)
    for res in outcomes:
        assert_clean_rejection(res, mentions=f"accessor {pos} has count '-5'")
    assert not out.exists()
