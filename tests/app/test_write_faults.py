"""Files on disk stay as they were when a write fails: kill -9, a full disk, a read-only folder.

Every writer of the program (project save, autosave, glTF, BVH, RigNet text, skeleton JSON, PNG
frames) goes through geometry/atomic.py; these tests check its promises on each of them: the
previous file intact or the new one complete, no temporary left behind (after the next start or
save for a killed process), the old file's permission bits kept, a clean one-line error, and
every ``-o`` checked before the work starts.
"""

from __future__ import annotations

import errno
import io
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from app.cli import main as cli_main
from app.document import project_io
from app.document.project_io import load_project, save_project, save_recovery, states_equal
from geometry import atomic
from geometry.animation import Clip
from geometry.errors import DualPoseError
from geometry.io.bvh import write_bvh
from geometry.io.gltf_export import export_gltf
from geometry.io.rignet import write_rignet
from tests.app.test_project_io import make_state

REPO = Path(__file__).resolve().parents[2]


def _temporaries(folder: Path) -> list[str]:
    if not folder.is_dir():
        return []
    return sorted(p.name for p in folder.iterdir() if p.name.endswith(".tmp")
                  or ".tmp." in p.name or p.name.endswith(".part"))


# --------------------------------------------------------------------------- kill -9

KILL_CHILD = r"""
import sys
sys.path.insert(0, sys.argv[1])
from pathlib import Path
from tests.app.test_write_faults import big_states, export_of
from app.document.project_io import save_project, save_recovery
states = big_states()
folder = Path(sys.argv[2])
print("ready", flush=True)
i = 0
while True:
    s = states[i % 2]
    save_project(folder / "proj.dualpose", s)
    save_recovery(s, original=folder / "proj.dualpose")
    export_of(s, folder / "out.glb")
    i += 1
"""


def big_states() -> list:
    """Two different states, large enough that a save takes a while (40,000 vertices)."""
    return [make_state(n_grid=5000, seed=1), make_state(n_grid=5000, seed=2)]


def export_of(state, out: Path) -> None:
    export_gltf(out, state.mesh, state.rig, [])


