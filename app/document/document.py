"""The document model: one immutable :class:`DocumentState` and the signals that announce changes.

Every field of the state is immutable (frozen dataclasses over read-only arrays), so an undo
command keeps the state before and after its edit at the cost of a few references, and
``undo()`` is ``document.restore(before)``.  Views subscribe to the per-part signals; edits
call :meth:`Document.apply` through undo commands, and so do loading and navigation that makes
no undo step (the current frame, the in-between pose while scrubbing, the stored camera).

Beside the state the document holds two navigation values: :class:`Selection` (what the user
picked) and :class:`ViewOptions` (how the scene is shown).  Every view and controller reads them
from the document and follows ``selection_changed`` / ``view_options_changed``, so that no view
keeps a copy and a new view of the selection (a graph editor, a gizmo) only subscribes.  They are
not edits, so they are not fields of :class:`DocumentState`: :meth:`Document.select` and
:meth:`Document.set_view_options` make no undo step and do not emit ``changed`` (the modified
marker and autosave follow the undo stack's clean state), undo and redo leave them as they are,
and project files do not store them.  The selection drops what a new state lacks, and empties
when the mesh changes (opening a mesh or loading a project).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

from psygnal import Signal

from geometry.deform import Method
from geometry.errors import GeometryError
from geometry.fcurve import FCurve
from geometry.mesh import TriMesh
from geometry.orientation import Orientation
from geometry.pose_library import PoseLibrary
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


#: the name of a project's first action (and of every action of a file before version 5)
DEFAULT_ACTION = "Animation"


@dataclass(frozen=True)
class Action:
    """A named clip that is not the one being edited: its key-poses (each a whole
    :class:`~geometry.rig.Pose`, so the root's translation and facing too) and its per-joint
    timing curves (``()``: the ones its keys' easings give, see :class:`DocumentState`)."""

    name: str
    keys: tuple[tuple[int, KeyPose], ...] = ()
    timing: tuple[FCurve, ...] = ()


@dataclass(frozen=True)
class Actions:
    """The actions of a project beside the active one, whose keys and curves are the state's
    ``keys`` and ``timing``: its ``active`` name, the ``others`` in order, and the ``index``
    the active one takes among them all (``app/document/actions.py`` edits them)."""

    active: str = DEFAULT_ACTION
    others: tuple[Action, ...] = ()
    index: int = 0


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


def method_named(name: str) -> Method:
    """The deformation method of a name as project files and the command line spell it
    (``"LBS"``, ``"DQS"``, ``"TAUBIN_FULL"``, ``"DUAL_RESOLUTION"``: the member's name)."""
    try:
        return Method[str(name)]
    except KeyError:
        raise GeometryError(
            f"unknown deformation method {name!r}: choose one of "
            f"{', '.join(m.name for m in Method)}") from None


@dataclass(frozen=True)
class SmoothingSettings:
    """Settings of the deformation pipeline (paper IV-B, IV-D).

    ``method`` is a :class:`geometry.deform.Method`; a method's name (what a project file or the
    command line holds) is taken too and becomes its member (:func:`method_named`).
    """

    method: Method = Method.LBS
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

    def __post_init__(self) -> None:
        if not isinstance(self.method, Method):
            object.__setattr__(self, "method", method_named(self.method))


@dataclass(frozen=True)
class Selection:
    """What the user picked: joints of the rig (the first is the active one, which the Rig
    dock's angles, the weight view and the motion trail show), skeleton nodes (the last two are
    what *Merge Nodes* joins), a skeleton link with the place along it where a click hit it
    (for *Split Link*), and mesh vertices (the weight view's probe)."""

    joints: tuple[int, ...] = ()
    nodes: tuple[int, ...] = ()
    link: int | None = None
    link_param: float = 0.5
    vertices: tuple[int, ...] = ()

    @property
    def active_joint(self) -> int | None:
        return self.joints[0] if self.joints else None

    def valid_for(self, state: DocumentState) -> Selection:
        """This selection less what ``state`` does not have (joints past its rig, nodes and
        links past its skeleton, vertices past its mesh)."""
        n_joints = 0 if state.rig is None else state.rig.n_joints
        sk = state.skeleton
        n_nodes = 0 if sk is None else sk.n_nodes
        n_links = 0 if sk is None else len(sk.linkages)
        n_vertices = 0 if state.mesh is None else state.mesh.n_vertices
        joints = tuple(j for j in self.joints if 0 <= j < n_joints)
        nodes = tuple(i for i in self.nodes if 0 <= i < n_nodes)
        link = self.link if self.link is not None and 0 <= self.link < n_links else None
        vertices = tuple(v for v in self.vertices if 0 <= v < n_vertices)
        if (joints, nodes, link, vertices) == (self.joints, self.nodes, self.link, self.vertices):
            return self
        return replace(self, joints=joints, nodes=nodes, link=link, vertices=vertices)


@dataclass(frozen=True)
class ViewOptions:
    """How the scene is shown (the Rig, Animation and Deformation toggles)."""

    show_skeleton: bool = True
    #: skeleton nodes drag in the view plane; clicks pick nodes and links
    edit_skeleton: bool = False
    #: the mesh coloured by the active joint's weights
    weights: bool = False
    #: the rest (dress) pose instead of the current pose
    rest_pose: bool = False
    xray: bool = True
    onion_skin: bool = False
    motion_trail: bool = False
    #: the dual-resolution coarse mesh as a wireframe over the fine one
    show_coarse: bool = False
    #: Pose > X-Mirror: every pose edit of a joint is applied mirrored to its pair too
    x_mirror: bool = False

    def skeleton_shown(self, state: DocumentState) -> bool:
        """The skeleton's nodes and links are drawn (and picked): without a rig, or in edit
        mode."""
        return self.show_skeleton and (state.rig is None or self.edit_skeleton)

    def bones_shown(self, state: DocumentState) -> bool:
        """The rig's bones are drawn (and picked): unless the skeleton is being edited."""
        return self.show_skeleton and not (self.edit_skeleton and state.skeleton is not None)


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
    keys: tuple[tuple[int, KeyPose], ...] = ()  # sorted by frame: the active action's
    #: the active action's per-joint timing curves (geometry.fcurve.timing_curve), one per rig
    #: joint; ``()`` (or curves that no longer fit the keys): the keys' easings give them
    #: (app/core/playback.py), so a project that never shaped a curve plays as its easings say
    timing: tuple[FCurve, ...] = ()
    #: the other actions (Walk, Idle...) and the active one's name
    actions: Actions = field(default_factory=Actions)
    #: joints every pose edit holds in place (geometry.ik.hold_pins), sorted, distinct
    pins: tuple[int, ...] = ()
    #: the named poses of Pose > Save Pose… (geometry.pose_library)
    pose_library: PoseLibrary = field(default_factory=PoseLibrary)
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
    "timing": "keys_changed",
    "actions": "keys_changed",
    "pins": "pins_changed",
    "pose_library": "pose_library_changed",
    "timeline": "timeline_changed",
    "smoothing": "smoothing_changed",
    "view": "view_changed",
}


class Document:
    """The open scene.  Holds a :class:`DocumentState`; emits a signal per changed part.

    Signals carry no arguments: a subscriber reads ``document.state``.  They fire in a fixed
    order (mesh, orientation, skeleton, rig, pose, keys, pins, pose library, timeline,
    smoothing, view, selection, view options) so that a view that redraws on ``mesh_changed``
    sees a consistent state, and one that follows the selection sees the rig it indexes.
    :attr:`selection` and :attr:`view_options` are navigation beside the state (see the
    module's notes).
    """

    mesh_changed = Signal()
    orientation_changed = Signal()
    skeleton_changed = Signal()
    rig_changed = Signal()
    pose_changed = Signal()
    keys_changed = Signal()
    pins_changed = Signal()
    pose_library_changed = Signal()
    timeline_changed = Signal()
    smoothing_changed = Signal()
    view_changed = Signal()
    selection_changed = Signal()
    view_options_changed = Signal()
    #: any change but of the navigation fields (selection, view options)
    changed = Signal()

    def __init__(self, state: DocumentState | None = None) -> None:
        self._state = state or DocumentState()
        self._selection = Selection()
        self._view_options = ViewOptions()

    @property
    def state(self) -> DocumentState:
        return self._state

    @property
    def selection(self) -> Selection:
        return self._selection

    @property
    def view_options(self) -> ViewOptions:
        return self._view_options

    def apply(self, **changes: Any) -> DocumentState:
        """Replace some fields of the state; returns the state as it was before."""
        before = self._state
        self.restore(replace(before, **changes))
        return before

    def select(self, **changes: Any) -> None:
        """Replace some fields of the :class:`Selection` (navigation: no undo step)."""
        self._set_selection(replace(self._selection, **changes).valid_for(self._state))

    def set_view_options(self, **changes: Any) -> None:
        """Replace some fields of the :class:`ViewOptions` (navigation: no undo step)."""
        options = replace(self._view_options, **changes)
        if options != self._view_options:
            self._view_options = options
            self.view_options_changed.emit()

    def _set_selection(self, selection: Selection) -> None:
        if selection != self._selection:
            self._selection = selection
            self.selection_changed.emit()

    def restore(self, state: DocumentState) -> None:
        """Make ``state`` current and emit the signals of the parts that differ; then the
        selection drops what ``state`` lacks (all of it with another mesh)."""
        before, self._state = self._state, state
        # before the signals: a view of the new rig never sees a joint past it
        old_selection = self._selection
        self._selection = (Selection() if state.mesh is not before.mesh
                           else old_selection.valid_for(state))
        emitted: list[str] = []
        for f in fields(DocumentState):
            if getattr(before, f.name) is not getattr(state, f.name):
                name = _SIGNAL_OF_FIELD[f.name]
                if name not in emitted:
                    emitted.append(name)
        order = list(dict.fromkeys(_SIGNAL_OF_FIELD.values()))
        for name in sorted(emitted, key=order.index):
            getattr(self, name).emit()
        if self._selection != old_selection:
            self.selection_changed.emit()
        if emitted:
            logger.debug("document changed: %s", ", ".join(emitted))
            self.changed.emit()
