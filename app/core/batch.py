"""Rigging a library of meshes on a Dask cluster: ``dualpose batch`` and :func:`rig_library`.

Each mesh is one task, submitted by its path: the worker reads the file itself
(:func:`rig_mesh`), so the client never holds a mesh.  A task validates the mesh (the report is
kept), repairs it when asked (:func:`geometry.repair.repair_mesh`), extracts the skeleton and
names its bones (paper III-A, :func:`app.core.rigging.named_bones`), binds the skin (IV-A,
:func:`geometry.binding.bind_skin_result`), writes the RigNet text rig (as ``dualpose rig``
does) and/or the ``.glb`` (:func:`app.core.export.export_document`, as ``dualpose export``
does) and, with a ground-truth folder, scores the rig with ``dualpose eval-rig``'s metric
blocks (:data:`app.cli.eval_rig.BLOCKS`).  Every file is written through
:mod:`geometry.atomic`, so a killed worker leaves no half-written output.

The client appends one JSON line per mesh to ``manifest.jsonl`` in the output folder as results
arrive (one ``write`` of the whole line, then ``fsync``): status, seconds per stage, counts,
metrics, and the error of a failure.  A mesh that fails (unreadable, or a stage raising) gets a
``failed`` row and the batch goes on; a worker that dies mid-task (killed, or over its memory
limit) has its mesh retried on another worker, at most :data:`ALLOWED_FAILURES` times.  With
``resume`` the meshes whose last row is ``ok`` (and whose outputs are there) are not redone.

Without a scheduler address a :class:`distributed.LocalCluster` of worker processes (one thread
each) runs the tasks; with one, the same tasks go to that cluster.

References
----------
Chen, Wu, Lin, Su (2009), sections III-A (skeleton) and IV-A (binding).
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import logging
import math
import os
import socket
import time
import uuid
from collections.abc import Callable, Iterator
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, Literal

logger = logging.getLogger(__name__)

#: the manifest's name in the output folder
MANIFEST = "manifest.jsonl"
#: the stages of one mesh, in order (``repair`` and ``evaluate`` only when asked)
STAGES = ("load", "validate", "repair", "skeleton", "bind", "write", "evaluate")
#: what a batch writes per mesh: the ``.glb``, the RigNet ``.txt``, or both
EXPORTS = ("glb", "txt", "both")
#: workers a mesh may be running on when they die before it is given up (Dask's
#: ``distributed.scheduler.allowed-failures``): a mesh is tried at most three times, so a
#: worker lost by chance is survived and a mesh that exhausts memory every time is not retried
#: for ever
ALLOWED_FAILURES = 2
#: ground-truth rig names tried for mesh ``NAME.*``, in order
GROUND_TRUTH_NAMES = ("{}_rig.txt", "{}.txt", "{}.glb", "{}.gltf", "{}.json")

Row = dict[str, Any]


@dataclasses.dataclass(frozen=True)
class BatchOptions:
    """What is done to each mesh.

    Attributes
    ----------
    method : str
        Skin binding: ``"domain"`` (the paper's) or ``"heat"`` (bone heat).
    export : str
        ``"glb"``, ``"txt"`` (RigNet) or ``"both"``.
    repair : bool
        Repair the mesh (:func:`geometry.repair.repair_mesh`) before rigging it.
    ground_truth : str or None
        Folder of ground-truth rigs (``NAME_rig.txt``, ``NAME.txt``, ``NAME.glb`` ...) to score
        each rig against.
    max_influences : int
        Joints per vertex.
    """

    method: str = "domain"
    export: Literal["glb", "txt", "both"] = "both"
    repair: bool = False
    ground_truth: str | None = None
    max_influences: int = 4


# ---------------------------------------------------------------------------------------------
# one mesh (runs on a worker)


class _Stages:
    """Seconds per stage, and the stage running when something raised."""

    def __init__(self) -> None:
        self.times: dict[str, float] = {}
        self.current: str | None = None

    @contextlib.contextmanager
    def __call__(self, name: str) -> Iterator[None]:
        self.current = name
        t0 = time.perf_counter()
        try:
            yield
        finally:
            self.times[name] = time.perf_counter() - t0


def ground_truth_for(mesh_path: str | Path, folder: str | Path) -> Path | None:
    """The ground-truth rig of ``mesh_path`` in ``folder`` (see :data:`GROUND_TRUTH_NAMES`)."""
    stem = Path(mesh_path).stem
    for pattern in GROUND_TRUTH_NAMES:
        candidate = Path(folder) / pattern.format(stem)
        if candidate.is_file():
            return candidate
    return None


def output_paths(out_dir: str | Path, key: str, export: str) -> dict[str, str]:
    """The files a mesh named ``key`` (its path under the source folder) gets in ``out_dir``."""
    base = Path(out_dir) / Path(key).with_suffix("")
    kinds = ("glb", "txt") if export == "both" else (export,)
    return {kind: str(base.with_name(base.name + ("_rig.txt" if kind == "txt" else ".glb")))
            for kind in kinds}


def _finite(value: Any) -> Any:
    """``value`` with non-finite floats as None (the manifest is strict JSON)."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_finite(v) for v in value]
    if hasattr(value, "item"):  # a numpy scalar
        return _finite(value.item())
    return value


def _evaluate(rig: Any, mesh: Any, gt_path: Path) -> dict[str, Any]:
    """``dualpose eval-rig``'s report of ``rig`` against the rig at ``gt_path``."""
    import numpy as np

    from app.cli.eval_rig import BLOCKS, Inputs, load_rig_like

    inp = Inputs(rig, load_rig_like(gt_path, n_vertices=mesh.n_vertices), mesh)
    with np.errstate(all="ignore"):  # a non-finite figure is written as null
        return _finite({name: block(inp) for name, block in BLOCKS.items()})


def _write(mesh: Any, rig: Any, source: Path, outputs: dict[str, str]) -> None:
    from app.core.export import export_document
    from app.document.document import DocumentState
    from geometry.io.rignet import write_rignet

    for path in outputs.values():
        Path(path).parent.mkdir(parents=True, exist_ok=True)
    if "txt" in outputs:
        write_rignet(outputs["txt"], rig)
    if "glb" in outputs:
        export_document(outputs["glb"], DocumentState(source_path=source, mesh=mesh, rig=rig))


def _error_text(exc: BaseException) -> str:
    from geometry.errors import DualPoseError

    if isinstance(exc, MemoryError):
        return "out of memory"
    text = str(exc).strip().splitlines()
    message = text[0] if text else ""
    return message if isinstance(exc, DualPoseError) else f"{type(exc).__name__}: {message}"


def new_row(key: str, path: str | Path) -> Row:
    """A manifest row of a mesh that has not been rigged (yet)."""
    return {"mesh": key, "path": str(path), "status": "failed", "stage": None, "error": None,
            "times": {}, "vertices": None, "faces": None, "joints": None, "validation": None,
            "repairs": [], "notes": [], "outputs": {}, "ground_truth": None, "metrics": None,
            "cpu_seconds": None, "worker": None, "finished": None}


def rig_mesh(path: str, out_dir: str, key: str, options: BatchOptions) -> Row:
    """Rig one mesh file and return its manifest row (the task of a batch; never raises).

    Parameters
    ----------
    path : str
        The mesh file, read here (on the worker).
    out_dir : str
        Where its outputs go (:func:`output_paths`).
    key : str
        Its name in the manifest: its path under the batch's source folder.
    options : BatchOptions

    Returns
    -------
    dict
        ``status`` ``"ok"`` or ``"failed"`` (then ``stage`` and ``error`` say where and why),
        ``times`` (seconds per stage and ``total``), ``cpu_seconds`` (the worker's CPU time
        meanwhile), ``vertices``/``faces`` of the mesh rigged
        (after the repair), ``joints``, the ``validation`` summary and problems of the mesh as
        read, ``outputs``, ``metrics`` (with a ground truth) and the ``worker``.
    """
    from app.core.rigging import named_bones
    from geometry.binding import bind_skin_result
    from geometry.io.meshio import load_mesh
    from geometry.repair import repair_mesh
    from geometry.skeleton import extract_skeleton
    from geometry.validate import validate_mesh

    row = new_row(key, path)
    row["worker"] = f"{socket.gethostname()}:{os.getpid()}"
    stage = _Stages()
    t_all, cpu_all = time.perf_counter(), time.process_time()
    try:
        with stage("load"):
            mesh = load_mesh(path)
        with stage("validate"):
            report = validate_mesh(mesh)
            row["validation"] = {"summary": report.summary(), "problems": report.problems(),
                                 "watertight": bool(report.watertight),
                                 "n_components": int(report.n_components)}
        if options.repair:
            with stage("repair"):
                repaired = repair_mesh(mesh)
                mesh = repaired.mesh
                row["repairs"] = [r.message for r in repaired.records]
        row["vertices"], row["faces"] = int(mesh.n_vertices), int(mesh.n_faces)
        with stage("skeleton"):
            rig = named_bones(mesh, extract_skeleton(mesh))
            row["joints"] = int(rig.n_joints)
        with stage("bind"):
            bound = bind_skin_result(mesh, rig, method=options.method,
                                     max_influences=options.max_influences)
            rig = rig.with_weights(bound.weights)
            row["notes"] = list(bound.notes)
        outputs = output_paths(out_dir, key, options.export)
        with stage("write"):
            _write(mesh, rig, Path(path), outputs)
        row["outputs"] = outputs
        gt = ground_truth_for(path, options.ground_truth) if options.ground_truth else None
        if gt is not None:
            row["ground_truth"] = str(gt)
            with stage("evaluate"):
                row["metrics"] = _evaluate(rig, mesh, gt)
        row["status"] = "ok"
    except Exception as exc:  # one bad mesh never stops the batch: its row says why
        logger.debug("%s failed at %s", key, stage.current, exc_info=True)
        row["stage"], row["error"] = stage.current, _error_text(exc)
    row["times"] = {**stage.times, "total": time.perf_counter() - t_all}
    # the worker's CPU time meanwhile: below ``total`` when the mesh waited for a core
    row["cpu_seconds"] = time.process_time() - cpu_all
    row["finished"] = datetime.now(timezone.utc).isoformat(timespec="seconds")
    return _finite(row)


# ---------------------------------------------------------------------------------------------
# the manifest (written by the client only)


def append_row(manifest: str | Path, row: Row) -> None:
    """Append ``row`` as one JSON line: a single ``write`` in append mode, then ``fsync``, so a
    reader sees whole rows only (a crash can at worst cut the last line, which
    :func:`read_manifest` skips)."""
    data = (json.dumps(row, allow_nan=False, sort_keys=True) + "\n").encode("utf-8")
    fd = os.open(manifest, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o666)
    try:
        view = memoryview(data)
        while view:
            view = view[os.write(fd, view):]
        os.fsync(fd)
    finally:
        os.close(fd)


def read_manifest(manifest: str | Path) -> dict[str, Row]:
    """The last row of each mesh in ``manifest`` (none when it does not exist); a line that is
    not a whole JSON object (cut by a crash) is skipped."""
    rows: dict[str, Row] = {}
    try:
        text = Path(manifest).read_text(encoding="utf-8")
    except FileNotFoundError:
        return rows
    for line in text.splitlines():
        try:
            row = json.loads(line)
        except json.JSONDecodeError:
            logger.warning("%s: skipped a line that is not a whole row", manifest)
            continue
        if isinstance(row, dict) and isinstance(row.get("mesh"), str):
            rows[row["mesh"]] = row
    return rows


def finished(row: Row | None) -> bool:
    """Whether a manifest row is a mesh rigged OK whose outputs are all there."""
    return (row is not None and row.get("status") == "ok"
            and all(Path(p).is_file() for p in row.get("outputs", {}).values()))


# ---------------------------------------------------------------------------------------------
# the batch (runs on the client)


def find_meshes(src: str | Path, pattern: str = "*.obj") -> dict[str, Path]:
    """``{key: path}`` of the meshes of ``src`` (a folder, searched with ``pattern``, which may
    hold ``**``; or one file), the key being the path under ``src``, in sorted order."""
    from geometry.errors import DualPoseError

    src = Path(src)
    if src.is_file():
        return {src.name: src}
    if not src.is_dir():
        raise DualPoseError(f"{src}: no such file or folder")
    return {p.relative_to(src).as_posix(): p for p in sorted(src.glob(pattern)) if p.is_file()}


def warm_up_pymeshlab() -> bool:
    """Run one pymeshlab filter on this thread; True when it is the main thread.

    A worker runs its tasks on a thread of its own.  When pymeshlab loads its filter plugins
    there (on the first filter a task calls), the process aborts on exit (glibc:
    ``malloc_consolidate(): unaligned fastbin chunk detected``); loaded once on the main thread
    first, it exits cleanly.  :class:`PymeshlabWarmUp` does this on every worker.
    """
    import threading

    import numpy as np
    import pymeshlab

    ms = pymeshlab.MeshSet()
    tetrahedron = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]], dtype=np.int32)
    ms.add_mesh(pymeshlab.Mesh(vertex_matrix=np.vstack([np.zeros(3), np.eye(3)]),
                               face_matrix=tetrahedron))
    ms.meshing_surface_subdivision_midpoint(iterations=1, threshold=pymeshlab.PureValue(0.5),
                                            selected=False)
    return threading.current_thread() is threading.main_thread()


