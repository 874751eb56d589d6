"""``dualpose export PROJECT_OR_MESH -o OUT.glb|.gltf``: the skinned character as glTF 2.0.

A ``.dualpose`` project exports its mesh, rig and key-poses (interpolated over the timeline's
frame range as one animation clip).  A rigged glTF is re-exported with its skin and clips.  A bare
mesh (OBJ, PLY, STL, OFF, glTF) is rigged automatically (skeleton extraction, bones, skin
binding: :func:`app.core.rigging.auto_rig`) and exported in its rest pose; ``--rig none`` exports
it bound to a single root joint instead.

``--corrective`` (projects) adds a morph target per key-pose that makes any engine show the
project's smoothing method (full-resolution Taubin or dual-resolution) exactly at the keys.  The
writing is :func:`app.core.export.export_document`'s, as File > Export glTF's in the window.
"""

from __future__ import annotations

import argparse
import dataclasses
import logging
import time
from pathlib import Path

from app.core.export import CannotBake, GltfExport, export_document
from app.core.pipeline import METHODS, with_method
from app.core.rigging import auto_rig, single_joint_rig, with_skin
from app.document.document import DocumentState
from app.document.project_io import SUFFIX, load_project
from geometry.atomic import check_writable
from geometry.errors import DualPoseError
from geometry.io.gltf_export import export_gltf
from geometry.io.gltf_skin import gltf_has_skin, read_gltf_animations, read_gltf_rig
from geometry.io.meshio import load_mesh

logger = logging.getLogger(__name__)

#: how to fix what :class:`app.core.export.CannotBake` names, on the command line
REMEDY = {"smoothing": "pass --method TAUBIN_FULL or DUAL_RESOLUTION",
          "keys": "key a pose in the window first"}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("input", metavar="PROJECT_OR_MESH",
                        help=f"a {SUFFIX} project or a mesh file (OBJ, PLY, STL, OFF, glTF/GLB)")
    parser.add_argument("-o", "--output", required=True, metavar="OUT.glb",
                        help="output file: .glb (binary) or .gltf (JSON, buffer embedded)")
    parser.add_argument("--rig", choices=("auto", "none"), default="auto",
                        help="for a bare mesh (or a project without a rig): rig it "
                        "automatically (default) or bind everything to one root joint")
    parser.add_argument("--clip-name", default=None,
                        help="name of the active action's clip (default: the action's name)")
    parser.add_argument("--corrective", action="store_true",
                        help="(projects) add a morph target per key-pose holding the "
                        "smoothed result of the project's deformation method")
    parser.add_argument("--method", choices=tuple(METHODS),
                        help="with --corrective: the deformation method to bake (default: "
                        "the project's)")


def _document(src: Path, args: argparse.Namespace) -> DocumentState:
    """The project, or the bare mesh, as a document with a skinned rig (bound, or made by
    ``--rig``: a rig made here has no keys)."""
    if src.suffix.lower() == SUFFIX:
        state = load_project(src)
        if state.mesh is None:
            raise DualPoseError(f"{src.name} holds no mesh to export")
    else:
        state = DocumentState(source_path=src, mesh=load_mesh(src))
    assert state.mesh is not None
    if state.rig is None:
        rig = single_joint_rig(state.mesh) if args.rig == "none" else auto_rig(state.mesh)
        return dataclasses.replace(state, rig=rig, keys=())
    return with_skin(state)


def _export(src: Path, out: Path, args: argparse.Namespace) -> GltfExport:
    """A rigged glTF re-exported with its own skin and clips, else the document's export."""
    if src.suffix.lower() in (".glb", ".gltf") and gltf_has_skin(src):
        mesh, rig = read_gltf_rig(src)
        clips = read_gltf_animations(src, rig)
        path = export_gltf(out, mesh, rig, clips)
        return GltfExport(path, mesh, rig, tuple(clips))
    state = with_method(_document(src, args), args.method)
    try:
        return export_document(out, state, clip_name=args.clip_name,
                               corrective=args.corrective)
    except CannotBake as exc:
        raise DualPoseError(f"{exc}: {REMEDY[exc.missing]}") from None


def run(args: argparse.Namespace) -> int:
    src, out = Path(args.input), Path(args.output)
    if out.suffix.lower() not in (".glb", ".gltf"):
        raise DualPoseError(f"the output must end in .glb or .gltf, not {out.name!r}")
    check_writable(out)
    t0 = time.perf_counter()
    if args.corrective and src.suffix.lower() != SUFFIX:
        raise DualPoseError("--corrective needs a project: its key-poses and smoothing "
                            "settings say what to bake")
    done = _export(src, out, args)
    frames = done.clips[0].n_frames if done.clips else 0
    shapes = f", {done.n_shapes} corrective shapes" if args.corrective else ""
    n = len(done.clips)
    print(f"{src.name}: {done.mesh.n_vertices} vertices, {done.rig.n_joints} joints, "
          f"{n} clip{'s' if n != 1 else ''} ({frames} frames{shapes}), "
          f"{time.perf_counter() - t0:.2f} s -> {done.path}")
    return 0
