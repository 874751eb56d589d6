"""Reading and writing BVH motion files (Biovision hierarchy + motion).

A BVH file holds a joint tree with fixed offsets and, per frame, each joint's channels (Euler
angles in the listed order, and positions for the root).  Its rest pose has every joint's axes
parallel to the world's, so it maps onto a :class:`geometry.rig.Rig` with identity rest rotations
and a :class:`geometry.animation.Clip` whose local rotations are the BVH rotations themselves.
Position channels of a non-root joint replace its OFFSET; they carry a stretched bone
(:attr:`geometry.rig.Pose.stretch`): written as ``stretch * OFFSET``, read back as the length
ratio against the OFFSET.

References
----------
Chen, Wu, Lin, Su (2009), section III-C ("each skeleton can be assigned a motion data").
Meredith, Maddock (2001), "Motion capture file formats explained" (the BVH format).
"""

from __future__ import annotations

import logging
import math
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from geometry.animation import Clip
from geometry.atomic import atomic_file
from geometry.bounded import MAX_TEXT_BYTES, read_bounded
from geometry.errors import DualPoseError
from geometry.rig import STRETCH_RANGE, Rig, forward_kinematics, frames_from_positions
from geometry.types import FloatArray, IntArray

logger = logging.getLogger(__name__)

_ROT = {"Xrotation": "X", "Yrotation": "Y", "Zrotation": "Z"}
_POS = {"Xposition": 0, "Yposition": 1, "Zposition": 2}


class BvhError(DualPoseError):
    """A BVH file could not be read or written."""


@dataclass(frozen=True, eq=False)
class BvhMotion:
    """What a BVH file holds.

    Parameters
    ----------
    rig : Rig
        The joints (End Sites are not joints), identity rest rotations, no weights.
    clip : Clip
        One sample per MOTION frame.
    end_sites : (J, 3) float64
        Offset of each joint's End Site from the joint (NaN for joints without one): the limb tip
        direction of leaf joints, which retargeting needs.
    channels : tuple of tuple of str
        The channel names of each joint, in file order.
    """

    rig: Rig
    clip: Clip
    end_sites: FloatArray
    channels: tuple[tuple[str, ...], ...]


@dataclass(frozen=True)
class _Hierarchy:
    names: tuple[str, ...]
    parents: IntArray  # (J,) parent joint, -1 at the root
    offsets: FloatArray  # (J, 3) OFFSET of each joint
    channels: tuple[tuple[str, ...], ...]
    end_sites: dict[int, FloatArray]  # joint -> OFFSET of its End Site


