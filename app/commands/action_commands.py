"""Undo commands of the actions (named clips): switch, new, duplicate, rename, delete, import.

Each applies one new state of ``app/document/actions.py`` as one undo step; only the fields an
action change touches (``keys``, ``timing``, ``actions``, and for an import the ``timeline``
that grows to hold it) are set on redo and put back on undo, as the key commands do
(``app/commands/key_commands.py``), so navigating in between is not rewound.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace

from app.commands.key_commands import FieldsCommand
from app.document import actions as act
from app.document.document import Action, Document, DocumentState


def _changes(state: DocumentState) -> dict[str, object]:
    return {"keys": state.keys, "timing": state.timing, "actions": state.actions}


class SwitchActionCommand(FieldsCommand):
    """Edit the action ``name``."""

    def __init__(self, document: Document, name: str) -> None:
        super().__init__(document, f"Switch to action {name}",
                         **_changes(act.switch_action(document.state, name)))


class NewActionCommand(FieldsCommand):
    """An empty action after the active one, made active."""

    def __init__(self, document: Document, name: str = "Action") -> None:
        new = act.new_action(document.state, name)
        super().__init__(document, f"New action {new.actions.active}", **_changes(new))


class DuplicateActionCommand(FieldsCommand):
    """A copy of the action ``name`` (default the active one), made active."""

    def __init__(self, document: Document, name: str | None = None,
                 new_name: str | None = None) -> None:
        new = act.duplicate_action(document.state, name, new_name)
        super().__init__(document, f"Duplicate action as {new.actions.active}", **_changes(new))


class RenameActionCommand(FieldsCommand):
    def __init__(self, document: Document, name: str, new_name: str) -> None:
        new = act.rename_action(document.state, name, new_name)
        super().__init__(document, f"Rename action {name}", **_changes(new))


class DeleteActionCommand(FieldsCommand):
    def __init__(self, document: Document, name: str) -> None:
        super().__init__(document, f"Delete action {name}",
                         **_changes(act.delete_action(document.state, name)))


class ImportActionsCommand(FieldsCommand):
    """Imported clips as actions after the active one, the first made active (an active action
    without keys is replaced); the frame range grows to hold the first one's keys."""

    def __init__(self, document: Document, actions: Sequence[Action], text: str) -> None:
        state = document.state
        new = act.add_actions(state, [replace(a, keys=tuple(sorted(a.keys, key=lambda fk: fk[0])))
                                      for a in actions])
        changes = _changes(new)
        frames = [f for f, _ in new.keys]
        t = state.timeline
        if frames:
            start, end = min(t.start, frames[0]), max(t.end, frames[-1])
            if (start, end) != (t.start, t.end):
                changes["timeline"] = replace(t, start=start, end=end)
        super().__init__(document, text, **changes)
