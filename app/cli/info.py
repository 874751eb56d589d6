"""``dualpose info MESH [--json]``: the validation report of a mesh file."""

from __future__ import annotations

import argparse
import json

from geometry.meshio import load_mesh


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("mesh", help="mesh file (OBJ, PLY, STL, OFF, glTF/GLB)")
    parser.add_argument("--json", action="store_true", help="print the report as JSON")


def run(args: argparse.Namespace) -> int:
    mesh = load_mesh(args.mesh)
    report = {"vertices": mesh.n_vertices, "faces": mesh.n_faces}
    print(json.dumps(report, indent=2) if args.json else report)
    return 0
