"""Batch rigging (:func:`app.core.batch.rig_library`): throughput on 1 and 2 workers, and a
two-node cluster giving the same manifest.

    python -m tests.bench.bench_batch [--max-faces N] [--out DIR]

The library is the meshes of ../shared/data/meshes (each once; ``--max-faces`` leaves out the
larger ones), rigged with the default options (domain binding, ``.glb`` and RigNet text) and
scored against ../shared/data/rigs where a ground truth is there.  It is rigged

1. on a local cluster of one worker process, then of two: meshes per minute (the cluster's
   start-up left out) and their ratio, the scaling (at best 2 on two cores);
2. on a cluster started as on two hosts, a ``dask scheduler`` and two ``dask worker``
   processes (each with a folder of its own) on this machine, through ``--scheduler``: its
   manifest must match the local run's row by row (status, vertices, faces, joints and every
   metric, to 1e-9 relative).

The machine's two cores are shared with other work: the load average is printed before and
after, and the scaling is only as good as the cores that were free.
"""

from __future__ import annotations

import argparse
import math
import os
import shutil
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from app.core.batch import BatchOptions, Row, rig_library
from geometry.io.meshio import load_mesh

REPO = Path(__file__).resolve().parents[2]
DATA = REPO.parent / "shared" / "data"


def library(folder: Path, max_faces: int | None) -> Path:
    """The shared meshes (at most ``max_faces`` faces each) linked into ``folder``."""
    folder.mkdir(parents=True, exist_ok=True)
    for mesh in sorted((DATA / "meshes").glob("*.obj")):
        if max_faces is None or load_mesh(mesh).n_faces <= max_faces:
            os.symlink(mesh, folder / mesh.name)
    return folder


def timed(src: Path, out: Path, **kwargs: Any) -> tuple[list[Row], float]:
    """The rows of a batch and its seconds from the first submission to the last row."""
    started: list[float] = []
    rows = rig_library(src, out, options=BatchOptions(ground_truth=str(DATA / "rigs")),
                       dashboard_address=None, say=lambda _: started.append(time.perf_counter()),
                       **kwargs)
    return rows, time.perf_counter() - started[0]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@contextmanager
def two_nodes(root: Path) -> Iterator[str]:
    """``dask scheduler`` and two ``dask worker`` processes, as a user starts them on two
    hosts (one process of one thread each, a local folder each); yields the address."""
    port = free_port()
    address = f"tcp://127.0.0.1:{port}"
    dask = [sys.executable, "-m", "dask"]
    env = {**os.environ, "DASK_DISTRIBUTED__SCHEDULER__ALLOWED_FAILURES": "2",
           "PYTHONPATH": os.pathsep.join([str(REPO), *filter(None, sys.path)])}
    procs = [subprocess.Popen([*dask, "scheduler", "--host", "127.0.0.1", "--port", str(port),
                               "--dashboard-address", ":0"], env=env,
                              stderr=subprocess.DEVNULL)]
    try:
        for name in ("node-a", "node-b"):
            (root / name).mkdir()
            procs.append(subprocess.Popen(
                [*dask, "worker", address, "--name", name, "--nworkers", "1", "--nthreads", "1",
                 "--memory-limit", "4GiB", "--local-directory", str(root / name)],
                env=env, stderr=subprocess.DEVNULL, cwd=root / name))
        from distributed import Client

        with Client(address, timeout=60) as client:
            client.wait_for_workers(2, timeout=120)
        yield address
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in procs:
            try:
                p.wait(timeout=30)
            except subprocess.TimeoutExpired:
                p.kill()


def _figures(row: Row) -> dict[str, Any]:
    metrics = row.get("metrics") or {}
    flat = {f"{b}.{k}": v for b, block in metrics.items() for k, v in block.items()}
    return {"status": row["status"], "vertices": row["vertices"], "faces": row["faces"],
            "joints": row["joints"], **flat}


def differences(a: list[Row], b: list[Row]) -> tuple[list[str], float]:
    """What differs between two manifests (beyond 1e-9 relative) and the largest relative
    difference of a metric."""
    bad, worst = [], 0.0
    rb = {r["mesh"]: r for r in b}
    for ra in a:
        fa, fb = _figures(ra), _figures(rb.get(ra["mesh"], {"status": "missing", "vertices": None,
                                                          "faces": None, "joints": None}))
        for k in sorted(set(fa) | set(fb)):
            x, y = fa.get(k), fb.get(k)
            if isinstance(x, float) and isinstance(y, float):
                rel = abs(x - y) / max(abs(x), abs(y), 1e-300)
                worst = max(worst, rel)
                if not math.isclose(x, y, rel_tol=1e-9, abs_tol=1e-12):
                    bad.append(f"{ra['mesh']} {k}: {x} vs {y}")
            elif x != y:
                bad.append(f"{ra['mesh']} {k}: {x} vs {y}")
    return bad, worst


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--max-faces", type=int, default=0,
                    help="leave out the meshes above this many faces (default 0: none)")
    ap.add_argument("--out", type=Path, help="keep the outputs here (default: a temporary)")
    args = ap.parse_args(argv)
    os.environ.setdefault("DASK_LOGGING__DISTRIBUTED", "error")
    root = Path(tempfile.mkdtemp(prefix="bench_batch.")) if args.out is None else args.out
    src = library(root / "src", args.max_faces or None)
    n = len(list(src.iterdir()))
    print(f"{n} meshes of {DATA / 'meshes'}; load average before {os.getloadavg()}")
    try:
        runs = {}
        for workers in (1, 2):
            rows, seconds = timed(src, root / f"local{workers}", workers=workers,
                                  memory_limit="4GiB")
            runs[workers] = (rows, seconds)
            ok = sum(r["status"] == "ok" for r in rows)
            busy = sum(r["times"]["total"] for r in rows)
            cpu = sum(r["cpu_seconds"] or 0.0 for r in rows)
            print(f"{workers} worker{'s' if workers > 1 else ''}: {seconds:.1f} s, "
                  f"{60 * n / seconds:.1f} meshes/min ({ok} ok); the meshes' own seconds add up "
                  f"to {busy:.1f} ({100 * busy / (workers * seconds):.0f} % of the workers' "
                  f"time), of which a core ran them {100 * cpu / busy:.0f} %  "
                  f"load average {os.getloadavg()}")
        slower = (sum(r["times"]["total"] for r in runs[2][0])
                  / sum(r["times"]["total"] for r in runs[1][0]))
        print(f"scaling 2 workers / 1 worker: {runs[1][1] / runs[2][1]:.2f}x (noisy: the two "
              f"cores are shared; a mesh took {slower:.2f}x as long with two running at once)")
        with two_nodes(root) as address:
            rows, seconds = timed(src, root / "nodes", scheduler=address)
        print(f"two nodes (dask scheduler + 2 dask worker at {address}): {seconds:.1f} s, "
              f"{60 * n / seconds:.1f} meshes/min")
        bad, worst = differences(runs[2][0], rows)
        print(f"manifest of the two nodes vs the local run: {len(bad)} differences, largest "
              f"relative metric difference {worst:.1e}")
        for line in bad[:20]:
            print("  ", line)
        print(f"load average after {os.getloadavg()}")
        return 1 if bad else 0
    finally:
        if args.out is None:
            shutil.rmtree(root, ignore_errors=True)


if __name__ == "__main__":
    raise SystemExit(main())
