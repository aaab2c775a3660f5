"""Hand-made final states in the simulator: solved ones succeed with score 1.0, near misses fail with a
reason that says why."""

import dataclasses
import math

import numpy as np
import pytest

from rx200_learn.sim.layout import BlockSpec, Layout, PlacedBlock
from rx200_learn.sim.params import COLOURS
from rx200_learn.tasks.pick_and_sort import ZONES
from rx200_learn.tasks.registry import make_task


def with_block(state, index, **changes):
    """The state with one block's observation changed (e.g. position, on_board, tilt)."""
    blocks = list(state.blocks)
    if "position" in changes:
        changes["position"] = np.asarray(changes["position"], float)
    blocks[index] = dataclasses.replace(blocks[index], **changes)
    return dataclasses.replace(state, blocks=tuple(blocks))


def cube(size, colour="red"):
    return BlockSpec("cube", size, colour)


def episode(name, level, seed=0):
    task = make_task(name, level)
    return task, task.sample_episode(np.random.default_rng(seed))


def moved(layout, index, x, y, z=0.0, yaw=0.0):
    blocks = list(layout.blocks)
    blocks[index] = PlacedBlock(blocks[index].spec, x, y, z, yaw)
    return Layout.of(blocks)


def ok(result):
    assert result.success and result.score == 1.0 and result.reason == "", result
    return result


def fails(result, *words):
    assert not result.success, result
    for w in words:
        assert w in result.reason, result.reason
    return result


# ------------------------------------------------------------------------------------------ teach_and_repeat
@pytest.mark.parametrize("level", [1, 2])
def test_teach_and_repeat(settle, level):
    task, ep = episode("teach_and_repeat", level)
    (ax, ay), (bx, by) = ep.goal["starts"]
    swapped = moved(moved(ep.layout, 0, bx, by), 1, ax, ay)
    ok(task.evaluate(ep, settle(swapped)))
    off = moved(moved(ep.layout, 0, bx + 20, by), 1, ax, ay)
    assert fails(task.evaluate(ep, settle(off)), "block 0", "20 mm from the other block's start").score == 0.5
    cx, cy = ep.goal["via"]
    parked = moved(moved(ep.layout, 0, bx, by), 1, cx, cy)
    fails(task.evaluate(ep, settle(parked)), "block 1", "intermediate spot is not empty")
    fails(task.evaluate(ep, settle(ep.layout)), "from the other block's start")


# ------------------------------------------------------------------------------------------- click_to_grab
@pytest.mark.parametrize("level", [1, 3, 4])
def test_click_to_grab(settle, level):
    task, ep = episode("click_to_grab", level)
    i, (x, y) = ep.goal["pick_index"], ep.goal["place_xy"]
    state = settle(moved(ep.layout, i, x, y))
    ok(task.evaluate(ep, state))
    fails(task.evaluate(ep, with_block(state, i, tilt=math.radians(15))), "tilted 15 deg")
    r = fails(task.evaluate(ep, settle(moved(ep.layout, i, x + 18, y))), "18 mm from the place point")
    assert 0.5 < r.score < 1.0
    if len(ep.layout.blocks) > 1:
        j = next(k for k in range(len(ep.layout.blocks)) if k != i)
        p = state.blocks[j].position
        fails(task.evaluate(ep, with_block(state, j, position=p + [12, 0, 0])), f"block {j}", "moved more than")


