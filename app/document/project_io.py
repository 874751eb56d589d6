"""Project files (``.dualpose``): the whole :class:`DocumentState` in a versioned zip, no pickle.

Layout: ``manifest.json`` (format name, version, every scalar and string field) plus one ``.npy``
file per array (``np.save``; read back through numpy's ``.npy`` header readers, no pickle).
Loading checks every field (types, shapes, dtypes, index ranges, value ranges, known version)
and raises :class:`ProjectError` naming the first bad one, so a corrupt, truncated, hostile or
hand-edited file gives a clear message and no crash.  Nothing is read on trust: each zip entry's
declared size is checked against what the manifest's shapes allow (and those against the limits
below) before it is read, in bounded chunks, so a zip bomb or a lying ``.npy`` header costs
nothing.

Saving is atomic: the zip is written to a temporary file in the same folder, flushed and fsynced,
then renamed over the old file (``os.replace``), so a crash or a full disk mid-save leaves the
previous project intact.  The same format serves the autosave recovery file
(:func:`recovery_path`).
"""

from __future__ import annotations

import io
import itertools
import json
import logging
import math
import os
import sys
import time
import zipfile
import zlib
from collections.abc import Callable
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np
import scipy.sparse as sp

from app.document.document import (
    DocumentState,
    KeyPose,
    ReferenceCurve,
    SmoothingSettings,
    Timeline,
)
from app.pipeline import MAX_COARSE_FRACTION, MAX_FALLOFF, METHODS
from geometry.atomic import atomic_file, remove_stale_temporaries
from geometry.deform import REBUILDS
from geometry.easing import EASING_NAMES
from geometry.errors import DualPoseError
from geometry.mesh import TriMesh
from geometry.orientation import Orientation, detect_orientation
from geometry.region import REGION_MODES
from geometry.rig import Pose, Rig
from geometry.skeleton import Skeleton
from geometry.smoothing import check_parameters

logger = logging.getLogger(__name__)

FORMAT = "dualpose-project"
#: 2: the smoothing region (mode, fall-off, selected vertices) and reference curves
#: 3: bone length factors (Pose.stretch) of the pose and the key-poses; ``smoothing.rebuild``
#:    and ``smoothing.keep_volume`` are optional (files without them load with the defaults,
#:    "correction" and true)
#: 4: the character's orientation (up axis and facing); files without it get the orientation
#:    detected from their mesh, as opening the mesh would
VERSION = 4
SUFFIX = ".dualpose"
MANIFEST = "manifest.json"
#: The fields of DocumentState this version stores (a test checks none is forgotten).
STORED_FIELDS = ("source_path", "mesh", "report", "repairs", "skeleton", "rig", "pose", "keys",
                 "timeline", "smoothing", "view", "orientation")


#: Limits no real project reaches; they bound what a hostile file can make the reader, render
#: and export allocate or compute.
#: vertices and faces of the mesh (a 3D scan of 20 million vertices still loads)
MAX_VERTICES = 20_000_000
MAX_FACES = 2 * MAX_VERTICES
#: joints of a rig, key-poses of an animation, points of a reference curve
MAX_JOINTS = 10_000
MAX_KEYS = 100_000
MAX_CURVE_POINTS = 100_000
#: frame numbers (timeline, key-poses) lie in -MAX_FRAME..MAX_FRAME, as the timeline's boxes
#: allow (widgets/timeline.py): at most 200,001 frames to render or export
MAX_FRAME = 100_000
#: frames per second, as the timeline's box allows
FPS_RANGE = (1.0, 240.0)
#: Taubin iterations (the dock offers up to 50; each costs two sparse products per frame)
MAX_ITERATIONS = 1_000
#: coordinates (vertices, joints, camera, lengths) lie within this distance of the origin: far
#: beyond any character in any unit (the float32 buffers of rendering and glTF export lose its
#: shape long before)
MAX_COORDINATE = 1e9
#: a weight, and a vertex's sum of weights (which must be 1), may be off by this much
WEIGHT_TOLERANCE = 1e-3
#: the manifest (JSON) holds settings, names and skeleton points: a few hundred kilobytes
MAX_MANIFEST_BYTES = 16 * 1024**2
#: deflate cannot expand a stream more than 1032 to 1; an entry declaring more lies
MAX_DEFLATE_RATIO = 1032


