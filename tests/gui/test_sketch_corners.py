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
from geometry.bones import pose_from_chain_positions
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


def test_a_shadow_drawn_looking_straight_down_says_the_depth_came_from_the_lengths(
    trex, qtbot
) -> None:
    from geometry.sketch import project_to_ground
    from tests.gui.test_sketch_posing import screen_path

    trex.set_mode(Mode.SKETCH)
    trex.sketch_controller.cursor_to_shadow = False
    settle(qtbot)
    # from 80 degrees up the shadow lies under the leg's own image
    cam = look(trex, elevation=80.0, azimuth=90.0, distance=3.5, height=0.3)
    chain = joints(trex, LEG)
    pos = positions(trex)
    # the leg reaching down and forwards, away from the view: drawn from above, then its shadow
    rig = trex.document.state.rig
    bent = [pos[chain[0]]]
    for k, d in enumerate(([0.1, -0.8, 0.6], [-0.1, -0.6, 0.8], [0.2, -0.7, 0.7],
                           [0.0, -0.5, 0.9], [0.1, -0.3, 0.9], [0.0, -0.2, 1.0])):
        length = np.linalg.norm(pos[chain[k + 1]] - pos[chain[k]])
        bent.append(bent[-1] + length * np.array(d) / np.linalg.norm(d))
    target = positions(trex, pose_from_chain_positions(rig, chain, np.array(bent)))[chain]
    overlay = trex.viewport.strokes
    draw(qtbot, overlay, screen_path(cam, target))
    assert trex.undo_stack.undoText() == "Sketch Back_Leg_Upper_L"
    up = np.array([0.0, 1.0, 0.0])
    height = float(trex.document.state.mesh.vertices[:, 1].min())
    shadow = project_to_ground(target, up=up, height=height)
    draw(qtbot, overlay, screen_path(cam, shadow))
    message = trex.sketch_controller.last_message
    assert message.startswith("Set the depth of Back_Leg_Upper_L")
    assert "depth comes from its length" in message
    got = positions(trex)[chain]
    lengths = np.linalg.norm(np.diff(got, axis=0), axis=1)
    np.testing.assert_allclose(lengths, np.linalg.norm(np.diff(pos[chain], axis=0), axis=1),
                               rtol=1e-6)
    # the leg's image stays on the view stroke, and every bone turns away from the view by as
    # much as its length and its image say (which of them is how steep the view cannot tell)
    image, drawn = cam.project(got), cam.project(target)
    assert (np.linalg.norm(image - drawn, axis=1) / limb_length(drawn)).max() < 0.03
    _, _, forward = cam.frame()
    assert np.all(np.diff(got, axis=0) @ forward > 0.0)