# ------------------------------------------------------------------------------------------ click_to_stack
@pytest.mark.parametrize("level", [1, 2, 4])
def test_click_to_stack(settle, level):
    task, ep = episode("click_to_stack", level, seed=3)
    i, s, (x, y) = ep.goal["pick_index"], ep.goal["support_index"], ep.goal["place_xy"]
    on_top = ep.layout.blocks[s].top(task.catalog)
    state = settle(moved(ep.layout, i, x, y, on_top))
    ok(task.evaluate(ep, state))
    fails(task.evaluate(ep, with_block(state, i, tilt=math.radians(15))), "tilted 15 deg")
    r = fails(task.evaluate(ep, settle(moved(ep.layout, i, x + 18, y, on_top))), "18 mm from the place point")
    assert 0.5 < r.score < 1.0
    p = state.blocks[i].position
    fails(task.evaluate(ep, with_block(state, i, position=p + [0, 0, 20])), "not resting on", "+20 mm")
    fails(task.evaluate(ep, with_block(state, s, position=state.blocks[s].position + [12, 0, 0])),
          f"block {s}", "moved more than")
    support = ep.layout.blocks[s].spec
    assert task.instruction(ep).endswith(f"on the {support.size} {support.colour} block")


# ------------------------------------------------------------------------------------------- pick_and_sort
def sorted_layout(ep):
    """Cubes on grids inside their zones, distractors where they started."""
    slots = {s: [(x, y) for y in (-130.0, -75.0, -20.0) for x in np.linspace(z[0][0] + 15, z[0][1] - 15, 3)]
             for s, z in ZONES.items()}
    blocks = []
    for b in ep.layout.blocks:
        if b.spec.is_cube:
            blocks.append(PlacedBlock(b.spec, *slots[b.spec.size].pop(0)))
        else:
            blocks.append(PlacedBlock(b.spec, b.x, b.y, 0.0, b.yaw))
    return Layout.of(blocks)


@pytest.mark.parametrize("level", [2, 4])
def test_pick_and_sort(settle, level):
    task, ep = episode("pick_and_sort", level)
    done = sorted_layout(ep)
    state = settle(done)
    ok(task.evaluate(ep, state))
    i = next(k for k, b in enumerate(done.blocks) if b.spec.size == "small" and b.spec.is_cube)
    n = sum(b.spec.is_cube for b in done.blocks)
    r = fails(task.evaluate(ep, settle(moved(done, i, 245.0, 0.0))), f"block {i}", "in the large zone")
    assert r.score == pytest.approx(1 - 1 / n)
    fails(task.evaluate(ep, with_block(state, i, position=[-600, 0, -30], on_board=False)), "knocked off the board")
    fails(task.evaluate(ep, with_block(state, i, speed=40.0)), "not at rest")
    gripping = type(state)(state.blocks, 20.0, state.tool_position)
    fails(task.evaluate(ep, gripping), "gripper not released")


# ------------------------------------------------------------------------------------------ pick_and_stack
def stacked_layout(ep, task, tags=None):
    tags = tags or {s: task.tag_xy(s) for s in ("small", "large")}
    blocks = [None] * len(ep.layout.blocks)
    for size in ("large", "small"):
        ids = [k for k, b in enumerate(ep.layout.blocks) if b.spec.is_cube and b.spec.size == size]
        for k, b in zip(ids, Layout.stack([ep.layout.blocks[k].spec for k in ids], *tags[size]), strict=True):
            blocks[k] = b
    blocks = [b or PlacedBlock(o.spec, o.x, o.y, 0.0, o.yaw) for b, o in zip(blocks, ep.layout.blocks, strict=True)]
    return Layout.of(blocks)


@pytest.mark.parametrize("level", [1, 4])
def test_pick_and_stack(settle, level):
    task, ep = episode("pick_and_stack", level)
    ok(task.evaluate(ep, settle(stacked_layout(ep, task))))
    if level > 1:
        swapped = {"small": task.tag_xy("large"), "large": task.tag_xy("small")}
        r = fails(task.evaluate(ep, settle(stacked_layout(ep, task, swapped))), "the small stack on tag 1 holds 0")
        assert r.score == 0.0
    tx, ty = task.tag_xy("large")
    r = fails(task.evaluate(ep, settle(stacked_layout(ep, task, {"small": task.tag_xy("small"),
                                                                 "large": (tx + 20, ty)}))),
              "the large stack on tag 2 holds 0", "20 mm from the tag")
    assert r.score < 1.0


