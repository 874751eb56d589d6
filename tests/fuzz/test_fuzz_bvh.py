"""BVH motion files that are damaged or hostile, read through :func:`geometry.io.bvh.read_bvh`.

BVH files are imported in the window only (no command reads them), so the promise is checked on
the reader itself, in a child process under the fuzz tier's memory limit: a file it cannot use
raises :class:`geometry.io.bvh.BvhError` (one line, naming the problem, with no warning printed
before it) within the case's time limit; a file it can use reads without a warning.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from tests.fuzz.api_batch import run_reader_batch
from tests.fuzz.harness import Outcome, assert_clean_rejection
from tests.fuzz.reader_seeds import bvh_seed

SEED = bvh_seed()
CASE_TIMEOUT = 10.0


def _sub(old: str, new: str, text: str = SEED, count: int = 1) -> str:
    assert old in text, old
    return text.replace(old, new, count)


def _chain(depth: int) -> str:
    """A valid BVH whose joints form one chain ``depth`` deep, with one frame."""
    lines = ["HIERARCHY", "ROOT j0", "{", "OFFSET 0 0 0",
             "CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation"]
    for k in range(1, depth):
        lines += [f"JOINT j{k}", "{", "OFFSET 0 1 0", "CHANNELS 1 Zrotation"]
    lines += ["End Site", "{", "OFFSET 0 1 0", "}"] + ["}"] * depth
    lines += ["MOTION", "Frames: 1", "Frame Time: 0.04", " ".join(["0"] * (5 + depth))]
    return "\n".join(lines) + "\n"


FRAME_TIME = "Frame Time: 0.03333333"
ROOT_OFFSET = "OFFSET -2 0 0"
FIRST_ROW = "-2 0 0 0 0 0 0 0 0 0 0 0"

#: (name, text, word the message must hold)
DAMAGED: list[tuple[str, str, str]] = [
    ("channels_negative", _sub("CHANNELS 3", "CHANNELS -2"), "channel count"),
    ("channels_minus_one", _sub("CHANNELS 3", "CHANNELS -1"), "channel count"),
    ("channels_huge", _sub("CHANNELS 3", "CHANNELS 99999999999"), "CHANNELS"),
    ("channels_seven", _sub("CHANNELS 6", "CHANNELS 7"), "channel"),
    ("channels_float", _sub("CHANNELS 3", "CHANNELS 3.0"), "channel count"),
    ("channel_unknown", _sub("Zrotation Yrotation Xrotation\n\t\tJOINT",
                             "Wrotation Yrotation Xrotation\n\t\tJOINT"), "Wrotation"),
    ("channel_twice", _sub("CHANNELS 3 Zrotation Yrotation Xrotation",
                           "CHANNELS 3 Zrotation Zrotation Xrotation"), "twice"),
    ("frame_time_nan", _sub(FRAME_TIME, "Frame Time: nan"), "frame time"),
    ("frame_time_inf", _sub(FRAME_TIME, "Frame Time: inf"), "frame time"),
    ("frame_time_minus_inf", _sub(FRAME_TIME, "Frame Time: -inf"), "frame time"),
    ("frame_time_overflow", _sub(FRAME_TIME, "Frame Time: 1e400"), "frame time"),
    ("frame_time_underflow", _sub(FRAME_TIME, "Frame Time: 1e-400"), "frame time"),
    ("frame_time_denormal", _sub(FRAME_TIME, "Frame Time: 1e-320"), "frame time"),
    ("frame_time_zero", _sub(FRAME_TIME, "Frame Time: 0"), "frame time"),
    ("frame_time_negative", _sub(FRAME_TIME, "Frame Time: -0.1"), "frame time"),
    ("frame_time_word", _sub(FRAME_TIME, "Frame Time: fast"), "Frame Time"),
    ("offset_nan", _sub(ROOT_OFFSET, "OFFSET nan 0 0"), "not finite"),
    ("offset_inf", _sub("OFFSET 2 0 0", "OFFSET 2 inf 0"), "not finite"),
    ("offsets_overflow", _sub("OFFSET 2 0 0", "OFFSET 1e308 0 0", count=2), "too large"),
    ("offset_short", _sub(ROOT_OFFSET, "OFFSET -2 0"), "number"),
    ("offset_missing", _sub(ROOT_OFFSET + "\n", ""), "no OFFSET"),
    ("end_site_nan", _sub("OFFSET 0.666667 0 0", "OFFSET nan 0 0"), "not finite"),
    ("motion_nan", _sub(FIRST_ROW, FIRST_ROW.replace("0 0 0 0 0 0 0 0 0", "nan 0 0 0 0 0 0 0 0")),
     "finite"),
    ("motion_inf", _sub(FIRST_ROW, FIRST_ROW[:-1] + "inf"), "finite"),
    ("motion_word", _sub(FIRST_ROW, FIRST_ROW[:-1] + "x"), "not a number"),
    ("frames_negative", _sub("Frames: 4", "Frames: -1"), "frame count"),
    ("frames_huge", _sub("Frames: 4", "Frames: 1000000000000"), "truncated"),
    ("frames_too_few", _sub("Frames: 4", "Frames: 3"), "mismatch"),
    ("frames_word", _sub("Frames: 4", "Frames: four"), "Frames"),
    ("row_short", _sub(FIRST_ROW, FIRST_ROW[:-2]), "values"),
    ("no_motion", SEED.split("MOTION")[0], "MOTION"),
    ("no_hierarchy", SEED.replace("HIERARCHY\n", ""), "HIERARCHY"),
    ("empty", "", "MOTION"),
    ("brace_extra", _sub("\t\t}\n\t}\n}", "\t\t}\n\t}\n}\n}"), "unbalanced"),
    ("brace_missing", _sub("\t\t}\n\t}\n}", "\t\t}\n\t}"), "unclosed"),
    ("joint_outside", _sub("}\nMOTION", "}\nJOINT stray\nMOTION"), "JOINT"),
    ("root_twice", _sub("}\nMOTION", "}\nROOT hip\n{\nOFFSET 0 0 0\n}\nMOTION"), "twice"),
    ("name_twice", _sub("JOINT foot", "JOINT knee"), "twice"),
    ("end_without_site", _sub("End Site", "End Zone"), "End"),
    ("name_missing", _sub("ROOT hip\n", "ROOT\n"), "OFFSET"),
    ("binary", "\x00\xff" * 200, "MOTION"),
]


def _check(name: str, out: Outcome, word: str) -> str | None:
    try:
        assert_clean_rejection(out, mentions=word)
        assert out.stderr.startswith("BvhError: "), out.stderr
    except AssertionError as exc:
        return f"{name}: {exc}"[:400]
    return None


def test_damaged_bvh_files_raise_bvh_error(tmp_path: Path) -> None:
    paths = []
    for name, text, _ in DAMAGED:
        p = tmp_path / f"{name}.bvh"
        p.write_text(text, encoding="utf-8", errors="surrogateescape")
        paths.append(("bvh", p))
    outcomes = run_reader_batch(paths, cwd=tmp_path, case_timeout=CASE_TIMEOUT)
    bad = [m for (name, _, word), out in zip(DAMAGED, outcomes) if (m := _check(name, out, word))]
    assert not bad, "\n".join(bad)


def test_a_deep_hierarchy_reads_in_linear_time(tmp_path: Path) -> None:
    # 100,000 joints in one chain: a valid file, read in seconds (it took minutes when each joint
    # name was looked up in a list of the names before it).
    small, big = tmp_path / "deep10k.bvh", tmp_path / "deep100k.bvh"
    small.write_text(_chain(10_000), encoding="utf-8")
    big.write_text(_chain(100_000), encoding="utf-8")
    t = time.perf_counter()
    fast, deep = run_reader_batch([("bvh", small), ("bvh", big)], cwd=tmp_path,
                                  case_timeout=30.0)
    assert fast.returncode == 0 and deep.returncode == 0, deep.stderr[-2000:]
    assert deep.stderr == ""
    assert time.perf_counter() - t < 40.0


def _mutants(n: int, seed: int) -> list[str]:
    """``n`` copies of the seed with a token replaced, removed or doubled, or the text cut."""
    rng = np.random.default_rng(seed)
    hostile = ["nan", "inf", "-inf", "-2", "-1", "0", "1e308", "1e-320", "99999999999", "{", "}",
               "JOINT", "ROOT", "End", "Site", "CHANNELS", "OFFSET", "MOTION", "Frames:", "x",
               "Xposition", "Zrotation", "3.5", ""]
    lines = SEED.splitlines()
    out = []
    for _ in range(n):
        doc = [ln.split() for ln in lines]
        for _ in range(int(rng.integers(1, 4))):
            i = int(rng.integers(len(doc)))
            if not doc[i]:
                continue
            j = int(rng.integers(len(doc[i])))
            action = rng.random()
            if action < 0.6:
                doc[i][j] = hostile[int(rng.integers(len(hostile)))]
            elif action < 0.8:
                del doc[i][j]
            else:
                doc.insert(i, list(doc[i]))
        text = "\n".join(" ".join(ln) for ln in doc) + "\n"
        if rng.random() < 0.15:
            text = text[: int(rng.integers(1, len(text)))]
        out.append(text)
    return out


def _read_or_refused(name: str, out: Outcome) -> str | None:
    try:
        assert "Traceback" not in out.stderr and "Warning:" not in out.stderr, out.stderr
        if out.returncode != 0:
            assert_clean_rejection(out)
            assert out.stderr.startswith("BvhError: "), out.stderr
    except AssertionError as exc:
        return f"{name}: {exc}"[:400]
    return None


def test_generated_damage_is_read_or_refused_cleanly(tmp_path: Path) -> None:
    cases = []
    for k, text in enumerate(_mutants(120, seed=30)):
        p = tmp_path / f"mutant{k}.bvh"
        p.write_text(text, encoding="utf-8")
        cases.append(("bvh", p))
    outcomes = run_reader_batch(cases, cwd=tmp_path, case_timeout=CASE_TIMEOUT)
    bad = [m for (_, p), out in zip(cases, outcomes) if (m := _read_or_refused(p.name, out))]
    assert not bad, "\n".join(bad)
    assert sum(out.returncode == 2 for out in outcomes) >= 40


def test_shared_motions_survive_mutation(shared_data: Path, tmp_path: Path) -> None:
    rng = np.random.default_rng(31)
    cases = []
    for src in sorted((shared_data / "motion").glob("*.bvh"))[:2]:
        text = src.read_text(encoding="utf-8")
        head, motion = text.split("MOTION", 1)
        for k in range(4):
            toks = head.split(" ")
            i = int(rng.integers(len(toks)))
            toks[i] = ["nan", "-3", "inf", "}"][k]
            p = tmp_path / f"{src.stem}_{k}.bvh"
            p.write_text(" ".join(toks) + "MOTION" + motion, encoding="utf-8")
            cases.append(("bvh", p))
    outcomes = run_reader_batch(cases, cwd=tmp_path, case_timeout=CASE_TIMEOUT)
    bad = [m for (_, p), out in zip(cases, outcomes) if (m := _read_or_refused(p.name, out))]
    assert not bad, "\n".join(bad)
