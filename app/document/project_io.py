"""Project files (``.dualpose``): the whole :class:`DocumentState` in a versioned zip, no pickle.

Layout: ``manifest.json`` (format name, version, every scalar and string field) plus one ``.npy``
file per array (``np.save``; read back through numpy's ``.npy`` header readers, no pickle).
Each stored field of the state has its codec in ``app/document/codecs/`` (its manifest entry
and arrays, and the checks of both); this module is the container: the zip, the manifest, the
bounded member reads, the version, and the loop over the codecs.  Loading checks every field
(types, shapes, dtypes, index ranges, value ranges, known version) and raises
:class:`ProjectError` naming the first bad one, so a corrupt, truncated, hostile or hand-edited
file gives a clear message and no crash.  Nothing is read on trust: each zip entry's declared
size is checked against what the manifest's shapes allow (and those against the codecs' limits)
before it is read, in bounded chunks, so a zip bomb or a lying ``.npy`` header costs nothing.

Saving is atomic: the zip is written to a temporary file in the same folder, flushed and fsynced,
then renamed over the old file (``os.replace``), so a crash or a full disk mid-save leaves the
previous project intact.  The same format serves the autosave recovery file
(:func:`recovery_path`).
"""

from __future__ import annotations

import itertools
import json
import logging
import os
import sys
import time
import zipfile
import zlib
from dataclasses import fields, replace
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from app.document.codecs import CODECS
from app.document.codecs.base import READ_ERRORS, ProjectError, Reader, Writer
from app.document.codecs.smoothing import SMOOTHING_FIELDS
from app.document.codecs.timeline import MAX_FRAME, TIMELINE_FIELDS
from app.document.document import Action, Actions, DocumentState, KeyPose
from geometry.atomic import atomic_file, remove_stale_temporaries
from geometry.errors import DualPoseError
from geometry.mesh import TriMesh
from geometry.pose_library import PoseLibrary
from geometry.rig import Pose, Rig
from geometry.skeleton import Skeleton

logger = logging.getLogger(__name__)

#: the public names (the limits and settings checks are the codecs', named here as before)
__all__ = ["FORMAT", "MANIFEST", "MAX_FRAME", "SMOOTHING_FIELDS", "STORED_FIELDS", "SUFFIX",
           "TIMELINE_FIELDS", "VERSION", "ProjectError", "config_dir", "discard_recovery",
           "find_recovery", "load_project", "read_manifest", "recovery_path",
           "restore_recovery_state", "save_project", "save_recovery", "set_aside_recovery",
           "states_equal"]

FORMAT = "dualpose-project"
#: 2: the smoothing region (mode, fall-off, selected vertices) and reference curves
#: 3: bone length factors (Pose.stretch) of the pose and the key-poses; ``smoothing.rebuild``
#:    and ``smoothing.keep_volume`` are optional (files without them load with the defaults,
#:    "correction" and true)
#: 4: the character's orientation (up axis and facing); files without it get the orientation
#:    detected from their mesh, as opening the mesh would
#: 5: actions (named clips beside the active one) and the per-joint timing curves; files
#:    without them hold one action, "Animation", whose curves its keys' easings give
#: A file of an older version loads through each codec's default for what it lacks
#: (``Codec.absent`` and the optional entries, app/document/codecs/).
VERSION = 5
SUFFIX = ".dualpose"
MANIFEST = "manifest.json"
#: The fields of DocumentState this version stores: those with a codec (a test checks none is
#: forgotten).
STORED_FIELDS = tuple(codec.field for codec in CODECS)

#: Limits of the container; each codec bounds its own fields and arrays.
#: the manifest (JSON) holds settings, names and skeleton points: a few hundred kilobytes
MAX_MANIFEST_BYTES = 16 * 1024**2
#: deflate cannot expand a stream more than 1032 to 1; an entry declaring more lies
MAX_DEFLATE_RATIO = 1032


# --------------------------------------------------------------------------- saving