# -------------------------------------------------------------------------------------------- line_them_up
def line(size, x, y0, step, colours=COLOURS):
    return [PlacedBlock(cube(size, c), x, y0 + step * k) for k, c in enumerate(colours)]


@pytest.mark.parametrize("level", [1, 2])
def test_line_them_up(settle, level):
    task = make_task("line_them_up", level)
    ep = task.sample_episode(np.random.default_rng(0))

    def judge(large, small=None):
        small = small if small is not None else line("small", 260.0, -100.0, 42.0)
        return task.evaluate(ep, settle(Layout.of(large + (small if level > 1 else []))))

    good = line("large", -260.0, -120.0, 50.0)
    ok(judge(good))
    ok(judge(good[::-1]))  # rainbow read either way
    wrong = line("large", -260.0, -120.0, 50.0, ["red", "yellow", "orange", "green", "blue", "violet"])
    fails(judge(wrong), "the large line is not in rainbow order: red yellow orange")
    off = list(good)
    off[2] = PlacedBlock(off[2].spec, off[2].x + 40.0, off[2].y)
    fails(judge(off), "block 2 (large yellow cube)", "from the large line (max 30)")
    r = fails(judge(line("large", -260.0, -140.0, 56.4)), "the large line is 320 mm long (max 300)")
    n = 12 if level > 1 else 6
    assert r.score == pytest.approx((6 * 300 / 320 + n - 6) / n, abs=0.01)
    if level > 1:
        swapped = ["red", "orange", "yellow", "blue", "green", "violet"]
        fails(judge(good, line("small", 260.0, -100.0, 42.0, swapped)),
              "the small line is not in rainbow order: red orange yellow blue green violet")


# ----------------------------------------------------------------------------------------- stack_them_high
@pytest.mark.parametrize("level", [1, 3])
def test_stack_them_high(settle, level):
    task, ep = episode("stack_them_high", level)
    specs = {s: sorted((b.spec for b in ep.layout.blocks if b.spec.is_cube and b.spec.size == s),
                       key=lambda s: COLOURS.index(s.colour)) for s in ("large", "small")}
    small = Layout.stack(specs["small"], 250.0, 100.0)
    ok(task.evaluate(ep, settle(Layout.of(Layout.stack(specs["large"], -250.0, 100.0) + small))))
    reordered = [specs["large"][1], specs["large"][0], *specs["large"][2:]]
    fails(task.evaluate(ep, settle(Layout.of(Layout.stack(reordered, -250.0, 100.0) + small))),
          "the large stack is not in rainbow order from the bottom")
    shifted = Layout.stack(specs["large"], -250.0, 100.0)
    shifted[-1] = PlacedBlock(shifted[-1].spec, -250.0 + 16.0, 100.0, shifted[-1].z)
    n = len(specs["large"])
    fails(task.evaluate(ep, settle(Layout.of(shifted + small))), f"holds {n - 1} of {n} large cubes")


# --------------------------------------------------------------------------------------------- to_the_sky
def test_to_the_sky(settle):
    task, ep = episode("to_the_sky", 2)
    large = [b.spec for b in ep.layout.blocks if b.spec.size == "large"]
    small = [PlacedBlock(b.spec, b.x, b.y, 0.0, b.yaw) for b in ep.layout.blocks if b.spec.size == "small"]
    r = ok(task.evaluate(ep, settle(Layout.of(Layout.stack(large, -200.0, -60.0) + small))))
    assert r.details["height_mm"] == pytest.approx(len(large) * 38.0, abs=2.0)
    two = Layout.stack(large[:3], -200.0, -60.0) + Layout.stack(large[3:], 200.0, -60.0)
    r = fails(task.evaluate(ep, settle(Layout.of(two + small))), "the tallest stack holds 3 of 5 large cubes")
    assert r.score == pytest.approx(3 / 5, abs=0.01)
