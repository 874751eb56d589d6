"""A document written as glTF 2.0: one export for ``dualpose export`` and File > Export glTF.

:func:`export_document` writes the document's mesh and rig with its key-poses interpolated over
the timeline's range as one clip (:func:`document_clip`, paper III-C) and, for corrective shapes,
a morph target per key-pose holding the smoothed result of the document's deformation method
(:func:`corrective_frames`; :func:`geometry.io.gltf_export.export_gltf`, ``morph_frames``), so
any engine shows the full-resolution Taubin or dual-resolution result exactly at the keys.  The
window passes its ready pipeline; the command line has it prepared here
(:func:`app.core.pipeline.prepare_state`).  The same document gives the same file either way.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Literal

from app.core.pipeline import Prepared, prepare_state
from app.document.document import DocumentState
from geometry.animation import Clip, keys_to_clip
from geometry.deform import Method, deform_solve
from geometry.errors import GeometryError
from geometry.io.gltf_export import export_gltf
from geometry.mesh import TriMesh
from geometry.rig import Rig
from geometry.types import FloatArray

#: the name of the clip a document's keys make (``dualpose export --clip-name`` changes it)
CLIP_NAME = "Animation"


class CannotBake(GeometryError):
    """Corrective shapes asked of a document that has nothing to bake.

    ``missing`` says what: ``"smoothing"`` (the document deforms by plain LBS) or ``"keys"`` (it
    has no key-pose).  The message says why; each front end adds how to fix it.
    """

    def __init__(self, missing: Literal["smoothing", "keys"], message: str) -> None:
        super().__init__(message)
        self.missing = missing


@dataclasses.dataclass(frozen=True)
class GltfExport:
    """What an export wrote: the file, the character, its clips and its corrective shapes."""

    path: Path
    mesh: TriMesh
    rig: Rig
    clips: tuple[Clip, ...] = ()
    n_shapes: int = 0


def document_clip(state: DocumentState, *, name: str = CLIP_NAME) -> Clip | None:
    """The document's keys sampled at every frame of the timeline's range (None without keys
    or without a rig)."""
    if not state.keys or state.rig is None:
        return None
    t = state.timeline
    return keys_to_clip([f for f, _ in state.keys], [k.pose for _, k in state.keys],
                        [k.easing for _, k in state.keys], start=t.start, end=t.end, fps=t.fps,
                        name=name, joint_names=state.rig.names)


def check_bakeable(state: DocumentState, clip: Clip | None) -> None:
    """Raise :class:`CannotBake` unless the document has a smoothing and keys to bake."""
    if state.smoothing.method is Method.LBS:
        raise CannotBake("smoothing", "the character deforms by plain LBS, so there is no "
                         "smoothing to bake")
    if clip is None:
        raise CannotBake("keys", "corrective shapes are made at key-poses and there are none")


def corrective_frames(state: DocumentState, clip: Clip | None,
                      prepared: Prepared | None = None) -> list[tuple[int, FloatArray]]:
    """``(clip sample, smoothed vertices)`` at every key-pose in the timeline's range.

    ``prepared`` is the document's pipeline (the window's ready one); None prepares it.
    """
    check_bakeable(state, clip)
    assert clip is not None
    if prepared is None:
        prepared = prepare_state(state)
    assert prepared is not None  # not LBS, so there is a pipeline
    t = state.timeline
    return [(f - t.start, deform_solve(prepared.data, clip.pose(f - t.start),
                                       with_normals=False).vertices)
            for f in state.key_frames() if t.start <= f <= t.end]


def export_document(path: str | Path, state: DocumentState, *, clip_name: str = CLIP_NAME,
                    corrective: bool = False,
                    prepared: Prepared | None = None) -> GltfExport:
    """Write the document's rigged character and its keys' clip as glTF (``.glb``/``.gltf``).

    With ``corrective``, a morph target per key-pose in the timeline's range carries the
    smoothed result of ``prepared`` (None: the document's pipeline, prepared here).

    Raises
    ------
    CannotBake
        With ``corrective``, when the document deforms by plain LBS or has no keys.
    DualPoseError
        Without a mesh or a rig, or when the file cannot be written.
    """
    if state.mesh is None or state.rig is None:
        raise GeometryError("there is no rigged character to export")
    clip = document_clip(state, name=clip_name)
    morphs = corrective_frames(state, clip, prepared) if corrective else []
    clips = () if clip is None else (clip,)
    out = export_gltf(path, state.mesh, state.rig, clips, morph_frames=morphs)
    return GltfExport(out, state.mesh, state.rig, clips, len(morphs))
