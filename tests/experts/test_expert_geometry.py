"""The expert's collision geometry, without the sim: transits over stacks and the jaw direction next to
neighbours (the unit behind 'never sweeps through a stack')."""

import math

import numpy as np

from rx200_learn.kinematics import default_model, forward, inverse, top_down_roll
from rx200_learn.vision.detection import Block
from scripted_experts import ScriptedExpert


def cube(x, y, level=1, size="large", colour="red"):
    e = 38.0 if size == "large" else 25.0
    h = e * level
    return Block(colour, size, (x, y, h), 0.0, h, level, e, (0.0, 0.0), 1.0)


def expert_seeing(*blocks):
    ex = ScriptedExpert(strategy=None, perception=None)
    ex.last_blocks = list(blocks)
    return ex


def tool_path_clear_of(qs, x, y, top, radius):
    """Lowest fingertip height (mm) above the column (x, y, top, radius) over a dense joint path."""
    lows = []
    for a, b in zip(qs[:-1], qs[1:], strict=True):
        for s in np.linspace(0, 1, 40):
            p = forward((1 - s) * a + s * b)[:3, 3]
            if math.hypot(p[0] - x, p[1] - y) < radius + 30:
                lows.append(p[2] - top)
    return min(lows, default=math.inf)


def test_a_retreat_from_a_tall_tower_goes_up_before_it_goes_home():
    tower = cube(150.0, -90.0, level=5)  # top at 190 mm
    ex = expert_seeing(tower)
    ex._placed = [(150.0, -90.0, 190.0, 38.0)]  # as just placed (the height map of the last look is older)
    m = default_model()
    q_above = inverse([150.0, -90.0, 215.0], -math.pi / 2, top_down_roll((150, -90), 0.0), model=m)[0]
    survey = np.asarray(m.sleep_pose, float)
    assert ex.path_clearance(q_above, survey) < ex.config.sweep_margin_mm  # the straight joint move would clip it
    ex._cmd = q_above.copy()
    cmds = [q_above] + [a[:5].astype(float) for a in ex._transit(survey)]
    assert np.allclose(cmds[-1], survey, atol=1e-6)
    assert tool_path_clear_of(cmds, 150.0, -90.0, 190.0, 27.0) > 15.0


def test_a_clear_transit_is_one_straight_move():
    ex = expert_seeing(cube(-250.0, 300.0))
    m = default_model()
    q0 = inverse([100.0, 250.0, 120.0], -math.pi / 2, 0.0, model=m)[0]
    q1 = inverse([200.0, 150.0, 120.0], -math.pi / 2, 0.0, model=m)[0]
    assert ex.path_clearance(q0, q1) > ex.config.sweep_margin_mm  # nothing but the board below
    ex._cmd = q0.copy()
    cmds = [a[:5].astype(float) for a in ex._transit(q1)]
    # a single synchronised profile: every joint moves monotonically toward the goal
    d = np.diff(np.array([q0] + cmds), axis=0)
    assert np.all(d * np.sign(q1 - q0) >= -1e-9)


def test_the_jaws_turn_away_from_a_close_neighbour():
    x, y = 0.0, 250.0
    base = top_down_roll((x, y), 0.0)
    waist = math.atan2(-x, y)
    phi = waist - base  # jaw axis direction of the default roll
    neighbour = cube(x + 45 * math.cos(phi), y + 45 * math.sin(phi))
    ex = expert_seeing(cube(x, y), neighbour)
    r = ex._jaw_roll(x, y, 0.0, 38.0)
    assert abs(abs(r - base) - math.pi / 2) < 1e-9
    # without the neighbour the default (least wrist rotation) is kept
    assert expert_seeing(cube(x, y))._jaw_roll(x, y, 0.0, 38.0) == base


def test_the_height_map_makes_distractors_obstacles_for_transits():
    from rx200_learn.vision.reconstruction import HeightMap

    heights = np.zeros((100, 120))
    hm = HeightMap(heights, -300.0, 0.0, 5.0)
    hm.heights[50:56, 60:66] = 120.0  # a 30 mm wide, 120 mm tall object around (15, 265)
    ex = expert_seeing()
    ex.heightmap = hm
    m = default_model()
    q0 = inverse([-100.0, 265.0, 100.0], -math.pi / 2, 0.0, model=m)[0]
    q1 = inverse([130.0, 265.0, 100.0], -math.pi / 2, 0.0, model=m)[0]
    assert ex.path_clearance(q0, q1) < 0  # straight through it
    assert hm.dilated(10.0).at([[15.0 + 22.0, 265.0]])[0] == 120.0  # 7 mm from its edge: a 10 mm ball touches it
    assert hm.dilated(10.0).at([[15.0 + 35.0, 265.0]])[0] == 0.0