class ProjectError(DualPoseError):
    """A project file could not be read or written."""


# --------------------------------------------------------------------------- saving


class _Writer:
    def __init__(self, zf: zipfile.ZipFile) -> None:
        self.zf = zf
        self.arrays: dict[str, dict[str, Any]] = {}

    def array(self, name: str, a: np.ndarray) -> str:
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


def _skeleton_record(w: _Writer, skeleton: Skeleton) -> dict[str, Any]:
    try:
        from geometry.skeleton.io import skeleton_to_dict
    except ImportError:  # pragma: no cover - the io module ships with the skeleton stage
        skeleton_to_dict = None
    if skeleton_to_dict is not None:
        d = skeleton_to_dict(skeleton)
        d.pop("vertex_linkage", None)
        d.pop("vertex_param", None)
    else:  # pragma: no cover
        d = {"nodes": skeleton.nodes.tolist(), "kinds": skeleton.kinds.tolist(),
             "root": int(skeleton.root),
             "linkages": [{"start": lk.start, "end": lk.end, "points": lk.points.tolist()}
                          for lk in skeleton.linkages]}
    # Per-vertex arrays go to .npy: exact (the dict rounds vertex_param) and compact.
    w.array("skeleton_vertex_linkage", skeleton.vertex_linkage)
    w.array("skeleton_vertex_param", skeleton.vertex_param)
    return d


def _report_record(report: Any) -> dict[str, Any] | None:
    if report is None:
        return None
    if hasattr(report, "__dataclass_fields__"):
        d = asdict(report)
        # JSON has no NaN/inf; a report of a broken mesh may hold them (as "not defined").
        return {k: _finite_or_none(list(v) if isinstance(v, tuple) else v) for k, v in d.items()}
    logger.warning("project: a report of type %s is not stored", type(report).__name__)
    return None


def _finite_or_none(v: Any) -> Any:
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if isinstance(v, list):
        return [_finite_or_none(x) for x in v]
    return v


def _repair_records(repairs: tuple[Any, ...]) -> list[dict[str, Any]]:
    out = []
    for r in repairs:
        if hasattr(r, "__dataclass_fields__"):
            d = asdict(r)
        elif isinstance(r, dict):
            d = dict(r)
        else:
            d = {"message": str(r)}
        out.append({k: v for k, v in d.items() if isinstance(v, (str, int, float, bool))})
    return out


def _encode(state: DocumentState, zf: zipfile.ZipFile, extra: dict[str, Any]) -> None:
    w = _Writer(zf)
    m: dict[str, Any] = {"format": FORMAT, "version": VERSION, **extra}
    m["source_path"] = None if state.source_path is None else str(state.source_path)
    if state.mesh is not None:
        m["mesh"] = {"name": state.mesh.name,
                     "vertices": w.array("mesh_vertices", state.mesh.vertices),
                     "faces": w.array("mesh_faces", state.mesh.faces)}
    else:
        m["mesh"] = None
    m["report"] = _report_record(state.report)
    m["repairs"] = _repair_records(state.repairs)
    m["skeleton"] = None if state.skeleton is None else _skeleton_record(w, state.skeleton)
    if state.rig is not None:
        rig = state.rig
        rec: dict[str, Any] = {"names": list(rig.names),
                               "parents": w.array("rig_parents", rig.parents),
                               "rest_frames": w.array("rig_rest_frames", rig.rest_frames),
                               "weights": None}
        if rig.weights is not None:
            wt = sp.csr_array(rig.weights)
            rec["weights"] = {"shape": list(wt.shape),
                              "data": w.array("rig_weights_data", wt.data.astype(np.float64)),
                              "indices": w.array("rig_weights_indices",
                                                 wt.indices.astype(np.int64)),
                              "indptr": w.array("rig_weights_indptr", wt.indptr.astype(np.int64))}
        m["rig"] = rec
    else:
        m["rig"] = None
    m["pose"] = None if state.pose is None else {
        "rotations": w.array("pose_rotations", state.pose.rotations),
        "translation": [float(x) for x in state.pose.translation],
        "stretch": w.array("pose_stretch", state.pose.stretch)}
    if state.keys:
        m["keys"] = {
            "frames": [int(f) for f, _ in state.keys],
            "easings": [k.easing for _, k in state.keys],
            "rotations": w.array("key_rotations", np.stack([k.pose.rotations
                                                            for _, k in state.keys])),
            "translations": w.array("key_translations", np.stack([k.pose.translation
                                                                  for _, k in state.keys])),
            "stretches": w.array("key_stretches", np.stack([k.pose.stretch
                                                            for _, k in state.keys])),
        }
    else:
        m["keys"] = None
    m["timeline"] = asdict(state.timeline)
    m["smoothing"] = _smoothing_record(w, state.smoothing)
    m["view"] = None if state.view is None else [[float(x) for x in v] for v in state.view]
    m["orientation"] = {"up": state.orientation.up, "forward": state.orientation.forward}
    m["arrays"] = w.arrays
    try:
        text = json.dumps(m, indent=1, allow_nan=False)
    except ValueError:
        raise ProjectError("cannot save: the scene holds NaN or infinite numbers (in the "
                           "skeleton, pose or settings); fix or remove them first") from None
    zf.writestr(MANIFEST, text)