class _HierarchyParser:
    """The HIERARCHY section's tokens to joints, one method per keyword.

    ``stack`` holds the joint of each open brace (``-2 - j`` for the End Site of joint ``j``);
    ``pending`` the joint (or End Site) whose ``{`` is expected next.
    """

    def __init__(self, name: str, toks: list[tuple[int, str]]) -> None:
        self.name = name
        self.toks = toks
        self.pos = 1
        self.names: list[str] = []
        self.seen: set[str] = set()
        self.parents: list[int] = []
        self.offsets: list[np.ndarray | None] = []
        self.channels: list[tuple[str, ...]] = []
        self.end_sites: dict[int, np.ndarray] = {}
        self.stack: list[int] = []
        self.pending: int | None = None

    def parse(self) -> _Hierarchy:
        handlers = {
            "ROOT": self._joint,
            "JOINT": self._joint,
            "END": self._end_site,
            "{": self._open,
            "}": self._close,
            "OFFSET": self._offset,
            "CHANNELS": self._channel_list,
        }
        while self.pos < len(self.toks):
            lineno, tok = self.toks[self.pos]
            self.pos += 1
            handler = handlers.get(tok.upper())
            if handler is None:
                raise BvhError(f"{self.name}, line {lineno}: unexpected {tok!r} in the hierarchy")
            handler(lineno, tok)
        if self.stack or self.pending is not None:
            raise BvhError(f"{self.name}: the hierarchy has unclosed braces (broken hierarchy)")
        if not self.names:
            raise BvhError(f"{self.name}: the hierarchy has no ROOT joint")
        return _Hierarchy(
            tuple(self.names),
            np.array(self.parents, dtype=np.int64),
            np.array(self.offsets),
            tuple(self.channels),
            self.end_sites,
        )

    def _need(self, k: int, what: str) -> list[str]:
        if self.pos + k > len(self.toks):
            raise BvhError(f"{self.name}: the hierarchy ends inside {what}")
        vals = [t for _, t in self.toks[self.pos : self.pos + k]]
        self.pos += k
        return vals

    def _number(self, tok: str, lineno: int) -> float:
        try:
            return float(tok)
        except ValueError:
            raise BvhError(
                f"{self.name}, line {lineno}: expected a number, got {tok!r}"
            ) from None

    def _joint(self, lineno: int, tok: str) -> None:
        key, name, stack = tok.upper(), self.name, self.stack
        if self.pending is not None:
            raise BvhError(f"{name}, line {lineno}: '{{' expected before {tok}")
        if key == "ROOT" and stack:
            raise BvhError(f"{name}, line {lineno}: ROOT inside another joint")
        if key == "JOINT" and (not stack or stack[-1] < 0):
            raise BvhError(f"{name}, line {lineno}: JOINT outside any joint")
        (jname,) = self._need(1, tok)
        if jname in self.seen:
            raise BvhError(f"{name}, line {lineno}: joint name {jname!r} used twice")
        self.names.append(jname)
        self.seen.add(jname)
        self.parents.append(stack[-1] if stack else -1)
        self.offsets.append(None)
        self.channels.append(())
        self.pending = len(self.names) - 1

    def _end_site(self, lineno: int, _tok: str) -> None:
        (site,) = self._need(1, "End Site")
        if site.upper() != "SITE" or not self.stack or self.stack[-1] < 0:
            raise BvhError(f"{self.name}, line {lineno}: misplaced End {site}")
        self.pending = -2 - self.stack[-1]  # encodes the owning joint

    def _open(self, lineno: int, _tok: str) -> None:
        if self.pending is None:
            raise BvhError(f"{self.name}, line {lineno}: '{{' without a joint")
        self.stack.append(self.pending)
        self.pending = None

    def _close(self, lineno: int, _tok: str) -> None:
        if not self.stack:
            raise BvhError(f"{self.name}, line {lineno}: unbalanced '}}' (broken hierarchy)")
        j = self.stack.pop()
        if j >= 0 and self.offsets[j] is None:
            raise BvhError(f"{self.name}: joint {self.names[j]!r} has no OFFSET")

    def _offset(self, lineno: int, _tok: str) -> None:
        stack = self.stack
        if not stack:
            raise BvhError(f"{self.name}, line {lineno}: OFFSET outside any joint")
        vals = np.array([self._number(v, lineno) for v in self._need(3, "OFFSET")])
        if not np.all(np.isfinite(vals)):
            owner = self.names[stack[-1] if stack[-1] >= 0 else -2 - stack[-1]]
            site = "" if stack[-1] >= 0 else "End Site "
            raise BvhError(f"{self.name}, line {lineno}: the {site}OFFSET of joint {owner!r} is "
                           "not finite")
        if stack[-1] >= 0:
            self.offsets[stack[-1]] = vals
        else:
            self.end_sites[-2 - stack[-1]] = vals

    def _channel_list(self, lineno: int, _tok: str) -> None:
        name, stack = self.name, self.stack
        if not stack or stack[-1] < 0:
            raise BvhError(f"{name}, line {lineno}: CHANNELS outside a joint")
        (count,) = self._need(1, "CHANNELS")
        try:
            k = int(count)
            if k < 0:
                raise ValueError
        except ValueError:
            raise BvhError(f"{name}, line {lineno}: bad channel count {count!r}") from None
        chans = tuple(self._need(k, "CHANNELS"))
        for c in chans:
            if c not in _ROT and c not in _POS:
                raise BvhError(
                    f"{name}, line {lineno}: unknown channel {c!r} of joint "
                    f"{self.names[stack[-1]]!r} (BVH channels are X/Y/Z position and rotation)"
                )
        if len(set(chans)) != len(chans):
            raise BvhError(f"{name}, line {lineno}: a channel is listed twice")
        self.channels[stack[-1]] = chans


