"""Timeline dock: every user intent emits its signal; programmatic setters stay silent."""

from __future__ import annotations

from PySide6.QtCore import QPoint, Qt

from tests.gui.harness import shown
from widgets.timeline import TimelineDock, TimelineWidget


def _widget(qtbot) -> TimelineWidget:
    return shown(qtbot, TimelineDock(), (700, 80)).timeline


def test_slider_and_spin_box_emit_frame_changed(x_server, qtbot) -> None:
    tl = _widget(qtbot)
    with qtbot.waitSignal(tl.frame_changed) as sig:
        tl.slider.setValue(42)
    assert sig.args == [42]
    assert tl.frame_spin.value() == 42 and tl.key_track._current == 42
    with qtbot.waitSignal(tl.frame_changed) as sig:
        tl.frame_spin.setValue(7)
    assert sig.args == [7] and tl.slider.value() == 7


def test_setters_do_not_emit(x_server, qtbot) -> None:
    tl = _widget(qtbot)
    with qtbot.assertNotEmitted(tl.frame_changed), qtbot.assertNotEmitted(tl.range_changed):
        tl.set_range(10, 50)
        tl.set_frame(30)
        tl.set_fps(30.0)
    assert tl.frame_range == (10, 50) and tl.frame == 30 and tl.fps == 30.0
    tl.set_frame(500)  # clamped to the range
    assert tl.frame == 50


def test_range_edit_emits_and_clamps_the_frame(x_server, qtbot) -> None:
    tl = _widget(qtbot)
    tl.set_frame(100)
    with qtbot.waitSignal(tl.range_changed) as sig:
        tl.end_spin.setValue(60)
    assert sig.args == [1, 60]
    assert tl.frame == 60 and tl.slider.maximum() == 60 and tl.start_spin.maximum() == 60
    with qtbot.waitSignal(tl.range_changed) as sig:
        tl.start_spin.setValue(20)
    assert sig.args == [20, 60] and tl.end_spin.minimum() == 20


def test_fps_edit_emits(x_server, qtbot) -> None:
    tl = _widget(qtbot)
    with qtbot.waitSignal(tl.fps_changed) as sig:
        tl.fps_spin.setValue(60.0)
    assert sig.args == [60.0]


def test_play_button_plays_and_loops(x_server, qtbot) -> None:
    tl = _widget(qtbot)
    tl.set_range(1, 3)
    tl.set_fps(200.0)
    frames: list[int] = []
    tl.frame_changed.connect(frames.append)
    with qtbot.waitSignal(tl.play_toggled) as sig:
        qtbot.mouseClick(tl.play_button, Qt.MouseButton.LeftButton)
    assert sig.args == [True] and tl.playing
    qtbot.waitUntil(lambda: len(frames) >= 4, timeout=3000)
    with qtbot.waitSignal(tl.play_toggled) as sig:
        qtbot.mouseClick(tl.play_button, Qt.MouseButton.LeftButton)
    assert sig.args == [False] and not tl.playing
    assert frames[:4] == [2, 3, 1, 2]  # wraps from the end frame to the start frame


def test_playback_without_loop_stops_at_the_end(x_server, qtbot) -> None:
    tl = _widget(qtbot)
    tl.set_range(1, 3)
    tl.set_fps(200.0)
    tl.loop = False
    with qtbot.waitSignals([tl.play_toggled, tl.play_toggled], timeout=3000):
        tl.set_playing(True)
    assert not tl.playing and tl.frame == 3


def test_key_track_draws_markers_and_clicks_ask_for_frames(x_server, qtbot) -> None:
    tl = _widget(qtbot)
    tl.set_range(1, 101)
    tl.set_keys([51, 1, 101, 51, 500])
    track = tl.key_track
    assert track.keys == (1, 51, 101, 500)
    rects = dict(track.marker_rects())
    assert sorted(rects) == [1, 51, 101]  # frame 500 is outside the range: not drawn
    mid = rects[51].center()
    assert abs(mid.x() - track.width() / 2) <= 1.0
    # the marker is painted: its centre pixel has the key colour
    img = track.grab().toImage()
    c = img.pixelColor(int(mid.x()), int(mid.y()))
    assert (c.red(), c.green()) > (200, 150) and c.blue() < 100
    with qtbot.waitSignal(tl.frame_changed) as sig:
        qtbot.mouseClick(track, Qt.MouseButton.LeftButton, pos=QPoint(int(mid.x()), 5))
    assert sig.args == [51]


def test_dropping_playback_arms_the_timer_for_each_frames_due_time(x_server, qtbot,
                                                                    monkeypatch) -> None:
    import widgets.timeline as timeline_module

    now = [100.0]
    monkeypatch.setattr(timeline_module.time, "perf_counter", lambda: now[0])
    tl = _widget(qtbot)
    tl.drop_frames = True
    tl.set_range(1, 100)
    tl.set_frame(1)
    tl.set_fps(25.0)  # 40 ms a frame
    frames: list[int] = []
    tl.frame_changed.connect(frames.append)
    tl.set_playing(True)
    assert tl._timer.isSingleShot() and tl._timer.interval() == 40
    # The timer fires a little early: no frame is due yet, and it is armed for the rest of
    # the 40 ms, not a whole period more.
    now[0] = 100.0395
    tl._advance()
    assert frames == [] and tl._timer.interval() == 1
    now[0] = 100.0401
    tl._advance()
    assert frames == [2] and tl._timer.interval() == 40
    # Drawing frame 2 took 100 ms: at 140 ms frame 4 is due (3 is dropped), 5 at 160 ms.
    now[0] = 100.1401
    tl._advance()
    assert frames == [2, 4] and tl._timer.interval() == 20
    assert tl.playing
    tl.set_playing(False)
    assert not tl.playing and not tl._timer.isActive()
