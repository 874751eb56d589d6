"""Undo commands of the key-poses on the timeline: insert, delete, move, ease, paste, import.

Each command changes only the fields it is about (``keys``, sometimes ``pose`` or ``timeline``)
on redo and puts back only those fields on undo, so navigating the timeline between an edit and
its undo (scrubbing, playback) is not rewound by the undo.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

from PySide6.QtGui import QUndoCommand

from app.document.document import DEFAULT_EASING, Document, KeyPose
from geometry.easing import check_easing
from geometry.rig import Pose

Keys = tuple[tuple[int, KeyPose], ...]


def key_at(keys: Keys, frame: int) -> KeyPose | None:
    """The key-pose at ``frame`` or None."""
    for f, k in keys:
        if f == frame:
            return k
    return None


def with_key(keys: Keys, frame: int, key: KeyPose) -> Keys:
    """``keys`` with ``key`` at ``frame`` (replacing one there), sorted by frame."""
    return tuple(sorted([(f, k) for f, k in keys if f != frame] + [(int(frame), key)],
                        key=lambda fk: fk[0]))


def without_key(keys: Keys, frame: int) -> Keys:
    return tuple((f, k) for f, k in keys if f != frame)


def previous_key(keys: Keys, frame: int) -> int | None:
    """The last key frame before ``frame`` (None when there is none)."""
    before = [f for f, _ in keys if f < frame]
    return before[-1] if before else None


def next_key(keys: Keys, frame: int) -> int | None:
    """The first key frame after ``frame`` (None when there is none)."""
    after = [f for f, _ in keys if f > frame]
    return after[0] if after else None


class FieldsCommand(QUndoCommand):
    """Set some fields of the document's state; undo sets those fields back (and only those)."""

    def __init__(self, document: Document, text: str, **after: Any) -> None:
        super().__init__(text)
        self.document = document
        state = document.state
        self.before = {name: getattr(state, name) for name in after}
        self.after = after

    def redo(self) -> None:
        self.document.apply(**self.after)

    def undo(self) -> None:
        self.document.apply(**self.before)


class InsertKeyCommand(FieldsCommand):
    """Key ``pose`` at ``frame`` (I); a key already there takes the new pose, keeps its easing."""

    def __init__(self, document: Document, frame: int, pose: Pose,
                 easing: str | None = None) -> None:
        keys = document.state.keys
        old = key_at(keys, frame)
        if easing is None:
            easing = old.easing if old is not None else DEFAULT_EASING
        new = with_key(keys, frame, KeyPose(pose, check_easing(easing)))
        verb = "Replace" if old is not None else "Insert"
        # a new key-pose: shaped timing curves (a key per key-pose) give way to the easings
        extra = {"timing": ()} if old is None and document.state.timing else {}
        super().__init__(document, f"{verb} key at frame {frame}", keys=new, **extra)


class DeleteKeyCommand(FieldsCommand):
    """Delete the key at ``frame`` (X / Delete)."""

    def __init__(self, document: Document, frame: int) -> None:
        if key_at(document.state.keys, frame) is None:
            raise ValueError(f"no key at frame {frame}")
        extra = {"timing": ()} if document.state.timing else {}
        super().__init__(document, f"Delete key at frame {frame}",
                         keys=without_key(document.state.keys, frame), **extra)


class MoveKeyCommand(FieldsCommand):
    """Move the key at ``source`` to ``target`` (a drag); a key at ``target`` is replaced.

    Shaped timing curves (``DocumentState.timing``) move their key with it when the keys keep
    their order, so the in-betweens keep their shape; otherwise they give way to the keys'
    easings (a curve's keys are the key-poses in order)."""

    def __init__(self, document: Document, source: int, target: int) -> None:
        s = document.state
        keys = s.keys
        key = key_at(keys, source)
        if key is None:
            raise ValueError(f"no key at frame {source}")
        new = with_key(without_key(keys, source), target, key)
        changes: dict[str, Any] = {"keys": new}
        if s.timing:
            old_index = [f for f, _ in keys].index(source)
            same_order = len(new) == len(keys) and [f for f, _ in new].index(target) == old_index
            changes["timing"] = (tuple(c.moved([old_index], float(target - source))
                                       for c in s.timing) if same_order else ())
        super().__init__(document, f"Move key {source} → {target}", **changes)


class SetKeyEasingCommand(FieldsCommand):
    """Choose the easing of the in-between that follows the key at ``frame``."""

    def __init__(self, document: Document, frame: int, easing: str) -> None:
        keys = document.state.keys
        key = key_at(keys, frame)
        if key is None:
            raise ValueError(f"no key at frame {frame}")
        new = with_key(keys, frame, replace(key, easing=check_easing(easing)))
        super().__init__(document, f"Easing of key {frame}: {easing}", keys=new)


class PastePoseCommand(FieldsCommand):
    """Paste a copied pose (Ctrl+V): the current pose, and the key at ``frame`` if there is one."""

    def __init__(self, document: Document, pose: Pose, frame: int) -> None:
        keys = document.state.keys
        old = key_at(keys, frame)
        changes: dict[str, Any] = {"pose": pose}
        if old is not None:
            changes["keys"] = with_key(keys, frame, replace(old, pose=pose))
        super().__init__(document, "Paste pose", **changes)


class ReplaceKeysCommand(FieldsCommand):
    """Replace all keys (imported motion); the frame range grows to hold them."""

    def __init__(self, document: Document, keys: Keys, text: str) -> None:
        t = document.state.timeline
        frames = [f for f, _ in keys]
        changes: dict[str, Any] = {"keys": tuple(sorted(keys, key=lambda fk: fk[0]))}
        if frames:
            start, end = min(t.start, min(frames)), max(t.end, max(frames))
            if (start, end) != (t.start, t.end):
                changes["timeline"] = replace(t, start=start, end=end)
        super().__init__(document, text, **changes)
