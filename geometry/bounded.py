"""Reading a whole file in memory bounded by what its format can need.

Readers that take a file whole (BVH and RigNet text, glTF JSON and binary, skeleton JSON) go
through :func:`read_bounded`: a path that is not a regular file (a named pipe, a device, a folder)
is refused by what it is, and a file larger than its format's limit is refused from its size,
before a byte is read; the read itself stops one byte past the limit, so a file that grows while
it is read cannot take more.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

from geometry.errors import DualPoseError

#: text formats (BVH motion, RigNet rigs, glTF and skeleton JSON): far above a real file (the
#: largest BVH shared with the tests is 0.8 MB; a rig of a million weighted vertices is ~60 MB)
MAX_TEXT_BYTES = 256 * 1024**2
#: binary formats (GLB, glTF buffers)
MAX_BINARY_BYTES = 1024**3


def file_kind(mode: int) -> str | None:
    """What a path that is not a regular file is, for a message (None: a regular file)."""
    for test, what in ((stat.S_ISFIFO, "a named pipe (FIFO)"), (stat.S_ISSOCK, "a socket"),
                       (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
                       (stat.S_ISDIR, "a folder")):
        if test(mode):
            return what
    return None if stat.S_ISREG(mode) else "not a regular file"


def size_text(n: int) -> str:
    """``n`` bytes as MB or GB, for a message."""
    return f"{n / 1024**3:.1f} GB" if n >= 1024**3 else f"{n / 1024**2:.0f} MB"


def stat_regular(path: Path, *, what: str, error: type[DualPoseError],
                 name: str | None = None) -> os.stat_result:
    """``path``'s status, refused (``error``) when it is missing or not a regular file.

    ``name`` is how messages call the file (default: its name); ``what`` its kind.
    """
    name = path.name if name is None else name
    try:
        st = path.stat()
    except FileNotFoundError:
        raise error(f"{name}: no such file; check the path") from None
    except OSError as exc:
        raise error(f"{name}: cannot read the {what} ({exc.strerror or exc})") from None
    other = file_kind(st.st_mode)
    if other is not None:
        raise error(f"{name}: is {other}, not a {what}; open a {what}")
    return st


def read_bounded(path: str | Path, *, limit: int, what: str,
                 error: type[DualPoseError] = DualPoseError) -> bytes:
    """The bytes of ``path``, refused when it is not a regular file or is over ``limit`` bytes.

    Parameters
    ----------
    path : str or Path
    limit : int
        The largest size the format can need, in bytes.
    what : str
        The file's kind for the messages ("BVH file", "rig file", …).
    error : type of DualPoseError
        The reader's own error type, raised with a message naming the file.

    Returns
    -------
    bytes
    """
    path = Path(path)
    st = stat_regular(path, what=what, error=error)
    if st.st_size > limit:
        raise error(f"{path.name}: is {size_text(st.st_size)}, more than a {what} can need "
                    f"({size_text(limit)}); the file is damaged or not a {what}")
    try:
        with path.open("rb") as fh:
            data = fh.read(limit + 1)
    except OSError as exc:
        raise error(f"{path.name}: cannot read the {what} ({exc.strerror or exc})") from None
    if len(data) > limit:
        raise error(f"{path.name}: grew past {size_text(limit)} while it was read; read it "
                    "again once it is complete")
    return data
