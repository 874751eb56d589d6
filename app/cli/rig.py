"""``dualpose rig MESH -o RIG.txt``: skeleton, bones and skin weights in RigNet text format.

The skeleton comes from :func:`geometry.skeleton.extract_skeleton`, or from ``--skeleton`` (a
skeleton ``.json``, or a rig ``.txt``/``.glb`` whose joints are used as they are: a rig with skin
weights only binds the joints that carry weight there, so a root on the floor stays empty).
Prints one line per step and the binding's notes.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from app.core.rigging import named_bones
from geometry.atomic import check_writable
from geometry.binding import MAX_JOINTS, METHODS, bind_skin_result
from geometry.errors import DualPoseError
from geometry.io.meshio import load_mesh
from geometry.io.rignet import write_rignet
from geometry.mesh import TriMesh
from geometry.metrics.skin_metrics import ground_truth_bindable
from geometry.rig import Rig
from geometry.skeleton import Skeleton


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("mesh", help="mesh file (OBJ, PLY, STL, OFF, glTF/GLB)")
    parser.add_argument("-o", "--output", required=True, metavar="RIG.txt", help="RigNet rig out")
    parser.add_argument(
        "--method",
        choices=METHODS,
        default="domain",
        help="domain: the paper's domain-ball binding (default); heat: Pinocchio bone heat",
    )
    parser.add_argument(
        "--max-influences", type=int, default=4, metavar="K", help="joints per vertex (default 4)"
    )
    parser.add_argument(
        "--skeleton",
        metavar="SKEL",
        help="use this skeleton (.json) or rig (.txt, .glb) instead of extracting one",
    )
    parser.add_argument(
        "--bones-per-linkage",
        type=int,
        metavar="N",
        help="bones along every linkage (default: from each limb's length and curvature)",
    )


def _bones_for(skel: Skeleton, args: argparse.Namespace, mesh: TriMesh) -> Rig:
    """The skeleton's rig, refused before it is built when it has too many joints to bind."""
    k = args.bones_per_linkage
    limit = MAX_JOINTS[args.method]
    if k is not None and skel.n_nodes + len(skel.linkages) * (k - 1) > limit:
        raise DualPoseError(
            f"--bones-per-linkage {k} gives {skel.n_nodes + len(skel.linkages) * (k - 1)} "
            f"joints on this skeleton's {len(skel.linkages)} linkages; {args.method} binding "
            f"handles at most {limit}"
        )
    return named_bones(mesh, skel, bones_per_linkage=k)


def _rig_for(args: argparse.Namespace, mesh: TriMesh) -> tuple[Rig, str]:
    if args.skeleton:
        from app.cli.eval_rig import load_rig_like

        loaded = load_rig_like(args.skeleton, n_vertices=mesh.n_vertices)
        if isinstance(loaded, Rig):
            return loaded, f"rig {Path(args.skeleton).name}"
        return _bones_for(loaded, args, mesh), f"skeleton {Path(args.skeleton).name}"
    from geometry.skeleton import extract_skeleton

    skel = extract_skeleton(mesh)
    return _bones_for(skel, args, mesh), "extracted skeleton"


def run(args: argparse.Namespace) -> int:
    if args.max_influences < 1:
        raise DualPoseError("--max-influences must be at least 1")
    limit = MAX_JOINTS[args.method]
    if args.bones_per_linkage is not None and not 1 <= args.bones_per_linkage <= limit:
        raise DualPoseError(f"--bones-per-linkage must be between 1 and {limit} for "
                            f"{args.method} binding")
    out = check_writable(args.output)
    mesh = load_mesh(args.mesh)
    t0 = time.perf_counter()
    rig, source = _rig_for(args, mesh)
    t_skel = time.perf_counter() - t0
    bindable = None
    if rig.weights is not None and rig.weights.shape[0] == mesh.n_vertices:
        bindable = ground_truth_bindable(rig)
    result = bind_skin_result(
        mesh, rig, method=args.method, max_influences=args.max_influences, bindable=bindable
    )
    write_rignet(out, rig.with_weights(result.weights))
    print(
        f"{Path(args.mesh).name}: {rig.n_joints} joints from {source} ({t_skel:.2f} s), "
        f"{args.method} binding of {mesh.n_vertices} vertices {result.timings['total']:.2f} s "
        f"-> {out}"
    )
    for note in result.notes:
        print(f"note: {note}")
    return 0
