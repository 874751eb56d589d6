"""The camera a stroke was drawn with, and the projections between the scene and the screen.

A stroke is a list of pixels; to turn it into 3D (a limb's new curve on the view plane, its depth
on the ground plane) the sketch stage needs the exact camera of the moment the stroke was drawn.
:class:`CameraState` is that camera as plain numbers (no VTK), with the same conventions as VTK's
``vtkCamera``: a vertical view angle, the view-up vector orthogonalized against the view direction,
and for parallel projection a ``parallel_scale`` that is half the viewport height in world units.

Pixels are Qt widget pixels: origin at the top-left corner of the viewport, x to the right, y down,
pixel centres at half-integers.

References
----------
Chen, Wu, Lin, Su (2009), section III-B: strokes are drawn on the view and ground planes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from geometry.orientation import Orientation
from geometry.types import FloatArray

#: Full vertical field of view of the window's and the render's camera, in degrees.
VIEW_ANGLE = 30.0
#: The Home view: this far above and to the left of the character's front (a turntable shot).
ELEVATION_DEG = 12.0
AZIMUTH_DEG = 25.0
#: The Home view leaves this fraction of the half-image free around the character.
HOME_MARGIN = 0.06


@dataclass(frozen=True)
class CameraState:
    """A pinhole (or parallel) camera and the viewport it renders into.

    Parameters
    ----------
    position, focal_point, view_up : tuple of 3 floats
        Eye position, the point looked at and the approximate up direction (world units).
    view_angle : float
        Full vertical field of view in degrees (perspective projection).
    width, height : int
        Viewport size in pixels.
    parallel_projection : bool
        Orthographic projection instead of perspective.
    parallel_scale : float
        Half the viewport height in world units (parallel projection only).
    """

    position: tuple[float, float, float]
    focal_point: tuple[float, float, float]
    view_up: tuple[float, float, float]
    view_angle: float
    width: int
    height: int
    parallel_projection: bool = False
    parallel_scale: float = 1.0

    def __post_init__(self) -> None:
        if self.width <= 0 or self.height <= 0:
            raise ValueError(f"viewport size must be positive, got {self.width}x{self.height}")
        d = np.subtract(self.focal_point, self.position)
        if not np.linalg.norm(d) > 0:
            raise ValueError("camera position and focal point coincide")
        if np.linalg.norm(np.cross(d, self.view_up)) <= 1e-12 * np.linalg.norm(d):
            raise ValueError("view_up is parallel to the view direction")

    def frame(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        """The camera's orthonormal frame.

        Returns
        -------
        right, up, forward : (3,) float64
            Unit vectors: screen right, screen up (``view_up`` made orthogonal to the view
            direction) and the view direction from the eye towards the focal point.
        """
        forward = np.subtract(self.focal_point, self.position).astype(np.float64)
        forward /= np.linalg.norm(forward)
        right = np.cross(forward, np.asarray(self.view_up, dtype=np.float64))
        right /= np.linalg.norm(right)
        up = np.cross(right, forward)
        return right, up, forward

    @property
    def aspect(self) -> float:
        return self.width / self.height

    def _half_extent(self, depth: FloatArray) -> FloatArray:
        """Half the viewport height in world units at each ``depth`` along the view direction."""
        if self.parallel_projection:
            return np.full_like(depth, self.parallel_scale)
        return depth * np.tan(np.radians(self.view_angle) / 2.0)

    def project(self, points: FloatArray) -> FloatArray:
        """Pixels of 3D points.

        Parameters
        ----------
        points : (k, 3) float64
            World positions.

        Returns
        -------
        (k, 2) float64
            Pixel coordinates ``(x, y)`` (top-left origin, y down).  Points behind the eye of a
            perspective camera get NaN.
        """
        p = np.atleast_2d(np.asarray(points, dtype=np.float64)) - np.asarray(self.position)
        right, up, forward = self.frame()
        depth = p @ forward
        half = self._half_extent(depth)
        with np.errstate(divide="ignore", invalid="ignore"):
            ndc_x = (p @ right) / (half * self.aspect)
            ndc_y = (p @ up) / half
        out = np.column_stack(
            [(ndc_x + 1.0) * 0.5 * self.width, (1.0 - ndc_y) * 0.5 * self.height]
        )
        if not self.parallel_projection:
            out[depth <= 0] = np.nan
        return out

    def rays(self, pixels: FloatArray) -> tuple[FloatArray, FloatArray]:
        """The rays through pixels: the inverse of :meth:`project`.

        Parameters
        ----------
        pixels : (k, 2) float64
            Pixel coordinates ``(x, y)`` (top-left origin, y down).

        Returns
        -------
        origins : (k, 3) float64
            Ray starts: the eye (perspective) or the pixel's point on the plane through the eye
            orthogonal to the view direction (parallel).
        directions : (k, 3) float64
            Unit ray directions, into the scene.
        """
        px = np.atleast_2d(np.asarray(pixels, dtype=np.float64))
        right, up, forward = self.frame()
        ndc_x = 2.0 * px[:, 0] / self.width - 1.0
        ndc_y = 1.0 - 2.0 * px[:, 1] / self.height
        eye = np.asarray(self.position, dtype=np.float64)
        if self.parallel_projection:
            s = self.parallel_scale
            origins = eye + np.outer(ndc_x * s * self.aspect, right) + np.outer(ndc_y * s, up)
            directions = np.tile(forward, (len(px), 1))
            return origins, directions
        t = np.tan(np.radians(self.view_angle) / 2.0)
        d = forward + np.outer(ndc_x * t * self.aspect, right) + np.outer(ndc_y * t, up)
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        return np.tile(eye, (len(px), 1)), d

    def unproject_to_plane(
        self, pixels: FloatArray, *, point: FloatArray, normal: FloatArray
    ) -> FloatArray:
        """Where the rays through pixels meet a plane.

        Parameters
        ----------
        pixels : (k, 2) float64
            Pixel coordinates.
        point, normal : (3,) float64
            A point of the plane and its normal (any length).

        Returns
        -------
        (k, 3) float64
            Intersection points; NaN where a ray is parallel to the plane or meets it behind
            the eye.
        """
        origins, dirs = self.rays(pixels)
        n = np.asarray(normal, dtype=np.float64)
        denom = dirs @ n
        with np.errstate(divide="ignore", invalid="ignore"):
            t = ((np.asarray(point, dtype=np.float64) - origins) @ n) / denom
        t[(np.abs(denom) < 1e-12) | (t < 0)] = np.nan
        return origins + dirs * t[:, None]


def home_view(
    lower: FloatArray,
    upper: FloatArray,
    orientation: Orientation,
    *,
    aspect: float,
    view_angle: float = VIEW_ANGLE,
    elevation: float = ELEVATION_DEG,
    azimuth: float = AZIMUTH_DEG,
    margin: float = HOME_MARGIN,
) -> tuple[tuple[float, float, float], tuple[float, float, float], tuple[float, float, float]]:
    """The Home camera: the whole bounding box seen from the character's front.

    The eye looks at the box's centre from in front of the character, ``elevation`` degrees
    above and ``azimuth`` degrees to its left, with the character's up pointing up on screen.
    Its distance is the smallest at which every corner of the box lies inside both the vertical
    and the horizontal field of view, less ``margin`` of the half-extent on each side, so a tall
    figure fits a wide view and a wide one a tall view.

    Parameters
    ----------
    lower, upper : (3,) float64
        The box's corners.
    orientation : Orientation
        The character's up axis and facing.
    aspect : float
        Viewport width over height.
    view_angle : float
        Full vertical field of view in degrees.
    elevation, azimuth : float
        Degrees above the character's front and towards its left.
    margin : float
        Fraction of the half-extent left free on each side of the image.

    Returns
    -------
    position, focal_point, view_up : tuple of 3 floats
    """
    lower, upper = np.asarray(lower, dtype=np.float64), np.asarray(upper, dtype=np.float64)
    if not aspect > 0:
        raise ValueError(f"aspect must be positive, got {aspect}")
    centre = (lower + upper) / 2.0
    up, front, left = orientation.up_vector, orientation.forward_vector, orientation.left_vector
    el, az = np.radians(elevation), np.radians(azimuth)
    direction = np.cos(el) * (np.cos(az) * front + np.sin(az) * left) + np.sin(el) * up
    right = np.cross(-direction, up)
    right /= np.linalg.norm(right)
    screen_up = np.cross(right, -direction)
    corners = np.array([[x, y, z] for x in (lower[0], upper[0]) for y in (lower[1], upper[1])
                        for z in (lower[2], upper[2])]) - centre
    tan_v = np.tan(np.radians(view_angle) / 2.0) * (1.0 - margin)
    tan_h = tan_v * aspect
    towards = corners @ direction  # how far each corner stands out towards the eye
    radius = max(float(np.linalg.norm(upper - lower)) / 2.0, 1e-6)
    distance = float(np.max(np.maximum(towards + np.abs(corners @ right) / tan_h,
                                       towards + np.abs(corners @ screen_up) / tan_v)))
    distance = max(distance, float(towards.max()) + 0.05 * radius)
    position = centre + direction * distance
    return (tuple(float(x) for x in position), tuple(float(x) for x in centre),
            tuple(float(x) for x in up))
