"""``dualpose skeleton MESH -o SKEL.json [--rig-txt OUT.txt]``: extract a skeleton from a mesh.

Prints one line: nodes by type, linkages, time.  The JSON is
:func:`geometry.skeleton.skeleton_to_dict`; ``--rig-txt`` also writes the joint hierarchy of
:func:`geometry.skeleton.skeleton_to_rig` in RigNet text format.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from geometry.atomic import check_writable, write_atomic
from geometry.errors import DualPoseError
from geometry.io.meshio import load_mesh
from geometry.io.rignet import write_rignet
from geometry.skeleton import NodeKind, extract_skeleton, skeleton_to_dict, skeleton_to_rig


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("mesh", help="mesh file (OBJ, PLY, STL, OFF, glTF/GLB)")
    parser.add_argument("-o", "--output", required=True, metavar="SKEL.json", help="skeleton JSON")
    parser.add_argument("--rig-txt", metavar="OUT.txt", help="also write a RigNet text rig")
    parser.add_argument(
        "--persistence",
        type=float,
        default=0.04,
        help="minimum limb length kept as an end point, fraction of the diagonal (default 0.04)",
    )


def run(args: argparse.Namespace) -> int:
    if not 0.0 < args.persistence < 1.0:
        raise DualPoseError("--persistence must be between 0 and 1")
    out = check_writable(args.output)
    if args.rig_txt:
        check_writable(args.rig_txt)
    mesh = load_mesh(args.mesh)
    t0 = time.perf_counter()
    skel = extract_skeleton(mesh, end_persistence=args.persistence)
    dt = time.perf_counter() - t0
    write_atomic(out, json.dumps(skeleton_to_dict(skel)))
    if args.rig_txt:
        write_rignet(args.rig_txt, skeleton_to_rig(skel))
    counts = np.bincount(skel.kinds, minlength=3)
    print(
        f"{Path(args.mesh).name}: {skel.n_nodes} nodes ({counts[NodeKind.END]} end, "
        f"{counts[NodeKind.JOINT]} joint, {counts[NodeKind.CONNECTION]} connection), "
        f"{len(skel.linkages)} linkages, {dt:.2f} s -> {out}"
    )
    return 0