def _warm_up_plugin() -> Any:
    from distributed.diagnostics.plugin import WorkerPlugin

    class PymeshlabWarmUp(WorkerPlugin):
        """:func:`warm_up_pymeshlab` on each worker's event loop (its main thread) as it
        starts, before it runs a task; also on the workers that replace lost ones."""

        name = "dualpose-pymeshlab-warm-up"

        def setup(self, worker: Any) -> None:
            warm_up_pymeshlab()

    return PymeshlabWarmUp()


@contextlib.contextmanager
def connect(scheduler: str | None = None, *, workers: int | None = None,
            memory_limit: str | int | None = None,
            dashboard_address: str | None = ":8787") -> Iterator[Any]:
    """A :class:`distributed.Client` of the cluster at ``scheduler``, or of a new local cluster.

    The local cluster has ``workers`` processes (default: the cores) of one thread each, each
    limited to ``memory_limit`` (bytes or ``"4GiB"``; default ``"auto"``, the machine's memory
    over the workers): a worker past 95 % of it is restarted and its mesh retried elsewhere.
    Tasks whose workers die go on :data:`ALLOWED_FAILURES` times (the scheduler's setting; for
    a cluster of your own, start its scheduler with
    ``DASK_DISTRIBUTED__SCHEDULER__ALLOWED_FAILURES``).
    """
    import dask
    from distributed import Client, LocalCluster

    with dask.config.set({"distributed.scheduler.allowed-failures": ALLOWED_FAILURES}):
        if scheduler:
            try:
                client = Client(scheduler)
            except (OSError, ValueError) as exc:  # unreachable, or not an address
                from geometry.errors import DualPoseError

                raise DualPoseError(f"cannot reach the Dask scheduler {scheduler}: "
                                    f"{_error_text(exc)}") from None
            with client:
                client.register_plugin(_warm_up_plugin())
                yield client
            return
        with LocalCluster(n_workers=workers or os.cpu_count() or 1, threads_per_worker=1,
                          processes=True, memory_limit=memory_limit or "auto",
                          dashboard_address=dashboard_address) as cluster, \
                Client(cluster) as client:
            client.register_plugin(_warm_up_plugin())
            yield client


