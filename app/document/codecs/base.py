"""What every project codec shares: the array writer and reader, the field checks, the errors.

A codec (:class:`Codec`) turns one :class:`~app.document.document.DocumentState` field into its
manifest entry (JSON) plus ``.npy`` arrays, and back.  The reader takes nothing on trust: each
array's declared size is checked against the shape its codec allows before a byte is read
(through the container's bounded member read, ``app/document/project_io.py``), its ``.npy``
header against the manifest, and each JSON value by one of the checks below, whose messages
name the field.
"""

from __future__ import annotations

import io
import logging
import math
import zipfile
import zlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from app.document.document import DocumentState
from geometry.errors import DualPoseError

logger = logging.getLogger(__name__)

#: The limits of the codecs (MAX_...) are ones no real project reaches; they bound what a hostile
#: file can make the reader, render and export allocate or compute.
#: coordinates (vertices, joints, camera, lengths) lie within this distance of the origin: far
#: beyond any character in any unit (the float32 buffers of rendering and glTF export lose its
#: shape long before)
MAX_COORDINATE = 1e9
#: an .npy header is at most this long (numpy's header readers refuse longer ones)
NPY_HEADER_MAX = 10_000 + 16
#: what reading a zip member may raise besides ``KeyError`` (missing) and ``ValueError``
READ_ERRORS = (ValueError, OSError, EOFError, zipfile.BadZipFile, zlib.error)
_KIND = {"f": "float", "i": "integer"}


class ProjectError(DualPoseError):
    """A project file could not be read or written."""


class Writer:
    """Writes a project's arrays as ``arrays/<name>.npy`` members and records their metadata."""

    def __init__(self, zf: zipfile.ZipFile) -> None:
        self.zf = zf
        self.arrays: dict[str, dict[str, Any]] = {}

    def array(self, name: str, a: np.ndarray) -> str:
        """Store ``a``; returns ``name``, the manifest's reference to it."""
        a = np.ascontiguousarray(a)
        if a.dtype == object:
            raise ProjectError(f"internal: array {name} is not numeric")
        buf = io.BytesIO()
        np.save(buf, a, allow_pickle=False)
        member = f"arrays/{name}.npy"
        # Large arrays barely compress; storing them keeps saves fast.
        method = zipfile.ZIP_STORED if a.nbytes > 4_000_000 else zipfile.ZIP_DEFLATED
        self.zf.writestr(member, buf.getvalue(), compress_type=method)
        self.arrays[name] = {"dtype": a.dtype.str, "shape": list(a.shape)}
        return name


class Reader:
    """Reads a project's arrays, each checked against what its codec allows.

    ``read(member, limit)`` is the container's bounded read of one zip member (``KeyError``
    when missing, ``ValueError`` when refused); ``meta`` the manifest's ``arrays`` record.
    """

    def __init__(self, read: Callable[[str, int], bytes], meta: Any, name: str) -> None:
        self.read = read
        self.name = name
        self.meta = meta if isinstance(meta, dict) else {}

    def fail(self, msg: str) -> ProjectError:
        return ProjectError(f"{self.name} is damaged or was edited by hand: {msg}")

    def array(self, ref: Any, what: str, dtype: str, shape: tuple[int | None, ...],
              limit: int) -> np.ndarray:
        """The array ``ref``: ``dtype`` kind ("f", "i"), ``shape`` (None: any length up to
        ``limit``).  Its size is checked against the manifest before a byte is read, and the
        ``.npy`` header against the data (numpy's own header reader, not ``np.load``)."""
        declared, dt = self._declared(ref, what, dtype, shape, limit)
        try:
            raw = self.read(f"arrays/{ref}.npy", math.prod(declared) * dt.itemsize
                            + NPY_HEADER_MAX)
            a = _npy(raw, declared, dt)
        except KeyError:
            raise self.fail(f"{what}: the array file is missing") from None
        except READ_ERRORS as exc:
            raise self.fail(f"{what}: the array cannot be read ({exc})") from None
        if dtype == "f" and not np.all(np.isfinite(a)):
            raise self.fail(f"{what}: holds NaN or infinite values")
        return a.astype(np.float64 if dtype == "f" else np.int64, copy=False)

    def _declared(self, ref: Any, what: str, dtype: str, shape: tuple[int | None, ...],
                  limit: int) -> tuple[tuple[int, ...], np.dtype]:
        """The manifest's shape and dtype of ``ref``, which must fit ``dtype`` and ``shape``."""
        info = self.meta.get(ref) if isinstance(ref, str) else None
        if not isinstance(info, dict):
            raise self.fail(f"{what}: no array recorded")
        declared = info.get("shape")
        try:
            dt = np.dtype(info.get("dtype"))
        except (TypeError, ValueError):
            dt = None
        if (dt is None or dt.kind != dtype or dt.itemsize > 8 or not isinstance(declared, list)
                or len(declared) != len(shape) or not all(_is_int(s) and s >= 0
                                                          for s in declared)):
            raise self.fail(f"{what}: expected a {len(shape)}-d {_KIND[dtype]} array")
        for want, got in zip(shape, declared):
            if got != want if want is not None else got > limit:
                raise self.fail(f"{what}: shape {tuple(declared)} does not fit (expected "
                                f"{_shape_text(shape, limit)})")
        return tuple(declared), dt


def _shape_text(shape: tuple[int | None, ...], limit: int) -> str:
    return "(" + ", ".join(f"up to {limit}" if s is None else str(s) for s in shape) + ")"


