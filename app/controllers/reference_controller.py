"""The Reference Curve tool (sketch mode): a curve drawn beside a limb sets the limb's radius.

With the tool on, the window is in sketch mode and a :class:`widgets.region_select.ToolCapture`
covers the viewport's posing overlay (posing strokes wait until the tool is off).  A finished
curve is lifted to 3D beside the limbs (:func:`geometry.reference.lift_to_limbs`), its limb and
radius profile found (:func:`geometry.reference.reference_from_curve`), and one undo command adds
it to the document's reference curves; the deformation pipeline is rebuilt in the worker and then
holds the smoothed limb at that radius in every pose.  A curve far from every limb says so and
changes nothing.  The stored curves are drawn over the view (cyan, dashed), moving with their
limb.

References
----------
Chen, Wu, Lin, Su (2009), section IV-B (constrained smoothing with a reference curve).
"""

from __future__ import annotations

import logging

import numpy as np

from app.commands.deform_commands import AddReferenceCurveCommand
from app.controllers.context import ControllerContext
from app.controllers.dock_tool import DockTool
from app.document.document import ReferenceCurve
from geometry.camera import CameraState
from geometry.deform import Method
from geometry.errors import DualPoseError
from geometry.polyline import polyline_length, resample_polyline
from geometry.reference import lift_to_limbs, reference_from_curve, rig_limbs
from geometry.rig import Pose, forward_kinematics, skinning_matrices
from geometry.sketch import smooth_polyline
from geometry.types import FloatArray
from widgets.deform_panel import DeformPanel
from widgets.region_select import REFERENCE_COLOR, CurveOverlay

logger = logging.getLogger(__name__)

#: pixels per point of a resampled reference stroke
SPACING_PX = 3.0


class ReferenceController(DockTool):
    """Reference Curve tool and the overlay of the stored curves.

    The tool draws in sketch mode: the window switches to it on ``switched_on`` and calls
    :meth:`on_mode_changed` when the mode changes.

    Parameters
    ----------
    ctx : ControllerContext
    panel : DeformPanel
    """

    NAME = "reference"
    SHAPE = "line"
    CLICK_HINT = "Drag a curve beside a limb; nothing changed."
    START_HINT = ("Reference Curve: draw a curve beside a limb where its outline should run; "
                  "click the button again to pose")
    STATUS_MS = 10000

    def __init__(self, ctx: ControllerContext, panel: DeformPanel) -> None:
        super().__init__(ctx, panel)
        self.capture.color = REFERENCE_COLOR
        self.overlay = CurveOverlay(self.viewport.strokes)
        d = self.document
        for signal in (d.smoothing_changed, d.pose_changed, d.rig_changed, d.mesh_changed):
            signal.connect(self.refresh_overlay)
        self.viewport.camera_changed.connect(self.refresh_overlay)

    # -- the tool (switches to sketch mode; the Select Region tool goes off) ----------------------
    def refusal(self) -> str | None:
        rig = self.document.state.rig
        if rig is None or rig.weights is None:
            return "Reference curves shape a limb of a bound rig: bind the skin first."
        return None

    def on_mode_changed(self, mode: str) -> None:
        """The window's mode (``"navigate"`` or ``"sketch"``): the tool goes off out of sketch
        mode."""
        if mode != "sketch" and self.active:
            self.set_tool(False)

    def _pose(self) -> Pose | None:
        s = self.document.state
        if s.rig is None:
            return None
        if s.pose is None or s.pose.rotations.shape[0] != s.rig.n_joints:
            return Pose.identity(s.rig.n_joints)
        return s.pose

    def _on_stroke(self, points: np.ndarray, camera: CameraState) -> None:
        s = self.document.state
        rig, pose, poly = s.rig, self._pose(), self.viewport.mesh_data
        if rig is None or pose is None or poly is None:
            return
        px = np.asarray(points, dtype=np.float64)
        length = polyline_length(px)
        px = smooth_polyline(resample_polyline(px, max(2, int(length / SPACING_PX))),
                             iterations=2)
        frames = forward_kinematics(rig, pose)
        joints = frames[:, :3, 3]
        lines = [joints[c] for c in rig_limbs(rig)]
        curve = lift_to_limbs(px, camera, lines)
        curve = curve[np.all(np.isfinite(curve), axis=1)]
        try:
            constraint = reference_from_curve(
                curve, rig, joints, np.asarray(poly.points, dtype=np.float64))
        except DualPoseError as exc:
            message = f"No reference curve added: {exc}."
            self.panel.set_message(message, error=True)
            self.status(message)
            return
        mats = skinning_matrices(rig, pose)
        limb = constraint.limb
        near = np.argmin(np.linalg.norm(curve[:, None, :] - joints[limb][None], axis=2), axis=1)
        anchors = limb[near]
        inv = np.linalg.inv(mats[anchors])
        rest = np.einsum("kab,kb->ka", inv[:, :3, :3], curve) + inv[:, :3, 3]
        ref = ReferenceCurve(
            limb=tuple(int(j) for j in limb),
            params=tuple(float(x) for x in constraint.params),
            radii=tuple(float(x) for x in constraint.radii),
            points=tuple((float(a), float(b), float(c)) for a, b, c in rest),
            anchors=tuple(int(j) for j in anchors),
        )
        name = f"{rig.names[int(limb[0])]}–{rig.names[int(limb[-1])]}"
        self.panel.set_message("")
        self.ctx.undo_stack.push(AddReferenceCurveCommand(self.document, ref, name))
        note = ""
        if s.smoothing.method not in (Method.TAUBIN_FULL, Method.DUAL_RESOLUTION):
            note = " It acts with a smoothing method: choose Dual-resolution or Full-resolution."
        self.status(f"Reference curve on {name}: radius {min(ref.radii):.3g}–{max(ref.radii):.3g}"
                    f" along {100 * (ref.params[-1] - ref.params[0]):.0f} % of the limb.{note}")

    # -- overlay ---------------------------------------------------------------------------------
    def screen_lines(self) -> list[FloatArray]:
        """The stored curves in the current pose, in widget pixels."""
        s = self.document.state
        pose = self._pose()
        refs = s.smoothing.references
        if s.rig is None or pose is None or not refs:
            return []
        mats = skinning_matrices(s.rig, pose)
        camera = self.viewport.camera_state()
        out = []
        for ref in refs:
            if not ref.points or max(ref.anchors, default=0) >= s.rig.n_joints:
                continue
            m = mats[np.asarray(ref.anchors)]
            p = np.asarray(ref.points, dtype=np.float64)
            posed = np.einsum("kab,kb->ka", m[:, :3, :3], p) + m[:, :3, 3]
            out.append(camera.project(posed))
        return out

    def refresh_overlay(self) -> None:
        self.overlay.set_lines(self.screen_lines())
