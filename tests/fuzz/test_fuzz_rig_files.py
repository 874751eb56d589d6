"""RigNet rig text and skeleton JSON files that are damaged or hostile, through ``eval-rig`` and
``rig --skeleton``.

The promise checked: a rig or skeleton file the readers cannot use makes the command exit 2 with
one line on stderr naming the problem (no traceback, no numpy warning before it), within the
case's time limit; a figure ``eval-rig`` prints is a finite number.
"""

from __future__ import annotations

import json
import math
import re
import time
from pathlib import Path
from typing import Any

import numpy as np

from geometry.skeleton import NodeKind, Skeleton, skeleton_to_dict
from geometry.skeleton.graph import Linkage
from tests.fuzz.api_batch import run_reader_batch
from tests.fuzz.harness import Outcome, assert_clean_rejection, run_batch
from tests.fuzz.reader_seeds import rignet_seed, small_character

CASE_TIMEOUT = 20.0


def _mesh(folder: Path) -> Path:
    mesh, _, _ = small_character()
    lines = [f"v {x:.17g} {y:.17g} {z:.17g}" for x, y, z in mesh.vertices]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in mesh.faces]
    path = folder / "torus.obj"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def _skeleton() -> dict[str, Any]:
    """A three-node skeleton along the torus's x axis, as a skeleton JSON document."""
    nodes = np.array([[-2.0, 0.0, 0.0], [0.0, 0.0, 0.0], [2.0, 0.0, 0.0]])
    links = tuple(Linkage(a, b, np.linspace(nodes[a], nodes[b], 4)) for a, b in ((0, 1), (1, 2)))
    kinds = np.array([int(NodeKind.END), int(NodeKind.CONNECTION), int(NodeKind.END)])
    skel = Skeleton(nodes, kinds, links, 1, np.zeros(0, np.int64), np.zeros(0))
    return skeleton_to_dict(skel)


def _seed_text(folder: Path) -> str:
    return rignet_seed(folder / "seed.txt").read_text(encoding="utf-8")


def _sub(text: str, pattern: str, new: str, count: int = 1) -> str:
    out, n = re.subn(pattern, new, text, count=count, flags=re.M)
    assert n, pattern
    return out


def damaged_rigs(seed: str) -> list[tuple[str, str, str]]:
    """(name, RigNet text, word of the message)."""
    return [
        ("two_parents", seed + "hier hip foot\n", "parent"),
        ("unknown_root", _sub(seed, r"^root hip$", "root nobody"), "nobody"),
        ("root_with_parent", _sub(seed, r"^root hip$", "root knee"), "root"),
        ("self_parent", seed + "hier knee knee\n", "knee"),
        ("cycle", seed + "hier foot hip\n", "parent"),
        ("joint_short", _sub(seed, r"^joints foot .*$", "joints foot 2 0"), "joints"),
        ("joint_no_name", seed + "joints\n", "joints"),
        ("hier_short", seed + "hier hip\n", "hier"),
        ("root_short", seed + "root\n", "root"),
        ("skin_short", seed + "skin 3\n", "skin"),
        ("skin_odd", seed + "skin 3 hip 0.5 knee\n", "skin"),
        ("joint_nan", _sub(seed, r"^joints foot .*$", "joints foot nan 0 0"), "finite"),
        ("joint_inf", _sub(seed, r"^joints foot .*$", "joints foot 2 inf 0"), "finite"),
        ("joint_word", _sub(seed, r"^joints foot .*$", "joints foot 2 zero 0"), "zero"),
        ("joints_huge", re.sub(r"^joints (\w+) .*$", r"joints \1 1e300 1e300 1e300", seed,
                               flags=re.M), "large"),
        ("weight_negative", _sub(seed, r"^skin 0 (\w+) 1$", r"skin 0 \1 -1"), "negative"),
        ("weights_all_negative", re.sub(r"^skin (\d+) (\w+) 1$", r"skin \1 \2 -1", seed,
                                        flags=re.M), "negative"),
        ("weights_overflow", _sub(seed, r"^skin 0 (\w+) 1$", r"skin 0 hip 1e308 knee 1e308"),
         "finite"),
        ("weight_nan", _sub(seed, r"^skin 0 (\w+) 1$", r"skin 0 \1 nan"), "finite"),
        ("weight_inf", _sub(seed, r"^skin 0 (\w+) 1$", r"skin 0 \1 inf"), "finite"),
        ("skin_vertex_negative", _sub(seed, r"^skin 0 ", "skin -1 "), "vertex"),
        ("skin_vertex_past_mesh", seed + "skin 30 hip 1\n", "vertex"),
        ("skin_vertex_huge", seed + "skin 999999999999999999 hip 1\n", "vertex"),
        ("skin_vertex_float", _sub(seed, r"^skin 0 ", "skin 0.5 "), "0.5"),
        ("skin_unknown_joint", _sub(seed, r"^skin 0 (\w+) 1$", "skin 0 elbow 1"), "elbow"),
        ("unknown_record", seed + "bone hip knee\n", "bone"),
        ("name_twice", seed + "joints hip 0 0 0\n", "twice"),
        ("hier_unknown", seed + "hier hip elbow\n", "elbow"),
        ("no_joints", "# nothing\n", "joints"),
        ("binary", "\x00\x01\x02\xff", "rig"),
    ]


