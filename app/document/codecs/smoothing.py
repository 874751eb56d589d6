"""The smoothing settings in a project (paper IV-B, IV-D): the scalar settings as they are, the
selected vertices as an array, the reference curves as lists (a few dozen numbers each).

Version 1 files have no region (Everywhere) and no curves; version 3 made ``rebuild`` and
``keep_volume`` optional (files without them load with the defaults, "correction" and true).
The method is stored by its name (``LBS``, ..., the names of :class:`geometry.deform.Method`).
"""

from __future__ import annotations

from dataclasses import asdict, replace
from typing import Any

import numpy as np

from app.core.pipeline import MAX_COARSE_FRACTION, MAX_FALLOFF, METHODS
from app.document.codecs.base import (
    MAX_COORDINATE,
    Check,
    Codec,
    Reader,
    Writer,
    boolean,
    choice,
    integer,
    number,
    obj,
    real,
    settings,
    vec3,
)
from app.document.codecs.mesh import vertex_limit
from app.document.codecs.rig import MAX_JOINTS
from app.document.document import DocumentState, ReferenceCurve, SmoothingSettings
from geometry.deform import REBUILDS
from geometry.errors import DualPoseError
from geometry.mesh import TriMesh
from geometry.region import REGION_MODES
from geometry.rig import Rig
from geometry.smoothing import check_parameters

#: Taubin iterations (the dock offers up to 50; each costs two sparse products per frame)
MAX_ITERATIONS = 1_000
#: points of a reference curve
MAX_CURVE_POINTS = 100_000
#: the lists of a reference curve; limb, params and radii must be there
_CURVE_PARTS = ("limb", "params", "radii", "points", "anchors")

#: How each stored scalar field is checked (adding a field to SmoothingSettings is one line
#: here; a test checks that none is left out).
SMOOTHING_FIELDS: dict[str, Check] = {
    # stored by the member's name; SmoothingSettings turns the checked name into the member
    "method": choice(METHODS),
    "iterations": integer(0, MAX_ITERATIONS),
    "lam": real(0.0, 1.0, open_low=True),
    "mu": real(-MAX_COORDINATE, 0.0),
    "coarse_fraction": real(0.0, MAX_COARSE_FRACTION, open_low=True),
    "region": choice(REGION_MODES),
    "falloff": integer(0, MAX_FALLOFF),
    "rebuild": choice(REBUILDS),
    "keep_volume": boolean,
}


def _encode(sm: SmoothingSettings, w: Writer) -> dict[str, Any]:
    d = asdict(sm)
    d.pop("references")
    d["method"] = sm.method.name
    d["selection"] = w.array("smoothing_selection", np.asarray(sm.selection, dtype=np.int64))
    d["references"] = [
        {"limb": list(c.limb), "params": list(c.params), "radii": list(c.radii),
         "points": [list(p) for p in c.points], "anchors": list(c.anchors)}
        for c in sm.references
    ]
    return d


def _decode(r: Reader, d: Any, loaded: DocumentState) -> SmoothingSettings:
    d = dict(obj(r, d, "smoothing"))
    sel_ref = d.pop("selection", None)
    refs_raw = d.pop("references", [])
    sm = settings(r, d, SmoothingSettings, "smoothing", SMOOTHING_FIELDS)
    try:
        check_parameters(sm.lam, sm.mu, sm.iterations)
    except DualPoseError as exc:
        raise r.fail(f"'smoothing.lam' and 'smoothing.mu' make no Taubin filter: {exc}") from None
    selection = () if sel_ref is None else _selection(r, sel_ref, loaded.mesh)
    if not isinstance(refs_raw, list) or len(refs_raw) > MAX_JOINTS:
        raise r.fail("'smoothing.references' must be a list")
    refs = tuple(_reference(r, c, loaded.rig) for c in refs_raw)
    return replace(sm, selection=selection, references=refs)


def _selection(r: Reader, ref: Any, mesh: TriMesh | None) -> tuple[int, ...]:
    """The selected vertices, sorted and distinct."""
    sel = r.array(ref, "smoothing selection", "i", (None,), vertex_limit(mesh))
    if sel.size and (sel.min() < 0 or (mesh is not None and sel.max() >= mesh.n_vertices)):
        raise r.fail("the smoothing selection refers to vertices that do not exist")
    return tuple(int(i) for i in np.unique(sel))


def _reference(r: Reader, c: Any, rig: Rig | None) -> ReferenceCurve:
    """One reference curve, whose joints must be the rig's."""
    parts = _curve_lists(r, obj(r, c, "smoothing.references[]"))
    nj = rig.n_joints if rig is not None else 0
    joints = [number(r, j, "reference limb", integer=True)
              for j in parts["limb"] + parts["anchors"]]
    if any(not 0 <= j < nj for j in joints):
        raise r.fail(f"a reference curve does not fit the rig (joints must lie in 0..{nj - 1})")
    limb = tuple(int(j) for j in parts["limb"])
    params = tuple(real(0.0, 1.0)(r, x, "reference params") for x in parts["params"])
    radii = tuple(real(0.0, MAX_COORDINATE, open_low=True)(r, x, "reference radii")
                  for x in parts["radii"])
    points = tuple(tuple(float(x) for x in vec3(r, p, "reference points"))
                   for p in parts["points"])
    anchors = tuple(int(j) for j in parts["anchors"])
    if (len(limb) < 2 or len(params) < 2 or len(params) != len(radii)
            or (anchors and len(anchors) != len(points))):
        raise r.fail("a reference curve does not fit the rig")
    return ReferenceCurve(limb, params, radii, points, anchors)


def _curve_lists(r: Reader, c: dict) -> dict[str, list]:
    """The lists of a curve (points and anchors may be missing: empty), none too long."""
    parts = {k: c.get(k, []) for k in _CURVE_PARTS}
    if not all(k in c for k in _CURVE_PARTS[:3]) or not all(
            isinstance(v, list) and len(v) <= MAX_CURVE_POINTS for v in parts.values()):
        raise r.fail("a reference curve needs limb, params and radii lists")
    return parts


SMOOTHING = Codec("smoothing", _encode, _decode, absent=dict)
