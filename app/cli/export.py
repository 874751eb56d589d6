"""``dualpose export PROJECT_OR_MESH -o OUT.glb|.gltf``: the skinned character as glTF 2.0.

A ``.dualpose`` project exports its mesh, rig and key-poses (interpolated over the timeline's
frame range as one animation clip).  A rigged glTF is re-exported with its skin and clips.  A bare
mesh (OBJ, PLY, STL, OFF, glTF) is rigged
automatically (skeleton extraction, bones, skin binding) and exported in its rest pose;
``--rig none`` exports it bound to a single root joint instead.

``--corrective`` (projects) adds a morph target per key-pose that makes any engine show the
project's smoothing method (full-resolution Taubin or dual-resolution, :mod:`app.pipeline`)
exactly at the keys (:func:`geometry.io.gltf_export.export_gltf`, ``morph_frames``).
"""

from __future__ import annotations

import argparse
import dataclasses
import logging
import time
from pathlib import Path

import numpy as np
import scipy.sparse as sp

from app.document.document import DocumentState
from app.document.project_io import SUFFIX, load_project
from app.pipeline import METHODS, prepare_state
from geometry.animation import Clip, keys_to_clip
from geometry.atomic import check_writable
from geometry.deform import Method, deform_solve
from geometry.errors import DualPoseError
from geometry.io.gltf_export import export_gltf
from geometry.io.gltf_skin import gltf_has_skin, read_gltf_animations, read_gltf_rig
from geometry.io.meshio import load_mesh
from geometry.mesh import TriMesh
from geometry.rig import Rig, frames_from_positions

logger = logging.getLogger(__name__)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("input", metavar="PROJECT_OR_MESH",
                        help=f"a {SUFFIX} project or a mesh file (OBJ, PLY, STL, OFF, glTF/GLB)")
    parser.add_argument("-o", "--output", required=True, metavar="OUT.glb",
                        help="output file: .glb (binary) or .gltf (JSON, buffer embedded)")
    parser.add_argument("--rig", choices=("auto", "none"), default="auto",
                        help="for a bare mesh (or a project without a rig): rig it "
                        "automatically (default) or bind everything to one root joint")
    parser.add_argument("--clip-name", default="Animation", help="name of the exported clip")
    parser.add_argument("--corrective", action="store_true",
                        help="(projects) add a morph target per key-pose holding the "
                        "smoothed result of the project's deformation method")
    parser.add_argument("--method", choices=tuple(METHODS),
                        help="with --corrective: the deformation method to bake (default: "
                        "the project's)")


def single_joint_rig(mesh: TriMesh) -> Rig:
    """A rig of one root joint at the bounding-box centre carrying every vertex."""
    lo, hi = mesh.bounds
    weights = sp.csr_array((np.ones(mesh.n_vertices), (np.arange(mesh.n_vertices),
                                                       np.zeros(mesh.n_vertices, dtype=int))),
                           shape=(mesh.n_vertices, 1))
    return Rig(("root",), np.array([-1]), frames_from_positions(((lo + hi) / 2)[None]), weights)


def auto_rig(mesh: TriMesh) -> Rig:
    """Skeleton extraction, bones along the linkages and skin binding (paper III-A, IV-A)."""
    from geometry.binding import bind_skin
    from geometry.bones import rig_from_skeleton
    from geometry.orientation import detect_orientation
    from geometry.skeleton import extract_skeleton

    skeleton = extract_skeleton(mesh)
    rig = rig_from_skeleton(skeleton, orientation=detect_orientation(mesh.vertices, mesh.faces))
    return rig.with_weights(bind_skin(mesh, rig))


def corrective_frames(state: DocumentState, rig: Rig, clip: Clip | None,
                      method: str | None) -> list[tuple[int, np.ndarray]]:
    """``(clip sample, smoothed vertices)`` at every key-pose in the timeline's range."""
    sm = state.smoothing if method is None else dataclasses.replace(state.smoothing,
                                                                    method=method)
    if sm.method is Method.LBS:
        raise DualPoseError("the project deforms by plain LBS, so there is no smoothing to "
                            "bake: pass --method TAUBIN_FULL or DUAL_RESOLUTION")
    if clip is None:
        raise DualPoseError("the project has no key-poses: corrective shapes are made at keys")
    prepared = prepare_state(dataclasses.replace(state, rig=rig, smoothing=sm))
    assert prepared is not None
    t = state.timeline
    return [(f - t.start, deform_solve(prepared.data, clip.pose(f - t.start),
                                       with_normals=False).vertices)
            for f in state.key_frames() if t.start <= f <= t.end]


def run(args: argparse.Namespace) -> int:
    src, out = Path(args.input), Path(args.output)
    if out.suffix.lower() not in (".glb", ".gltf"):
        raise DualPoseError(f"the output must end in .glb or .gltf, not {out.name!r}")
    check_writable(out)
    t0 = time.perf_counter()
    clips = []
    morphs: list[tuple[int, np.ndarray]] = []
    if args.corrective and src.suffix.lower() != SUFFIX:
        raise DualPoseError("--corrective needs a project: its key-poses and smoothing "
                            "settings say what to bake")
    if src.suffix.lower() == SUFFIX:
        state = load_project(src)
        if state.mesh is None:
            raise DualPoseError(f"{src.name} holds no mesh to export")
        mesh, rig = state.mesh, state.rig
        if rig is not None and rig.weights is None:
            from geometry.binding import bind_skin

            rig = rig.with_weights(bind_skin(mesh, rig))
        if rig is not None and state.keys:
            tl = state.timeline
            clips.append(keys_to_clip(
                [f for f, _ in state.keys], [k.pose for _, k in state.keys],
                [k.easing for _, k in state.keys], start=tl.start, end=tl.end, fps=tl.fps,
                name=args.clip_name, joint_names=rig.names))
        if args.corrective:
            morphs = corrective_frames(state, rig, clips[0] if clips else None, args.method)
    elif src.suffix.lower() in (".glb", ".gltf") and gltf_has_skin(src):
        mesh, rig = read_gltf_rig(src)
        clips = read_gltf_animations(src, rig)
    else:
        mesh, rig = load_mesh(src), None
    if rig is None:
        rig = single_joint_rig(mesh) if args.rig == "none" else auto_rig(mesh)
    export_gltf(out, mesh, rig, clips, morph_frames=morphs)
    frames = clips[0].n_frames if clips else 0
    shapes = f", {len(morphs)} corrective shapes" if args.corrective else ""
    print(f"{src.name}: {mesh.n_vertices} vertices, {rig.n_joints} joints, "
          f"{len(clips)} clip{'s' if len(clips) != 1 else ''} ({frames} frames{shapes}), "
          f"{time.perf_counter() - t0:.2f} s -> {out}")
    return 0