def _smoothing_record(w: _Writer, sm: SmoothingSettings) -> dict[str, Any]:
    """The scalar settings as they are; the selection as an array, the reference curves as lists
    (a few dozen numbers each)."""
    d = asdict(sm)
    d["method"] = sm.method.name  # the file keeps the method's name ("DUAL_RESOLUTION")
    d.pop("references")
    d["selection"] = w.array("smoothing_selection", np.asarray(sm.selection, dtype=np.int64))
    d["references"] = [
        {"limb": list(c.limb), "params": list(c.params), "radii": list(c.radii),
         "points": [list(p) for p in c.points], "anchors": list(c.anchors)}
        for c in sm.references
    ]
    return d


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


class _Reader:
    def __init__(self, zf: zipfile.ZipFile, manifest: dict, name: str) -> None:
        self.zf = zf
        self.name = name
        arrays = manifest.get("arrays")
        self.meta = arrays if isinstance(arrays, dict) else {}

    def fail(self, msg: str) -> ProjectError:
        return ProjectError(f"{self.name} is damaged or was edited by hand: {msg}")

    def array(self, ref: Any, what: str, dtype: str, shape: tuple[int | None, ...],
              limit: int) -> np.ndarray:
        """The array ``ref``: ``dtype`` kind ("f", "i"), ``shape`` (None: any length up to
        ``limit``).  Its size is checked against the manifest before a byte is read, and the
        ``.npy`` header against the data (numpy's own header reader, not ``np.load``)."""
        info = self.meta.get(ref) if isinstance(ref, str) else None
        if not isinstance(info, dict):
            raise self.fail(f"{what}: no array recorded")
        declared = info.get("shape")
        try:
            dt = np.dtype(info.get("dtype"))
        except (TypeError, ValueError):
            dt = None
        if (dt is None or dt.kind != dtype or dt.itemsize > 8 or not isinstance(declared, list)
                or len(declared) != len(shape)
                or not all(isinstance(s, int) and not isinstance(s, bool) and s >= 0
                           for s in declared)):
            raise self.fail(f"{what}: expected a {len(shape)}-d {_KIND[dtype]} array")
        for want, got in zip(shape, declared):
            if got != want if want is not None else got > limit:
                raise self.fail(f"{what}: shape {tuple(declared)} does not fit (expected "
                                f"{_shape_text(shape, limit)})")
        nbytes = math.prod(declared) * dt.itemsize
        try:
            raw = _member(self.zf, f"arrays/{ref}.npy", nbytes + _NPY_HEADER_MAX)
            a = _npy(raw, tuple(declared), dt)
        except KeyError:
            raise self.fail(f"{what}: the array file is missing") from None
        except (ValueError, OSError, EOFError, zipfile.BadZipFile, zlib.error) as exc:
            raise self.fail(f"{what}: the array cannot be read ({exc})") from None
        if dtype == "f" and not np.all(np.isfinite(a)):
            raise self.fail(f"{what}: holds NaN or infinite values")
        return a.astype(np.float64 if dtype == "f" else np.int64, copy=False)


