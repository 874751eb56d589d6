"""The IK drag handle: press on a joint and drag its target over the screen.

A press on one of the given joints (or a drag the caller starts on a joint it picked itself,
:meth:`IKHandle.start_drag`) moves a target point on the plane through the joint parallel to
the view plane, under the pointer.  The handle rings the joint under the pointer and, while
dragging, draws the target and a line from the joint to it.  A controller turns the live
target into ``geometry.ik.solve_ik`` from the pose kept at the press (then
``geometry.ik.hold_pins`` when joints are pinned, see geometry/ik.py), and pushes one command
at the release.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence

import numpy as np
import pyvista as pv
from PySide6.QtCore import Signal

from geometry.camera import CameraState
from geometry.picking import pick_point
from geometry.types import FloatArray
from widgets.viewport import Viewport
from widgets.viewport_tool import (
    HIGHLIGHT_WIDTH,
    LINE_WIDTH,
    DragTool,
    Handle,
    flat_actor,
    line_poly,
    screen_circle,
    set_points,
)

logger = logging.getLogger(__name__)

#: the IK target and its handles: yellow, apart from the axis colours and the clay
IK_COLOR = (1.0, 0.86, 0.1)
#: a joint is pressed within this many pixels of it
PICK_RADIUS = 10.0
#: the ring around the hovered joint (pixels)
RING_RADIUS_PX = 9.0
RING_SAMPLES = 33
TARGET_SIZE = 11.0


class IKHandle(DragTool):
    """Drag a joint's IK target on the view plane through it.

    Parameters
    ----------
    viewport : Viewport

    Signals
    -------
    drag_started(joint)
        ``joint`` (int) was pressed; the target starts at its position.
    target_moved(joint, target)
        Live: ``target`` ``(3,) float64`` world point under the pointer on the plane through the
        joint's position at the press, orthogonal to the view direction.
    target_released(joint, target)
        At the release, once per drag.
    cancelled()
        Esc, a right click, or no motion.
    """

    target_moved = Signal(int, object)
    target_released = Signal(int, object)

    def __init__(self, viewport: Viewport) -> None:
        super().__init__(viewport)
        self.pick_radius = PICK_RADIUS
        self._positions: FloatArray | None = None
        self._candidates: np.ndarray | None = None
        self._joint = -1
        self._origin = np.zeros(3)
        self._normal = np.zeros(3)
        self._target = np.zeros(3)
        self._ring = self.layer.add(flat_actor(line_poly(RING_SAMPLES), IK_COLOR,
                                               line_width=HIGHLIGHT_WIDTH))
        self._link = self.layer.add(flat_actor(line_poly(2), IK_COLOR, line_width=LINE_WIDTH))
        target = self.layer.add(flat_actor(pv.PolyData(np.zeros((1, 3), np.float32)), IK_COLOR))
        target.prop.point_size = TARGET_SIZE
        target.prop.render_points_as_spheres = True
        self._target_actor = target
        self._restyle()

    # -- state -----------------------------------------------------------------------------------
    @property
    def target(self) -> FloatArray | None:
        """The target of the drag under way (None: no drag)."""
        return None if self._active is None else self._target.copy()

    def set_joints(self, positions: FloatArray | None,
                   candidates: Sequence[int] | None = None) -> None:
        """The joints at the current pose and which of them a press picks (None hides the tool).

        Parameters
        ----------
        positions : (J, 3) float64 or None
            World positions of every joint.
        candidates : sequence of int, optional
            The joints a press may pick (end effectors, say); all of them when omitted.  An
            empty sequence picks none: the caller starts drags with :meth:`start_drag`.
        """
        if positions is None:
            self._positions = None
            self.set_visible(False)
            return
        self._positions = np.asarray(positions, dtype=np.float64).reshape(-1, 3).copy()
        n = len(self._positions)
        self._candidates = np.arange(n) if candidates is None else \
            np.asarray([c for c in candidates if 0 <= c < n], dtype=np.int64)
        if self.visible:
            self.layer.request_render()
        else:
            self.set_visible(True)

    def start_drag(self, joint: int, pixel: Sequence[float]) -> None:
        """Begin a drag of ``joint`` with the pointer at ``pixel`` (a controller's own pick on
        a press it took): the moves and the release that follow drive this drag."""
        if self._positions is None or not 0 <= joint < len(self._positions):
            raise ValueError(f"no joint {joint} to drag: call set_joints() first")
        self._start(int(joint), np.asarray(pixel, dtype=np.float64))

    # -- drawing ---------------------------------------------------------------------------------
    def _update(self, camera: CameraState) -> None:
        if self._positions is None:
            return
        joint = self._joint if self._active is not None else self._hover
        if isinstance(joint, int) and 0 <= joint < len(self._positions):
            c = self._origin if self._active is not None else self._positions[joint]
            set_points(self._ring, screen_circle(camera, c, RING_RADIUS_PX, RING_SAMPLES))
        if self._active is not None:
            set_points(self._link, np.stack([self._origin, self._target]))
            set_points(self._target_actor, self._target[None])

    def _restyle(self) -> None:
        self._ring.SetVisibility(self._active is not None or self._hover is not None)
        self._link.SetVisibility(self._active is not None)
        self._target_actor.SetVisibility(self._active is not None)

    # -- drag ------------------------------------------------------------------------------------
    def _hit(self, pixel: FloatArray, camera: CameraState) -> Handle | None:
        if self._positions is None or self._candidates is None or len(self._candidates) == 0:
            return None
        i = pick_point(self._positions[self._candidates], camera, pixel,
                       radius=self.pick_radius)
        return None if i is None else int(self._candidates[i])

    def _begin(self, handle: Handle, pixel: FloatArray, camera: CameraState) -> None:
        assert self._positions is not None
        self._joint = int(handle)
        self._origin = self._positions[self._joint].copy()
        _, _, self._normal = camera.frame()
        self._target = self._origin.copy()

    def _drag_to(self, pixel: FloatArray, snap: bool) -> None:
        camera = self.viewport.camera_state()
        p = camera.unproject_to_plane(pixel[None], point=self._origin, normal=self._normal)[0]
        if np.all(np.isfinite(p)):
            self._target = p
        self.target_moved.emit(self._joint, self._target.copy())

    def _finish(self) -> None:
        logger.debug("IK target of joint %d released at %s", self._joint, self._target)
        self.target_released.emit(self._joint, self._target.copy())