@dataclass(frozen=True)
class _Motion:
    data: FloatArray  # (F, C) channel values per frame, in file order
    frame_time: float  # seconds


@dataclass(frozen=True)
class _Channels:
    quats: FloatArray  # (F, J, 4) local rotations
    translation: FloatArray  # (F, 3) root translation
    stretches: FloatArray  # (F, J) bone length factors
    ignored: tuple[str, ...]  # joints at their parent whose position channels were dropped
    sideways: tuple[str, ...]  # joints whose position channels leave their OFFSET's line


def _read_lines(path: Path) -> list[str]:
    """The file's lines (any line endings)."""
    text = read_bounded(path, limit=MAX_TEXT_BYTES, what="BVH file",
                        error=BvhError).decode("utf-8", errors="replace")
    return text.splitlines()


def _hierarchy_tokens(name: str, lines: list[str]) -> tuple[list[tuple[int, str]], int]:
    """The HIERARCHY section's ``(line number, token)`` pairs and the MOTION line's index."""
    motion_line = next((i for i, ln in enumerate(lines) if ln.strip().upper() == "MOTION"), None)
    if motion_line is None:
        raise BvhError(f"{name}: no MOTION section; is this a BVH file?")
    toks = [(i + 1, t) for i, ln in enumerate(lines[:motion_line]) for t in ln.split()]
    if not toks or toks[0][1].upper() != "HIERARCHY":
        raise BvhError(f"{name}: the file must start with HIERARCHY")
    return toks, motion_line


def _motion_header(name: str, lines: list[str], motion_line: int) -> tuple[int, float]:
    """Frame count and frame time: ``Frames: N`` and ``Frame Time: dt`` after MOTION."""
    head = [ln.strip() for ln in lines[motion_line + 1 : motion_line + 3]]
    try:
        if not head[0].lower().startswith("frames:") or not head[1].lower().startswith(
            "frame time:"
        ):
            raise ValueError
        n_frames = int(head[0].split(":", 1)[1])
        frame_time = float(head[1].split(":", 1)[1])
    except (ValueError, IndexError):
        raise BvhError(
            f"{name}: MOTION must be followed by 'Frames: N' and 'Frame Time: T'"
        ) from None
    if n_frames < 0:
        raise BvhError(f"{name}: bad frame count {n_frames}")
    if not (math.isfinite(frame_time) and frame_time > 0 and math.isfinite(1.0 / frame_time)):
        raise BvhError(f"{name}: bad frame time {head[1].split(':', 1)[1].strip()[:40]!r} (a "
                       "positive number of seconds)")
    return n_frames, frame_time


def _read_motion(name: str, lines: list[str], motion_line: int, n_chan: int) -> _Motion:
    """The MOTION section: its header, then one line of ``n_chan`` numbers per frame."""
    n_frames, frame_time = _motion_header(name, lines, motion_line)
    rows = [ln for ln in lines[motion_line + 3 :] if ln.strip()]
    if len(rows) < n_frames:
        raise BvhError(
            f"{name}: truncated MOTION: the header says {n_frames} frames, the file has "
            f"{len(rows)}"
        )
    if len(rows) > n_frames:
        raise BvhError(
            f"{name}: frame count mismatch: the header says {n_frames} frames, the file has "
            f"{len(rows)}"
        )
    try:
        data = np.array(" ".join(rows).split(), dtype=np.float64)
    except ValueError:
        raise BvhError(f"{name}: the MOTION data holds something that is not a number") from None
    if data.size != n_frames * n_chan:
        raise BvhError(
            f"{name}: truncated MOTION: {data.size} values for {n_frames} frames of "
            f"{n_chan} channels"
        )
    data = data.reshape(n_frames, n_chan)
    if not np.all(np.isfinite(data)):
        raise BvhError(f"{name}: the MOTION data holds numbers that are not finite (NaN or inf)")
    return _Motion(data, frame_time)