_KIND = {"f": "float", "i": "integer"}
#: an .npy header is at most this long (numpy's header readers refuse longer ones)
_NPY_HEADER_MAX = 10_000 + 16


def _shape_text(shape: tuple[int | None, ...], limit: int) -> str:
    return "(" + ", ".join(f"up to {limit}" if s is None else str(s) for s in shape) + ")"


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


# -- field checks: one helper per kind of value; each names the field in its message


def _obj(r: _Reader, d: Any, what: str) -> dict:
    if not isinstance(d, dict):
        raise r.fail(f"'{what}' must be an object")
    return d


def _number(r: _Reader, v: Any, what: str, *, integer: bool = False) -> float | int:
    ok = isinstance(v, int) if integer else isinstance(v, (int, float))
    if isinstance(v, bool) or not ok or not math.isfinite(v):
        raise r.fail(f"'{what}' must be a{'n integer' if integer else ' finite number'}")
    return v


Check = Callable[[_Reader, Any, str], Any]


def _integer(lo: int, hi: int) -> Check:
    """An integer in ``lo..hi``."""
    def check(r: _Reader, v: Any, what: str) -> int:
        v = _number(r, v, what, integer=True)
        if not lo <= v <= hi:
            raise r.fail(f"'{what}' must lie in {lo}..{hi}, got {v}")
        return int(v)
    return check


def _real(lo: float, hi: float, *, open_low: bool = False) -> Check:
    """A finite number in ``[lo, hi]`` (``(lo, hi]`` with ``open_low``)."""
    def check(r: _Reader, v: Any, what: str) -> float:
        v = float(_number(r, v, what))
        if not (lo < v if open_low else lo <= v) or v > hi:
            raise r.fail(f"'{what}' must lie in {'(' if open_low else '['}{lo:g}, {hi:g}], "
                         f"got {v:g}")
        return v
    return check


def _choice(names: Any) -> Check:
    """One of ``names``."""
    def check(r: _Reader, v: Any, what: str) -> str:
        if not isinstance(v, str) or v not in names:
            raise r.fail(f"'{what}' must be one of {', '.join(names)}, got {v!r:.40}")
        return v
    return check


def _boolean(r: _Reader, v: Any, what: str) -> bool:
    if not isinstance(v, bool):
        raise r.fail(f"'{what}' must be true or false")
    return v


def _text(r: _Reader, v: Any, what: str) -> str:
    if not isinstance(v, str):
        raise r.fail(f"'{what}' must be a string")
    return v


def _vec3(r: _Reader, v: Any, what: str) -> np.ndarray:
    """Three finite numbers within :data:`MAX_COORDINATE`."""
    if not isinstance(v, list) or len(v) != 3:
        raise r.fail(f"'{what}' must be three numbers")
    a = np.array([_number(r, x, what) for x in v], dtype=np.float64)
    if np.any(np.abs(a) > MAX_COORDINATE):
        raise r.fail(f"'{what}' lies beyond {MAX_COORDINATE:g} from the origin")
    return a


#: How each stored settings field is checked (adding a field to Timeline or SmoothingSettings
#: is one line here; a test checks that none is left out).
TIMELINE_FIELDS: dict[str, Check] = {
    "start": _integer(-MAX_FRAME, MAX_FRAME),
    "end": _integer(-MAX_FRAME, MAX_FRAME),
    "fps": _real(*FPS_RANGE),
    "current": _integer(-MAX_FRAME, MAX_FRAME),
    "loop": _boolean,
}
SMOOTHING_FIELDS: dict[str, Check] = {
    "method": _choice(METHODS),
    "iterations": _integer(0, MAX_ITERATIONS),
    "lam": _real(0.0, 1.0, open_low=True),
    "mu": _real(-MAX_COORDINATE, 0.0),
    "coarse_fraction": _real(0.0, MAX_COARSE_FRACTION, open_low=True),
    "region": _choice(REGION_MODES),
    "falloff": _integer(0, MAX_FALLOFF),
    "rebuild": _choice(REBUILDS),
    "keep_volume": _boolean,
}