def _encode(state: DocumentState, zf: zipfile.ZipFile, extra: dict[str, Any]) -> None:
    """The manifest (one entry per codec, in :data:`CODECS` order) and the arrays."""
    w = Writer(zf)
    m: dict[str, Any] = {"format": FORMAT, "version": VERSION, **extra}
    for codec in CODECS:
        entry = codec.encode(getattr(state, codec.field), w)
        if entry is not None or not codec.optional:
            m[codec.field] = entry
    m["arrays"] = w.arrays
    try:
        text = json.dumps(m, indent=1, allow_nan=False)
    except ValueError:
        raise ProjectError("cannot save: the scene holds NaN or infinite numbers (in the "
                           "skeleton, pose or settings); fix or remove them first") from None
    zf.writestr(MANIFEST, text)


def save_project(path: str | Path, state: DocumentState, *, _extra: dict | None = None) -> Path:
    """Save ``state`` as a ``.dualpose`` project, atomically.

    Parameters
    ----------
    path : str or Path
        The project file; the ``.dualpose`` suffix is added when missing.
    state : DocumentState

    Returns
    -------
    Path
        The written file.

    Raises
    ------
    ProjectError
        When the folder is missing or not writable, or the disk is full; the previous file at
        ``path`` is then left as it was.
    """
    path = Path(path)
    if path.suffix.lower() != SUFFIX:
        path = path.with_name(path.name + SUFFIX)
    if not path.parent.is_dir():
        raise ProjectError(f"cannot save {path}: the folder {path.parent} does not exist")
    with atomic_file(path, error=ProjectError, verb="save",
                     hint=" (the previous file, if any, is unchanged)") as fh:
        with zipfile.ZipFile(fh, "w", compression=zipfile.ZIP_DEFLATED, compresslevel=1) as zf:
            _encode(state, zf, _extra or {})
    logger.info("saved project %s", path)
    return path


# --------------------------------------------------------------------------- loading


def _member(zf: zipfile.ZipFile, name: str, limit: int) -> bytes:
    """The bytes of one zip entry, at most ``limit`` of them, read in bounded chunks.

    The entry's declared size and compression ratio are checked first; an encrypted entry or
    one compressed otherwise than the writer does (stored, deflate) is refused, since other
    methods (bzip2, lzma) expand a few bytes into gigabytes.  ``KeyError`` when missing,
    ``ValueError`` when refused.
    """
    info = zf.getinfo(name)
    if info.flag_bits & 0x1:
        raise ValueError(f"{name} is encrypted")
    if info.compress_type not in (zipfile.ZIP_STORED, zipfile.ZIP_DEFLATED):
        raise ValueError(f"{name} uses an unsupported compression method "
                         f"({info.compress_type}; DualPose writes stored or deflate)")
    if info.file_size > limit:
        raise ValueError(f"{name} declares {info.file_size} bytes, more than the {limit} its "
                         "manifest allows")
    if info.file_size > MAX_DEFLATE_RATIO * info.compress_size + 64:
        raise ValueError(f"{name} declares a compression ratio deflate cannot reach")
    chunks, total = [], 0
    with zf.open(info) as fh:
        while chunk := fh.read(1 << 20):
            total += len(chunk)
            if total > min(limit, info.file_size):
                raise ValueError(f"{name} holds more than it declares")
            chunks.append(chunk)
    return b"".join(chunks)


def _decode(r: Reader, m: dict) -> DocumentState:
    """The state from the manifest, each field by its codec, which sees the ones before it."""
    loaded = DocumentState()
    for codec in CODECS:
        entry = m.get(codec.field) if codec.absent is None else m.get(codec.field,
                                                                       codec.absent())
        loaded = replace(loaded, **{codec.field: codec.decode(r, entry, loaded)})
    return loaded


def read_manifest(path: str | Path) -> dict[str, Any]:
    """The manifest of a project file (format, version, and e.g. ``recovery_of``)."""
    path = Path(path)
    with _open_zip(path) as zf:
        return _manifest(zf, path.name)


