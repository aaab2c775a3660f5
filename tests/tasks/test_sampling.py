"""Every task at every level: seeded sampling is deterministic, layouts validate and fit the pool, the blocks
to move and the targets are reachable top-down, and no episode is solved at reset in the simulator."""

import json
import math

import numpy as np
import pytest

from rx200_learn.sim.layout import Layout
from rx200_learn.tasks import LEVELS, observe_world
from rx200_learn.tasks.pick_and_sort import ZONES
from rx200_learn.tasks.pick_and_stack import COUNTS as STACK_COUNTS
from rx200_learn.tasks.registry import make_task, task_names
from rx200_learn.tasks.sampling import block_reachable, check_pool, top_down_reachable
from rx200_learn.vision.camera import load_camera

SEEDS = range(50)
CASES = [(n, lv) for n in task_names() for lv in LEVELS]
_EPISODES = {}


def episodes(name, level):
    if (name, level) not in _EPISODES:
        task = make_task(name, level)
        _EPISODES[name, level] = task, [task.sample_episode(np.random.default_rng(s)) for s in SEEDS]
    return _EPISODES[name, level]


@pytest.mark.parametrize("name, level", CASES)
def test_sampling_is_deterministic_valid_and_reachable(name, level):
    task, eps = episodes(name, level)
    again = make_task(name, level)
    lengths = set()
    for seed, ep in zip(SEEDS, eps, strict=True):
        assert again.sample_episode(np.random.default_rng(seed)) == ep
        ep.layout.validate(task.board, task.catalog)
        check_pool(ep.layout)
        json.dumps(ep.goal)
        for b in ep.layout.blocks:
            if b.spec.is_cube:  # every task's cubes may need moving
                assert block_reachable(b, task.catalog), (seed, b)
        text = task.instruction(ep)
        assert text and "\n" not in text
        v = task.goal_vector(ep)
        assert v.dtype == np.float32 and v.ndim == 1 and np.all(np.isfinite(v))
        lengths.add(v.shape)
    assert len(lengths) == 1
    assert len({ep.layout for ep in eps}) > 1 or name == "teach_and_repeat" and level == 1


@pytest.mark.parametrize("level", LEVELS)
def test_click_to_grab_goal(level):
    task, eps = episodes("click_to_grab", level)
    cam = load_camera()
    for ep in eps:
        g, blocks = ep.goal, ep.layout.blocks
        b = blocks[g["pick_index"]]
        assert b.spec.is_cube and not any(o.z > b.z and math.hypot(o.x - b.x, o.y - b.y) < 20 for o in blocks)
        x, y = g["place_xy"]
        assert top_down_reachable(x, y, task.catalog.cube_edge[b.spec.size] / 2)
        assert math.hypot(x - b.x, y - b.y) >= 80
        moved = Layout.of([o if o is not b else type(b)(b.spec, x, y, 0.0, b.yaw) for o in blocks])
        moved.validate()  # the place spot is free
        uv = cam.project(np.array([[b.x, b.y, b.top()], [x, y, 0.0]]))[0]
        np.testing.assert_allclose(uv, [g["p1"], g["p2"]], atol=1e-6)
        assert np.all((uv >= 0) & (uv < [1280, 720]))
        np.testing.assert_allclose(task.goal_vector(ep), [b.x, b.y, x, y], rtol=1e-6)


@pytest.mark.parametrize("level", LEVELS)
def test_teach_and_repeat_spots(level):
    task, eps = episodes("teach_and_repeat", level)
    for ep in eps:
        g = ep.goal
        spots = [*g["starts"], g["via"]]
        for x, y in spots:
            assert top_down_reachable(x, y, task.catalog.cube_edge["large"] / 2)
        assert all(math.dist(p, q) >= 100 for i, p in enumerate(spots) for q in spots[i + 1:])
        assert all(math.dist((b.x, b.y), g["via"]) > 60 for b in ep.layout.blocks)
        if level == 1:
            assert spots == [[-100.0, 225.0], [100.0, 225.0], [250.0, 75.0]]


def test_targets_are_reachable():
    task = make_task("pick_and_stack", 4)
    for size, n in (("large", STACK_COUNTS[4][0][1]), ("small", STACK_COUNTS[4][1][1])):
        e = task.catalog.cube_edge[size]
        x, y = task.tag_xy(size)
        assert all(top_down_reachable(x, y, e / 2 + k * e) for k in range(n)), size
    for size, ((x0, x1), (y0, y1)) in ZONES.items():
        e = task.catalog.cube_edge[size]
        for x in np.linspace(x0, x1, 7):
            for y in np.linspace(y0, y1, 7):
                assert top_down_reachable(x, y, e / 2), (size, x, y)


@pytest.mark.parametrize("name, level", CASES)
def test_not_solved_at_reset(world, name, level):
    task, eps = episodes(name, level)
    for ep in eps:
        world.reset(ep.layout, 0)
        world.step(0.3)
        state = observe_world(world)
        assert not task.judge(ep, state).success
        assert not task.evaluate(ep, state).success
        start = np.array([b.centre() for b in ep.layout.blocks])
        now = np.array([b.position for b in state.blocks])
        assert np.max(np.linalg.norm(now - start, axis=1)) < 3.0  # starting stacks stand