def _rest_rig(name: str, h: _Hierarchy) -> Rig:
    """The rest rig: joints at their summed OFFSETs, axes parallel to the world's."""
    world = h.offsets.copy()
    with np.errstate(over="ignore", invalid="ignore"):
        for j in range(len(h.names)):
            if h.parents[j] >= 0:
                world[j] += world[h.parents[j]]
    if not np.all(np.isfinite(world)):
        raise BvhError(f"{name}: the OFFSETs add up to joint positions too large for floating "
                       "point")
    return Rig(h.names, h.parents, frames_from_positions(world))


def _channel_values(h: _Hierarchy, data: FloatArray) -> _Channels:
    """Rotations, root translation and bone stretches from the channels' columns."""
    n_frames = data.shape[0]
    offs, par = h.offsets, h.parents
    quats = np.tile(np.array([0.0, 0.0, 0.0, 1.0]), (n_frames, len(h.names), 1))
    translation = np.zeros((n_frames, 3))
    stretches = np.ones((n_frames, len(h.names)))
    col = 0
    ignored: list[str] = []
    sideways: list[str] = []
    # Joints with the same rotation order are converted at once (one call per order).
    by_order: dict[str, tuple[list[int], list[list[int]]]] = {}
    # Huge position channels overflow in their lengths: such a stretch is limited like any other.
    with warnings.catch_warnings(), np.errstate(over="ignore", invalid="ignore"):
        warnings.simplefilter("ignore", UserWarning)  # gimbal-lock notes are irrelevant here
        for j, chans in enumerate(h.channels):
            idx = np.arange(col, col + len(chans))
            col += len(chans)
            rot_cols = [int(i) for i, c in zip(idx, chans) if c in _ROT]
            if rot_cols:
                joints_of, cols_of = by_order.setdefault(
                    "".join(_ROT[c] for c in chans if c in _ROT), ([], []))
                joints_of.append(j)
                cols_of.append(rot_cols)
            pos_cols = [(i, _POS[c]) for i, c in zip(idx, chans) if c in _POS]
            if not pos_cols:
                continue
            local = np.tile(offs[j], (n_frames, 1))
            for i, axis in pos_cols:
                local[:, axis] = data[:, i]
            # Position channels replace the joint's OFFSET (as Blender reads them).
            if par[j] < 0:
                translation = local - offs[j]
                continue
            factor, along = _stretch(local, offs[j])
            if factor is None:
                ignored.append(h.names[j])
                continue
            if not along:
                sideways.append(h.names[j])
            stretches[:, j] = np.clip(factor, *STRETCH_RANGE)
        for order, (joints_of, cols_of) in by_order.items() if n_frames else ():
            angles = data[:, np.array(cols_of)].reshape(-1, len(order))
            quats[:, joints_of] = Rotation.from_euler(order, angles, degrees=True).as_quat(
                ).reshape(n_frames, len(joints_of), 4)
    return _Channels(quats, translation, stretches, tuple(ignored), tuple(sideways))


def _stretch(local: FloatArray, offset: FloatArray) -> tuple[FloatArray | None, bool]:
    """Length factor of ``(F, 3)`` positions over the OFFSET, and whether they lie along it.

    ``None`` for a zero OFFSET (a joint at its parent has no length to stretch).
    """
    rest_len = float(np.linalg.norm(offset))
    if rest_len <= 1e-12:
        return None, True
    length = np.linalg.norm(local, axis=1)
    factor = length / rest_len
    # The file's numbers are rounded: a factor this near one is the rest length.
    factor[np.abs(factor - 1.0) < 1e-5] = 1.0
    along = np.einsum("ij,j->i", local, offset) / np.maximum(length * rest_len, 1e-300)
    return factor, not np.any(along < 1.0 - 1e-6)


def _warn_channels(name: str, ch: _Channels) -> None:
    """Log what the position channels lost: ignored joints, sideways positions, limits."""
    if ch.ignored:
        logger.warning("%s: position channels of joints at their parent (zero OFFSET) ignored: "
                       "%s", name, list(ch.ignored))
    if ch.sideways:
        logger.warning("%s: position channels of %s do not point along the OFFSET; only their "
                       "length is kept (as the bone's stretch)", name, list(ch.sideways))
    stretches = ch.stretches
    if np.any(stretches != 1.0) and np.any(
            (stretches == STRETCH_RANGE[0]) | (stretches == STRETCH_RANGE[1])):
        logger.warning("%s: bone stretches beyond [%g, %g] were limited to it", name,
                       *STRETCH_RANGE)


