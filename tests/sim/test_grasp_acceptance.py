"""The gripper holds blocks by friction alone: pick a cube, carry it through the fastest move the joint limits
allow, place it. Acceptance: slip under 1 mm while carried in >= 99 of 100 randomised trials per size
(position on the board and yaw +-45 deg randomised). The picks read the true block pose (an oracle): this
tests the physics, not perception."""

import numpy as np
import pytest

from rx200_learn.sim.pick_place import random_trials


@pytest.mark.parametrize("size", ["small", "large"])
def test_pick_carry_place_quick(world, size):
    results = random_trials(world, size, 8, seed=7)
    assert all(r.grasped for r in results)
    assert all(r.slip_mm < 1.0 for r in results), [round(r.slip_mm, 3) for r in results]
    assert all(r.upright and r.place_error_mm < 5.0 for r in results)


@pytest.mark.slow
@pytest.mark.parametrize("size", ["small", "large"])
def test_slip_under_1mm_in_99_of_100_trials(world, size):
    results = random_trials(world, size, 100, seed=2024)
    slips = np.array([r.slip_mm for r in results])
    assert all(r.grasped for r in results)
    assert (slips < 1.0).sum() >= 99, np.sort(slips)[-5:]
    assert sum(r.upright for r in results) >= 99
    assert np.median([r.place_error_mm for r in results]) < 2.0
    # the carry really is the fastest move: at the joint limits, typically well under 1.5 s
    assert np.median([r.carry_time for r in results]) < 1.5
