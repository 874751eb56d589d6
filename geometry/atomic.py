"""Writing a file so that a crash, a full disk or an error never leaves it half-written.

Every file DualPose writes (glTF, BVH, RigNet text, skeleton JSON, PNG frames, videos, projects
and the autosave) goes through :func:`atomic_file` or :func:`atomic_path`: the data go to a hidden
temporary file beside the target, ``.NAME.PID.XXXXXXXX.tmp``, which is flushed to disk and renamed
over the target only when all of it is there.  Until then the previous file, if any, stays as it
was.  The new file takes the previous file's permission bits, or for a new file the ones the
umask gives (as ``open`` would), not the private mode of the temporary.

A process killed mid-write (``kill -9``, a power cut) leaves its temporary behind;
:func:`remove_stale_temporaries` deletes those of a process that no longer runs (the pid is in
the name), or older than :data:`STALE_AGE` seconds, and every write calls it for its target.

The data reach the disk through :func:`os.write` and :func:`os.fsync` (looked up at each call),
which is where a full disk shows; the fault tests replace them to simulate one.
"""

from __future__ import annotations

import contextlib
import io
import os
import re
import stat
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import BinaryIO

from geometry.errors import DualPoseError

#: a temporary whose pid cannot be told to be dead (a foreign name, another machine's pid that
#: happens to run here) is removed once it is this old: no save takes a day
STALE_AGE = 24 * 3600.0
_TMP = re.compile(r"\.(?P<name>.+)\.(?P<pid>\d+)\.[^.]+\.tmp(?:\.\w+)?")
_OLD_TMP = re.compile(r"\.(?P<name>.+)\.[^.]+\.tmp")  # written before the pid was in the name


class _Raw(io.RawIOBase):
    """The temporary file's descriptor; every byte goes through :func:`os.write`."""

    def __init__(self, fd: int) -> None:
        self.fd = fd

    def writable(self) -> bool:
        return True

    def seekable(self) -> bool:
        return True

    def readable(self) -> bool:
        return False

    def write(self, b: bytes | bytearray | memoryview) -> int:  # type: ignore[override]
        return os.write(self.fd, b)

    def seek(self, offset: int, whence: int = os.SEEK_SET) -> int:
        return os.lseek(self.fd, offset, whence)

    def tell(self) -> int:
        return os.lseek(self.fd, 0, os.SEEK_CUR)

    def truncate(self, size: int | None = None) -> int:
        size = self.tell() if size is None else size
        os.ftruncate(self.fd, size)
        return size

    def fileno(self) -> int:
        return self.fd

    def close(self) -> None:
        if not self.closed:
            try:
                os.close(self.fd)
            finally:
                super().close()


def current_umask() -> int:
    """The process's umask, read without changing it where the system allows (Linux)."""
    try:
        with open("/proc/self/status", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _target_mode(path: Path) -> int:
    try:
        return stat.S_IMODE(path.stat().st_mode)
    except OSError:
        return 0o666 & ~current_umask()


def _remove_quietly(path: str | Path) -> None:
    # The cleanup of a failed write must not fail again (a read-only folder refuses even the
    # removal of a file that is not there).
    with contextlib.suppress(OSError):
        os.unlink(path)


def _pid_alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OSError):
        return True  # another user's process, or cannot tell
    return True


def remove_stale_temporaries(folder: str | Path, name: str | None = None) -> list[Path]:
    """Delete the temporaries that killed writes left in ``folder`` (of target ``name`` only).

    A temporary of a process that no longer runs is removed at once; one without a pid in its
    name, or of a live pid, once it is :data:`STALE_AGE` seconds old (a pid may be reused).
    Errors are ignored: this is housekeeping.

    Returns
    -------
    list of Path
        The files removed.
    """
    folder = Path(folder)
    pattern = f".{name}.*.tmp*" if name is not None else ".*.tmp*"
    removed = []
    try:
        candidates = list(folder.glob(pattern))
    except OSError:
        return []
    now = time.time()
    for p in candidates:
        m = _TMP.fullmatch(p.name)
        if m is None and _OLD_TMP.fullmatch(p.name) is None:
            continue
        if name is not None and (m.group("name") if m else p.name[1:].rsplit(".", 2)[0]) != name:
            continue
        try:
            st = p.lstat()
        except OSError:
            continue
        if not stat.S_ISREG(st.st_mode):
            continue
        dead = m is not None and not _pid_alive(int(m.group("pid")))
        if dead or now - st.st_mtime > STALE_AGE:
            try:
                p.unlink()
            except OSError:
                continue
            removed.append(p)
    return removed


def _fail(error: type[DualPoseError], verb: str, path: Path, exc: OSError,
          hint: str) -> DualPoseError:
    return error(f"cannot {verb} {path}: {exc.strerror or exc}{hint}")