def _fps(frame_time: float) -> float:
    """Frames per second; files store the frame time rounded (0.008333 for 120 fps): snap to
    the whole rate meant."""
    fps = 1.0 / frame_time
    if abs(fps - round(fps)) < 1e-3 * fps:
        fps = float(round(fps))
    return fps


def read_bvh(path: str | Path) -> BvhMotion:
    """Read a BVH file.

    Channels may come in any order and any subset per joint (rotations become a quaternion in the
    listed intrinsic order; root positions become the pose translation; positions of a non-root
    joint become its bone's length factor, the length of the position over the OFFSET's, with a
    warning when they do not point along the OFFSET).  CRLF, LF and mixed line endings are
    accepted.

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    BvhMotion

    Raises
    ------
    BvhError
        On an unknown channel, a broken hierarchy (unbalanced braces, missing OFFSET, no ROOT),
        a frame count that disagrees with the data, or a truncated MOTION section.

    References
    ----------
    Chen, Wu, Lin, Su (2009), section III-C.
    """
    path = Path(path)
    name = path.name
    lines = _read_lines(path)
    toks, motion_line = _hierarchy_tokens(name, lines)
    h = _HierarchyParser(name, toks).parse()
    motion = _read_motion(name, lines, motion_line, sum(len(c) for c in h.channels))
    rig = _rest_rig(name, h)
    ch = _channel_values(h, motion.data)
    _warn_channels(name, ch)
    fps = _fps(motion.frame_time)
    n_frames = motion.data.shape[0]
    clip = Clip(path.stem, fps, np.arange(n_frames) / fps, ch.quats, ch.translation, rig.names,
                ch.stretches)
    es = np.full((len(h.names), 3), np.nan)
    for j, v in h.end_sites.items():
        es[j] = v
    logger.debug("%s: %d joints, %d frames at %.3g fps", name, len(h.names), n_frames, fps)
    return BvhMotion(rig, clip, es, h.channels)


def _fmt(x: float) -> str:
    s = f"{x:.6f}".rstrip("0").rstrip(".")
    return "0" if s in ("-0", "") else s