def damaged_skeletons() -> list[tuple[str, Any, str]]:
    """(name, JSON value or raw text, word of the message)."""
    good = _skeleton()

    def changed(**kv: Any) -> dict[str, Any]:
        return {**json.loads(json.dumps(good)), **kv}

    deep = "[" * 100_000 + "]" * 100_000
    return [
        ("deep", deep, "nested"),
        ("deep_in_notes", json.dumps(changed(notes="DEEP")).replace('"DEEP"', deep), "nested"),
        ("list", [good], "object"),
        ("null", None, "object"),
        ("wrong_format", changed(format="other"), "format"),
        ("version_string", changed(version="1"), "version"),
        ("nodes_nan", changed(nodes=[[math.nan, 0, 0], [0, 0, 0], [2, 0, 0]]), "finite"),
        ("nodes_inf", changed(nodes=[[1e400, 0, 0], [0, 0, 0], [2, 0, 0]]), "finite"),
        ("nodes_huge", changed(nodes=[[1e300, 0, 0], [0, 0, 0], [2, 0, 0]]), "large"),
        ("nodes_ragged", changed(nodes=[[0, 0], [0, 0, 0, 1], [2]]), "nodes"),
        ("nodes_words", changed(nodes="abc"), "nodes"),
        ("root_out_of_range", changed(root=7), "root"),
        ("root_float", changed(root=1.0), "root"),
        ("kinds_short", changed(kinds=["end"]), "kinds"),
        ("kinds_unknown", changed(kinds=["end", "elbow", "end"]), "kind"),
        ("kinds_bad_number", changed(kinds=[0, 99, 0]), "kind"),
        ("link_missing_node", changed(linkages=[{"start": 0, "end": 9,
                                                 "points": [[0, 0, 0], [1, 0, 0]]}]), "linkage"),
        ("link_points_flat", changed(linkages=[{"start": 0, "end": 1, "points": [0, 0, 0]}]),
         "linkage 0"),
        ("link_one_point", changed(linkages=[{"start": 0, "end": 1, "points": [[0, 0, 0]]}]),
         "linkage 0"),
        ("link_points_nan", changed(linkages=[{"start": 0, "end": 1,
                                               "points": [[0, 0, 0], [math.nan, 0, 0]]}]),
         "finite"),
        ("link_not_object", changed(linkages=[7]), "linkage 0"),
        ("link_start_float", changed(linkages=[{"start": 0.5, "end": 1,
                                                "points": [[0, 0, 0], [1, 0, 0]]}]), "linkage 0"),
        ("linkages_missing", {k: v for k, v in good.items() if k != "linkages"}, "linkages"),
        ("vertex_linkage_bad", changed(vertex_linkage=[5], vertex_param=[0.5]), "vertex"),
        ("vertex_param_nan", changed(vertex_linkage=[0], vertex_param=[math.nan]), "finite"),
        ("vertex_lists_differ", changed(vertex_linkage=[0, 1], vertex_param=[0.5]), "vertex"),
        ("notes_not_list", changed(notes=5), "notes"),
        ("not_json", "{nodes: }", "JSON"),
    ]


