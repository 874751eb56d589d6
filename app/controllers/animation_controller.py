"""Key-poses on the timeline, eased in-betweens on the skinned mesh, and playback.

:class:`AnimationController` makes an *Animation* menu (the window puts it in its menu bar)
and gives the timeline dock its behaviour, with Blender's keys (each also in the menu and in the
key track's tooltip):

========================  =====================================================================
I                         insert (or replace) a key-pose at the current frame from the pose
Alt+I; X / Delete         delete the key at the current frame (X / Delete while the timeline
                          has the focus: in the 3D view those keys belong to the rig stage)
Up / Down                 jump to the next / previous key (timeline focus; Blender's habit)
Shift+Left / Shift+Right  jump to the first / last frame (timeline focus)
Ctrl+C / Ctrl+V           copy the current pose / paste it (also into the key at this frame)
Space                     play / pause (at the timeline's fps, looping, dropping frames when
                          drawing is slower than the rate; the achieved fps is in the status bar)
drag a key marker         move the key (one undo step)
right click a marker      the key's easing: Constant, Linear, Sine/Quad/Cubic/Expo In/Out/In-Out
========================  =====================================================================

Scrubbing or playing sets the document's pose to the in-between at the current frame
(:func:`geometry.animation.pose_at`, paper III-C); the window's skin model
(:class:`app.skin_model.SkinModel`) skins the mesh from it, by the Deformation dock's method once
it is ready and by LBS meanwhile (in-place point update); the onion skin's ghosts are its LBS.
Moving the current frame is navigation, not an edit: it makes no undo step.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import replace
from typing import Any

import numpy as np
from PySide6.QtCore import QPoint, QSignalBlocker, Qt
from PySide6.QtGui import QAction, QActionGroup, QKeySequence
from PySide6.QtWidgets import QLabel, QMenu

from app.commands.key_commands import (
    DeleteKeyCommand,
    InsertKeyCommand,
    MoveKeyCommand,
    PastePoseCommand,
    SetKeyEasingCommand,
    key_at,
    next_key,
    previous_key,
)
from app.controllers.context import Controller, ControllerContext
from app.core.playback import pose_at_frame, sample_action, usable_keys
from geometry.easing import EASING_NAMES
from geometry.errors import DualPoseError
from geometry.rig import Pose, forward_kinematics
from geometry.types import FloatArray
from widgets.key_editing import KeyTrackEditor
from widgets.onion import OnionSkin
from widgets.timeline import TimelineDock

logger = logging.getLogger(__name__)

#: how often the achieved playback rate is shown (seconds)
FPS_REPORT_S = 0.5

TRACK_TIP = (
    "Key-poses. I: insert key · X / Del (here) or Alt+I: delete key · ↑ / ↓: next / previous key "
    "· drag a key to move it · right-click a key: easing · Ctrl+C / Ctrl+V: copy / paste pose · "
    "Space: play / pause"
)


def easing_label(name: str) -> str:
    """Blender's wording of an easing name: ``"SINE_IN_OUT"`` -> ``"Sine In-Out"``."""
    parts = name.split("_")
    if len(parts) == 1:
        return parts[0].capitalize()
    kind = parts[0].capitalize()
    rest = "-".join(p.capitalize() for p in parts[1:])
    return f"{kind} {rest}"