def _settings(r: _Reader, d: Any, cls: type, what: str, checks: dict[str, Check]) -> Any:
    d = _obj(r, d, what)
    kwargs = {name: check(r, d[name], f"{what}.{name}") for name, check in checks.items()
              if name in d}  # a field added after this file was written keeps its default
    unknown = set(d) - set(checks)
    if unknown:
        logger.warning("project: unknown %s settings ignored: %s", what, sorted(unknown))
    return cls(**kwargs)


def _exact_pose(q: np.ndarray, t: np.ndarray, stretch: np.ndarray | None = None) -> Pose:
    """A Pose holding exactly the saved quaternions.

    Pose normalizes its input, which can move an already unit quaternion by an ulp; a saved
    pose came out of a Pose, so its numbers are kept bit for bit (load(save(x)) == x).
    ``stretch`` None (files before version 3): rest bone lengths.
    """
    pose = Pose(q, t, stretch)
    if np.allclose(pose.rotations, q, rtol=0, atol=1e-15):
        exact = np.array(q, dtype=np.float64)
        exact.flags.writeable = False
        object.__setattr__(pose, "rotations", exact)
    return pose


def _quats(r: _Reader, q: np.ndarray, what: str) -> None:
    n = np.linalg.norm(q, axis=-1)
    if np.any(np.abs(n - 1.0) > 1e-6):
        raise r.fail(f"{what}: rotations must be unit quaternions")


