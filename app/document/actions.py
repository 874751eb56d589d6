"""Actions: the named clips of a project (Walk, Idle...), switched, duplicated, renamed, deleted.

The active action lives where the editing code has always found it: its key-poses are
``DocumentState.keys`` and its timing curves ``DocumentState.timing``, so every key command,
the timeline, playback and export keep working on it unchanged.  ``DocumentState.actions``
(:class:`~app.document.document.Actions`) holds the active one's name and the others.  Each
function here returns a new state (only ``keys``, ``timing`` and ``actions`` differ), which one
undo command applies (``app/commands/action_commands.py``); none touches the pose or the
timeline, so switching back and forth is exact.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace

from app.document.document import Action, Actions, DocumentState
from geometry.errors import GeometryError

#: the longest action name (a project file holds no longer one)
MAX_NAME = 200


def active_action(state: DocumentState) -> Action:
    """The active action as an :class:`Action` (its keys and curves are the state's)."""
    return Action(state.actions.active, state.keys, state.timing)


def all_actions(state: DocumentState) -> tuple[Action, ...]:
    """Every action in order, the active one at its place."""
    a = state.actions
    return (*a.others[:a.index], active_action(state), *a.others[a.index:])


def action_names(state: DocumentState) -> tuple[str, ...]:
    return tuple(x.name for x in all_actions(state))


def check_name(name: str, taken: Sequence[str] = ()) -> str:
    """``name`` stripped; :class:`GeometryError` when empty, too long or taken."""
    if not isinstance(name, str) or not name.strip():
        raise GeometryError("an action needs a name")
    name = name.strip()
    if len(name) > MAX_NAME:
        raise GeometryError(f"an action's name is at most {MAX_NAME} characters")
    if name in taken:
        raise GeometryError(f"there is already an action named {name!r}")
    return name


def unique_name(name: str, taken: Sequence[str]) -> str:
    """``name``, or ``name.001``, ``name.002``... (Blender's habit) when it is taken."""
    name = name.strip()[:MAX_NAME - 4] or "Action"
    if name not in taken:
        return name
    n = 1
    while f"{name}.{n:03d}" in taken:
        n += 1
    return f"{name}.{n:03d}"


def with_actions(state: DocumentState, actions: Sequence[Action], active: int) -> DocumentState:
    """``state`` holding ``actions`` in order, action ``active`` the one being edited."""
    if not actions:
        raise GeometryError("a project keeps at least one action")
    if len({a.name for a in actions}) != len(actions):
        raise GeometryError("two actions have the same name")
    if not 0 <= active < len(actions):
        raise GeometryError(f"no action {active}")
    act = actions[active]
    others = tuple(actions[:active]) + tuple(actions[active + 1:])
    return replace(state, keys=act.keys, timing=act.timing,
                   actions=Actions(act.name, others, active))


def _index(state: DocumentState, name: str) -> int:
    names = action_names(state)
    if name not in names:
        raise GeometryError(f"there is no action named {name!r}")
    return names.index(name)


def switch_action(state: DocumentState, name: str) -> DocumentState:
    """``state`` editing the action ``name``; the one active before keeps its keys and curves."""
    return with_actions(state, all_actions(state), _index(state, name))


def duplicate_action(state: DocumentState, name: str | None = None,
                     new_name: str | None = None) -> DocumentState:
    """A copy of action ``name`` (default the active one) after it, named ``new_name``
    (default ``name.001``...), made the active one."""
    acts = list(all_actions(state))
    i = state.actions.index if name is None else _index(state, name)
    taken = [a.name for a in acts]
    new = (unique_name(acts[i].name, taken) if new_name is None
           else check_name(new_name, taken))
    acts.insert(i + 1, replace(acts[i], name=new))
    return with_actions(state, acts, i + 1)


def new_action(state: DocumentState, name: str = "Action") -> DocumentState:
    """An empty action (no key) after the active one, made active."""
    acts = list(all_actions(state))
    i = state.actions.index
    acts.insert(i + 1, Action(unique_name(name, [a.name for a in acts])))
    return with_actions(state, acts, i + 1)


def rename_action(state: DocumentState, name: str, new_name: str) -> DocumentState:
    acts = list(all_actions(state))
    i = _index(state, name)
    new = check_name(new_name, [a.name for j, a in enumerate(acts) if j != i])
    acts[i] = replace(acts[i], name=new)
    return with_actions(state, acts, state.actions.index)


def delete_action(state: DocumentState, name: str) -> DocumentState:
    """``state`` without action ``name``; deleting the active one activates its neighbour
    (the one before it, else the one after).  The last action cannot be deleted."""
    acts = list(all_actions(state))
    if len(acts) == 1:
        raise GeometryError("the last action cannot be deleted")
    i = _index(state, name)
    del acts[i]
    active = state.actions.index
    if i < active or (i == active and active > 0):
        active -= 1
    return with_actions(state, acts, active)


def add_actions(state: DocumentState, actions: Sequence[Action]) -> DocumentState:
    """``state`` with ``actions`` added after the active one (names made unique), the first
    of them made active (imported clips).  An active action without keys is replaced."""
    if not actions:
        return state
    acts = list(all_actions(state))
    i = state.actions.index
    if not acts[i].keys:
        del acts[i]
        i -= 1
    taken = [a.name for a in acts]
    added = []
    for a in actions:
        name = unique_name(a.name, taken)
        taken.append(name)
        added.append(replace(a, name=name))
    acts[i + 1:i + 1] = added
    return with_actions(state, acts, i + 1)
