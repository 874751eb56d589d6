"""Writing a file so that a crash, a full disk or an error never leaves it half-written.

Every exporter (glTF, BVH) and the project files write through :func:`atomic_file`: the data go
to a hidden temporary file beside the target, which is flushed to disk and renamed over the
target only when all of it is there.  Until then the previous file, if any, stays as it was.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import BinaryIO

from geometry.errors import DualPoseError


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
        The temporary file, open for writing.
    """
    path = Path(path)
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    except OSError as exc:
        raise error(f"cannot {verb} {path}: {exc.strerror or exc}{hint}") from None
    try:
        with os.fdopen(fd, "wb") as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except OSError as exc:
        Path(tmp).unlink(missing_ok=True)
        raise error(f"cannot {verb} {path}: {exc.strerror or exc}{hint}") from None
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
