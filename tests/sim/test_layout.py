"""Layouts are data and are validated: on the board, no interpenetration, raised blocks rest on others."""

import math

import pytest

from rx200_learn.sim import BlockSpec, Layout, LayoutError, PlacedBlock

LARGE, SMALL = BlockSpec("cube", "large", "red"), BlockSpec("cube", "small", "blue")


def test_valid_layouts_pass():
    blocks = Layout.stack([LARGE, SMALL, SMALL], 0, 175) + [
        PlacedBlock(LARGE, 100, 200, yaw=0.7),
        PlacedBlock(LARGE, 150, 200),
        PlacedBlock(LARGE, -300, 400),
        PlacedBlock(LARGE, -262, 400),  # touching its neighbour's face is fine
        PlacedBlock(BlockSpec("arch", colour="green"), -200, 100),
        PlacedBlock(BlockSpec("cylinder", colour="violet"), 300, 300),
    ]
    assert Layout.of(blocks).validate() is not None


@pytest.mark.parametrize("blocks, message", [
    ([PlacedBlock(LARGE, 490, 200)], "not fully on the board"),
    ([PlacedBlock(LARGE, 0, -180)], "not fully on the board"),
    ([PlacedBlock(LARGE, 0, 200), PlacedBlock(LARGE, 20, 210)], "interpenetrate"),
    ([PlacedBlock(LARGE, 0, 200), PlacedBlock(SMALL, 0, 200, z=20)], "interpenetrate"),
    ([PlacedBlock(LARGE, 0, 200, z=38)], "does not rest"),
    ([PlacedBlock(LARGE, 0, 200), PlacedBlock(SMALL, 40, 200, z=38)], "does not rest"),
    ([PlacedBlock(LARGE, 0, 200, z=-5)], "below the board"),
    ([PlacedBlock(LARGE, math.nan, 200)], "finite"),
])
def test_invalid_layouts_say_what_is_wrong(blocks, message):
    with pytest.raises(LayoutError, match=message):
        Layout.of(blocks).validate()


def test_rotated_blocks_use_their_real_footprint():
    # 45 deg yaw makes a 38 mm cube 53.7 mm wide: two of them 50 mm apart touch corner to corner... and overlap
    a, b = PlacedBlock(LARGE, 0, 200, yaw=math.pi / 4), PlacedBlock(LARGE, 50, 200, yaw=math.pi / 4)
    with pytest.raises(LayoutError, match="interpenetrate"):
        Layout.of([a, b]).validate()
    Layout.of([a, PlacedBlock(LARGE, 55, 200, yaw=math.pi / 4)]).validate()


@pytest.mark.parametrize("kwargs, message", [
    ({"kind": "pyramid"}, "unknown block kind"),
    ({"size": "huge"}, "unknown cube size"),
    ({"colour": "pink"}, "unknown colour"),
])
def test_unknown_blocks_are_rejected(kwargs, message):
    with pytest.raises(LayoutError, match=message):
        BlockSpec(**kwargs)