class AnimationController(Controller):
    """Keys, in-betweens and playback in the main window.  Construct once per window.

    Parameters
    ----------
    ctx : ControllerContext
    timeline_dock : TimelineDock
        Its timeline's slider, key track and play button are what this controller drives.
    """

    def __init__(self, ctx: ControllerContext, timeline_dock: TimelineDock) -> None:
        super().__init__(ctx)
        self.timeline_dock = timeline_dock
        self.timeline = timeline_dock.timeline
        self.timeline.drop_frames = True
        self.clipboard: Pose | None = None
        self._shown_frame = self.document.state.timeline.current
        self._play_times: list[float] = []
        self._last_report = 0.0
        self.achieved_fps: float | None = None
        self.editor = KeyTrackEditor(self.timeline.key_track)
        self.editor.key_moved.connect(self.move_key)
        self.editor.key_menu_requested.connect(self._show_easing_menu)
        self.editor.describe = self.describe_key
        self.timeline.key_track.setToolTip(TRACK_TIP)
        # a click on the track gives the timeline the focus, so X / Delete / arrows act on keys
        self.timeline.key_track.setFocusPolicy(Qt.FocusPolicy.ClickFocus)
        self.timeline.play_button.setToolTip("Play / pause (Space)")
        self.timeline.slider.setToolTip(
            "Scrub: drag to show any frame · ←/→ a frame · ↑/↓ next / previous key · "
            "Shift+←/→ first / last frame")
        self.timeline.play_toggled.connect(self._on_play_toggled)
        self.fps_label = QLabel(ctx.parent)
        self.fps_label.setToolTip("Frames drawn per second during playback (the timeline keeps "
                                  "its own rate: frames that cannot be drawn in time are skipped)")
        self.fps_label.setVisible(False)
        ctx.host.statusBar().addPermanentWidget(self.fps_label)
        self.onion = OnionSkin(ctx.viewport)
        self._trail_key: tuple[Any, ...] | None = None
        self._trail: FloatArray | None = None
        self._ghost_key: tuple[Any, ...] | None = None
        self._in_frame = False
        self._make_actions()
        self._make_menu()
        self.document.timeline_changed.connect(self._on_timeline_changed)
        self.document.keys_changed.connect(self.refresh_overlays)
        self.document.pose_changed.connect(self._refresh_trail_later)
        self.document.selection_changed.connect(self._refresh_trail_later)
        self.document.view_options_changed.connect(self._on_view_options_changed)
        self.document.mesh_changed.connect(self.refresh_overlays)
        self.document.rig_changed.connect(self.refresh_overlays)
        self.document.keys_changed.connect(self._update_actions)
        self.document.pose_changed.connect(self._update_actions)
        self.document.rig_changed.connect(self._update_actions)
        self._update_actions()

    # -- construction ----------------------------------------------------------------------------
    def _action(self, text: str, slot: Callable[[], Any], shortcuts: tuple[str, ...] = (),
                tip: str = "", *, timeline_only: bool = False) -> QAction:
        act = QAction(text, self.ctx.parent)
        act.triggered.connect(lambda _checked=False: slot())
        if shortcuts:
            act.setShortcuts([QKeySequence(s) for s in shortcuts])
        if timeline_only:
            # keys the rig stage uses in the 3D view (X, Delete, arrows) act on keys only while
            # the timeline dock has the focus
            act.setShortcutContext(Qt.ShortcutContext.WidgetWithChildrenShortcut)
            self.timeline_dock.addAction(act)
        else:
            self.ctx.host.addAction(act)
        keys = " / ".join(shortcuts)
        act.setToolTip(f"{tip or text} ({keys})" if keys else (tip or text))
        act.setStatusTip(act.toolTip())
        return act

    def _make_actions(self) -> None:
        a = self._action
        self.act_insert = a("&Insert Key", self.insert_key, ("I",),
                            "Key the current pose at the current frame")
        self.act_delete = a("&Delete Key", self.delete_key, ("Alt+I",),
                            "Delete the key at the current frame (X / Del on the timeline)")
        self.act_delete_tl = a("Delete Key (timeline)", self.delete_key, ("X", "Delete"),
                               timeline_only=True)
        self.act_next = a("&Next Key", self.jump_next, ("Up",), "Jump to the next key",
                          timeline_only=True)
        self.act_prev = a("&Previous Key", self.jump_previous, ("Down",),
                          "Jump to the previous key", timeline_only=True)
        self.act_first = a("&First Frame", self.jump_start, ("Shift+Left",), timeline_only=True)
        self.act_last = a("&Last Frame", self.jump_end, ("Shift+Right",), timeline_only=True)
        self.act_copy = a("&Copy Pose", self.copy_pose, ("Ctrl+C",))
        self.act_paste = a("&Paste Pose", self.paste_pose, ("Ctrl+V",),
                           "Paste the copied pose (into the key at this frame too)")
        self.act_play = a("P&lay / Pause", self.toggle_play, ("Space",))
        self.act_loop = QAction("&Loop", self.ctx.parent, checkable=True)
        self.act_loop.setChecked(self.document.state.timeline.loop)
        self.act_loop.toggled.connect(self.set_loop)
        self.act_onion = QAction("&Onion Skin", self.ctx.parent, checkable=True)
        self.act_onion.setToolTip("Ghosts of the previous (red) and next (green) key-poses")
        self.act_onion.setShortcut(QKeySequence("Alt+O"))
        self.ctx.host.addAction(self.act_onion)
        self.act_onion.toggled.connect(
            lambda on: self.document.set_view_options(onion_skin=bool(on)))
        self.act_trail = QAction("Motion &Trail", self.ctx.parent, checkable=True)
        self.act_trail.setToolTip("The path of the selected bone's joint over the frame range")
        self.act_trail.setShortcut(QKeySequence("Alt+T"))
        self.ctx.host.addAction(self.act_trail)
        self.act_trail.toggled.connect(
            lambda on: self.document.set_view_options(motion_trail=bool(on)))
        self.easing_group = QActionGroup(self)
        self.easing_group.setExclusive(True)
        self.easing_actions: dict[str, QAction] = {}
        for name in EASING_NAMES:
            act = QAction(easing_label(name), self.ctx.parent, checkable=True)
            act.setData(name)
            act.triggered.connect(lambda _checked=False, name=name: self.set_easing(name))
            self.easing_group.addAction(act)
            self.easing_actions[name] = act

    def _make_menu(self) -> None:
        menu = QMenu("&Animation", self.ctx.parent)
        for act in (self.act_insert, self.act_delete):
            menu.addAction(act)
        self.easing_menu = menu.addMenu("Key &Easing")
        self.easing_menu.setToolTipsVisible(True)
        for act in self.easing_actions.values():
            self.easing_menu.addAction(act)
        self.easing_menu.aboutToShow.connect(self._check_easing)
        menu.addSeparator()
        for act in (self.act_prev, self.act_next, self.act_first, self.act_last):
            menu.addAction(act)
        menu.addSeparator()
        menu.addAction(self.act_copy)
        menu.addAction(self.act_paste)
        menu.addSeparator()
        menu.addAction(self.act_play)
        menu.addAction(self.act_loop)
        menu.setToolTipsVisible(True)
        #: the Animation menu; the window puts it in its menu bar, and the onion skin and the
        #: motion trail (:attr:`view_actions`) in its View menu
        self.menu = menu
        self.view_actions = (self.act_onion, self.act_trail)

    # -- state -----------------------------------------------------------------------------------
    @property
    def frame(self) -> int:
        return self.document.state.timeline.current

    def current_pose(self) -> Pose | None:
        """The pose shown now (the rest pose of the rig when none was set)."""
        s = self.document.state
        if s.rig is None:
            return s.pose
        if s.pose is None or s.pose.rotations.shape[0] != s.rig.n_joints:
            return Pose.identity(s.rig.n_joints)
        return s.pose

    def _update_actions(self) -> None:
        s = self.document.state
        has_key = key_at(s.keys, self.frame) is not None
        self.act_insert.setEnabled(self.current_pose() is not None)
        self.act_delete.setEnabled(has_key)
        self.act_delete_tl.setEnabled(has_key)
        self.act_copy.setEnabled(self.current_pose() is not None)
        self.act_paste.setEnabled(self.clipboard is not None)
        self.easing_menu.setEnabled(has_key)
        self.act_loop.setChecked(s.timeline.loop)

    def _check_easing(self) -> None:
        key = key_at(self.document.state.keys, self.frame)
        for name, act in self.easing_actions.items():
            act.setChecked(key is not None and key.easing == name)

    def status(self, message: str, ms: int = 4000) -> None:
        self.ctx.status(message, ms)

    # -- key edits (each one undo step) ----------------------------------------------------------
    def insert_key(self) -> bool:
        pose = self.current_pose()
        if pose is None:
            self.status("Nothing to key: bind a rig first (Rig menu)")
            return False
        self.undo_stack.push(InsertKeyCommand(self.document, self.frame, pose))
        self.status(f"Key-pose at frame {self.frame}")
        return True

    def delete_key(self, frame: int | None = None) -> bool:
        frame = self.frame if frame is None else int(frame)
        if key_at(self.document.state.keys, frame) is None:
            self.status(f"No key at frame {frame}")
            return False
        self.undo_stack.push(DeleteKeyCommand(self.document, frame))
        return True

    def move_key(self, source: int, target: int) -> bool:
        t = self.document.state.timeline
        target = min(max(int(target), t.start), t.end)
        if target == source or key_at(self.document.state.keys, source) is None:
            return False
        self.undo_stack.push(MoveKeyCommand(self.document, source, target))
        self.status(f"Moved key {source} → {target}")
        return True

    def set_easing(self, easing: str, frame: int | None = None) -> bool:
        frame = self.frame if frame is None else int(frame)
        key = key_at(self.document.state.keys, frame)
        if key is None or key.easing == easing:
            return False
        self.undo_stack.push(SetKeyEasingCommand(self.document, frame, easing))
        return True

    def copy_pose(self) -> bool:
        self.clipboard = self.current_pose()
        self._update_actions()
        if self.clipboard is not None:
            self.status(f"Copied the pose of frame {self.frame}")
        return self.clipboard is not None

    def paste_pose(self) -> bool:
        s = self.document.state
        pose = self.clipboard
        if pose is None:
            return False
        if s.rig is not None and pose.rotations.shape[0] != s.rig.n_joints:
            self.ctx.show_error("Cannot paste the pose",
                                   f"the copied pose has {pose.rotations.shape[0]} joints but the "
                                   f"rig has {s.rig.n_joints}: copy a pose of this rig")
            return False
        self.undo_stack.push(PastePoseCommand(self.document, pose, self.frame))
        return True

    def describe_key(self, frame: int) -> str:
        """A key marker's tooltip: its frame and the easing of the in-between after it."""
        key = key_at(self.document.state.keys, frame)
        if key is None:
            return TRACK_TIP
        return (f"Key at frame {frame}: {easing_label(key.easing)} to the next key "
                "(drag to move, right-click for the easing)")

    def easing_menu_for(self, frame: int) -> QMenu:
        """The context menu of the key at ``frame``: its easing, and Delete."""
        key = key_at(self.document.state.keys, frame)
        menu = QMenu(self.timeline)
        menu.setToolTipsVisible(True)
        title = menu.addAction(f"Key at frame {frame}: in-between easing")
        title.setEnabled(False)
        group = QActionGroup(menu)
        for name in EASING_NAMES:
            act = menu.addAction(easing_label(name))
            act.setCheckable(True)
            act.setChecked(key is not None and key.easing == name)
            act.setData(name)
            group.addAction(act)
            act.triggered.connect(lambda _c=False, name=name: self.set_easing(name, frame))
        menu.addSeparator()
        menu.addAction("Delete Key", lambda: self.delete_key(frame))
        return menu

    def _show_easing_menu(self, frame: int, pos: QPoint) -> None:
        menu = self.easing_menu_for(frame)
        menu.setAttribute(Qt.WidgetAttribute.WA_DeleteOnClose)
        menu.popup(pos)

    # -- navigation ------------------------------------------------------------------------------
    def go_to(self, frame: int) -> None:
        """Make ``frame`` current (navigation: no undo step); the widget follows the document."""
        t = self.document.state.timeline
        frame = min(max(int(frame), t.start), t.end)
        if frame != t.current:
            self.document.apply(timeline=replace(t, current=frame))

    def jump_next(self) -> bool:
        f = next_key(self.document.state.keys, self.frame)
        if f is not None:
            self.go_to(f)
        return f is not None

    def jump_previous(self) -> bool:
        f = previous_key(self.document.state.keys, self.frame)
        if f is not None:
            self.go_to(f)
        return f is not None

    def jump_start(self) -> None:
        self.go_to(self.document.state.timeline.start)

    def jump_end(self) -> None:
        self.go_to(self.document.state.timeline.end)

    def _on_timeline_changed(self) -> None:
        t = self.document.state.timeline
        if t.current != self._shown_frame:
            self._shown_frame = t.current
            # overlays first, so that the pose's redraw shows them (one render a frame)
            drawn = self.refresh_overlays(render=False)
            self._in_frame = True
            try:
                posed = self.show_frame(t.current)
            finally:
                self._in_frame = False
            if drawn and not posed:
                self.ctx.viewport.render()
            if self.timeline.playing:
                self._count_played_frame()
        self._update_actions()

    def adopt_frame(self, frame: int) -> None:
        """Take ``frame`` as shown without posing it (a loaded document keeps its own pose)."""
        self._shown_frame = int(frame)

    def interpolated_pose(self, frame: float) -> Pose | None:
        """The in-between at ``frame`` (paper III-C), or None without usable keys."""
        s = self.document.state
        if not s.keys or s.rig is None:
            return None
        if not usable_keys(s):
            return None  # keys of another rig (the rig was rebuilt): leave the pose alone
        try:
            return pose_at_frame(s.keys, s.timing, frame)
        except DualPoseError as exc:
            logger.warning("cannot interpolate the keys: %s", exc)
            return None

    def show_frame(self, frame: int) -> bool:
        """Pose the character at ``frame`` from the keys (the rig stage skins and draws it).

        Returns whether the pose changed.
        """
        pose = self.interpolated_pose(frame)
        if pose is not None and pose is not self.document.state.pose:
            self.document.apply(pose=pose)
            return True
        return False

    # -- playback --------------------------------------------------------------------------------
    def toggle_play(self) -> None:
        self.timeline.set_playing(not self.timeline.playing)

    def set_loop(self, on: bool) -> None:
        t = self.document.state.timeline
        self.timeline.loop = bool(on)
        if t.loop != bool(on):
            self.document.apply(timeline=replace(t, loop=bool(on)))

    def _on_play_toggled(self, playing: bool) -> None:
        self._play_times = [time.perf_counter()]
        self._last_report = self._play_times[0]
        self.fps_label.setVisible(playing)
        self.fps_label.setText(f"▶ – / {self.timeline.fps:g} fps")
        if not playing:
            if self.achieved_fps is not None:
                self.status(f"Stopped · played at {self.achieved_fps:.1f} fps "
                            f"(target {self.timeline.fps:g})", 6000)
        else:
            self.achieved_fps = None
            self.status(f"Playing at {self.timeline.fps:g} fps…", 0)

    def _count_played_frame(self) -> None:
        now = time.perf_counter()
        self._play_times.append(now)
        # the rate over the last second of shown frames
        while len(self._play_times) > 2 and now - self._play_times[0] > 1.0:
            self._play_times.pop(0)
        span = now - self._play_times[0]
        if span > 0 and len(self._play_times) > 1:
            self.achieved_fps = (len(self._play_times) - 1) / span
        if now - self._last_report >= FPS_REPORT_S and self.achieved_fps is not None:
            self._last_report = now
            self.fps_label.setText(f"▶ {self.achieved_fps:.1f} / {self.timeline.fps:g} fps")
            self.status(f"Playing: {self.achieved_fps:.1f} fps (target "
                        f"{self.timeline.fps:g}; late frames are dropped)", 0)

    # -- onion skin and motion trail ---------------------------------------------------------------
    def ghost_frames(self) -> tuple[int | None, int | None]:
        """The key frames whose poses are ghosted: the last before and the first after now."""
        keys = self.document.state.keys
        return previous_key(keys, self.frame), next_key(keys, self.frame)

    def trail_joint(self) -> int | None:
        joint = self.document.selection.active_joint
        rig = self.document.state.rig
        return joint if rig is not None and joint is not None and joint < rig.n_joints else None

    def joint_trail(self, joint: int) -> FloatArray | None:
        """World positions ``(F, 3)`` of ``joint`` at every frame of the range (None: no keys)."""
        s = self.document.state
        if not s.keys or s.rig is None:
            return None
        t = s.timeline
        key = (s.keys, s.timing, s.rig, t.start, t.end, joint)
        if self._trail_key == key:
            return self._trail
        poses = [k.pose for _, k in s.keys]
        if any(p.rotations.shape[0] != s.rig.n_joints for p in poses):
            return None
        frames = np.arange(t.start, t.end + 1, dtype=np.float64)
        sampled = sample_action(s.keys, s.timing, frames)
        out = np.array([forward_kinematics(s.rig, p)[joint, :3, 3] for p in sampled])
        self._trail_key, self._trail = key, out
        return out

    def _refresh_trail_later(self) -> None:
        if self.document.view_options.motion_trail and not self._in_frame:
            self.refresh_overlays()

    def _on_view_options_changed(self) -> None:
        vo = self.document.view_options
        for act, on in ((self.act_onion, vo.onion_skin), (self.act_trail, vo.motion_trail)):
            with QSignalBlocker(act):
                act.setChecked(on)
        self.refresh_overlays()

    def refresh_overlays(self, *, render: bool = True) -> bool:
        """Redraw the ghosts and the trail for the current frame (or clear them when off).

        Returns whether anything was drawn or removed (then the view needs a render).
        """
        s = self.document.state
        vo = self.document.view_options
        onion, trail_on = vo.onion_skin, vo.motion_trail
        if not onion and not trail_on:
            if not self.onion.shown:
                return False  # the playback path: nothing to do, no extra render
            self._ghost_key = None
            self.onion.clear(render=render)
            return True
        ghost_key = (self.ghost_frames(), s.keys, s.mesh, s.rig) if onion else None
        if ghost_key != self._ghost_key:
            self._ghost_key = ghost_key
            ghosts: list[FloatArray | None] = [None, None]
            for i, f in enumerate(self.ghost_frames() if onion else ()):
                k = None if f is None else key_at(s.keys, f)
                if k is not None:
                    ghosts[i] = self.skin.lbs_points(k.pose)
            faces = None if s.mesh is None else s.mesh.faces
            self.onion.set_ghosts(ghosts[0], ghosts[1], faces, render=False)
        joint = self.trail_joint()
        trail = self.joint_trail(joint) if trail_on and joint is not None else None
        self.onion.set_trail(trail, self.frame - s.timeline.start, render=False)
        if render:
            self.ctx.viewport.render()
        return True
