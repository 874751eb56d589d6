"""The current pose and the key-poses in a project: per-joint quaternions, the root translation
and the bone length factors (``Pose.stretch``, version 3 on) as arrays; key frames and easings in
the manifest."""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np

from app.document.codecs.base import MAX_COORDINATE, Codec, Reader, Writer, obj, vec3
from app.document.codecs.timeline import FRAME
from app.document.document import DocumentState, KeyPose
from geometry.easing import EASING_NAMES
from geometry.errors import DualPoseError
from geometry.rig import Pose, Rig

#: key-poses of an animation
MAX_KEYS = 100_000


def _exact_pose(q: np.ndarray, t: np.ndarray, stretch: np.ndarray | None = None) -> Pose:
    """A Pose holding exactly the saved quaternions.

    Pose normalizes its input, which can move an already unit quaternion by an ulp; a saved
    pose came out of a Pose, so its numbers are kept bit for bit (load(save(x)) == x).
    ``stretch`` None (files before version 3): rest bone lengths.
    """
    pose = Pose(q, t, stretch)
    if np.allclose(pose.rotations, q, rtol=0, atol=1e-15):
        exact = np.array(q, dtype=np.float64)
        exact.flags.writeable = False
        object.__setattr__(pose, "rotations", exact)
    return pose


def _quats(r: Reader, q: np.ndarray, what: str) -> None:
    n = np.linalg.norm(q, axis=-1)
    if np.any(np.abs(n - 1.0) > 1e-6):
        raise r.fail(f"{what}: rotations must be unit quaternions")


def _joints_of(r: Reader, rig: Rig | None, what: str) -> int:
    if rig is None:
        raise r.fail(f"{what} is stored but the project has no rig")
    return rig.n_joints


def _encode_pose(pose: Pose | None, w: Writer) -> dict[str, Any] | None:
    if pose is None:
        return None
    return {"rotations": w.array("pose_rotations", pose.rotations),
            "translation": [float(x) for x in pose.translation],
            "stretch": w.array("pose_stretch", pose.stretch)}


def _decode_pose(r: Reader, d: Any, loaded: DocumentState) -> Pose | None:
    if d is None:
        return None
    pd = obj(r, d, "pose")
    nj = _joints_of(r, loaded.rig, "a pose")
    q = r.array(pd.get("rotations"), "pose rotations", "f", (nj, 4), nj)
    _quats(r, q, "pose")
    ps = None
    if pd.get("stretch") is not None:  # version 3 on; before, bones kept their lengths
        ps = r.array(pd["stretch"], "pose stretch", "f", (nj,), nj)
    try:
        return _exact_pose(q, vec3(r, pd.get("translation"), "pose.translation"), ps)
    except DualPoseError as exc:
        raise r.fail(f"pose: {exc}") from None


def encode_keys(keys: tuple[tuple[int, KeyPose], ...], w: Writer, prefix: str = "key"
                ) -> dict[str, Any] | None:
    """The manifest entry of key-poses; their arrays are named ``<prefix>_rotations``..."""
    if not keys:
        return None
    return {
        "frames": [int(f) for f, _ in keys],
        "easings": [k.easing for _, k in keys],
        "rotations": w.array(f"{prefix}_rotations",
                             np.stack([k.pose.rotations for _, k in keys])),
        "translations": w.array(f"{prefix}_translations",
                                np.stack([k.pose.translation for _, k in keys])),
        "stretches": w.array(f"{prefix}_stretches", np.stack([k.pose.stretch for _, k in keys])),
    }


def _encode_keys(keys: tuple[tuple[int, KeyPose], ...], w: Writer) -> dict[str, Any] | None:
    return encode_keys(keys, w)


def _decode_keys(r: Reader, d: Any, loaded: DocumentState) -> tuple[tuple[int, KeyPose], ...]:
    return decode_keys(r, d, loaded, "keys")


def decode_keys(r: Reader, d: Any, loaded: DocumentState, what: str
                ) -> tuple[tuple[int, KeyPose], ...]:
    """Key-poses from their manifest entry (``what`` names it in messages)."""
    if d is None:
        return ()
    kd = obj(r, d, what)
    frames, easings = _frames_and_easings(r, kd, what)
    label = "key" if what == "keys" else f"{what} key"
    nk, nj = len(frames), _joints_of(r, loaded.rig, "a key-pose")
    kq = r.array(kd.get("rotations"), f"{label} rotations", "f", (nk, nj, 4), max(nk, nj))
    kt = r.array(kd.get("translations"), f"{label} translations", "f", (nk, 3), nk)
    _quats(r, kq, f"{label}-poses")
    if np.any(np.abs(kt) > MAX_COORDINATE):
        raise r.fail(f"{label} translations: beyond {MAX_COORDINATE:g} from the origin")
    ks = None
    if kd.get("stretches") is not None:  # version 3 on
        ks = r.array(kd["stretches"], f"{label} stretches", "f", (nk, nj), max(nk, nj))
    try:
        return tuple((f, KeyPose(_exact_pose(kq[i], kt[i], None if ks is None else ks[i]), e))
                     for i, (f, e) in enumerate(zip(frames, easings)))
    except DualPoseError as exc:
        raise r.fail(f"{label}-poses: {exc}") from None


def _frames_and_easings(r: Reader, kd: dict, what: str = "keys"
                        ) -> tuple[list[int], list[str]]:
    """The key frames (sorted, distinct, in the timeline's range) and one easing per key."""
    frames, easings = kd.get("frames"), kd.get("easings")
    if not isinstance(frames, list) or len(frames) > MAX_KEYS:
        raise r.fail(f"'{what}.frames' must be a list of at most {MAX_KEYS} frames")
    frames = [FRAME(r, f, f"{what}.frames") for f in frames]
    if any(b <= a for a, b in itertools.pairwise(frames)):
        raise r.fail(f"'{what}.frames' must be sorted and distinct")
    if not isinstance(easings, list) or len(easings) != len(frames):
        raise r.fail(f"'{what}.easings' must name one easing per key")
    for e in easings:
        if not isinstance(e, str) or e not in EASING_NAMES:
            raise r.fail(f"unknown easing {e!r:.40} (known: {', '.join(EASING_NAMES)})")
    return frames, easings


POSE = Codec("pose", _encode_pose, _decode_pose)
KEYS = Codec("keys", _encode_keys, _decode_keys)