def _write_skeleton(path: Path, value: Any) -> Path:
    path.write_text(value if isinstance(value, str) else json.dumps(value), encoding="utf-8")
    return path


def failures(cases: list[tuple[str, list[str], str | None]], outcomes: list[Outcome]
             ) -> list[str]:
    bad = []
    for (name, _args, word), out in zip(cases, outcomes):
        try:
            assert_clean_rejection(out, mentions=word)
            assert "Warning" not in out.stderr, out.stderr
        except AssertionError as exc:
            bad.append(f"{name}: {exc}"[:400])
    return bad


def test_damaged_rig_and_skeleton_files_are_refused(tmp_path: Path) -> None:
    mesh = _mesh(tmp_path)
    good_rig = rignet_seed(tmp_path / "good_rig.txt")
    good_skel = _write_skeleton(tmp_path / "good_skel.json", _skeleton())
    cases: list[tuple[str, list[str], str | None]] = []
    for name, text, word in damaged_rigs(_seed_text(tmp_path)):
        p = tmp_path / f"{name}.txt"
        p.write_text(text, encoding="utf-8", errors="surrogateescape")
        cases.append((f"{name} [eval-rig pred]", ["eval-rig", str(p), str(good_rig), "--mesh",
                                                  str(mesh)], word))
        cases.append((f"{name} [eval-rig gt]", ["eval-rig", str(good_skel), str(p), "--mesh",
                                                str(mesh)], word))
        cases.append((f"{name} [rig]", ["rig", str(mesh), "--skeleton", str(p), "-o",
                                        str(tmp_path / f"{name}_out.txt")], word))
    for name, value, word in damaged_skeletons():
        p = _write_skeleton(tmp_path / f"{name}.json", value)
        cases.append((f"{name}.json [eval-rig]", ["eval-rig", str(p), str(good_rig), "--mesh",
                                                  str(mesh)], word))
        cases.append((f"{name}.json [rig]", ["rig", str(mesh), "--skeleton", str(p), "-o",
                                             str(tmp_path / f"{name}_out.txt")], word))
    outcomes = run_batch([args for _, args, _ in cases], cwd=tmp_path, case_timeout=CASE_TIMEOUT)
    bad = failures(cases, outcomes)
    assert not bad, "\n".join(bad)
    assert not list(tmp_path.glob("*_out.txt")), "rig wrote an output for a damaged input"


def test_the_seeds_score_with_finite_figures(tmp_path: Path) -> None:
    mesh = _mesh(tmp_path)
    rig = rignet_seed(tmp_path / "rig.txt")
    skel = _write_skeleton(tmp_path / "skel.json", _skeleton())
    cases = [["eval-rig", str(rig), str(rig), "--mesh", str(mesh), "--json"],
             ["eval-rig", str(skel), str(rig), "--mesh", str(mesh), "--json"]]
    for out in run_batch(cases, cwd=tmp_path, case_timeout=CASE_TIMEOUT):
        assert out.returncode == 0 and out.stderr == "", out.stderr
        report = json.loads(out.stdout)
        figures = [v for block in report.values() for v in block.values()
                   if isinstance(v, float)]
        assert figures and all(math.isfinite(v) for v in figures), report
    same = json.loads(run_batch(cases[:1], cwd=tmp_path)[0].stdout)
    assert same["skeleton"]["cd_j2j"] == 0.0


