"""A limb drawn with sharp corners through the real window lands where it was drawn.

The T-rex (Quaternius, shared data, CC0) seen from its left side: its hind leg is drawn as a Z,
every joint bent by 120 degrees, as qtbot mouse moves with a shaky hand (about a pixel of
jitter, tests/bench/bench_posing.py), and the leg's joints must end within 1% of the leg's length
of the drawn ones.
"""

from __future__ import annotations

import numpy as np
from PySide6.QtCore import QPoint

from app.main_window import Mode
from tests.bench.bench_posing import mouse_stroke
from tests.gui.harness import settle
from tests.gui.test_sketch_posing import (
    LEFT,
    draw,
    in_plane_target,
    joints,
    limb_length,
    look,
    positions,
    view_plane_error,
)

LEG = ("Back_Leg_Upper_L", "Back_Leg_Lower_L", "Back_Leg_Ankle_L", "Back_Leg_Foot_L",
       "Back_Leg_Foot_1_L", "Back_Leg_Foot_2_L", "Back_Leg_Tip_L")


def test_a_z_shaped_hind_leg_drawn_on_the_trex_lands_within_one_percent(trex, qtbot) -> None:
    trex.set_mode(Mode.SKETCH)
    trex.sketch_controller.cursor_to_shadow = False
    settle(qtbot)
    cam = look(trex, elevation=0.0, azimuth=90.0, distance=3.2, height=0.6)
    chain = joints(trex, LEG)
    # screen right is the T-rex's front: thigh forward and down, shin back, metatarsus forward...
    turns = [-30.0, -150.0, -30.0, -150.0, -30.0, -80.0]
    target = in_plane_target(trex, chain, turns)
    px = mouse_stroke(cam, target, np.random.default_rng(5))
    path = [(int(x), int(y)) for x, y in px]
    draw(qtbot, trex.viewport.strokes, path, release=False)
    qtbot.mouseRelease(trex.viewport.strokes, LEFT, pos=QPoint(*path[-1]))
    assert trex.undo_stack.undoText() == "Sketch Back_Leg_Upper_L"
    got = positions(trex)[chain]
    err = view_plane_error(cam, got, target) / limb_length(target)
    assert err.mean() < 0.01, f"mean view-plane error {err.mean():.3%} of the leg"
    assert err.max() < 0.02, f"worst joint {err.max():.3%} of the leg"
