"""What the mesh format readers share: the error they raise, text checks, tokens and fans.

The readers of :mod:`geometry.io.obj`, :mod:`geometry.io.off`, :mod:`geometry.io.stl` and
:mod:`geometry.io.ply` parse without a Python loop per record: text is checked for binary bytes,
normalized (line ends, blanks, comments), split into lines and tokens with numpy, and numbers
are parsed in C.  They raise :class:`MeshParseError`, which :func:`geometry.io.meshio.load_mesh`
turns into a :class:`geometry.errors.MeshReadError` naming the file.
"""

from __future__ import annotations

import re
import warnings
from collections.abc import Callable
from typing import Any

import numpy as np

from geometry.types import FloatArray, IntArray

#: The end of most messages: what the user can do about a damaged file.
FIX_HINT = "export the mesh again or open a different file"


class MeshParseError(Exception):
    """A problem found while parsing; :func:`geometry.io.meshio.load_mesh` adds the file name."""


def first_control_byte(buf: np.ndarray) -> int:
    """Index of the first byte that never occurs in a text file, or -1."""
    ctrl = ((buf < 32) & (buf != 9) & (buf != 10) & (buf != 11) & (buf != 12) & (buf != 13)) | (
        buf == 127
    )
    hits = np.flatnonzero(ctrl)
    return int(hits[0]) if hits.size else -1


def check_text(data: bytes, fmt: str) -> None:
    """Raise :class:`MeshParseError` when ``data`` holds a byte that never occurs in a text file."""
    pos = first_control_byte(np.frombuffer(data, dtype=np.uint8))
    if pos >= 0:
        line = data.count(b"\n", 0, pos) + 1
        raise MeshParseError(
            f"binary data at byte {pos} (line {line}): this is not a text {fmt} file "
            f"(damaged or not a mesh); {FIX_HINT}"
        )


def normalize_text(data: bytes, fmt: str) -> bytes:
    """Unix line ends, spaces for tabs, comments removed, leading blanks stripped, final newline.

    Raises :class:`MeshParseError` for binary data.
    """
    check_text(data, fmt)
    text = data.replace(b"\r\n", b"\n").replace(b"\r", b"\n")
    text = text.translate(_BLANKS)
    text = re.sub(rb"#[^\n]*", b"", text)
    text = re.sub(rb"(?m)^ +", b"", text)
    if not text.endswith(b"\n"):
        text += b"\n"
    return text


_BLANKS = bytes.maketrans(b"\t\x0b\x0c", b"   ")


def last_line_if_cut(data: bytes) -> str | None:
    """The last line when the file does not end with a line break (a sign of truncation)."""
    if data.endswith((b"\n", b"\r")):
        return None
    tail = data[data.rfind(b"\n") + 1 :].strip()
    if not tail or tail.startswith(b"#"):
        return None
    return tail[:60].decode("utf-8", "replace")


def line_bounds(buf: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Start and end (index of the ``\\n``) of each line of a buffer ending with ``\\n``."""
    ends = np.flatnonzero(buf == 10)
    starts = np.empty_like(ends)
    starts[0] = 0
    starts[1:] = ends[:-1] + 1
    return starts, ends


def token_counts(buf: np.ndarray, n_lines: int) -> np.ndarray:
    """Number of whitespace-separated tokens on each line of ``buf`` (lines end in ``\\n``)."""
    ws = (buf == 32) | (buf == 10)
    start = ~ws
    start[1:] &= ws[:-1]
    nl = buf == 10
    line_of = np.cumsum(nl) - nl
    return np.bincount(line_of[start], minlength=n_lines)[:n_lines]


def tokens(buf: np.ndarray, n_lines: int) -> tuple[list[bytes], np.ndarray]:
    """Whitespace tokens of ``buf`` (lines ending in ``\\n``) and the token count of each line."""
    return buf.tobytes().split(), token_counts(buf, n_lines)


def numbers(text: bytes, dtype: type, expected: int, what: str, where: Any) -> np.ndarray:
    """All whitespace-separated numbers of ``text`` (``expected`` of them), parsed in C.

    ``np.fromstring`` is several times faster than converting a token list; on any mismatch the
    token list is parsed instead, which names the first bad token.
    """
    if expected == 0:
        return np.zeros(0, dtype=dtype)
    try:
        # numpy < 2.3 only warns (DeprecationWarning) where it stops at a bad token.
        with warnings.catch_warnings():
            warnings.simplefilter("error", DeprecationWarning)
            out = np.fromstring(text, dtype=dtype, sep=" ")
        if out.size == expected:
            return out
    except (ValueError, DeprecationWarning):
        pass
    tokens = text.split()
    return to_float(tokens, what, where) if dtype is np.float64 else to_int(tokens, what, where)


def _to_array(tokens: list[bytes], dtype: type, where: Any, parse: Callable[[bytes], object],
              expected: str) -> np.ndarray:
    """``tokens`` as an array of ``dtype``; the first token ``parse`` refuses is named (at
    ``where(i)``) as not being ``expected``."""
    try:
        return np.array(tokens).astype(dtype)
    except (ValueError, OverflowError):
        for i, t in enumerate(tokens):
            try:
                parse(t)
            except ValueError:
                raise MeshParseError(
                    f"{where(i)}: '{t[:30].decode('utf-8', 'replace')}' is not a "
                    f"{expected}; the file is damaged or not a mesh"
                ) from None
        raise


def _index(token: bytes) -> int:
    v = int(token)
    if abs(v) >= 2**62:
        raise ValueError
    return v


def to_float(tokens: list[bytes], what: str, where: Any) -> FloatArray:
    return _to_array(tokens, np.float64, where, float, f"number ({what})")


def to_int(tokens: list[bytes], what: str, where: Any) -> IntArray:
    return _to_array(tokens, np.int64, where, _index, f"valid {what}")


def fan(flat: IntArray, first: IntArray, k: IntArray) -> IntArray:
    """Fan triangulation of polygons ``flat[first[p] : first[p] + k[p]]`` (all ``k >= 3``)."""
    if k.size and (k == 3).all():
        return flat.reshape(-1, 3)
    n_tri = k - 2
    poly = np.repeat(np.arange(k.size), n_tri)
    j = np.arange(poly.size) - np.repeat(np.cumsum(n_tri) - n_tri, n_tri)
    s = first[poly]
    return np.stack([flat[s], flat[s + j + 1], flat[s + j + 2]], axis=1)