def describe(client: Any) -> str:
    """One line about a client's cluster: scheduler, workers, their memory, the dashboard."""
    info = client.scheduler_info()
    mem = [w.get("memory_limit") or 0 for w in info.get("workers", {}).values()]
    limit = f", memory limit {min(mem) / 2**30:.1f} GiB each" if mem and min(mem) else ""
    services = info.get("services", {})
    board = client.dashboard_link if "dashboard" in services else "not served (needs bokeh)"
    return (f"scheduler {info.get('address', '?')}: {len(mem)} worker"
            f"{'s' if len(mem) != 1 else ''}{limit}; dashboard {board}")


def _lost_row(key: str, path: Path, exc: BaseException) -> Row:
    """The row of a mesh whose task ended without a row (its workers died, it was cancelled)."""
    from distributed import KilledWorker

    row = new_row(key, path)
    if isinstance(exc, KilledWorker):
        row["error"] = (f"the worker running it died {ALLOWED_FAILURES + 1} times (out of "
                        "memory? see --memory-limit)")
    else:
        row["error"] = _error_text(exc)
    row["finished"] = datetime.now(timezone.utc).isoformat(timespec="seconds")
    return row


def rig_library(src: str | Path, out: str | Path, *, pattern: str = "*.obj",
                options: BatchOptions | None = None, workers: int | None = None,
                scheduler: str | None = None, memory_limit: str | int | None = None,
                resume: bool = False, progress: bool = False,
                dashboard_address: str | None = ":8787",
                say: Callable[[str], None] | None = None) -> list[Row]:
    """Rig every mesh of ``src`` on a Dask cluster; the manifest rows, one per mesh.

    Parameters
    ----------
    src : str or Path
        A folder of meshes (``pattern`` picks them) or one mesh file.
    out : str or Path
        The output folder (made when missing): the rigs and ``manifest.jsonl``.
    pattern : str
        Glob of the meshes under ``src``, e.g. ``"*.obj"`` or ``"**/*.glb"``.
    options : BatchOptions, optional
        What is done per mesh (default :class:`BatchOptions`).
    workers, memory_limit, scheduler, dashboard_address
        The cluster (see :func:`connect`).
    resume : bool
        Keep the manifest and skip the meshes whose last row is ``ok`` with their outputs
        there; without it the manifest is started anew.
    progress : bool
        Show a progress bar (tqdm, on stderr).
    say : callable, optional
        Gets a line about the cluster (its dashboard) once connected.

    Returns
    -------
    list of dict
        The last manifest row of every mesh, in the order of ``src`` (see :func:`rig_mesh`).
    """
    from distributed import as_completed
    from tqdm import tqdm

    from geometry.atomic import check_folder_writable, remove_stale_temporaries

    options = options or BatchOptions()
    meshes = find_meshes(src, pattern)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    check_folder_writable(out, what=f"into {out}")
    manifest = out / MANIFEST
    if not resume:
        manifest.unlink(missing_ok=True)
    rows = read_manifest(manifest)
    todo = {k: p for k, p in meshes.items() if not finished(rows.get(k))}
    if len(todo) < len(meshes):
        logger.info("resuming: %d of %d meshes are done", len(meshes) - len(todo), len(meshes))
    if todo:
        with connect(scheduler, workers=workers, memory_limit=memory_limit,
                     dashboard_address=dashboard_address) as client:
            if say is not None:
                say(describe(client))
            # the largest files first, so that a long mesh does not start last
            order = sorted(todo, key=lambda k: -todo[k].stat().st_size)
            futures = {client.submit(rig_mesh, str(todo[k].resolve()), str(out.resolve()), k,
                                     options, key=f"rig-{k}-{uuid.uuid4().hex[:8]}",
                                     pure=False, priority=len(order) - i): k
                       for i, k in enumerate(order)}
            bar = tqdm(total=len(meshes), initial=len(meshes) - len(todo), unit="mesh",
                       disable=not progress, dynamic_ncols=True)
            with bar:
                for future in as_completed(futures):
                    key = futures[future]
                    try:
                        row = future.result()
                    except Exception as exc:  # its workers died, or it was cancelled
                        row = _lost_row(key, todo[key], exc)
                    future.release()
                    append_row(manifest, row)
                    rows[key] = row
                    bar.set_postfix_str(f"{key} {row['status']}", refresh=False)
                    bar.update()
        remove_stale_temporaries(out)
    return [rows[k] for k in meshes if k in rows]