def test_a_deep_rig_chain_reads_in_linear_time(tmp_path: Path) -> None:
    # 100,000 joints in one chain, listed leaf first: valid, and read in seconds (sorting the
    # joints parents-first took two minutes when the cycle check searched a list).
    n = 100_000
    lines = [f"joints j{k} {k * 1e-4!r} 0 0" for k in reversed(range(n))] + ["root j0"]
    lines += [f"hier j{k - 1} j{k}" for k in range(1, n)]
    deep = tmp_path / "deep.txt"
    deep.write_text("\n".join(lines) + "\n", encoding="utf-8")
    t = time.perf_counter()
    (out,) = run_reader_batch([("rignet", deep)], cwd=tmp_path, case_timeout=30.0)
    assert out.returncode == 0 and out.stderr == "", out.stderr[-2000:]
    assert time.perf_counter() - t < 40.0


def _token_mutants(seed: str, n: int, rng: np.random.Generator) -> list[str]:
    hostile = ["nan", "inf", "-1", "1e300", "-1e300", "0", "hip", "knee", "joints", "root",
               "hier", "skin", "", "x", "99", "0.5"]
    lines = seed.splitlines()
    out = []
    for _ in range(n):
        doc = [ln.split() for ln in lines]
        for _ in range(int(rng.integers(1, 3))):
            i = int(rng.integers(len(doc)))
            j = int(rng.integers(len(doc[i])))
            if rng.random() < 0.7:
                doc[i][j] = hostile[int(rng.integers(len(hostile)))]
            else:
                del doc[i][j]
        out.append("\n".join(" ".join(ln) for ln in doc) + "\n")
    return out


def test_generated_damage_is_read_or_refused_cleanly(tmp_path: Path) -> None:
    mesh = _mesh(tmp_path)
    good = rignet_seed(tmp_path / "good.txt")
    rng = np.random.default_rng(40)
    cases = []
    for k, text in enumerate(_token_mutants(_seed_text(tmp_path), 70, rng)):
        p = tmp_path / f"mutant{k}.txt"
        p.write_text(text, encoding="utf-8")
        cases.append(["eval-rig", str(p), str(good), "--mesh", str(mesh), "--json"])
    skel = _skeleton()
    pool: list[Any] = [None, -1, 0, 1, 99, 0.5, math.nan, math.inf, "", "end", [], {}, [[0]],
                       [[1e300, 0, 0]], True]
    for k in range(40):
        doc = json.loads(json.dumps(skel))
        key = list(doc)[int(rng.integers(len(doc)))]
        doc[key] = pool[int(rng.integers(len(pool)))]
        p = _write_skeleton(tmp_path / f"mutant{k}.json", doc)
        cases.append(["eval-rig", str(p), str(good), "--mesh", str(mesh), "--json"])
    outcomes = run_batch(cases, cwd=tmp_path, case_timeout=CASE_TIMEOUT)
    bad = []
    for args, out in zip(cases, outcomes):
        try:
            assert "Traceback" not in out.stderr and "Warning" not in out.stderr, out.stderr
            if out.returncode == 0:
                report = json.loads(out.stdout)
                assert all(math.isfinite(v) for block in report.values()
                           for v in block.values() if isinstance(v, float)), report
            else:
                assert_clean_rejection(out)
        except AssertionError as exc:
            bad.append(f"{Path(args[1]).name}: {exc}"[:400])
    assert not bad, "\n".join(bad)


def test_shared_rigs_survive_mutation(shared_data: Path, tmp_path: Path) -> None:
    rng = np.random.default_rng(41)
    mesh = shared_data / "meshes" / "m2m_fox.obj"
    gt = shared_data / "rigs" / "m2m_fox_rig.txt"
    cases = []
    for k, text in enumerate(_token_mutants(gt.read_text(encoding="utf-8"), 6, rng)):
        p = tmp_path / f"fox{k}.txt"
        p.write_text(text, encoding="utf-8")
        cases.append(["eval-rig", str(p), str(gt), "--mesh", str(mesh)])
    outcomes = run_batch(cases, cwd=tmp_path, case_timeout=CASE_TIMEOUT)
    for out in outcomes:
        assert "Traceback" not in out.stderr and "Warning" not in out.stderr, out.stderr
        if out.returncode:
            assert_clean_rejection(out)
