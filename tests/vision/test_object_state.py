"""The perceived object state's tracker (rx200_learn.vision.object_state): slots, occlusion, the held cube."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rx200_learn.vision.board import load_board
from rx200_learn.vision.camera import load_camera
from rx200_learn.vision.detection import Block
from rx200_learn.vision.object_state import ObjectStatePerception, ObjectTracker, PerceptionError

EDGE = {"large": 38.0, "small": 25.0}


def cube(x: float, y: float, size: str = "large", yaw: float = 0.0, level: int = 1, colour: str = "red") -> Block:
    top = EDGE[size] * level
    return Block(colour, size, (x, y, top), yaw, top, level, EDGE[size], (0.0, 0.0), 1.0)


def tracker() -> ObjectTracker:
    return ObjectTracker(max_blocks=6, cube_edges=EDGE)


def slots(t: ObjectTracker) -> np.ndarray:
    return t.slots_array().reshape(-1, 5)


def status(t: ObjectTracker) -> np.ndarray:
    return t.status_array().reshape(-1, 3)


def covered(points: np.ndarray) -> np.ndarray:
    """surface_z of a depth image that shows something above every point (the arm over the cubes)."""
    return points[:, 2] + 80.0


def board_only(points: np.ndarray) -> np.ndarray:
    """surface_z of a depth image that shows the bare board where the points are."""
    return np.zeros(len(points))


def test_first_look_orders_slots_left_to_right_with_centres_and_flags():
    t = tracker()
    t.look([cube(100, 200), cube(-150, 50, "small", yaw=0.3), cube(0, 300)])
    s, f = slots(t), status(t)
    np.testing.assert_allclose(s[:3, 0], [-150, 0, 100])  # by x, whatever the detector's order
    np.testing.assert_allclose(s[0, :5], [-150, 50, 12.5, 0.3, 1.0], atol=1e-6)  # the centre is half an edge down
    np.testing.assert_allclose(s[1, 2], 19.0)
    np.testing.assert_array_equal(f[:3], [[1, 0, 0], [1, 0, 1], [1, 0, 1]])  # seen, not held, large?
    assert not s[3:].any() and not f[3:].any()  # absent slots are zeros


def test_a_stack_top_gives_slots_to_the_cubes_under_it_flagged_not_seen():
    t = tracker()
    t.look([cube(50, 200, level=2)])
    s, f = slots(t), status(t)
    np.testing.assert_allclose(s[:2, 2], [19.0, 57.0])  # bottom first
    np.testing.assert_array_equal(f[:2, 0], [0, 1])


@settings(max_examples=30, deadline=None)
@given(st.permutations(range(4)), st.lists(st.floats(-1.5, 1.5), min_size=4, max_size=4))
def test_slots_stay_with_their_cubes_whatever_the_detection_order(order, jitter):
    t = tracker()
    cubes = [cube(-200, 100), cube(-50, 250), cube(120, 150), cube(260, 320)]
    t.look(cubes)
    before = slots(t).copy()
    moved = [cube(c.position[0] + j, c.position[1] - j) for c, j in zip(cubes, jitter, strict=True)]
    t.look([moved[i] for i in order], covered)
    after = slots(t)
    np.testing.assert_allclose(after[:4, :2], before[:4, :2] + np.c_[jitter, -np.asarray(jitter)], atol=1e-9)


def test_an_occluded_cube_keeps_its_pose_flagged_not_seen():
    t = tracker()
    t.look([cube(-100, 200), cube(150, 150)])
    before = slots(t).copy()
    for _ in range(5):  # the arm over the first cube: only the second is detected, the depth shows the arm
        t.look([cube(150, 150)], covered)
    np.testing.assert_array_equal(slots(t), before)
    np.testing.assert_array_equal(status(t)[:2, 0], [0, 1])
    t.look([cube(-100, 200), cube(150, 150)], covered)
    assert status(t)[0, 0] == 1


def test_a_cube_that_left_the_board_is_absent_and_comes_back_in_its_own_slot():
    t = tracker()
    t.look([cube(-100, 200), cube(150, 150)])
    t.look([cube(150, 150)], board_only)
    assert slots(t)[0, 4] == 1  # one look is not enough (a detection can miss)
    t.look([cube(150, 150)], board_only)
    assert not slots(t)[0].any() and not status(t)[0].any()
    t.look([cube(-95, 205), cube(150, 150)], board_only)
    np.testing.assert_allclose(slots(t)[0, :2], [-95, 205])
    assert len(t.slots) == 2


def test_a_cube_fallen_on_an_edge_is_absent():
    t = tracker()
    t.look([cube(-100, 200)])
    for _ in range(2):  # the detector refuses the region there (not a cube from above)
        t.look([], covered, rejected=[np.array([-98.0, 203.0, 30.0])])
    assert slots(t)[0, 4] == 0


def _grasp(t: ObjectTracker, tool: np.ndarray, yaw: float = 0.0) -> None:
    for opening in (0.9, 0.8, 0.7, 0.6, 0.59, 0.59):  # the fingers close on the cube and stop
        t.follow(tool, yaw, opening)


def test_a_held_cube_follows_the_tool_and_is_put_down_where_released():
    t = tracker()
    t.look([cube(100, 200), cube(-100, 100)])
    tool = np.array([100.0, 200.0, 11.0])
    _grasp(t, tool)
    assert status(t)[1, 1] == 1 and status(t)[0, 1] == 0  # slot 1 is the cube at x = 100
    np.testing.assert_allclose(slots(t)[1, :3], [100, 200, 19])
    for k in range(1, 31):  # carry it 200 mm to the left and 60 mm up, turning the wrist
        now = tool + [-200.0 * k / 30, 0.0, 60.0 * k / 30]
        t.follow(now, 0.2 * k / 30, 0.59)
        if k % 6 == 0:  # the camera sees it between the fingers: the tool, not the detector, places it
            t.look([cube(-100, 100), cube(now[0] + 12, 200)], covered, tool=now)
    np.testing.assert_allclose(slots(t)[1, :3], [-100, 200, 79], atol=1e-9)
    assert math.isclose(slots(t)[1, 3], 0.2, abs_tol=1e-6)
    for k in range(1, 11):
        t.follow(tool + [-200.0, 0.0, 60.0 - 5.0 * k], 0.2, 0.59)
    t.follow(tool + [-200.0, 0.0, 10.0], 0.2, 0.9)  # open: let go
    assert status(t)[1, 1] == 0
    t.follow(tool + [-200.0, 0.0, 90.0], 0.2, 0.9)  # the tool leaves; the cube stays, dropped onto the board
    np.testing.assert_allclose(slots(t)[1, :3], [-100, 200, 19], atol=1e-9)
    assert len(t.slots) == 2


def test_a_cube_released_over_another_lands_on_it():
    t = tracker()
    t.look([cube(100, 200), cube(-100, 100, "small")])
    _grasp(t, np.array([100.0, 200.0, 11.0]))
    t.follow(np.array([-97.0, 101.0, 43.0]), 0.0, 0.59)  # over the small cube, 4 mm above its top
    t.follow(np.array([-97.0, 101.0, 43.0]), 0.0, 0.9)
    np.testing.assert_allclose(slots(t)[1, :3], [-97, 101, 25 + 19], atol=1e-9)


def test_a_grasp_that_closes_on_nothing_leaves_the_cube_where_it_was():
    t = tracker()
    t.look([cube(100, 200)])
    tool = np.array([110.0, 205.0, 11.0])
    for opening in (0.9, 0.7, 0.5, 0.3, 0.1, 0.02):
        t.follow(tool + [0, 0, 30 * (0.9 - opening)], 0.0, opening)
    assert status(t)[0, 1] == 0
    np.testing.assert_allclose(slots(t)[0, :3], [100, 200, 19])


def test_closing_far_from_a_cube_holds_nothing():
    t = tracker()
    t.look([cube(100, 200)])
    _grasp(t, np.array([100.0, 260.0, 11.0]))
    assert not status(t)[:, 1].any()


def test_no_tags_in_view_is_a_clear_error():
    cam = load_camera()
    k = cam.intrinsics
    p = ObjectStatePerception(load_board(), k)
    with pytest.raises(PerceptionError, match="AprilTags are in view"):
        p.start_episode(np.zeros((k.height, k.width, 3), np.uint8))
    with pytest.raises(PerceptionError, match="start_episode"):
        p.observe(0, np.zeros(5), 1.0, lambda: None)
