"""The command-line front end on hostile arguments and inputs: one line on stderr, exit 2, bounded.

Promise checked by every case: ``dualpose CMD ...`` with bad arguments (usage errors, values out
of range) or an input that would cost unbounded time or memory (a rig of 10,000 joints, a
million bones, a mesh of long thin triangles) exits 2 with exactly one line on stderr, no
traceback and no warning line before it, within its time limit and the tier's address-space
limit (``tests/fuzz/harness.py``).  A usage error reads
``dualpose CMD: error: MESSAGE  (see dualpose CMD --help)``.  A successful headless render
writes nothing on stderr.
"""

from __future__ import annotations

import re
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from tests.fuzz.harness import assert_clean_rejection, run_batch, run_cli

CASE_TIMEOUT = 30.0
USAGE = re.compile(r"^dualpose( [a-z-]+)?: error: .+  \(see dualpose( [a-z-]+)? --help\)$")


def prism_obj(path: Path, sides: int = 1000) -> Path:
    """A closed ``sides``-sided prism whose caps are fans of long, thin triangles."""
    t = np.linspace(0.0, 2.0 * np.pi, sides, endpoint=False)
    ring = np.c_[np.cos(t), np.sin(t)]
    v = np.r_[np.c_[ring, np.full(sides, 0.5)], np.c_[ring, np.full(sides, -0.5)]]
    i = np.arange(sides)
    j = (i + 1) % sides
    side = np.r_[np.c_[i, j, sides + j], np.c_[i, sides + j, sides + i]]
    k = np.arange(1, sides - 1)
    caps = np.r_[np.c_[np.zeros_like(k), k + 1, k], np.c_[np.full_like(k, sides), sides + k,
                                                          sides + k + 1]]
    lines = [f"v {x:.17g} {y:.17g} {z:.17g}" for x, y, z in v]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in np.r_[side, caps]]
    path.write_text("\n".join(lines) + "\n")
    return path


def many_joint_rig(path: Path, lo: np.ndarray, hi: np.ndarray, n: int) -> Path:
    """A RigNet text rig of ``n`` joints in a chain, inside the box ``lo``..``hi``."""
    p = lo + np.random.default_rng(n).random((n, 3)) * (hi - lo)
    lines = [f"joints j{i} {x:.6f} {y:.6f} {z:.6f}" for i, (x, y, z) in enumerate(p)]
    lines.append("root j0")
    lines += [f"hier j{i - 1} j{i}" for i in range(1, n)]
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.fixture(scope="module")
def inputs(tmp_path_factory: pytest.TempPathFactory, shared_data: Path) -> Iterator[dict[str, str]]:
    from geometry.io.meshio import load_mesh

    folder = tmp_path_factory.mktemp("cli")
    fox = shared_data / "meshes" / "m2m_fox.obj"
    mesh = load_mesh(fox)
    lo, hi = mesh.bounds
    huge = folder / "huge.obj"
    huge.write_text("v 1e300 0 0\nv 0 1e300 0\nv 0 0 1e300\nv 1e300 1e300 1e300\n"
                    "f 1 2 3\nf 1 2 4\nf 2 3 4\nf 1 3 4\n")
    yield {
        "fox": str(fox),
        "prism": str(prism_obj(folder / "prism.obj")),
        "rig10k": str(many_joint_rig(folder / "rig10k.txt", lo, hi, 10_000)),
        "rig500": str(many_joint_rig(folder / "rig500.txt", lo, hi, 500)),
        "huge": str(huge),
        "out": str(folder / "out"),
        "folder": str(folder),
    }


def usage_cases(f: dict[str, str]) -> list[list[str]]:
    fox, out = f["fox"], f["out"]
    return [
        ["--bogus"], ["--size"], ["info"], ["info", "--bogus", fox], ["skeleton"],
        ["skeleton", fox], ["skeleton", fox, "-o", out, "--persistence", "lots"],
        ["rig", fox], ["rig", fox, "-o", out, "--method", "magic"],
        ["rig", fox, "-o", out, "--max-influences", "four"],
        ["rig", fox, "-o", out, "--bones-per-linkage", "1.5"], ["render"],
        ["render", "p.dualpose", "-o", out, "--start", "1.5"],
        ["render", "p.dualpose", "-o", out, "--fps", "fast"],
        ["render", "p.dualpose", "-o", out, "--method", "magic"], ["eval-rig"], ["export"],
        ["info", fox, "--json=yes"],
    ]


def test_usage_errors_are_one_line_that_points_to_help(inputs: dict[str, str]) -> None:
    """argparse printed its whole usage block before the message."""
    cases = usage_cases(inputs)
    outcomes = run_batch(cases, cwd=Path(inputs["folder"]), case_timeout=CASE_TIMEOUT)
    for args, out in zip(cases, outcomes, strict=True):
        assert_clean_rejection(out)
        line = out.stderr_lines[0]
        assert USAGE.match(line), (args, line)
        command = next((a for a in args if not a.startswith("-")), None)
        if command in ("info", "skeleton", "rig", "render", "eval-rig", "export"):
            assert line.startswith(f"dualpose {command}: error: ") and line.endswith(
                f"(see dualpose {command} --help)"), line