def bvh_text(
    rig: Rig, clip: Clip, *, end_sites: FloatArray | None = None, order: str = "ZYX"
) -> str:
    """The BVH text of a rig's animation (see :func:`write_bvh`)."""
    n = rig.n_joints
    if clip.n_joints != n:
        raise BvhError(f"the clip has {clip.n_joints} joints, the rig {n}")
    if clip.n_frames == 0:
        raise BvhError("the clip has no frames to write")
    if sorted(order.upper()) != ["X", "Y", "Z"]:
        raise BvhError(f"rotation order must be a permutation of XYZ, got {order!r}")
    order = order.upper()
    names = [nm.replace(" ", "_") or f"joint{j}" for j, nm in enumerate(rig.names)]
    rest = rig.rest_frames
    pos = rest[:, :3, 3]
    offsets = pos.copy()
    has_parent = rig.parents >= 0
    offsets[has_parent] -= pos[rig.parents[has_parent]]
    if end_sites is None:
        end_sites = np.full((n, 3), np.nan)
    # BVH rest axes are the world's; a joint's BVH rotation is its world rotation delta from the
    # rest pose, taken relative to its parent's delta.  This reproduces every joint position.
    rest_rot = Rotation.from_matrix(rest[:, :3, :3] / np.cbrt(np.linalg.det(rest[:, :3, :3]))[
        :, None, None])
    euler = np.empty((clip.n_frames, n, 3))
    root_pos = np.empty((clip.n_frames, n, 3))
    # A stretched joint (any sample) gets position channels: its OFFSET scaled by the factor.
    stretched = has_parent & np.any(clip.stretches != 1.0, axis=0)
    joint_pos = clip.stretches[:, :, None] * offsets[None]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        for t in range(clip.n_frames):
            world = forward_kinematics(rig, clip.pose(t))
            w_rot = Rotation.from_matrix(world[:, :3, :3] / np.cbrt(
                np.linalg.det(world[:, :3, :3]))[:, None, None])
            delta = w_rot * rest_rot.inv()
            local = delta.as_quat()
            if np.any(has_parent):
                local[has_parent] = (
                    delta[rig.parents[has_parent]].inv() * delta[has_parent]
                ).as_quat()
            euler[t] = Rotation.from_quat(local).as_euler(order, degrees=True)
            root_pos[t] = world[:, :3, 3]
    out: list[str] = ["HIERARCHY"]
    children = [np.flatnonzero(rig.parents == j) for j in range(n)]
    rot_names = " ".join(f"{a}rotation" for a in order)
    column_of: list[tuple[int, str]] = []

    def emit(j: int, depth: int) -> None:
        ind = "\t" * depth
        out.append(f"{ind}{'ROOT' if rig.parents[j] < 0 else 'JOINT'} {names[j]}")
        out.append(f"{ind}{{")
        out.append(f"{ind}\tOFFSET " + " ".join(_fmt(v) for v in offsets[j]))
        if rig.parents[j] < 0:
            out.append(f"{ind}\tCHANNELS 6 Xposition Yposition Zposition {rot_names}")
            column_of.append((j, "pos"))
        elif stretched[j]:
            out.append(f"{ind}\tCHANNELS 6 Xposition Yposition Zposition {rot_names}")
            column_of.append((j, "offset"))
        else:
            out.append(f"{ind}\tCHANNELS 3 {rot_names}")
        column_of.append((j, "rot"))
        for c in children[j]:
            emit(int(c), depth + 1)
        if len(children[j]) == 0:
            tip = end_sites[j]
            if not np.all(np.isfinite(tip)):
                # No tip known: continue the parent bone's direction by a third of its length.
                tip = offsets[j] / 3.0 if rig.parents[j] >= 0 else np.array([0.0, 1.0, 0.0])
            out.append(f"{ind}\tEnd Site")
            out.append(f"{ind}\t{{")
            out.append(f"{ind}\t\tOFFSET " + " ".join(_fmt(v) for v in tip))
            out.append(f"{ind}\t}}")
        out.append(f"{ind}}}")

    for r in rig.roots:
        emit(int(r), 0)
    out.append("MOTION")
    out.append(f"Frames: {clip.n_frames}")
    out.append(f"Frame Time: {1.0 / clip.fps:.8f}")
    for t in range(clip.n_frames):
        vals: list[float] = []
        for j, kind in column_of:
            if kind == "pos":
                vals.extend(root_pos[t, j])
            elif kind == "offset":
                vals.extend(joint_pos[t, j])
            else:
                vals.extend(euler[t, j])
        out.append(" ".join(_fmt(v) for v in vals))
    return "\n".join(out) + "\n"


def write_bvh(
    path: str | Path,
    rig: Rig,
    clip: Clip,
    *,
    end_sites: FloatArray | None = None,
    order: str = "ZYX",
) -> None:
    """Write a rig's animation as BVH, atomically (temporary file, then rename).

    The BVH rest pose is the rig's rest pose with world-aligned axes; each frame's rotations are
    the joints' world rotation deltas from the rest pose made local to the parent, so the written
    file moves every joint exactly as :func:`geometry.rig.forward_kinematics` does.  A joint
    whose bone is stretched in any frame also gets position channels (``stretch * OFFSET``);
    an unstretched clip has position channels on the roots only.

    Parameters
    ----------
    path : str or Path
    rig : Rig
    clip : Clip
        ``clip.n_joints == rig.n_joints``.
    end_sites : (J, 3) float64, optional
        End Site offsets of leaf joints (NaN rows: a third of the parent bone, continued).
    order : str
        Euler order of the rotation channels (intrinsic), default ``"ZYX"`` as CMU files.

    Raises
    ------
    BvhError
        When the clip does not fit the rig or the file cannot be written.

    References
    ----------
    Chen, Wu, Lin, Su (2009), section III-C.
    """
    path = Path(path)
    text = bvh_text(rig, clip, end_sites=end_sites, order=order)
    _atomic_write_text(path, text)


def _atomic_write_text(path: Path, text: str) -> None:
    with atomic_file(path, error=BvhError) as fh:
        fh.write(text.encode("utf-8"))