def _open_zip(path: Path) -> zipfile.ZipFile:
    try:
        return zipfile.ZipFile(path, "r")
    except FileNotFoundError:
        raise ProjectError(f"{path}: no such project file") from None
    except (zipfile.BadZipFile, OSError, EOFError, ValueError) as exc:
        raise ProjectError(f"{path.name} is not a DualPose project or is truncated ({exc})"
                           ) from None


def _manifest(zf: zipfile.ZipFile, name: str) -> dict[str, Any]:
    try:
        m = json.loads(_member(zf, MANIFEST, MAX_MANIFEST_BYTES).decode("utf-8"))
    except KeyError:
        raise ProjectError(f"{name} is not a DualPose project (no {MANIFEST})") from None
    except RecursionError:
        raise ProjectError(f"{name} is damaged: its manifest is nested too deeply") from None
    except READ_ERRORS as exc:  # UnicodeDecodeError is a ValueError
        raise ProjectError(f"{name} is damaged: its manifest cannot be read ({exc})") from None
    if not isinstance(m, dict) or m.get("format") != FORMAT:
        raise ProjectError(f"{name} is not a DualPose project (format is not {FORMAT!r})")
    v = m.get("version")
    if not isinstance(v, int) or isinstance(v, bool) or v < 1:
        raise ProjectError(f"{name}: the project version {v!r:.40} is invalid")
    if v > VERSION:
        raise ProjectError(f"{name} was saved by a newer DualPose (project version {v}; this "
                           f"one reads up to {VERSION}): update DualPose to open it")
    return m


def load_project(path: str | Path) -> DocumentState:
    """Load a ``.dualpose`` project, checking every field.

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    DocumentState

    Raises
    ------
    ProjectError
        For a missing, truncated, corrupt, hand-edited or newer-version file, with a message
        naming what is wrong.
    """
    path = Path(path)
    remove_stale_temporaries(path.parent, path.name)  # of a save that was killed
    with _open_zip(path) as zf:
        m = _manifest(zf, path.name)
        r = Reader(partial(_member, zf), m.get("arrays"), path.name)
        try:
            state = _decode(r, m)
        except ProjectError:
            raise
        except (zipfile.BadZipFile, EOFError, OSError, zlib.error) as exc:
            raise ProjectError(f"{path.name} is truncated or damaged ({exc})") from None
        except RecursionError:
            raise r.fail("a field is nested too deeply") from None
        except (TypeError, ValueError, KeyError, AttributeError) as exc:
            raise r.fail(f"unexpected content ({type(exc).__name__}: {exc})") from None
    logger.info("loaded project %s", path)
    return state


def states_equal(a: DocumentState, b: DocumentState) -> bool:
    """Whether two states hold the same data (arrays compared exactly)."""
    def same(x: Any, y: Any) -> bool:
        if x is None or y is None:
            return x is y
        if isinstance(x, TriMesh):
            return isinstance(y, TriMesh) and x.equals(y) and x.name == y.name
        if isinstance(x, Rig):
            wx, wy = x.weights, y.weights
            return (x.names == y.names and np.array_equal(x.parents, y.parents)
                    and np.array_equal(x.rest_frames, y.rest_frames)
                    and (wx is None) == (wy is None)
                    and (wx is None or (wx.shape == wy.shape and (wx != wy).nnz == 0)))
        if isinstance(x, Pose):
            return (np.array_equal(x.rotations, y.rotations)
                    and np.array_equal(x.translation, y.translation)
                    and np.array_equal(x.stretch, y.stretch))
        if isinstance(x, Skeleton):
            return (np.array_equal(x.nodes, y.nodes) and np.array_equal(x.kinds, y.kinds)
                    and x.root == y.root and len(x.linkages) == len(y.linkages)
                    and all(p.start == q.start and p.end == q.end
                            and np.array_equal(p.points, q.points)
                            for p, q in zip(x.linkages, y.linkages))
                    and np.array_equal(x.vertex_linkage, y.vertex_linkage)
                    and np.array_equal(x.vertex_param, y.vertex_param)
                    and x.notes == y.notes)
        if isinstance(x, KeyPose):
            return x.easing == y.easing and same(x.pose, y.pose)
        if isinstance(x, PoseLibrary):
            return isinstance(y, PoseLibrary) and x.to_dict() == y.to_dict()
        if isinstance(x, (Action, Actions)):
            return type(x) is type(y) and all(same(getattr(x, f.name), getattr(y, f.name))
                                              for f in fields(x))
        if isinstance(x, tuple) and isinstance(y, tuple):
            return len(x) == len(y) and all(same(p, q) for p, q in zip(x, y))
        return bool(x == y)

    return all(same(getattr(a, f), getattr(b, f)) for f in STORED_FIELDS)