def bounded_cases(f: dict[str, str]) -> list[tuple[list[str], str]]:
    """(arguments, text the one line must hold) for values out of range and costly inputs."""
    fox, out = f["fox"], f["out"]
    rig = ["rig", fox, "-o", out + ".txt"]
    render = ["render", "none.dualpose", "-o", out]
    return [
        # 123 s and then 2.33 TiB asked for, before the bound
        ([*rig, "--bones-per-linkage", "100000"], "--bones-per-linkage"),
        ([*rig, "--bones-per-linkage", "0"], "--bones-per-linkage"),
        ([*rig, "--bones-per-linkage", "-5"], "--bones-per-linkage"),
        ([*rig, "--bones-per-linkage", "1000"], "joints"),
        ([*rig, "--method", "heat", "--bones-per-linkage", "1000"], "--bones-per-linkage"),
        # a 10,000-joint rig asked for 2.23 GiB before the bound
        ([*rig, "--skeleton", f["rig10k"]], "10000 joints"),
        ([*rig, "--method", "heat", "--skeleton", f["rig500"]], "domain binding"),
        ([*rig, "--max-influences", "0"], "--max-influences"),
        ([*rig, "--max-influences", "-1"], "--max-influences"),
        (["skeleton", fox, "-o", out, "--persistence", "0"], "--persistence"),
        (["skeleton", fox, "-o", out, "--persistence", "1.5"], "--persistence"),
        (["skeleton", fox, "-o", out, "--persistence", "nan"], "--persistence"),
        (["skeleton", fox, "-o", out, "--persistence", "-inf"], "--persistence"),
        # 34.6 s and 971 MB, then "a linkage refers to a node that does not exist"
        (["skeleton", f["prism"], "-o", out + ".json"], "long, thin triangles"),
        (["rig", f["prism"], "-o", out + ".txt"], "long, thin triangles"),
        # numpy RuntimeWarnings came first, then "the mesh is empty"
        (["skeleton", f["huge"], "-o", out + ".json"], "coordinates beyond"),
        (["rig", f["huge"], "-o", out + ".txt"], "coordinates beyond"),
        (["info", f["huge"], "--json"], "coordinates beyond"),
        (["export", f["huge"], "-o", out + ".glb"], "coordinates beyond"),
        ([*render], "no such project"),
        ([*render, "--size", "0x0"], "size"),
        ([*render, "--size", "99999x10"], "size"),
        ([*render, "--size", "wide"], "size"),
    ]


def test_out_of_range_values_and_costly_inputs_are_refused_quickly(
        inputs: dict[str, str]) -> None:
    cases = bounded_cases(inputs)
    outcomes = run_batch([args for args, _ in cases], cwd=Path(inputs["folder"]),
                         case_timeout=CASE_TIMEOUT)
    failures = []
    for (args, mentions), out in zip(cases, outcomes, strict=True):
        try:
            assert_clean_rejection(out, mentions=mentions)
        except AssertionError as exc:
            failures.append(f"{' '.join(args[:1] + args[3:])}: {exc}")
    assert not failures, "\n".join(failures)


@pytest.fixture
def project(tmp_path: Path) -> Path:
    from app.document.project_io import save_project
    from tests.app.test_project_io import make_state

    path = tmp_path / "walk.dualpose"
    save_project(path, make_state())
    return path


def test_a_headless_render_writes_nothing_on_stderr(project: Path, tmp_path: Path) -> None:
    """VTK printed "bad X server connection" on every render without a display."""
    out = run_cli(["render", str(project), "-o", str(tmp_path / "frames"), "--size", "32x24",
                   "--end", "1"], cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    assert out.stderr_lines == []
    assert sorted(p.name for p in (tmp_path / "frames").iterdir()) == ["frame_0001.png"]


def test_a_video_encoder_failure_is_one_line_and_the_log_goes_to_verbose(
        project: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    """imageio-ffmpeg's error carries ffmpeg's whole log; only its first line is the message."""
    import imageio_ffmpeg

    from app.cli import main

    log = "ffmpeg encoding failed\nffmpeg version 7.0\nlibx264 error: broken\nConversion failed!"

    def failing_writer(*_args: object, **_kwargs: object) -> Iterator[None]:
        yield None
        raise RuntimeError(log)

    monkeypatch.setattr(imageio_ffmpeg, "write_frames", failing_writer)
    video = tmp_path / "walk.mp4"
    assert main(["render", str(project), "-o", str(video), "--size", "32x24", "--end", "1"]) == 2
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert len(err) == 1, err
    assert err[0].startswith("dualpose render: error: cannot write") and "ffmpeg encoding failed" \
        in err[0] and "libx264" not in err[0]
    assert not video.exists()
