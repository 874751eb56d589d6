"""``dualpose batch SRC -o OUT``: rig a library of meshes on a Dask cluster.

Every mesh of SRC (``--glob``) is rigged as ``dualpose rig`` and exported as ``dualpose export``
would (``--export``), one task per mesh, on a local cluster of ``--workers`` processes or on the
cluster at ``--scheduler``; ``OUT/manifest.jsonl`` gets a row per mesh as it finishes, and a
summary table is printed at the end.  The work is :func:`app.core.batch.rig_library`'s.
"""

from __future__ import annotations

import argparse
import logging
import os
import sys

from app.core.batch import EXPORTS, BatchOptions, rig_library, summary_table
from geometry.binding import METHODS
from geometry.errors import DualPoseError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("src", metavar="SRC", help="folder of meshes (or one mesh file)")
    parser.add_argument("-o", "--output", required=True, metavar="OUT",
                        help="output folder: the rigs and manifest.jsonl")
    parser.add_argument("--glob", default="*.obj", metavar="PATTERN",
                        help='meshes of SRC to rig (default "*.obj"; "**/*.obj" for subfolders)')
    parser.add_argument("--workers", type=int, metavar="N",
                        help="local worker processes, one thread each (default: the cores)")
    parser.add_argument("--scheduler", metavar="ADDRESS",
                        help="run on this Dask cluster (tcp://HOST:8786) instead of a local one")
    parser.add_argument("--memory-limit", metavar="SIZE",
                        help='memory per local worker, e.g. "4GiB" (default: the machine\'s '
                        "memory over the workers); a worker past 95%% of it is restarted")
    parser.add_argument("--method", choices=METHODS, default="domain",
                        help="skin binding: domain (the paper's, default) or heat")
    parser.add_argument("--export", choices=EXPORTS, default="both",
                        help="write NAME.glb, the RigNet NAME_rig.txt, or both (default)")
    parser.add_argument("--ground-truth", metavar="DIR",
                        help="score each rig against DIR/NAME_rig.txt (or NAME.txt, .glb, "
                        ".json) with the metrics of dualpose eval-rig")
    parser.add_argument("--resume", action="store_true",
                        help="skip the meshes whose manifest row in OUT is ok")
    parser.add_argument("--repair", action="store_true", help="repair each mesh before rigging")
    parser.add_argument("--dashboard-address", default=":8787", metavar="[HOST]:PORT",
                        help="where a local cluster serves its dashboard (default :8787; :0 "
                        "picks a free port)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def _quiet_dask(verbose: bool) -> None:
    """Dask's own log at warning level (a worker over its memory, a lost worker) unless
    ``--verbose``; set in the environment too, for the worker processes it spawns."""
    level = "info" if verbose else "warning"
    os.environ.setdefault("DASK_LOGGING__DISTRIBUTED", level)
    logging.getLogger("distributed").setLevel(os.environ["DASK_LOGGING__DISTRIBUTED"].upper())


def run(args: argparse.Namespace) -> int:
    _quiet_dask(args.verbose)  # before dask is imported: it reads its settings then
    if args.workers is not None and args.workers < 1:
        raise DualPoseError("--workers must be at least 1")
    if args.scheduler and (args.workers is not None or args.memory_limit):
        raise DualPoseError("--workers and --memory-limit are for a local cluster; a cluster "
                            "of your own has them on its dask worker command lines")
    if args.memory_limit:
        from dask.utils import parse_bytes

        try:
            parse_bytes(args.memory_limit)
        except ValueError:
            raise DualPoseError(f"--memory-limit {args.memory_limit!r} is not a size; write "
                                'e.g. "4GiB" or "1500MB"') from None
    options = BatchOptions(method=args.method, export=args.export, repair=args.repair,
                           ground_truth=args.ground_truth)
    rows = rig_library(args.src, args.output, pattern=args.glob, options=options,
                       workers=args.workers, scheduler=args.scheduler,
                       memory_limit=args.memory_limit, resume=args.resume,
                       progress=not args.no_progress,
                       dashboard_address=args.dashboard_address,
                       say=lambda line: print(line, file=sys.stderr, flush=True))
    if not rows:
        raise DualPoseError(f"no mesh matches {args.glob!r} in {args.src}")
    print(summary_table(rows))
    return 0 if all(r["status"] == "ok" for r in rows) else 1
