"""The pick/place planner: fingertip heights and the vertical approach's waypoints (FK round trips, the tilt
fallback, the carry height lowered until it reaches, unreachable points)."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rx200_learn.errors import UnreachableError
from rx200_learn.kinematics import default_model, forward, tool_pitch
from rx200_learn.kinematics.pick_place import (
    GRASP_FRACTION,
    grasp_height,
    release_height,
    solve_down,
    solve_high,
    vertical_approach,
)

M = default_model()


def _tool(q) -> np.ndarray:
    return forward(q, M)[:3, 3]


def test_heights():
    assert grasp_height(38.0, 38.0) == pytest.approx(GRASP_FRACTION * 38.0)  # a cube on the board
    assert grasp_height(63.0, 25.0) == pytest.approx(38.0 + 7.5)  # a small cube on a large one
    assert release_height(38.0, 25.0, 4.0) == pytest.approx(38.0 + 7.5 + 4.0)
    # what a grasp takes, a release sets down on the same surface
    assert release_height(0.0, 38.0) == pytest.approx(grasp_height(38.0, 38.0))


@settings(max_examples=60, deadline=None)
@given(r=st.floats(160.0, 320.0), phi=st.floats(-1.2, 1.2), top=st.floats(25.0, 80.0), roll=st.floats(-0.7, 0.7))
def test_vertical_approach_reaches_its_points_straight_down(r, phi, top, roll):
    x, y = r * math.sin(phi), r * math.cos(phi)
    z_at = grasp_height(top, 25.0)
    a = vertical_approach(x, y, z_at, top + 30.0, roll, M.sleep_pose, M, z_over=top + 60.0)
    for q, z in ((a.at, z_at), (a.above, top + 30.0)):
        np.testing.assert_allclose(_tool(q), [x, y, z], atol=1e-6)
        assert tool_pitch(forward(q, M)) == pytest.approx(-math.pi / 2, abs=1e-6)
    over = _tool(a.over)
    np.testing.assert_allclose(over[:2], [x, y], atol=1e-6)
    assert top + 30.0 - 1e-6 <= over[2] <= top + 60.0 + 1e-6
    chained = vertical_approach(x, y, z_at, top + 30.0, roll, M.sleep_pose, M, z_over=top + 60.0, chain=True)
    for q, qc in zip(a, chained, strict=True):  # the same branch either way in the arm's front workspace
        np.testing.assert_allclose(q, qc, atol=1e-9)


def test_without_a_carry_height_over_is_above():
    a = vertical_approach(0.0, 250.0, 10.0, 80.0, 0.0, M.sleep_pose, M)
    np.testing.assert_array_equal(a.over, a.above)


def test_far_points_tilt_and_high_waypoints_come_down_until_they_reach():
    x, y, z = 0.0, 420.0, 150.0  # beyond straight-down reach at this height
    q = solve_down(x, y, z, 0.0, M.sleep_pose, M)
    np.testing.assert_allclose(_tool(q), [x, y, z], atol=1e-6)
    assert tool_pitch(forward(q, M)) > -math.pi / 2 + 0.05
    q = solve_high(0.0, 250.0, 2000.0, 50.0, 0.0, M.sleep_pose, M)  # 2 m up is out of reach: lowered
    tool = _tool(q)
    assert 50.0 <= tool[2] < 2000.0 and np.allclose(tool[:2], [0.0, 250.0], atol=1e-6)
    with pytest.raises(UnreachableError):
        solve_high(0.0, 900.0, 100.0, 50.0, 0.0, M.sleep_pose, M)
    with pytest.raises(UnreachableError):
        vertical_approach(0.0, 900.0, 10.0, 60.0, 0.0, M.sleep_pose, M)