def test_kill_9_at_random_moments_of_save_autosave_and_export(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Old file intact or new one complete and loadable; no temporary after the next start."""
    monkeypatch.setenv("DUALPOSE_CONFIG_DIR", str(tmp_path / "cfg"))
    work = tmp_path / "work"
    work.mkdir()
    states = big_states()
    refs = []
    for k, s in enumerate(states):
        export_of(s, tmp_path / f"ref{k}.glb")
        refs.append((tmp_path / f"ref{k}.glb").read_bytes())
    script = tmp_path / "child.py"
    script.write_text(KILL_CHILD)
    env = dict(os.environ, DUALPOSE_CONFIG_DIR=str(tmp_path / "cfg"))
    rng = np.random.default_rng(20)
    left_behind = 0
    for _trial in range(6):
        child = subprocess.Popen([sys.executable, str(script), str(REPO), str(work)],
                                 stdout=subprocess.PIPE, text=True, env=env)
        try:
            assert child.stdout.readline().strip() == "ready"
            time.sleep(float(rng.uniform(0.05, 1.2)))
            os.kill(child.pid, signal.SIGKILL)
        finally:
            child.wait(timeout=30)
            child.stdout.close()
        assert child.returncode == -signal.SIGKILL
        left_behind += len(_temporaries(work)) + len(_temporaries(project_io.recovery_path()
                                                                   .parent))
        for path in (work / "proj.dualpose", project_io.recovery_path()):
            if path.exists():  # the first kill may come before the first save ends
                back = load_project(path)
                assert any(states_equal(back, s) for s in states)
        if (work / "out.glb").exists():
            assert (work / "out.glb").read_bytes() in refs
    assert left_behind > 0, "no kill landed in the middle of a write"
    # The next start looks for a recovery file and cleans its folder; opening or saving a
    # project, or exporting, cleans the temporaries of that file.
    project_io.find_recovery()
    assert _temporaries(project_io.recovery_path().parent) == []
    if (work / "proj.dualpose").exists():
        load_project(work / "proj.dualpose")
    export_of(states[0], work / "out.glb")
    assert _temporaries(work) == []


def test_stale_temporaries_of_dead_processes_are_removed_and_live_ones_kept(
        tmp_path: Path) -> None:
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    mine = tmp_path / f".p.dualpose.{os.getpid()}.abcd1234.tmp"
    gone = tmp_path / f".p.dualpose.{dead.pid}.abcd1234.tmp"
    old_style = tmp_path / ".p.dualpose.zz99yy88.tmp"
    young_old_style = tmp_path / ".p.dualpose.qq11ww22.tmp"
    other = tmp_path / f".q.dualpose.{dead.pid}.abcd1234.tmp"
    for p in (mine, gone, old_style, young_old_style, other):
        p.write_bytes(b"x" * 100)
    day_ago = time.time() - atomic.STALE_AGE - 10
    os.utime(old_style, (day_ago, day_ago))
    save_project(tmp_path / "p.dualpose", make_state())
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        [mine.name, young_old_style.name, other.name, "p.dualpose"])


# --------------------------------------------------------------------------- writers

def _mesh_file(tmp_path: Path) -> Path:
    mesh = make_state().mesh
    out = tmp_path / "tube.obj"
    out.write_text("".join(f"v {x:.9g} {y:.9g} {z:.9g}\n" for x, y, z in mesh.vertices)
                   + "".join(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in mesh.faces))
    return out


def _skeleton_cli(out: Path) -> None:
    """``dualpose skeleton MESH -o OUT``; its one-line error raised as a DualPoseError."""
    import contextlib

    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        code = cli_main(["skeleton", str(_MESH[0]), "-o", str(out)])
    if code != 0:
        assert code == 2 and len(err.getvalue().splitlines()) == 1, err.getvalue()
        raise DualPoseError(err.getvalue())


_MESH: list[Path] = []


def _write_png(out: Path) -> None:
    from app.media import PngSequence

    seq = PngSequence(out.parent)
    seq.write(1, np.full((8, 8, 3), 200, dtype=np.uint8))


WRITERS: dict[str, tuple[str, Callable[[Path], None]]] = {
    "project": ("p.dualpose", lambda p: save_project(p, make_state(seed=9))),
    "gltf": ("c.glb", lambda p: export_of(make_state(seed=9), p)),
    "bvh": ("m.bvh", lambda p: write_bvh(p, make_state().rig, Clip(
        "walk", 24.0, np.array([0.0, 1 / 24]), np.tile([0, 0, 0, 1.0], (2, 3, 1)),
        np.zeros((2, 3))))),
    "rignet": ("r.txt", lambda p: write_rignet(p, make_state().rig)),
    "skeleton-cli": ("s.json", _skeleton_cli),
    "png": ("frame_0001.png", _write_png),
}


@pytest.fixture
def fast_skeleton(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """``dualpose skeleton`` on a small mesh, the extraction replaced by a stored skeleton."""
    import app.cli.skeleton

    _MESH[:] = [_mesh_file(tmp_path)]
    monkeypatch.setattr(app.cli.skeleton, "extract_skeleton",
                        lambda mesh, **kw: make_state().skeleton)


def _fd_in(fd: int, folder: Path) -> bool:
    try:
        return os.readlink(f"/proc/self/fd/{fd}").startswith(str(folder))
    except OSError:
        return False


@pytest.mark.parametrize("where", ["write", "fsync"])
@pytest.mark.parametrize("writer", list(WRITERS))
def test_full_disk_keeps_the_previous_file_of_every_writer(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, fast_skeleton: None, writer: str,
        where: str) -> None:
    """ENOSPC from the writer's os.write or os.fsync: a clear error, the old file as it was."""
    name, write = WRITERS[writer]
    folder = tmp_path / "out"
    folder.mkdir()
    target = folder / name
    write(target)  # a first, complete file
    before = target.read_bytes()
    real_write, real_fsync = os.write, os.fsync

    def full_write(fd: int, data: bytes) -> int:
        if _fd_in(fd, folder):
            raise OSError(errno.ENOSPC, "No space left on device")
        return real_write(fd, data)

    def full_fsync(fd: int) -> None:
        if _fd_in(fd, folder):
            raise OSError(errno.ENOSPC, "No space left on device")
        real_fsync(fd)

    monkeypatch.setattr(os, where, full_write if where == "write" else full_fsync)
    with pytest.raises(DualPoseError, match="No space left on device"):
        write(target)
    monkeypatch.undo()
    assert target.read_bytes() == before
    assert _temporaries(folder) == []


@pytest.mark.parametrize("writer", list(WRITERS))
def test_every_writer_keeps_the_old_mode_or_takes_the_umask(
        tmp_path: Path, fast_skeleton: None, writer: str) -> None:
    name, write = WRITERS[writer]
    target = tmp_path / name
    old = os.umask(0o022)
    try:
        write(target)
        assert oct(target.stat().st_mode & 0o777) == oct(0o644)
        target.chmod(0o640)
        write(target)
        assert oct(target.stat().st_mode & 0o777) == oct(0o640)
        os.umask(0o077)
        target.unlink()
        write(target)
        assert oct(target.stat().st_mode & 0o777) == oct(0o600)
    finally:
        os.umask(old)


def _erofs(*_a: object, **_k: object) -> None:
    raise OSError(errno.EROFS, "Read-only file system")


@pytest.fixture
def read_only(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """A folder that refuses every change, as a read-only mount does (EROFS even for removing
    a file that is not there); root ignores permission bits, so this is simulated."""
    import builtins
    import tempfile

    folder = tmp_path / "ro"
    folder.mkdir()
    real_open, real_os_open = builtins.open, os.open
    real_mkstemp, real_unlink, real_replace = tempfile.mkstemp, os.unlink, os.replace

    def inside(p: object) -> bool:
        return isinstance(p, (str, os.PathLike)) and str(Path(p).absolute()).startswith(
            str(folder))

    def ro_open(file: Any, mode: str = "r", *a: Any, **k: Any) -> Any:
        if inside(file) and any(c in mode for c in "wax+"):
            _erofs()
        return real_open(file, mode, *a, **k)

    def ro_os_open(path: Any, flags: int, *a: Any, **k: Any) -> int:
        if inside(path) and flags & (os.O_WRONLY | os.O_RDWR | os.O_CREAT):
            _erofs()
        return real_os_open(path, flags, *a, **k)

    def ro_mkstemp(*a: Any, dir: Any = None, **k: Any) -> tuple[int, str]:
        if inside(dir):
            _erofs()
        return real_mkstemp(*a, dir=dir, **k)

    def ro_unlink(path: Any, *a: Any, **k: Any) -> None:
        if inside(path):
            _erofs()
        return real_unlink(path, *a, **k)

    def ro_replace(src: Any, dst: Any, *a: Any, **k: Any) -> None:
        if inside(dst):
            _erofs()
        return real_replace(src, dst, *a, **k)

    monkeypatch.setattr(builtins, "open", ro_open)
    monkeypatch.setattr(io, "open", ro_open)
    monkeypatch.setattr(os, "open", ro_os_open)
    monkeypatch.setattr(tempfile, "mkstemp", ro_mkstemp)
    monkeypatch.setattr(os, "unlink", ro_unlink)
    monkeypatch.setattr(os, "remove", ro_unlink)
    monkeypatch.setattr(os, "replace", ro_replace)
    return folder


@pytest.mark.parametrize("writer", list(WRITERS))
def test_a_read_only_folder_is_a_clean_error_for_every_writer(
        read_only: Path, fast_skeleton: None, writer: str) -> None:
    name, write = WRITERS[writer]
    with pytest.raises(DualPoseError, match="Read-only file system") as info:
        write(read_only / name)
    assert info.value.__context__ is None or not isinstance(info.value.__context__, OSError) \
        or info.value.__suppress_context__
    assert list(read_only.iterdir()) == []


#: the user a root test run drops to in a child process, so that permission bits apply to it
NOBODY = 65534


def _write_as_nobody(write: Callable[[], None]) -> str:
    """Run ``write`` in a forked child as the unprivileged user: root writes through permission
    bits, so a test run as root (CI) checks the locked folder with the rights of a user."""
    r, w = os.pipe()
    pid = os.fork()
    if pid == 0:  # the child: drop the rights, write, say what happened, leave at once
        try:
            os.close(r)
            os.setgroups([])
            os.setgid(NOBODY)
            os.setuid(NOBODY)
            try:
                write()
                outcome = "wrote"
            except DualPoseError as exc:
                outcome = f"error: {exc}"
            except BaseException as exc:  # reported to the parent, which fails the test
                outcome = f"escaped: {exc!r}"
            os.write(w, outcome.encode())
        finally:
            os._exit(0)
    os.close(w)
    chunks = []
    while chunk := os.read(r, 65536):
        chunks.append(chunk)
    os.close(r)
    os.waitpid(pid, 0)
    return b"".join(chunks).decode()


@pytest.mark.parametrize("writer", list(WRITERS))
def test_a_folder_without_write_permission_is_a_clean_error(
        fast_skeleton: None, writer: str) -> None:
    name, write = WRITERS[writer]
    # a folder every user can enter and read (the mesh the skeleton writer reads lies there),
    # holding the locked one
    base = Path(tempfile.mkdtemp(prefix="dualpose-locked-"))
    try:
        base.chmod(0o755)
        _MESH[:] = [_mesh_file(base)]
        folder = base / "locked"
        folder.mkdir()
        folder.chmod(0o555)
        if os.geteuid() == 0:
            # one write where it may: what the writer imports lazily is loaded before the
            # child drops the rights it may need to read the installation
            (base / "warm").mkdir()
            write(base / "warm" / name)
            outcome = _write_as_nobody(lambda: write(folder / name))
        else:
            try:
                write(folder / name)
                outcome = "wrote"
            except DualPoseError as exc:
                outcome = f"error: {exc}"
        assert outcome.startswith("error: ") and "ermission denied" in outcome, outcome
        assert list(folder.iterdir()) == []
    finally:
        shutil.rmtree(base, ignore_errors=True)


# --------------------------------------------------------------------------- -o checked first

def _never(*_a: object, **_k: object) -> None:
    raise AssertionError("the work started before the output was checked")


@pytest.mark.parametrize("command", ["skeleton", "rig", "export", "export-rig-txt", "render"])
def test_every_output_is_checked_before_the_work(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture,
        command: str) -> None:
    import app.cli.export
    import app.cli.render
    import app.cli.rig
    import app.cli.skeleton

    mesh = _mesh_file(tmp_path)
    project = save_project(tmp_path / "p.dualpose", make_state())
    for mod, attr in ((app.cli.skeleton, "extract_skeleton"), (app.cli.rig, "_rig_for"),
                      (app.cli.export, "auto_rig"), (app.cli.export, "load_mesh"),
                      (app.cli.rig, "load_mesh"), (app.cli.skeleton, "load_mesh"),
                      (app.cli.render, "prepare_state"), (app.cli.render, "FrameRenderer")):
        monkeypatch.setattr(mod, attr, _never)
    missing = tmp_path / "no" / "such"
    args = {
        "skeleton": ["skeleton", str(mesh), "-o", str(missing / "s.json")],
        "export-rig-txt": ["skeleton", str(mesh), "-o", str(tmp_path / "s.json"),
                           "--rig-txt", str(missing / "r.txt")],
        "rig": ["rig", str(mesh), "-o", str(missing / "r.txt")],
        "export": ["export", str(mesh), "-o", str(missing / "c.glb")],
        "render": ["render", str(project), "-o", str(mesh / "frames")],  # under a file
    }[command]
    assert cli_main(args) == 2
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1 and "error" in err, err
    assert "does not exist" in err or "Not a directory" in err or "not a folder" in err, err


def test_png_frames_into_a_read_only_folder_leave_one_clean_error(read_only: Path) -> None:
    """The cleanup after a refused frame does not raise a second error."""
    from app.media import PngSequence

    seq = PngSequence(read_only)
    with pytest.raises(DualPoseError, match=r"frame_0003\.png.*Read-only") as info:
        seq.write(3, np.zeros((4, 4, 3), dtype=np.uint8))
    assert info.value.__context__ is None or info.value.__suppress_context__
    seq.abort()


def test_recovery_in_a_read_only_config_folder_is_a_clean_error(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, read_only: Path) -> None:
    monkeypatch.setenv("DUALPOSE_CONFIG_DIR", str(read_only))
    with pytest.raises(DualPoseError, match="Read-only file system"):
        save_recovery(make_state())


# --------------------------------------------------------------------------- recovery file

def test_a_truncated_recovery_file_is_reported_once_and_kept_aside(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("DUALPOSE_CONFIG_DIR", str(tmp_path / "cfg"))
    rec = save_recovery(make_state())
    data = rec.read_bytes()
    rec.write_bytes(data[: len(data) // 2])
    with pytest.raises(project_io.ProjectError, match=r"recovery.*kept as .*autosave\.damaged"):
        project_io.find_recovery()
    assert project_io.find_recovery() is None  # told once
    (aside,) = rec.parent.glob("autosave.damaged-*.dualpose")
    assert aside.read_bytes() == data[: len(data) // 2] and not rec.exists()


def test_a_recovery_file_that_fails_to_load_is_set_aside(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("DUALPOSE_CONFIG_DIR", str(tmp_path / "cfg"))
    rec = save_recovery(make_state())
    assert project_io.find_recovery() is not None
    aside = project_io.set_aside_recovery()
    assert aside is not None and aside.is_file() and not rec.exists()
    assert aside.name.startswith("autosave.damaged-") and project_io.find_recovery() is None
    rec2 = save_recovery(make_state())
    aside2 = project_io.set_aside_recovery()
    assert aside2 != aside and aside.is_file() and aside2.is_file() and not rec2.exists()


def test_a_video_on_a_full_disk_keeps_the_old_file_and_its_mode(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """ffmpeg writes the temporary itself; the disk filling at the final fsync still leaves
    the previous video and its mode, and no temporary."""
    from app.media import VideoFile

    path = tmp_path / "walk.mp4"
    path.write_bytes(b"the previous render")
    path.chmod(0o640)
    real_fsync = os.fsync

    def full(fd: int) -> None:
        if _fd_in(fd, tmp_path):
            raise OSError(errno.ENOSPC, "No space left on device")
        real_fsync(fd)

    sink = VideoFile(path, fps=24)
    sink.write(1, np.full((16, 16, 3), 90, dtype=np.uint8))
    monkeypatch.setattr(os, "fsync", full)
    with pytest.raises(DualPoseError, match="No space left on device"):
        sink.close()
    monkeypatch.undo()
    assert path.read_bytes() == b"the previous render"
    assert [p.name for p in tmp_path.iterdir()] == ["walk.mp4"]
    sink = VideoFile(path, fps=24)
    sink.write(1, np.full((16, 16, 3), 90, dtype=np.uint8))
    assert sink.close() == [path]
    assert path.stat().st_size > 100 and oct(path.stat().st_mode & 0o777) == oct(0o640)
