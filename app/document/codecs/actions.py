"""The actions of a project (version 5 on): the active action's timing curves, and the other
actions with their names, key-poses and curves.

Timing curves are stored in the manifest as :meth:`geometry.fcurve.FCurve.to_dict` data, each
distinct curve once (``"curves"``) and a curve index per joint (``"joints"``), since most joints
share one.  ``null`` (and a file before version 5): the curves the keys' easings give.  The
other actions' key-poses are stored as the active one's are (``app/document/codecs/pose.py``),
their arrays named ``action<n>_key_...``.  Every value is checked and bounded: a hostile file
cannot make the reader build more than :data:`MAX_CURVE_KEYS` curve keys or
:data:`MAX_ACTIONS` actions.
"""

from __future__ import annotations

import math
from typing import Any

from app.document.actions import MAX_NAME
from app.document.codecs.base import Codec, Reader, Writer, integer, number, obj, text
from app.document.codecs.pose import MAX_KEYS, decode_keys, encode_keys
from app.document.codecs.timeline import MAX_FRAME
from app.document.document import DEFAULT_ACTION, Action, Actions, DocumentState
from geometry.errors import DualPoseError
from geometry.fcurve import HANDLE_TYPES, INTERPOLATIONS, FCurve

#: actions of a project
MAX_ACTIONS = 1_000
#: keys of all the timing curves of a project together
MAX_CURVE_KEYS = 200_000
#: a timing key's value is a key-pose's index; a handle may overshoot it a little
MAX_CURVE_VALUE = 10.0 * MAX_KEYS
#: a handle's frame lies this far from the frame range at most
MAX_HANDLE_FRAME = 10.0 * MAX_FRAME


def encode_timing(timing: tuple[FCurve, ...], w: Writer) -> dict[str, Any] | None:
    if not timing:
        return None
    curves: list[FCurve] = []
    joints = []
    for c in timing:
        # the same curve object (the default's) or an equal one: stored once
        found = next((i for i, d in enumerate(curves) if d is c or d == c), None)
        if found is None:
            curves.append(c)
            found = len(curves) - 1
        joints.append(found)
    return {"curves": [c.to_dict() for c in curves], "joints": joints}


def decode_timing(r: Reader, d: Any, loaded: DocumentState, what: str,
                  budget: list[int]) -> tuple[FCurve, ...]:
    """Timing curves, one per rig joint; ``budget`` counts the curve keys left to read."""
    if d is None:
        return ()
    d = obj(r, d, what)
    if loaded.rig is None:
        raise r.fail(f"'{what}' is stored but the project has no rig")
    nj = loaded.rig.n_joints
    curves, joints = d.get("curves"), d.get("joints")
    if not isinstance(joints, list) or len(joints) != nj:
        raise r.fail(f"'{what}.joints' must give a curve to each of the rig's {nj} joints")
    if not isinstance(curves, list) or not 1 <= len(curves) <= nj:
        raise r.fail(f"'{what}.curves' must be a list of 1 to {nj} curves")
    made = [_curve(r, c, f"{what}.curves[{i}]", budget) for i, c in enumerate(curves)]
    pick = integer(0, len(made) - 1)
    return tuple(made[pick(r, j, f"{what}.joints")] for j in joints)


def _curve(r: Reader, d: Any, what: str, budget: list[int]) -> FCurve:
    d = obj(r, d, what)
    keys = d.get("keys")
    if not isinstance(keys, list) or not keys:
        raise r.fail(f"'{what}.keys' must be a non-empty list")
    budget[0] -= len(keys)
    if budget[0] < 0:
        raise r.fail(f"'{what}': the timing curves hold more than {MAX_CURVE_KEYS} keys")
    if d.get("timing") is not True:
        raise r.fail(f"'{what}.timing' must be true (a timing curve)")
    for k in keys:
        _key(r, k, f"{what}.keys")
    try:
        return FCurve.from_dict(d)
    except DualPoseError as exc:
        raise r.fail(f"'{what}': {exc}") from None


