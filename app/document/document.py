"""The document model: one immutable :class:`DocumentState` and the signals that announce changes.

Every field of the state is immutable (frozen dataclasses over read-only arrays), so an undo
command keeps the state before and after its edit at the cost of a few references, and
``undo()`` is ``document.restore(before)``.  Views subscribe to the per-part signals; edits
call :meth:`Document.apply` through undo commands, and so do loading and navigation that makes
no undo step (the current frame, the in-between pose while scrubbing, the stored camera).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

from psygnal import Signal

from geometry.mesh import TriMesh
from geometry.orientation import Orientation
from geometry.rig import Pose, Rig
from geometry.simplify import DEFAULT_FRACTION
from geometry.skeleton import Skeleton

logger = logging.getLogger(__name__)

#: Easing names, as Blender calls them; the paper's default is slow-in/slow-out.
EASINGS: tuple[str, ...] = (
    "CONSTANT",
    "LINEAR",
    "SINE_IN",
    "SINE_OUT",
    "SINE_IN_OUT",
    "CUBIC_IN",
    "CUBIC_OUT",
    "CUBIC_IN_OUT",
)
DEFAULT_EASING = "SINE_IN_OUT"


@dataclass(frozen=True)
class KeyPose:
    """A key-pose on the timeline and the easing of the in-between that follows it."""

    pose: Pose
    easing: str = DEFAULT_EASING


@dataclass(frozen=True)
class Timeline:
    """Frame range, rate and the current frame."""

    start: int = 1
    end: int = 120
    fps: float = 24.0
    current: int = 1
    loop: bool = True


@dataclass(frozen=True)
class ReferenceCurve:
    """A reference curve drawn beside a limb: the radius it sets along the limb (paper IV-B).

    ``limb`` are the limb's joint indices (start to tip), ``params``/``radii`` the radius
    profile (arc-length fraction along the limb, radius); ``points`` the drawn curve in the rest
    pose, each point moving with the joint ``anchors`` names (for display).
    """

    limb: tuple[int, ...]
    params: tuple[float, ...]
    radii: tuple[float, ...]
    points: tuple[tuple[float, float, float], ...] = ()
    anchors: tuple[int, ...] = ()


@dataclass(frozen=True)
class SmoothingSettings:
    """Settings of the deformation pipeline (paper IV-B, IV-D)."""

    method: str = "LBS"  # LBS | DQS | TAUBIN_FULL | DUAL_RESOLUTION
    iterations: int = 10
    lam: float = 0.5
    mu: float = -0.526
    coarse_fraction: float = DEFAULT_FRACTION
    region: str = "EVERYWHERE"  # EVERYWHERE | JOINTS | SELECTION
    falloff: int = 3  # edge rings of the region's smooth border
    selection: tuple[int, ...] = ()  # sorted vertex indices of the user's selection
    references: tuple[ReferenceCurve, ...] = ()
    #: dual resolution: how the fine mesh follows the smoothed coarse one ("correction": the
    #: coarse skin plus the smoothing's correction; "displacement": the paper's rebuild)
    rebuild: str = "correction"
    #: dual resolution: hold each joint's volume after the smoothing (geometry.volume)
    keep_volume: bool = True


@dataclass(frozen=True)
class DocumentState:
    """Everything a project file stores.  Each field is immutable."""

    source_path: Path | None = None
    mesh: TriMesh | None = None
    report: Any = None  # geometry.validate.ValidationReport of the loaded file
    repairs: tuple[Any, ...] = ()  # geometry.repair records applied on load
    skeleton: Skeleton | None = None
    rig: Rig | None = None
    pose: Pose | None = None
    keys: tuple[tuple[int, KeyPose], ...] = ()  # sorted by frame
    timeline: Timeline = field(default_factory=Timeline)
    smoothing: SmoothingSettings = field(default_factory=SmoothingSettings)
    view: tuple[tuple[float, float, float], ...] | None = None  # camera position, focal, up
    #: the character's up axis and facing (detected when the mesh is opened, View menu fixes)
    orientation: Orientation = field(default_factory=Orientation)

    def key_frames(self) -> tuple[int, ...]:
        return tuple(f for f, _ in self.keys)


#: Which signal announces a change of each state field.
_SIGNAL_OF_FIELD = {
    "source_path": "mesh_changed",
    "mesh": "mesh_changed",
    "report": "mesh_changed",
    "repairs": "mesh_changed",
    "orientation": "orientation_changed",
    "skeleton": "skeleton_changed",
    "rig": "rig_changed",
    "pose": "pose_changed",
    "keys": "keys_changed",
    "timeline": "timeline_changed",
    "smoothing": "smoothing_changed",
    "view": "view_changed",
}


class Document:
    """The open scene.  Holds a :class:`DocumentState`; emits a signal per changed part.

    Signals carry no arguments: a subscriber reads ``document.state``.  They fire in a fixed
    order (mesh, orientation, skeleton, rig, pose, keys, timeline, smoothing, view) so that a
    view that redraws on ``mesh_changed`` sees a consistent state.
    """

    mesh_changed = Signal()
    orientation_changed = Signal()
    skeleton_changed = Signal()
    rig_changed = Signal()
    pose_changed = Signal()
    keys_changed = Signal()
    timeline_changed = Signal()
    smoothing_changed = Signal()
    view_changed = Signal()
    #: any change at all (for the modified marker, autosave)
    changed = Signal()

    def __init__(self, state: DocumentState | None = None) -> None:
        self._state = state or DocumentState()

    @property
    def state(self) -> DocumentState:
        return self._state

    def apply(self, **changes: Any) -> DocumentState:
        """Replace some fields of the state; returns the state as it was before."""
        before = self._state
        self.restore(replace(before, **changes))
        return before

    def restore(self, state: DocumentState) -> None:
        """Make ``state`` current and emit the signals of the parts that differ."""
        before, self._state = self._state, state
        emitted: list[str] = []
        for f in fields(DocumentState):
            if getattr(before, f.name) is not getattr(state, f.name):
                name = _SIGNAL_OF_FIELD[f.name]
                if name not in emitted:
                    emitted.append(name)
        order = list(dict.fromkeys(_SIGNAL_OF_FIELD.values()))
        for name in sorted(emitted, key=order.index):
            getattr(self, name).emit()
        if emitted:
            logger.debug("document changed: %s", ", ".join(emitted))
            self.changed.emit()
