import pytest

from rx200_learn.sim import SimWorld
from rx200_learn.tasks import observe_world


@pytest.fixture(scope="module")
def world():
    w = SimWorld()
    yield w
    w.close()


@pytest.fixture(scope="module")
def settle(world):
    """settle(layout, seconds=0.5) -> the WorldState after resetting the world to the layout and stepping."""

    def run(layout, seconds=0.5, seed=0):
        world.reset(layout, seed)
        world.step(seconds)
        return observe_world(world)

    return run