def _decode(r: _Reader, m: dict) -> DocumentState:
    src = m.get("source_path")
    if src is not None and not isinstance(src, str):
        raise r.fail("'source_path' must be a string or null")
    mesh = None
    if m.get("mesh") is not None:
        md = _obj(r, m["mesh"], "mesh")
        v = r.array(md.get("vertices"), "mesh vertices", "f", (None, 3), MAX_VERTICES)
        f = r.array(md.get("faces"), "mesh faces", "i", (None, 3), MAX_FACES)
        if v.shape[0] < 3 or np.any(np.abs(v) > MAX_COORDINATE):
            raise r.fail(f"mesh vertices: a mesh needs at least 3 vertices within "
                         f"{MAX_COORDINATE:g} of the origin (got {v.shape[0]})")
        if f.shape[0] == 0:
            raise r.fail("mesh faces: the mesh has no face")
        if f.min() < 0 or f.max() >= v.shape[0]:
            raise r.fail("mesh faces refer to vertices that do not exist")
        mesh = TriMesh(v, f, _text(r, md.get("name", ""), "mesh.name"))
    n_vertices = None if mesh is None else mesh.n_vertices
    per_vertex = MAX_VERTICES if n_vertices is None else n_vertices

    report = None
    if m.get("report") is not None:
        from geometry.validate import ValidationReport

        rd = _obj(r, m["report"], "report")
        try:
            report = ValidationReport(**{k: tuple(v) if isinstance(v, list) else v
                                         for k, v in rd.items()})
        except TypeError:
            # The report is derived data; a file from another version may list other fields.
            logger.warning("project: the stored mesh report does not fit this version; dropped")
    repairs_raw = m.get("repairs", [])
    if not isinstance(repairs_raw, list):
        raise r.fail("'repairs' must be a list")
    repairs = tuple(_repair(r, d) for d in repairs_raw)

    skeleton = None
    if m.get("skeleton") is not None:
        sd = dict(_obj(r, m["skeleton"], "skeleton"))
        vl = r.array("skeleton_vertex_linkage", "skeleton vertex_linkage", "i", (None,),
                     per_vertex)
        vp = r.array("skeleton_vertex_param", "skeleton vertex_param", "f", vl.shape,
                     per_vertex)
        if n_vertices is not None and vl.size not in (0, n_vertices):
            raise r.fail("the skeleton's vertex correspondence does not fit the mesh")
        sd["vertex_linkage"] = vl.tolist()
        sd["vertex_param"] = vp.tolist()
        try:
            from geometry.skeleton.io import skeleton_from_dict

            skeleton = skeleton_from_dict(sd)
        except DualPoseError as exc:
            raise r.fail(f"skeleton: {exc}") from None
        if not np.all(np.abs(skeleton.nodes) <= MAX_COORDINATE) or not all(
                np.all(np.abs(lk.points) <= MAX_COORDINATE) for lk in skeleton.linkages):
            raise r.fail(f"skeleton: its points must be finite, within {MAX_COORDINATE:g} of "
                         "the origin")
        if vp.size:
            # The dict path rounds the parameters; the .npy holds them exactly.
            from dataclasses import replace

            skeleton = replace(skeleton, vertex_param=vp)

    rig = None
    if m.get("rig") is not None:
        rd = _obj(r, m["rig"], "rig")
        names = rd.get("names")
        if (not isinstance(names, list) or not 1 <= len(names) <= MAX_JOINTS
                or not all(isinstance(x, str) for x in names)):
            raise r.fail(f"'rig.names' must be a list of 1 to {MAX_JOINTS} strings")
        nj = len(names)
        parents = r.array(rd.get("parents"), "rig parents", "i", (nj,), nj)
        frames = r.array(rd.get("rest_frames"), "rig rest frames", "f", (nj, 4, 4), nj)
        if np.any(np.abs(frames) > MAX_COORDINATE):
            raise r.fail(f"rig rest frames: beyond {MAX_COORDINATE:g} from the origin")
        weights = None
        if rd.get("weights") is not None:
            wd = _obj(r, rd["weights"], "rig.weights")
            shape = wd.get("shape")
            if (not isinstance(shape, list) or len(shape) != 2 or shape[1] != nj
                    or not isinstance(shape[0], int) or not 0 <= shape[0] <= per_vertex):
                raise r.fail("'rig.weights.shape' must be [n_vertices, n_joints]")
            if n_vertices is not None and shape[0] != n_vertices:
                raise r.fail(f"the rig's weights have {shape[0]} rows for {n_vertices} vertices")
            data = r.array(wd.get("data"), "rig weights", "f", (None,), shape[0] * nj)
            ind = r.array(wd.get("indices"), "rig weight indices", "i", data.shape, data.size)
            ptr = r.array(wd.get("indptr"), "rig weight pointers", "i", (shape[0] + 1,),
                          shape[0] + 1)
            if (ptr[0] != 0 or ptr[-1] != data.size or np.any(np.diff(ptr) < 0)
                    or (ind.size and (ind.min() < 0 or ind.max() >= nj))):
                raise r.fail("the rig's weight matrix is inconsistent")
            if np.any(data < 0) or np.any(data > 1.0 + WEIGHT_TOLERANCE):
                raise r.fail("rig weights: each weight must lie in [0, 1]")
            weights = sp.csr_array((data, ind, ptr), shape=tuple(shape))
            sums = np.asarray(weights.sum(axis=1)).ravel()
            off = np.flatnonzero(np.abs(sums - 1.0) > WEIGHT_TOLERANCE)
            if off.size:
                raise r.fail(f"rig weights: each vertex's weights must sum to 1 (vertex "
                             f"{off[0]} sums to {sums[off[0]]:.6g})")
        try:
            rig = Rig(tuple(names), parents, frames, weights)
        except DualPoseError as exc:
            raise r.fail(f"rig: {exc}") from None
        if np.any(np.abs(np.linalg.det(frames[:, :3, :3])) < 1e-12):
            raise r.fail("a rig rest frame is singular")

    def joints_of(what: str) -> int:
        if rig is None:
            raise r.fail(f"{what} is stored but the project has no rig")
        return rig.n_joints

    pose = None
    if m.get("pose") is not None:
        pd = _obj(r, m["pose"], "pose")
        nj = joints_of("a pose")
        q = r.array(pd.get("rotations"), "pose rotations", "f", (nj, 4), nj)
        _quats(r, q, "pose")
        ps = None
        if pd.get("stretch") is not None:  # version 3 on; before, bones kept their lengths
            ps = r.array(pd["stretch"], "pose stretch", "f", (nj,), nj)
        try:
            pose = _exact_pose(q, _vec3(r, pd.get("translation"), "pose.translation"), ps)
        except DualPoseError as exc:
            raise r.fail(f"pose: {exc}") from None

    keys: tuple[tuple[int, KeyPose], ...] = ()
    if m.get("keys") is not None:
        kd = _obj(r, m["keys"], "keys")
        frames_k = kd.get("frames")
        easings = kd.get("easings")
        if not isinstance(frames_k, list) or len(frames_k) > MAX_KEYS:
            raise r.fail(f"'keys.frames' must be a list of at most {MAX_KEYS} frames")
        frames_k = [_integer(-MAX_FRAME, MAX_FRAME)(r, f, "keys.frames") for f in frames_k]
        if any(b <= a for a, b in itertools.pairwise(frames_k)):
            raise r.fail("'keys.frames' must be sorted and distinct")
        if not isinstance(easings, list) or len(easings) != len(frames_k):
            raise r.fail("'keys.easings' must name one easing per key")
        for e in easings:
            if not isinstance(e, str) or e not in EASING_NAMES:
                raise r.fail(f"unknown easing {e!r:.40} (known: {', '.join(EASING_NAMES)})")
        nk, nj = len(frames_k), joints_of("a key-pose")
        kq = r.array(kd.get("rotations"), "key rotations", "f", (nk, nj, 4), max(nk, nj))
        kt = r.array(kd.get("translations"), "key translations", "f", (nk, 3), nk)
        _quats(r, kq, "key-poses")
        if np.any(np.abs(kt) > MAX_COORDINATE):
            raise r.fail(f"key translations: beyond {MAX_COORDINATE:g} from the origin")
        ks = None
        if kd.get("stretches") is not None:  # version 3 on
            ks = r.array(kd["stretches"], "key stretches", "f", (nk, nj), max(nk, nj))
        try:
            keys = tuple((f, KeyPose(_exact_pose(kq[i], kt[i], None if ks is None else ks[i]), e))
                         for i, (f, e) in enumerate(zip(frames_k, easings)))
        except DualPoseError as exc:
            raise r.fail(f"key-poses: {exc}") from None

    timeline = _settings(r, m.get("timeline", {}), Timeline, "timeline", TIMELINE_FIELDS)
    if timeline.end < timeline.start:
        raise r.fail(f"the timeline ends ('timeline.end' {timeline.end}) before it starts "
                     f"('timeline.start' {timeline.start})")
    smoothing = _smoothing(r, m.get("smoothing", {}), n_vertices, rig)
    view = None
    if m.get("view") is not None:
        view = _view(r, m["view"])
    return DocumentState(
        source_path=None if src is None else Path(src), mesh=mesh, report=report,
        repairs=repairs, skeleton=skeleton, rig=rig, pose=pose, keys=keys, timeline=timeline,
        smoothing=smoothing, view=view, orientation=_orientation(r, m.get("orientation"), mesh))


