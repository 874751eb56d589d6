"""Which way a character stands and faces: its up axis and its forward axis, detected once.

Every stage that needs the character's frame (limb names, retargeting, the ground grid, Home and
the command-line render's camera) takes one :class:`Orientation`.  The window detects it when a
mesh is opened (:func:`detect_orientation`), stores it in the document and lets the user correct
it; nothing else guesses.

Both axes are signed coordinate axes (``"+y"``, ``"-z"``, ...): files are modelled along the
coordinate axes, and a correction is one choice among six ups and four facings.

Detection (:func:`estimate_orientation`) works on area-weighted surface samples:

- **side**: a character is mirror-symmetric left to right, so the axis whose mirror image of
  the samples lies closest to the samples is the side axis (up and forward are the other two);
- **up**: a character rests on the ground on its feet (or a base).  For each candidate up, the
  samples in a thin slab at the bottom are the contact.  A candidate scores by the contact's
  spread (convex hull) and its filled area, both relative to the whole footprint, whether the
  centroid stands above the contact (a stable stance), whether the contact lies off the
  symmetry plane (feet on both sides of a gap, not a belly or a back), and whether the
  character is not flat along it (a T-posed figure lying on its back is flat);
- **forward**: toes point forward of the ankles, and a head sits at the front of the top.

When the evidence is weak the usual conventions decide: Y up (glTF, most OBJ exporters) unless
the bounding box is thinnest along Y and tall along Z (Blender, 3ds Max), the positive sign when
an axis stands about as well either way up, and facing +Z for a Y-up character, -Y for a Z-up
one.

References
----------
Chen, Wu, Lin, Su (2009), section III-A: the character stands in the scene; its skeleton's limbs
are named by where they point (:func:`geometry.bones.limb_labels`).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import ConvexHull, QhullError, cKDTree

from geometry.types import FloatArray, IntArray

logger = logging.getLogger(__name__)

#: The six signed axes, in menu order.
AXIS_NAMES: tuple[str, ...] = ("+x", "-x", "+y", "-y", "+z", "-z")
_INDEX = {"x": 0, "y": 1, "z": 2}

#: Surface samples the detection looks at (area-weighted, fixed seed: detection is repeatable).
N_SAMPLES = 4000
#: The bottom slab taken as the contact with the ground, as a fraction of the height.
CONTACT_SLAB = 0.03
#: The thicker bottom slab whose hull must hold the centroid for a stable stance (a walking
#: pose lifts some feet off the thin slab).
STANCE_SLAB = 0.10
#: The side axis is taken from mirror symmetry when its mirror error is below this fraction of
#: the next axis's.
SYMMETRY_RATIO = 0.7
#: A character flatter than this along a candidate up (height over its length) is taken as
#: lying down on that side.
FLAT_RATIO = 0.35
#: Below this score no candidate stands on the ground: the conventional up is used.
MIN_UP_SCORE = 0.005
#: The up axes detection chooses between: files are stored +Y up (glTF, OBJ from most tools) or
#: +Z up (Blender, 3ds Max, scanners), hardly ever upside down or on their side.  Weighing only
#: these keeps a character that rests on nothing (a fish) or on a flat top (a bird's spread
#: wings) the right way up; any other axis is the user's choice (View > Up Axis).
DETECTED_UPS: tuple[str, ...] = ("+y", "+z")
#: Below this toes-and-head evidence (fractions of the length) the conventional facing is used.
MIN_FACING = 0.2


def axis_vector(name: str) -> FloatArray:
    """The unit vector of a signed axis name (``"+x"``, ``"-z"``, ...).

    Returns
    -------
    (3,) float64
    """
    if name not in AXIS_NAMES:
        raise ValueError(f"not an axis: {name!r} (use one of {', '.join(AXIS_NAMES)})")
    v = np.zeros(3)
    v[_INDEX[name[1]]] = 1.0 if name[0] == "+" else -1.0
    return v


def axis_index(name: str) -> int:
    """0, 1 or 2: the coordinate a signed axis name runs along."""
    axis_vector(name)
    return _INDEX[name[1]]


def axis_name(index: int, sign: float) -> str:
    """The signed axis name of coordinate ``index`` (0..2) with the sign of ``sign``."""
    return ("+" if sign >= 0 else "-") + "xyz"[index]


def facings(up: str) -> tuple[str, ...]:
    """The four directions a character standing along ``up`` can face, in menu order."""
    i = axis_index(up)
    return tuple(a for a in AXIS_NAMES if _INDEX[a[1]] != i)


def conventional_forward(up: str) -> str:
    """The usual facing for an up axis: -Y for a Z-up character (Blender), else +Z (glTF);
    an X-up one faces +Z too."""
    return "-y" if axis_index(up) == 2 else "+z"


@dataclass(frozen=True)
class Orientation:
    """A character's up axis and the direction it faces, as signed axis names.

    Its left is ``up x forward`` (+X for Y-up facing +Z, and for Z-up facing -Y).
    """

    up: str = "+y"
    forward: str = "+z"

    def __post_init__(self) -> None:
        if self.forward not in facings(self.up):
            raise ValueError(f"a character standing along {self.up} cannot face "
                             f"{self.forward!r} (use one of {', '.join(facings(self.up))})")

    @property
    def up_vector(self) -> FloatArray:
        return axis_vector(self.up)

    @property
    def forward_vector(self) -> FloatArray:
        return axis_vector(self.forward)

    @property
    def left_vector(self) -> FloatArray:
        return np.cross(self.up_vector, self.forward_vector)

    def frame(self) -> FloatArray:
        """``(3, 3)``: columns left, up, forward (a rotation from the conventional Y-up,
        facing +Z frame into this one)."""
        return np.column_stack([self.left_vector, self.up_vector, self.forward_vector])

    def with_up(self, up: str) -> Orientation:
        """The same facing standing along ``up`` if it still fits, else the usual one."""
        forward = self.forward if self.forward in facings(up) else conventional_forward(up)
        return Orientation(up, forward)

    def label(self) -> str:
        """For the status bar: ``"Up +Z, facing -Y"``."""
        return f"Up {self.up.upper()}, facing {self.forward.upper()}"


@dataclass(frozen=True)
class OrientationEstimate:
    """What :func:`estimate_orientation` found, with its evidence.

    Attributes
    ----------
    orientation : Orientation
    side_axis : int or None
        Coordinate of the mirror-symmetry axis (None: no clear symmetry).
    symmetry : (3,) float64
        Mean distance from the samples mirrored along each axis to the samples, over the
        bounding-box diagonal.
    up_scores : dict of str -> float
        The ground-contact score of every candidate up.
    facing_score : float
        Toes-and-head evidence for ``orientation.forward`` (fractions of the length; negative
        when the convention overrode weak evidence the other way).
    up_fallback, facing_fallback : bool
        The convention decided (the evidence was weak).
    """

    orientation: Orientation
    side_axis: int | None
    symmetry: FloatArray
    up_scores: dict[str, float] = field(default_factory=dict)
    facing_score: float = 0.0
    up_fallback: bool = False
    facing_fallback: bool = False


def _samples(vertices: FloatArray, faces: IntArray | None) -> tuple[FloatArray, FloatArray | None]:
    """Area-weighted points on the surface and their unit face normals (the vertices and no
    normals when there are no faces)."""
    v = np.asarray(vertices, dtype=np.float64)
    rng = np.random.default_rng(0)
    if faces is None or len(faces) == 0:
        if len(v) <= N_SAMPLES:
            return v, None
        return v[rng.choice(len(v), N_SAMPLES, replace=False)], None
    f = np.asarray(faces, dtype=np.int64)
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    cross = np.cross(b - a, c - a)
    area = 0.5 * np.linalg.norm(cross, axis=1)
    if not area.sum() > 0:
        return _samples(v, None)
    pick = rng.choice(len(f), N_SAMPLES, p=area / area.sum())
    r1, r2 = rng.random(N_SAMPLES), rng.random(N_SAMPLES)
    s = np.sqrt(r1)
    points = (a[pick] * (1 - s)[:, None] + b[pick] * (s * (1 - r2))[:, None]
              + c[pick] * (s * r2)[:, None])
    return points, cross[pick] / (2.0 * area[pick, None])


def _area(points: FloatArray) -> tuple[float, ConvexHull | None]:
    """Area of the 2D convex hull of ``points`` (0 and None when it is degenerate)."""
    if len(points) < 3:
        return 0.0, None
    try:
        hull = ConvexHull(points)
    except QhullError:
        return 0.0, None
    return float(hull.volume), hull


def _filled_area(points: FloatArray, cell: float) -> float:
    """Area of the grid cells of side ``cell`` that hold a point."""
    keys = np.floor(points / cell).astype(np.int64)
    return float(len(np.unique(keys, axis=0))) * cell * cell


def _symmetry(p: FloatArray, diag: float) -> FloatArray:
    """Per axis, the mean distance from the mirrored samples to the samples (over ``diag``)."""
    tree = cKDTree(p)
    centre = p.mean(axis=0)
    out = np.empty(3)
    for a in range(3):
        q = p.copy()
        q[:, a] = 2.0 * centre[a] - q[:, a]
        d, _ = tree.query(q)
        out[a] = float(d.mean()) / diag
    return out


def _up_score(p: FloatArray, normals: FloatArray | None, up: str, side: int | None,
              ext: FloatArray, diag: float) -> float:
    """How well the samples stand on the ground with ``up`` up (0 = not at all)."""
    a = axis_index(up)
    h = p @ axis_vector(up)
    h = h - h.min()
    height = float(h.max())
    if not height > 0:
        return 0.0
    plane = [i for i in range(3) if i != a]
    low = h < CONTACT_SLAB * height
    contact = p[low]
    footprint, _ = _area(p[:, plane])
    if not footprint > 0:
        return 0.0
    spread, _ = _area(contact[:, plane])
    filled = min(_filled_area(contact[:, plane], diag / 50.0), footprint)
    centre = p[:, plane].mean(axis=0)
    _, stance = _area(p[h < STANCE_SLAB * height][:, plane])
    stable = stance is not None and bool(np.all(
        stance.equations[:, :2] @ centre + stance.equations[:, 2] <= 1e-9 * diag))
    length = max(float(ext[i]) for i in plane if i != side)
    flat = min(1.0, float(ext[a]) / max(length, 1e-300) / FLAT_RATIO)
    off = 1.0 if side is None else float(np.mean(
        np.abs(contact[:, side] - p[:, side].mean()) > 0.025 * ext[side]))
    support = np.sqrt(spread * filled) / footprint
    # soles and bases face the ground; the edge of a tail fin faces sideways
    facing_ground = 1.0 if normals is None else float(np.mean(np.abs(normals[low, a])))
    return float(support * (1.0 if stable else 0.3) * flat * (0.5 + off) * facing_ground)


def _conventional_up(ext: FloatArray) -> str:
    """Y up, unless Y is the box's thinnest side and Z clearly exceeds it (a Z-up body is
    thinnest front to back)."""
    if ext[1] <= ext[0] and ext[1] <= ext[2] and ext[2] > 1.5 * ext[1]:
        return "+z"
    return "+y"


def _facing(p: FloatArray, up: str, side: int, ext: FloatArray,
            side_known: bool) -> tuple[str, float, bool]:
    """The facing along the axis that is neither ``up`` nor ``side``: toes forward of the
    ankles (counted twice), the top's centre (a head) forward of the body's.  Weak evidence
    takes the usual facing, unless the mirror symmetry says that is the side axis."""
    f_axis = next(i for i in range(3) if i not in (axis_index(up), side))
    h = p @ axis_vector(up)
    h = (h - h.min()) / max(float(np.ptp(h)), 1e-300)
    x = p[:, f_axis] / max(float(ext[f_axis]), 1e-300)
    toes = ankles = 0.0
    feet, shins = h < 0.04, (h > 0.06) & (h < 0.14)
    if np.any(feet) and np.any(shins):
        toes, ankles = float(x[feet].mean()), float(x[shins].mean())
    top = h > 0.75
    head = float(x[top].mean() - x.mean()) if np.any(top) else 0.0
    score = 2.0 * (toes - ankles) + head
    usual = conventional_forward(up)
    weak = abs(score) < MIN_FACING
    forward = axis_name(f_axis, score)
    if weak and (axis_index(usual) == f_axis or not side_known):
        forward = usual
    # the evidence for the facing taken (0 for a usual facing across the measured axis)
    return forward, score * float(axis_vector(forward)[f_axis]), weak


def estimate_orientation(
    vertices: FloatArray, faces: IntArray | None = None, *, up: str | None = None
) -> OrientationEstimate:
    """Detect the up axis and the facing of a character, with the evidence.

    Parameters
    ----------
    vertices : (n, 3) float64
        Vertex positions (a mesh's, or a skeleton's points).
    faces : (m, 3) int64, optional
        Triangles; the surface is sampled by area (else the vertices are the samples).
    up : str, optional
        A known up axis: only the facing is detected.

    Returns
    -------
    OrientationEstimate
    """
    v = np.asarray(vertices, dtype=np.float64)
    if v.ndim != 2 or v.shape[1] != 3:
        raise ValueError(f"vertices must have shape (n, 3), got {v.shape}")
    if len(v) < 4 or not np.all(np.isfinite(v)):
        o = Orientation() if up is None else Orientation(up, conventional_forward(up))
        return OrientationEstimate(o, None, np.zeros(3), up_fallback=up is None,
                                   facing_fallback=True)
    p, normals = _samples(v, faces)
    ext = np.ptp(p, axis=0)
    diag = max(float(np.linalg.norm(ext)), 1e-300)
    sym = _symmetry(p, diag)
    order = np.argsort(sym)
    side: int | None = int(order[0]) if sym[order[0]] < SYMMETRY_RATIO * sym[order[1]] else None
    scores: dict[str, float] = {}
    up_fallback = False
    if up is None:
        candidates = [a for a in DETECTED_UPS if side is None or axis_index(a) != side]
        scores = {a: _up_score(p, normals, a, side, ext, diag) for a in candidates}
        up = max(scores, key=lambda a: scores[a])
        usual = _conventional_up(ext)
        if scores[up] < MIN_UP_SCORE and usual in scores:
            up, up_fallback = usual, True
    facing_side = side
    if facing_side is None or facing_side == axis_index(up):
        rest = [i for i in range(3) if i != axis_index(up)]
        facing_side = min(rest, key=lambda i: sym[i])
    forward, facing_score, facing_fallback = _facing(p, up, facing_side, ext,
                                                     facing_side == side)
    estimate = OrientationEstimate(Orientation(up, forward), side, sym, scores, facing_score,
                                   up_fallback, facing_fallback)
    logger.debug("orientation: %s (side %s, up scores %s, facing %.3f%s)",
                 estimate.orientation.label(), side,
                 {k: round(s, 3) for k, s in scores.items()}, facing_score,
                 ", by convention" if facing_fallback else "")
    return estimate


def detect_orientation(
    vertices: FloatArray, faces: IntArray | None = None, *, up: str | None = None
) -> Orientation:
    """The up axis and the facing of a character (:func:`estimate_orientation`).

    Parameters
    ----------
    vertices : (n, 3) float64
    faces : (m, 3) int64, optional
    up : str, optional
        A known up axis: only the facing is detected.

    Returns
    -------
    Orientation
    """
    return estimate_orientation(vertices, faces, up=up).orientation
