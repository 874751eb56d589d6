"""The posing tools in the 3D view: IK drag, rotate and move gizmos, pins, mirroring, the pose
library (the Pose menu and the Pose dock).

:class:`PoseToolsController` puts the viewport tools of widgets/ (:class:`widgets.ik_handle.
IKHandle`, :class:`widgets.gizmo.RotateGizmo` and :class:`widgets.gizmo.MoveGizmo`,
:class:`widgets.pin_markers.PinMarkers`) on the pose the skin shows and turns their drags into
the solvers of geometry/:

- **IK Drag**: a press on a joint drags it on the view plane; the chain above it follows
  (:func:`geometry.ik.solve_ik`, from the pose at the press): two bones with a pole target at
  :func:`geometry.ik.pole_position` of the press, so an elbow or knee keeps bending its way, or
  FABRIK for a longer chain.  The Pose dock's *IK chain* says how many bones follow (Auto: the
  last two of an arm or leg, the whole limb otherwise); a root joint moves the root translation.
- **Rotate Gizmo** on the active joint: a ring's drag turns the joint about its axis
  (:func:`geometry.rig.rotated_local`); **Move Gizmo** on the root: the root translation.
- **Pins** hold the pinned joints of every pose edit in place, and **X-Mirror** turns each
  turned joint's pair too (:func:`app.commands.pose_commands.constrained`).
- **Flip Pose**, **Copy Pose to Other Side** (:mod:`geometry.symmetry`), the **pose library**
  (:mod:`geometry.pose_library`).

Each drag is one undo step: its live updates push :class:`app.commands.pose_commands.
PoseEditCommand` with the drag's id, which merge; a cancelled drag (Esc, right click) takes its
command back.  The live poses go through the document, so the Deformation dock's controller
draws the coarse mesh while a drag moves faster than the fine mesh can be drawn
(:meth:`app.controllers.deform_controller.DeformController._track_motion`), and the fine one at
the release (``drag_finished``, which the window connects to its ``end_motion``).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from PySide6.QtCore import QSignalBlocker, Signal
from PySide6.QtWidgets import QInputDialog, QMenu

from app.commands.pose_commands import (
    PoseEditCommand,
    SetPinsCommand,
    SetPoseLibraryCommand,
    constrained,
    current_pose,
    new_pose_drag_id,
    symmetry_of,
)
from app.controllers.context import Controller, ControllerContext, view_action
from geometry.errors import DualPoseError
from geometry.ik import chain_to, limb_start, pole_position, solve_ik
from geometry.pose_library import apply_pose, capture_pose
from geometry.rig import Pose, Rig, forward_kinematics, rotated_local
from geometry.symmetry import copy_pose_to_other_side, mirror_pose
from geometry.types import FloatArray
from widgets.gizmo import MoveGizmo, RotateGizmo
from widgets.ik_handle import IKHandle
from widgets.pin_markers import PinMarkers
from widgets.pose_panel import PosePanel

logger = logging.getLogger(__name__)

IK_HINT = ("IK Drag: drag a joint, the chain above it follows (the Pose dock's IK chain sets "
           "how many bones); Esc or a right click cancels")


@dataclass
class _Drag:
    """A drag under way: what it started from."""

    tool: str  # "ik", "rotate", "move"
    joint: int
    start: Pose
    drag_id: int
    chain_start: int | None = None  # IK: the chain's first joint (None: a root's translation)
    pole: FloatArray | None = None
    origin: FloatArray | None = None  # IK: the joint's position at the press
    pushed: bool = False


def root_joint(rig: Rig) -> int:
    """The rig's first root (the move gizmo's joint)."""
    return int(np.flatnonzero(rig.parents < 0)[0])


class PoseToolsController(Controller):
    """IK drag, gizmos, pins, X-Mirror, Flip Pose, the pose library.  One per main window.

    Parameters
    ----------
    ctx : ControllerContext
    panel : PosePanel
        The Pose dock.

    Attributes
    ----------
    stretch_provider : callable
        Whether Mode > Stretch Limbs is on (the window wires it): IK and pins then lengthen
        bones to reach.

    Signals
    -------
    drag_finished()
        A drag's release set its final pose (the window shows the fine mesh then).
    """

    drag_finished = Signal()

    def __init__(self, ctx: ControllerContext, panel: PosePanel) -> None:
        super().__init__(ctx)
        self.panel = panel
        self.stretch_provider: Callable[[], bool] = lambda: False
        #: bones of an IK chain (0: Auto)
        self.chain_bones = 0
        self._drag: _Drag | None = None
        vp = self.viewport
        self.ik = IKHandle(vp)
        self.rotate_gizmo = RotateGizmo(vp)
        self.move_gizmo = MoveGizmo(vp)
        self.pin_markers = PinMarkers(vp)
        self._make_actions()
        self._connect()
        self._on_rig_changed()

    # -- construction ----------------------------------------------------------------------------
    def _make_actions(self) -> None:
        c = self.ctx
        self.act_ik = view_action(c, "&IK Drag", self._on_tool_toggled, "Ctrl+3",
                                  checkable=True)
        self.act_ik.setToolTip(IK_HINT)
        self.act_rotate = view_action(c, "&Rotate Gizmo", self._on_tool_toggled, "Ctrl+R",
                                      checkable=True)
        self.act_rotate.setToolTip("Rings on the selected joint: drag one to turn the joint "
                                   "about its axis (Ctrl snaps to 5°)")
        self.act_move = view_action(c, "&Move Gizmo", self._on_tool_toggled, "Ctrl+G",
                                    checkable=True)
        self.act_move.setToolTip("Arrows on the root: drag to move the whole character (the "
                                 "root translation)")
        self.act_pin = view_action(c, "&Pin/Unpin Joint", self.toggle_pins, "Shift+P")
        self.act_pin.setToolTip("Pinned joints stay where they are while the rest of the pose "
                                "is edited")
        self.act_unpin_all = view_action(c, "&Unpin All", self.unpin_all)
        self.act_flip = view_action(c, "&Flip Pose", self.flip_pose, "Ctrl+Shift+F")
        self.act_copy_side = view_action(c, "&Copy Pose to Other Side", self.copy_to_other_side)
        self.act_x_mirror = view_action(c, "&X-Mirror", self.set_x_mirror, "Shift+X",
                                        checkable=True,
                                        checked=self.document.view_options.x_mirror)
        self.act_x_mirror.setToolTip("Every edit of a joint is applied mirrored to its pair")
        self.act_save_pose = view_action(c, "&Save Pose…", self.save_pose)
        self.act_save_selected = view_action(c, "Save Pose of Selected &Joints…",
                                             lambda: self.save_pose(selected=True))
        self.act_save_selected.setToolTip("Store the selected joints' rotations only: applying "
                                          "it turns those joints and leaves the others")
        self.rig_actions = (self.act_ik, self.act_rotate, self.act_move, self.act_pin,
                            self.act_unpin_all, self.act_flip, self.act_copy_side,
                            self.act_x_mirror, self.act_save_pose, self.act_save_selected)
        menu = QMenu("&Pose", c.parent)
        for group in ((self.act_ik, self.act_rotate, self.act_move),
                      (self.act_pin, self.act_unpin_all),
                      (self.act_flip, self.act_copy_side, self.act_x_mirror),
                      (self.act_save_pose, self.act_save_selected,
                       self.panel.toggleViewAction())):
            for act in group:
                menu.addAction(act)
            menu.addSeparator()
        #: the window installs it in the menu bar
        self.menu = menu

    def _connect(self) -> None:
        d = self.document
        d.rig_changed.connect(self._on_rig_changed)
        d.pins_changed.connect(self._place_tools)
        d.selection_changed.connect(self._place_tools)
        d.pose_library_changed.connect(self._show_library)
        d.view_options_changed.connect(self._on_view_options_changed)
        self.skin.skin_changed.connect(self._place_tools)
        self.ik.drag_started.connect(self._on_ik_started)
        self.ik.target_moved.connect(self._on_ik_moved)
        self.ik.target_released.connect(lambda j, t: self._finish(self._on_ik_moved, j, t))
        self.rotate_gizmo.drag_started.connect(lambda _h: self._on_gizmo_started("rotate"))
        self.rotate_gizmo.rotating.connect(self._on_rotating)
        self.rotate_gizmo.rotated.connect(lambda a, t: self._finish(self._on_rotating, a, t))
        self.move_gizmo.drag_started.connect(lambda _h: self._on_gizmo_started("move"))
        self.move_gizmo.moving.connect(self._on_moving)
        self.move_gizmo.moved.connect(lambda t: self._finish(self._on_moving, t))
        for tool in (self.ik, self.rotate_gizmo, self.move_gizmo):
            tool.cancelled.connect(self._on_cancelled)
        p = self.panel
        p.chain_changed.connect(self.set_chain_bones)
        p.save_requested.connect(self.save_pose)
        p.apply_requested.connect(self.apply_library_pose)
        p.delete_requested.connect(self.delete_library_pose)

    # -- document -> tools -----------------------------------------------------------------------
    def _on_rig_changed(self) -> None:
        rig = self.document.state.rig
        for act in self.rig_actions:
            act.setEnabled(rig is not None)
        self._show_library()
        self._place_tools()

    def _show_library(self) -> None:
        self.panel.set_poses(self.document.state.pose_library.names)

    def _on_view_options_changed(self) -> None:
        with QSignalBlocker(self.act_x_mirror):
            self.act_x_mirror.setChecked(self.document.view_options.x_mirror)
        self._place_tools()

    def _on_tool_toggled(self, on: bool) -> None:
        if on and self.sender() is self.act_ik:
            self.ctx.status(IK_HINT, 10000)
        self._place_tools()

    def _world(self) -> FloatArray | None:
        """The joints' world frames at the pose shown (None: no rig, or the rest pose view)."""
        rig, pose = self.document.state.rig, self.skin.pose
        if rig is None or pose is None or pose.rotations.shape[0] != rig.n_joints or \
                self.document.view_options.rest_pose:
            return None
        return forward_kinematics(rig, pose)

    def _place_tools(self) -> None:
        """The tools on the shown pose: the IK handle on every joint, the rotate gizmo on the
        active joint, the move gizmo on the root, a cube on each pin."""
        world = self._world()
        rig = self.document.state.rig
        if world is None or rig is None:
            self.ik.set_joints(None)
            self.rotate_gizmo.set_frame(None)
            self.move_gizmo.set_frame(None)
            self.pin_markers.set_pins(None)
            return
        pos = world[:, :3, 3]
        self.ik.set_joints(pos if self.act_ik.isChecked() else None)
        j = self.document.selection.active_joint
        on = self.act_rotate.isChecked() and j is not None
        self.rotate_gizmo.set_frame(pos[j] if on else None, world[j, :3, :3] if on else None)
        r = root_joint(rig)
        self.move_gizmo.set_frame(pos[r] if self.act_move.isChecked() else None)
        pins = [p for p in self.document.state.pins if p < rig.n_joints]
        self.pin_markers.set_pins(pos[pins] if pins else None)

    # -- drags -----------------------------------------------------------------------------------
    def _begin(self, tool: str, joint: int) -> _Drag:
        if self.document.view_options.rest_pose:
            self.document.set_view_options(rest_pose=False)
        self._drag = _Drag(tool, int(joint), current_pose(self.document), new_pose_drag_id())
        return self._drag

    def chain_start(self, joint: int) -> int:
        """The first joint of the IK chain dragged at ``joint`` (a joint with a parent).

        :attr:`chain_bones` bones above it (stopping at a root); Auto (0): the last two bones of
        a paired limb (an arm, a leg: a joint with a left/right counterpart) with more, else
        the whole limb (:func:`geometry.ik.limb_start`), at least one bone.
        """
        rig = self.document.state.rig
        assert rig is not None
        if self.chain_bones > 0:
            k = int(joint)
            for _ in range(self.chain_bones):
                if rig.parents[k] < 0:
                    break
                k = int(rig.parents[k])
            return k
        start = limb_start(rig, joint)
        chain = chain_to(rig, joint, start)
        if chain.size > 3:
            pair = symmetry_of(self.document).counterpart(rig.n_joints)[joint]
            if pair != joint:
                return int(chain[-3])
        if chain.size < 2:
            return int(rig.parents[joint])
        return start

    def set_chain_bones(self, bones: int) -> None:
        self.chain_bones = max(0, int(bones))
        self.panel.set_chain(self.chain_bones)

    def _on_ik_started(self, handle: object) -> None:
        rig = self.document.state.rig
        if rig is None or not isinstance(handle, int | np.integer):
            return
        joint = int(handle)
        self.document.select(joints=(joint,))
        drag = self._begin("ik", joint)
        drag.origin = forward_kinematics(rig, drag.start)[joint, :3, 3].copy()
        if rig.parents[joint] >= 0:
            drag.chain_start = self.chain_start(joint)
            if chain_to(rig, joint, drag.chain_start).size == 3:
                drag.pole = pole_position(rig, drag.start, joint)
        name = rig.names[joint]
        first = "the root translation" if drag.chain_start is None else \
            f"{rig.names[drag.chain_start]} to {name}"
        self.ctx.status(f"IK drag of {name}: {first}", 6000)

    def _on_ik_moved(self, joint: int, target: object) -> None:
        drag, rig = self._drag, self.document.state.rig
        if drag is None or drag.tool != "ik" or rig is None or drag.origin is None:
            return
        t = np.asarray(target, dtype=np.float64)
        s = drag.start
        if drag.chain_start is None:
            pose = Pose(s.rotations, s.translation + t - drag.origin, s.stretch)
        else:
            try:
                pose = solve_ik(rig, s, drag.joint, t, start=drag.chain_start, pole=drag.pole,
                                stretch=self.stretch_provider())
            except DualPoseError as exc:
                self.ctx.status(str(exc), 8000)
                return
        self._push_live(pose, f"IK drag {rig.names[drag.joint]}")

    def _on_gizmo_started(self, tool: str) -> None:
        rig = self.document.state.rig
        if rig is None:
            return
        if tool == "rotate":
            j = self.document.selection.active_joint
            if j is None:
                return
            self._begin(tool, j)
        else:
            self._begin(tool, root_joint(rig))

    def _on_rotating(self, axis: object, angle: float) -> None:
        drag, rig = self._drag, self.document.state.rig
        if drag is None or drag.tool != "rotate" or rig is None:
            return
        q = rotated_local(rig, drag.start, drag.joint, np.asarray(axis, dtype=np.float64),
                          math.degrees(float(angle)))
        self._push_live(drag.start.with_rotation(drag.joint, q),
                        f"Rotate {rig.names[drag.joint]}")

    def _on_moving(self, translation: object) -> None:
        drag = self._drag
        if drag is None or drag.tool != "move":
            return
        s = drag.start
        t = np.asarray(translation, dtype=np.float64)
        self._push_live(Pose(s.rotations, s.translation + t, s.stretch), "Move root")

    def _push_live(self, pose: Pose, text: str) -> None:
        """One live update of the drag: X-Mirror and pins, then a command that merges with the
        drag's others."""
        drag = self._drag
        assert drag is not None
        try:
            pose = constrained(self.document, drag.start, pose, stretch=self.stretch_provider())
        except DualPoseError as exc:
            self.ctx.status(str(exc), 8000)
            return
        if self.ctx.push(lambda: PoseEditCommand(self.document, pose, text,
                                                 drag_id=drag.drag_id)):
            drag.pushed = True

    def _finish(self, live: Callable[..., None], *args: object) -> None:
        """The release: the final value (as a live one), then the drag is over."""
        live(*args)
        self._drag = None
        self.drag_finished.emit()

    def _on_cancelled(self) -> None:
        """Esc or a right click: the drag's command is taken back (and off the stack)."""
        drag, self._drag = self._drag, None
        if drag is None:
            return
        self.drag_finished.emit()
        if not drag.pushed:
            return
        stack = self.ctx.undo_stack
        cmd = stack.command(stack.index() - 1)
        if isinstance(cmd, PoseEditCommand) and cmd.drag_id == drag.drag_id:
            # QUndoStack.undo() drops an obsolete command without undoing it: undo it first
            cmd.undo()
            cmd.setObsolete(True)
            stack.undo()
        self.ctx.status("Drag cancelled; the pose is as it was", 4000)

    # -- pins and mirroring ----------------------------------------------------------------------
    def toggle_pins(self) -> bool:
        """Pin the selected joints, or unpin them when all of them are pinned already."""
        rig, chosen = self.document.state.rig, self.document.selection.joints
        if rig is None or not chosen:
            self.ctx.status("Select a joint first (click a bone, or the Rig dock's list)")
            return False
        pins = set(self.document.state.pins)
        names = ", ".join(rig.names[j] for j in chosen)
        if pins.issuperset(chosen):
            return self.ctx.push(lambda: SetPinsCommand(self.document, sorted(pins - set(chosen)),
                                                        f"Unpin {names}"))
        return self.ctx.push(lambda: SetPinsCommand(self.document, sorted(pins | set(chosen)),
                                                    f"Pin {names}"))

    def unpin_all(self) -> bool:
        if not self.document.state.pins:
            return False
        return self.ctx.push(lambda: SetPinsCommand(self.document, (), "Unpin all"))

    def set_x_mirror(self, on: bool) -> None:
        self.document.set_view_options(x_mirror=bool(on))

    def flip_pose(self) -> bool:
        """Pose > Flip Pose: the whole pose mirrored across the character's plane."""
        rig = self.document.state.rig
        if rig is None:
            return False
        return self.ctx.push(lambda: PoseEditCommand(
            self.document, mirror_pose(rig, current_pose(self.document),
                                       symmetry_of(self.document)), "Flip pose"))

    def copy_to_other_side(self) -> bool:
        """The selected joints' rotations, mirrored onto their pairs."""
        rig, chosen = self.document.state.rig, self.document.selection.joints
        if rig is None or not chosen:
            self.ctx.status("Select the joints to copy first")
            return False
        pose = current_pose(self.document)
        new = copy_pose_to_other_side(rig, pose, chosen, symmetry_of(self.document))
        if new is pose:
            self.ctx.status("None of the selected joints has a pair on the other side")
            return False
        return self.ctx.push(lambda: PoseEditCommand(self.document, new,
                                                     "Copy pose to other side"))

    # -- pose library ----------------------------------------------------------------------------
    def save_pose(self, name: str | None = None, *, selected: bool = False) -> bool:
        """Store the current pose in the library under ``name`` (asked for when None); a pose
        of that name is replaced.  With ``selected``, only the selected joints' rotations (and
        no root translation): applying it poses those joints and leaves the rest."""
        rig = self.document.state.rig
        if rig is None:
            return False
        joints = self.document.selection.joints if selected else None
        if selected and not joints:
            self.ctx.status("Select the joints whose pose to store first")
            return False
        lib = self.document.state.pose_library
        if name is None:
            name, ok = QInputDialog.getText(self.ctx.parent, "Save Pose", "Name of the pose:",
                                            text=f"Pose {len(lib.poses) + 1}")
            if not ok:
                return False
        name = name.strip()
        if not name:
            self.ctx.status("A pose needs a name")
            return False
        named = capture_pose(name, rig, current_pose(self.document), joints)
        return self.ctx.push(lambda: SetPoseLibraryCommand(self.document, lib.with_pose(named),
                                                           f"Save pose {name}"))

    def apply_library_pose(self, name: str, blend: float = 1.0) -> bool:
        """The named pose blended into the current one (``blend`` 1: as stored)."""
        rig = self.document.state.rig
        if rig is None:
            return False
        lib = self.document.state.pose_library
        return self.ctx.push(lambda: PoseEditCommand(
            self.document, apply_pose(rig, current_pose(self.document), lib.get(name), blend),
            f"Apply pose {name}" + ("" if blend >= 1.0 else f" ({100 * blend:.0f} %)")))

    def delete_library_pose(self, name: str) -> bool:
        lib = self.document.state.pose_library
        return self.ctx.push(lambda: SetPoseLibraryCommand(self.document, lib.without(name),
                                                           f"Delete pose {name}"))