def check_writable(path: str | Path, *, error: type[DualPoseError] = DualPoseError,
                   what: str = "the output") -> Path:
    """Raise ``error`` unless a file can be written at ``path`` (checked before long work).

    The folder must exist and take a new file (see :func:`check_folder_writable`), and ``path``
    must not be a folder.
    """
    path = Path(path)
    if not path.parent.is_dir():
        raise error(f"cannot write {what} {path}: the folder {path.parent} does not exist")
    if path.is_dir():
        raise error(f"cannot write {what} {path}: it is a folder")
    check_folder_writable(path.parent, error=error, what=f"{what} {path}")
    return path


def check_folder_writable(folder: str | Path, *, error: type[DualPoseError] = DualPoseError,
                          what: str = "into the folder") -> None:
    """Raise ``error`` unless ``folder`` takes a new file: tried with a temporary, which also
    catches a read-only disk and what the permission bits alone would allow to root."""
    folder = Path(folder)
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".probe.{os.getpid()}.", suffix=".tmp", dir=folder)
    except OSError as exc:
        raise error(f"cannot write {what}: {exc.strerror or exc}") from None
    os.close(fd)
    _remove_quietly(tmp)


def _temporary(path: Path, error: type[DualPoseError], verb: str, hint: str) -> tuple[int, str]:
    remove_stale_temporaries(path.parent, path.name)
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.{os.getpid()}.", suffix=".tmp",
                                   dir=path.parent)
    except OSError as exc:
        raise _fail(error, verb, path, exc, hint) from None
    try:
        os.fchmod(fd, _target_mode(path))
    except OSError:
        pass  # a file system without modes (FAT): the file keeps what it got
    return fd, tmp


def _fsync_dir(folder: Path) -> None:
    # Makes the rename itself durable on POSIX; Windows cannot open folders.
    if os.name != "posix":
        return
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


@contextmanager
def atomic_file(
    path: str | Path,
    *,
    error: type[DualPoseError] = DualPoseError,
    verb: str = "write",
    hint: str = "",
) -> Iterator[BinaryIO]:
    """An open binary file that becomes ``path`` when the ``with`` block ends without error.

    Parameters
    ----------
    path : str or Path
        The target; its folder must exist.
    error : type of DualPoseError
        Raised (``"cannot <verb> <path>: <reason><hint>"``) when the disk refuses the write;
        the temporary file is removed and ``path`` is left as it was.
    verb, hint : str
        Wording of that message.

    Yields
    ------
    BinaryIO
        The temporary file, open for writing (and seeking).
    """
    path = Path(path)
    fd, tmp = _temporary(path, error, verb, hint)
    try:
        with io.BufferedWriter(_Raw(fd), buffer_size=1 << 20) as fh:
            yield fh  # type: ignore[misc]
            fh.flush()
            os.fsync(fd)
        os.replace(tmp, path)
    except OSError as exc:
        _remove_quietly(tmp)
        raise _fail(error, verb, path, exc, hint) from None
    except BaseException:
        _remove_quietly(tmp)
        raise
    _fsync_dir(path.parent)


@contextmanager
def atomic_path(
    path: str | Path,
    *,
    error: type[DualPoseError] = DualPoseError,
    verb: str = "write",
    hint: str = "",
    suffix: str = "",
) -> Iterator[Path]:
    """Like :func:`atomic_file`, for a writer that wants a file name (ffmpeg, an image library).

    The yielded temporary exists (empty); the writer fills it under that name before the block
    ends.  ``suffix`` is added after ``.tmp`` for a writer that picks the format by the name.
    """
    path = Path(path)
    fd, tmp = _temporary(path, error, verb, hint)
    os.close(fd)
    final_tmp = tmp
    try:
        if suffix:
            final_tmp = tmp + suffix
            os.replace(tmp, final_tmp)
        yield Path(final_tmp)
        fd = os.open(final_tmp, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(final_tmp, path)
    except OSError as exc:
        _remove_quietly(final_tmp)
        _remove_quietly(tmp)
        raise _fail(error, verb, path, exc, hint) from None
    except BaseException:
        _remove_quietly(final_tmp)
        _remove_quietly(tmp)
        raise
    _fsync_dir(path.parent)


def write_atomic(path: str | Path, data: bytes | str, *,
                 error: type[DualPoseError] = DualPoseError, verb: str = "write",
                 hint: str = "") -> Path:
    """Write ``data`` (text as UTF-8) to ``path`` through :func:`atomic_file`."""
    with atomic_file(path, error=error, verb=verb, hint=hint) as fh:
        fh.write(data.encode("utf-8") if isinstance(data, str) else data)
    return Path(path)