# ---------------------------------------------------------------------------------------------
# the summary


def _cell(value: Any) -> str:
    if value is None:
        return "-"
    if isinstance(value, float):
        return f"{value:.4f}" if abs(value) < 100 else f"{value:.0f}"
    return str(value)


def summary_table(rows: list[Row]) -> str:
    """The rows as a table: status, counts, seconds, the main metrics, the error."""
    header = ("mesh", "status", "vertices", "faces", "joints", "seconds", "CD-J2J", "CD-J2B",
              "CD-B2B", "precision", "recall", "error")
    lines = [header]
    for r in rows:
        m = r.get("metrics") or {}
        skel, skin = m.get("skeleton") or {}, m.get("skin") or {}
        lines.append((r["mesh"], r["status"], _cell(r.get("vertices")), _cell(r.get("faces")),
                      _cell(r.get("joints")), f"{r.get('times', {}).get('total', 0.0):.2f}",
                      _cell(skel.get("cd_j2j")), _cell(skel.get("cd_j2b")),
                      _cell(skel.get("cd_b2b")), _cell(skin.get("precision")),
                      _cell(skin.get("recall")),
                      "" if r["status"] == "ok" else f"{r.get('stage') or '-'}: {r.get('error')}"))
    widths = [max(len(line[i]) for line in lines) for i in range(len(header) - 1)]
    text = ["  ".join(c.ljust(w) for c, w in zip(line[:-1], widths)) + "  " + line[-1]
            for line in lines]
    ok = sum(r["status"] == "ok" for r in rows)
    text.append(f"{ok} of {len(rows)} meshes rigged, {len(rows) - ok} failed")
    return "\n".join(t.rstrip() for t in text)
