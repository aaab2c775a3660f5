"""HeightMap: what stands where on the board, from one depth frame (distractors included)."""

import pytest

from rx200_learn.sim import BlockSpec, Layout, PlacedBlock, SimWorld
from rx200_learn.vision.reconstruction import HeightMap


@pytest.fixture(scope="module")
def scene():
    w = SimWorld()
    w.reset(Layout.of([PlacedBlock(BlockSpec("cube", "large", "red"), 150, 250, yaw=0.4),
                       PlacedBlock(BlockSpec("cylinder", "large", "blue"), -150, 300),
                       PlacedBlock(BlockSpec("cube", "small", "green"), 150, 250, 38.0)]), seed=0)
    hm = HeightMap.from_depth(w.render_depth(), w.camera_model(), w.board.x_range, w.board.y_range)
    yield w, hm
    w.close()


def test_heights_of_a_stack_a_distractor_and_the_bare_board(scene):
    w, hm = scene
    assert hm.max_in_disc(150, 250, 15) == pytest.approx(63.0, abs=5.0)  # small on large: 38 + 25 mm
    cyl_top = BlockSpec("cylinder", "large", "blue").dimensions(w.catalog)[2]
    assert hm.max_in_disc(-150, 300, 10) == pytest.approx(cyl_top, abs=5.0)
    assert hm.max_in_disc(0, 400, 30) < 6.0  # bare board: depth noise only


def test_nearest_and_exclusion(scene):
    _, hm = scene
    d = hm.nearest(-150 + 60, 300, 80)  # 60 mm right of the cylinder's axis
    r = BlockSpec("cylinder", "large", "blue").dimensions(scene[0].catalog)[0] / 2
    assert d == pytest.approx(60 - r, abs=6.0)
    assert hm.nearest(0, 400, 40) == 40.0  # nothing within 40 mm
    assert hm.nearest(150, 250, 20, exclude=(150, 250, 40)) == 20.0  # the cube itself ignored
    assert hm.cleared((100, 200), (200, 300)).max_in_disc(150, 250, 15) == 0.0