def _orientation(r: _Reader, d: Any, mesh: TriMesh | None) -> Orientation:
    """The stored orientation; a file before version 4 gets its mesh's detected one."""
    if d is None:
        return Orientation() if mesh is None else detect_orientation(mesh.vertices, mesh.faces)
    od = _obj(r, d, "orientation")
    try:
        return Orientation(str(od.get("up")), str(od.get("forward")))
    except ValueError as exc:
        raise r.fail(f"'orientation' is invalid: {exc}") from None


def _view(r: _Reader, vw: Any) -> tuple[tuple[float, float, float], ...]:
    """The camera: position, focal point and up, which must make a view (a distance between the
    two points, an up that is not zero nor along the line of sight)."""
    if not isinstance(vw, list) or len(vw) != 3:
        raise r.fail("'view' must be [position, focal point, up]")
    pos, focal, up = (_vec3(r, v, "view") for v in vw)
    sight = focal - pos
    span = max(float(np.abs(pos).max()), float(np.abs(focal).max()), 1.0)
    if np.linalg.norm(sight) <= 1e-9 * span:
        raise r.fail("'view': the camera's position and focal point coincide")
    if np.linalg.norm(np.cross(sight / np.linalg.norm(sight), up)) <= 1e-9 * max(
            float(np.linalg.norm(up)), 1e-300):
        raise r.fail("'view': the up direction is zero or along the line of sight")
    return tuple(tuple(float(x) for x in v) for v in (pos, focal, up))


