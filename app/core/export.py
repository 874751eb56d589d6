"""A document written as glTF 2.0: one export for ``dualpose export`` and File > Export glTF.

:func:`export_document` writes the document's mesh and rig with every action's key-poses
interpolated as a clip (:func:`document_clips`; the active one over the timeline's range,
:func:`document_clip`, paper III-C) and, for corrective shapes,
a morph target per key-pose holding the smoothed result of the document's deformation method
(:func:`corrective_frames`; :func:`geometry.io.gltf_export.export_gltf`, ``morph_frames``), so
any engine shows the full-resolution Taubin or dual-resolution result exactly at the keys.  The
window passes its ready pipeline; the command line has it prepared here
(:func:`app.core.pipeline.prepare_state`).  The same document gives the same file either way.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from pathlib import Path
from typing import Literal

import numpy as np

from app.core.pipeline import Prepared, prepare_state
from app.core.playback import Keys, sample_action, usable_keys
from app.document.actions import all_actions
from app.document.document import DEFAULT_ACTION, DocumentState
from geometry.animation import Clip
from geometry.deform import Method, deform_solve
from geometry.errors import GeometryError
from geometry.fcurve import FCurve
from geometry.io.gltf_export import export_gltf
from geometry.mesh import TriMesh
from geometry.rig import Rig
from geometry.types import FloatArray

#: the name of the clip of a document's first action (``dualpose export --clip-name`` changes
#: the active action's)
CLIP_NAME = DEFAULT_ACTION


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


def action_clip(keys: Keys, timing: Sequence[FCurve], *, start: int, end: int, fps: float,
                name: str, joint_names: tuple[str, ...]) -> Clip:
    """An action's in-betweens (:func:`app.core.playback.sample_action`) at every frame of
    ``start..end``, frame ``start`` at time 0."""
    if end < start:
        raise GeometryError(f"the frame range {start}..{end} is empty")
    at = np.arange(start, end + 1, dtype=np.float64)
    poses = sample_action(keys, timing, at)
    return Clip(name, float(fps), (at - start) / float(fps),
                np.stack([p.rotations for p in poses]), np.stack([p.translation for p in poses]),
                joint_names, np.stack([p.stretch for p in poses]))


def document_clip(state: DocumentState, *, name: str | None = None) -> Clip | None:
    """The active action sampled at every frame of the timeline's range, named ``name``
    (default the action's name; None without keys or without a rig)."""
    if not usable_keys(state):
        return None
    t = state.timeline
    assert state.rig is not None
    return action_clip(state.keys, state.timing, start=t.start, end=t.end, fps=t.fps,
                       name=state.actions.active if name is None else name,
                       joint_names=state.rig.names)


def document_clips(state: DocumentState, *, name: str | None = None) -> tuple[Clip, ...]:
    """A clip per action with keys: first the active one over the timeline's range
    (:func:`document_clip`, named ``name`` when given; the corrective shapes' clip), then the
    others in the actions' order, each over its own keys' range (its first key at time 0), at
    the timeline's rate."""
    active = document_clip(state, name=name)
    rig = state.rig
    if rig is None:
        return ()
    t = state.timeline
    clips = [] if active is None else [active]
    for i, act in enumerate(all_actions(state)):
        if (i != state.actions.index and act.keys
                and all(k.pose.rotations.shape[0] == rig.n_joints for _, k in act.keys)):
            clips.append(action_clip(act.keys, act.timing, start=act.keys[0][0],
                                     end=act.keys[-1][0], fps=t.fps, name=act.name,
                                     joint_names=rig.names))
    return tuple(clips)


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


def export_document(path: str | Path, state: DocumentState, *, clip_name: str | None = None,
                    corrective: bool = False,
                    prepared: Prepared | None = None) -> GltfExport:
    """Write the document's rigged character and every action's clip as glTF
    (``.glb``/``.gltf``; :func:`document_clips`, the active one named ``clip_name`` if given).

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
    clips = document_clips(state, name=clip_name)
    out = export_gltf(path, state.mesh, state.rig, clips, morph_frames=morphs)
    return GltfExport(out, state.mesh, state.rig, clips, len(morphs))