# --------------------------------------------------------------------------- recovery


def config_dir() -> Path:
    """DualPose's settings folder: ``$DUALPOSE_CONFIG_DIR`` or the platform's config folder."""
    env = os.environ.get("DUALPOSE_CONFIG_DIR")
    if env:
        return Path(env)
    if sys.platform == "win32":
        base = Path(os.environ.get("APPDATA", Path.home() / "AppData" / "Roaming"))
        return base / "DualPose"
    if sys.platform == "darwin":
        return Path.home() / "Library" / "Application Support" / "DualPose"
    return Path(os.environ.get("XDG_CONFIG_HOME", Path.home() / ".config")) / "dualpose"


def recovery_path() -> Path:
    """Where autosave writes the recovery project."""
    return config_dir() / "recovery" / f"autosave{SUFFIX}"


def save_recovery(state: DocumentState, *, original: str | Path | None = None) -> Path:
    """Autosave ``state`` to :func:`recovery_path` (atomically), noting the project it came from."""
    target = recovery_path()
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ProjectError(f"cannot create the recovery folder {target.parent}: "
                           f"{exc.strerror or exc}") from None
    return save_project(target, state,
                        _extra={"recovery_of": None if original is None else str(original)})


def find_recovery() -> tuple[Path, Path | None] | None:
    """The recovery file left by a previous session and the project it belongs to, if any.

    Called at start: also removes the temporaries of autosaves that were killed.

    Raises
    ------
    ProjectError
        When the recovery file is there but cannot be read (truncated, damaged); it is first
        set aside (:func:`set_aside_recovery`), so the user is told once and can inspect it.
    """
    target = recovery_path()
    remove_stale_temporaries(target.parent)
    if not target.is_file():
        return None
    try:
        original = read_manifest(target).get("recovery_of")
    except ProjectError as exc:
        raise _set_aside_error(exc) from None
    return target, (Path(original) if isinstance(original, str) else None)


def set_aside_recovery() -> Path | None:
    """Rename the recovery file ``autosave.damaged-<date>-<time>.dualpose`` beside it (kept for
    the user to inspect, never offered again); returns the new name, None if there was none."""
    target = recovery_path()
    stamp = time.strftime("%Y%m%d-%H%M%S")
    for n in itertools.count():
        aside = target.with_name(f"autosave.damaged-{stamp}{f'-{n}' if n else ''}{SUFFIX}")
        if not aside.exists():
            break
    try:
        os.rename(target, aside)
    except FileNotFoundError:
        return None
    except OSError as exc:
        raise ProjectError(f"cannot set the damaged recovery file {target} aside: "
                           f"{exc.strerror or exc}") from None
    logger.warning("the damaged recovery file was renamed %s", aside)
    return aside


def _set_aside_error(exc: DualPoseError) -> ProjectError:
    aside = set_aside_recovery()
    kept = f"; it was kept as {aside}" if aside is not None else ""
    return ProjectError(f"The unsaved work of the last session cannot be restored: the "
                        f"recovery file is damaged ({exc}){kept}")


def restore_recovery_state(path: str | Path) -> DocumentState:
    """Load the recovery file; one that fails to load is set aside, named in the error."""
    try:
        return load_project(path)
    except DualPoseError as exc:
        raise _set_aside_error(exc) from None


def discard_recovery() -> None:
    """Delete the recovery file (after a clean save or when the user declines it)."""
    recovery_path().unlink(missing_ok=True)