def _smoothing(r: _Reader, d: Any, n_vertices: int | None, rig: Rig | None) -> SmoothingSettings:
    """The smoothing settings; a version-1 file has no region (Everywhere) and no curves."""
    from dataclasses import replace

    d = dict(_obj(r, d, "smoothing"))
    sel_ref = d.pop("selection", None)
    refs_raw = d.pop("references", [])
    sm = _settings(r, d, SmoothingSettings, "smoothing", SMOOTHING_FIELDS)
    try:
        check_parameters(sm.lam, sm.mu, sm.iterations)
    except DualPoseError as exc:
        raise r.fail(f"'smoothing.lam' and 'smoothing.mu' make no Taubin filter: {exc}") from None
    selection: tuple[int, ...] = ()
    if sel_ref is not None:
        sel = r.array(sel_ref, "smoothing selection", "i", (None,),
                      MAX_VERTICES if n_vertices is None else n_vertices)
        if sel.size and (sel.min() < 0 or (n_vertices is not None and sel.max() >= n_vertices)):
            raise r.fail("the smoothing selection refers to vertices that do not exist")
        selection = tuple(int(i) for i in np.unique(sel))
    if not isinstance(refs_raw, list) or len(refs_raw) > MAX_JOINTS:
        raise r.fail("'smoothing.references' must be a list")
    nj = rig.n_joints if rig is not None else 0
    refs = []
    for c in refs_raw:
        c = _obj(r, c, "smoothing.references[]")
        parts = {k: c.get(k, []) for k in ("limb", "params", "radii", "points", "anchors")}
        if not all(k in c for k in ("limb", "params", "radii")) or not all(
                isinstance(v, list) and len(v) <= MAX_CURVE_POINTS for v in parts.values()):
            raise r.fail("a reference curve needs limb, params and radii lists")
        joints = [_number(r, j, "reference limb", integer=True)
                  for j in parts["limb"] + parts["anchors"]]
        if any(not 0 <= j < nj for j in joints):
            raise r.fail(f"a reference curve does not fit the rig (joints must lie in "
                         f"0..{nj - 1})")
        limb = tuple(int(j) for j in parts["limb"])
        params = tuple(_real(0.0, 1.0)(r, x, "reference params") for x in parts["params"])
        radii = tuple(_real(0.0, MAX_COORDINATE, open_low=True)(r, x, "reference radii")
                      for x in parts["radii"])
        points = tuple(tuple(float(x) for x in _vec3(r, p, "reference points"))
                       for p in parts["points"])
        anchors = tuple(int(j) for j in parts["anchors"])
        if (len(limb) < 2 or len(params) < 2 or len(params) != len(radii)
                or (anchors and len(anchors) != len(points))):
            raise r.fail("a reference curve does not fit the rig")
        refs.append(ReferenceCurve(limb, params, radii, points, anchors))
    return replace(sm, selection=selection, references=tuple(refs))


def _repair(r: _Reader, d: Any) -> Any:
    d = _obj(r, d, "repairs[]")
    try:
        from geometry.repair import RepairRecord
    except ImportError:  # pragma: no cover
        return d
    name, count, message = d.get("name"), d.get("count"), d.get("message")
    if not isinstance(name, str) or not isinstance(message, str):
        raise r.fail("a repair record needs a name and a message")
    return RepairRecord(name, _integer(0, 2**62)(r, count, "repairs[].count"), message)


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
    except (ValueError, UnicodeDecodeError, zipfile.BadZipFile, OSError, EOFError,
            zlib.error) as exc:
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
        r = _Reader(zf, m, path.name)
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