def _npy(raw: bytes, shape: tuple[int, ...], dt: np.dtype) -> np.ndarray:
    """An array from ``.npy`` bytes whose header must say ``shape`` and ``dt`` (the manifest's)
    and whose data must be exactly that long; no pickle, no allocation from the header."""
    bio = io.BytesIO(raw)
    version = np.lib.format.read_magic(bio)
    if version == (1, 0):
        got_shape, fortran, got_dt = np.lib.format.read_array_header_1_0(bio)
    elif version == (2, 0):
        got_shape, fortran, got_dt = np.lib.format.read_array_header_2_0(bio)
    else:
        raise ValueError(f"unsupported .npy version {version}")
    if got_dt.hasobject or got_dt.kind != dt.kind or got_dt.itemsize != dt.itemsize:
        raise ValueError(f"its data are {got_dt}, not the manifest's {_KIND.get(dt.kind)} "
                         f"({dt})")
    if tuple(got_shape) != shape:
        raise ValueError(f"its header says shape {tuple(got_shape)}, the manifest {shape}")
    if fortran and len(shape) > 1:
        raise ValueError("it is in Fortran order (DualPose writes C order)")
    count = math.prod(shape)
    if len(raw) - bio.tell() != count * got_dt.itemsize:
        raise ValueError(f"it holds {len(raw) - bio.tell()} bytes of data for shape {shape}")
    return np.frombuffer(raw, dtype=got_dt, count=count, offset=bio.tell()).reshape(shape)


@dataclass(frozen=True)
class Codec:
    """How one :class:`~app.document.document.DocumentState` field is stored.

    ``encode(value, writer)`` gives the field's manifest entry (JSON-ready; arrays through
    :meth:`Writer.array`).  ``decode(reader, entry, loaded)`` checks the entry and gives the
    value; ``loaded`` holds the fields decoded before it (in the order of
    ``app.document.codecs.CODECS``), e.g. the mesh whose vertex count a rig's weights must fit.
    ``absent()`` is the entry read for a file without it (a version before the field; None
    when not given: it reads as null).  An ``optional`` field's entry is left out of the
    manifest when it encodes to None (a field newer than the files before it: a project that
    does not use it is written as before).
    """

    field: str
    encode: Callable[[Any, Writer], Any]
    decode: Callable[[Reader, Any, DocumentState], Any]
    absent: Callable[[], Any] | None = None
    optional: bool = False


# -- field checks: one helper per kind of value; each names the field in its message


def _is_int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def obj(r: Reader, d: Any, what: str) -> dict:
    if not isinstance(d, dict):
        raise r.fail(f"'{what}' must be an object")
    return d


def number(r: Reader, v: Any, what: str, *, integer: bool = False) -> float | int:
    ok = isinstance(v, int) if integer else isinstance(v, (int, float))
    if isinstance(v, bool) or not ok or not math.isfinite(v):
        raise r.fail(f"'{what}' must be a{'n integer' if integer else ' finite number'}")
    return v


Check = Callable[[Reader, Any, str], Any]


def integer(lo: int, hi: int) -> Check:
    """An integer in ``lo..hi``."""
    def check(r: Reader, v: Any, what: str) -> int:
        v = number(r, v, what, integer=True)
        if not lo <= v <= hi:
            raise r.fail(f"'{what}' must lie in {lo}..{hi}, got {v}")
        return int(v)
    return check


def real(lo: float, hi: float, *, open_low: bool = False) -> Check:
    """A finite number in ``[lo, hi]`` (``(lo, hi]`` with ``open_low``)."""
    def check(r: Reader, v: Any, what: str) -> float:
        v = float(number(r, v, what))
        if not (lo < v if open_low else lo <= v) or v > hi:
            raise r.fail(f"'{what}' must lie in {'(' if open_low else '['}{lo:g}, {hi:g}], "
                         f"got {v:g}")
        return v
    return check


def choice(names: Any) -> Check:
    """One of ``names``."""
    def check(r: Reader, v: Any, what: str) -> str:
        if not isinstance(v, str) or v not in names:
            raise r.fail(f"'{what}' must be one of {', '.join(names)}, got {v!r:.40}")
        return v
    return check


def boolean(r: Reader, v: Any, what: str) -> bool:
    if not isinstance(v, bool):
        raise r.fail(f"'{what}' must be true or false")
    return v


def text(r: Reader, v: Any, what: str) -> str:
    if not isinstance(v, str):
        raise r.fail(f"'{what}' must be a string")
    return v


def vec3(r: Reader, v: Any, what: str) -> np.ndarray:
    """Three finite numbers within :data:`MAX_COORDINATE`."""
    if not isinstance(v, list) or len(v) != 3:
        raise r.fail(f"'{what}' must be three numbers")
    a = np.array([number(r, x, what) for x in v], dtype=np.float64)
    if np.any(np.abs(a) > MAX_COORDINATE):
        raise r.fail(f"'{what}' lies beyond {MAX_COORDINATE:g} from the origin")
    return a


def settings(r: Reader, d: Any, cls: type, what: str, checks: dict[str, Check]) -> Any:
    """A settings dataclass ``cls`` from the object ``d``, each field checked by ``checks``; a
    field missing from the file (written before the field existed) keeps its default."""
    d = obj(r, d, what)
    kwargs = {name: check(r, d[name], f"{what}.{name}") for name, check in checks.items()
              if name in d}
    unknown = set(d) - set(checks)
    if unknown:
        logger.warning("project: unknown %s settings ignored: %s", what, sorted(unknown))
    return cls(**kwargs)