def _key(r: Reader, k: Any, what: str) -> None:
    """``[frame, value, interpolation, handle type, [frame, value], [frame, value]]``."""
    if not isinstance(k, list) or len(k) != 6:
        raise r.fail(f"'{what}': each key must be [frame, value, interpolation, handle type, "
                     "left handle, right handle]")
    frame, value, interp, kind, left, right = k
    _bounded(r, number(r, frame, f"{what} frame"), MAX_FRAME, f"{what} frame")
    _bounded(r, number(r, value, f"{what} value"), MAX_CURVE_VALUE, f"{what} value")
    if interp not in INTERPOLATIONS:
        raise r.fail(f"'{what}': unknown interpolation {interp!r:.40} (known: "
                     f"{', '.join(INTERPOLATIONS)})")
    if kind not in HANDLE_TYPES:
        raise r.fail(f"'{what}': unknown handle type {kind!r:.40} (known: "
                     f"{', '.join(HANDLE_TYPES)})")
    for h, side in ((left, "left"), (right, "right")):
        if not isinstance(h, list) or len(h) != 2:
            raise r.fail(f"'{what}': the {side} handle must be [frame, value]")
        _bounded(r, number(r, h[0], f"{what} {side} handle"), MAX_HANDLE_FRAME,
                 f"{what} {side} handle")
        _bounded(r, number(r, h[1], f"{what} {side} handle"), MAX_CURVE_VALUE,
                 f"{what} {side} handle")


def _bounded(r: Reader, v: float, limit: float, what: str) -> None:
    if not math.isfinite(v) or abs(v) > limit:
        raise r.fail(f"'{what}' must lie within ±{limit:g}, got {v:g}")


# -- the fields


def _encode_active_timing(timing: tuple[FCurve, ...], w: Writer) -> dict[str, Any] | None:
    return encode_timing(timing, w)


def _decode_active_timing(r: Reader, d: Any, loaded: DocumentState) -> tuple[FCurve, ...]:
    return decode_timing(r, d, loaded, "timing", [MAX_CURVE_KEYS])


def _encode_actions(actions: Actions, w: Writer) -> dict[str, Any] | None:
    if not actions.others and actions.active == DEFAULT_ACTION:
        return None
    return {"active": actions.active, "index": actions.index,
            "others": [{"name": a.name, "keys": encode_keys(a.keys, w, f"action{i}_key"),
                        "timing": encode_timing(a.timing, w)}
                       for i, a in enumerate(actions.others)]}


def _name(r: Reader, v: Any, what: str) -> str:
    v = text(r, v, what)
    if not v.strip() or len(v) > MAX_NAME or v != v.strip():
        raise r.fail(f"'{what}' must be a name of 1 to {MAX_NAME} characters without "
                     "surrounding spaces")
    return v


def _decode_actions(r: Reader, d: Any, loaded: DocumentState) -> Actions:
    if d is None:
        return Actions()
    d = obj(r, d, "actions")
    active = _name(r, d.get("active"), "actions.active")
    others = d.get("others")
    if not isinstance(others, list) or len(others) >= MAX_ACTIONS:
        raise r.fail(f"'actions.others' must be a list of fewer than {MAX_ACTIONS} actions")
    index = integer(0, len(others))(r, d.get("index"), "actions.index")
    budget = [MAX_CURVE_KEYS - sum(len(c) for c in {id(c): c for c in loaded.timing}.values())]
    made = []
    for i, a in enumerate(others):
        what = f"actions.others[{i}]"
        a = obj(r, a, what)
        made.append(Action(_name(r, a.get("name"), f"{what}.name"),
                           decode_keys(r, a.get("keys"), loaded, f"{what}.keys"),
                           decode_timing(r, a.get("timing"), loaded, f"{what}.timing", budget)))
    names = [active, *(a.name for a in made)]
    if len(set(names)) != len(names):
        raise r.fail("'actions': two actions have the same name")
    return Actions(active, tuple(made), index)


TIMING = Codec("timing", _encode_active_timing, _decode_active_timing)
ACTIONS = Codec("actions", _encode_actions, _decode_actions)
