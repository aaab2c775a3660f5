"""Block detection on rendered RGB-D frames: every colour and size, yaw, stacks, touching blocks, distractors,
the arm in view, an empty board and bad input."""

import math

import numpy as np
import pytest
import yaml

from rx200_learn.configio import config_path
from rx200_learn.errors import ConfigError
from rx200_learn.sim import BlockSpec, Layout, PlacedBlock, SimConfig, SimWorld
from rx200_learn.sim.params import COLOURS
from rx200_learn.vision.detection import detect_blocks, parse_detection_params, stack_heights


@pytest.fixture(scope="module")
def world():
    w = SimWorld(SimConfig(pool_large=20, pool_small=20))
    yield w
    w.close()


def _detect(world, layout, seed=0, q0=None):
    world.reset(layout, seed=seed, q0=q0)
    world.step(0.2)
    return detect_blocks(world.render_rgb(), world.render_depth(), world.camera_model(), world.board)


def _yaw_err(a, b):
    return abs((a - b + math.pi / 4) % (math.pi / 2) - math.pi / 4)


def _match(det, layout):
    """Pair each layout block with the nearest detection (mm)."""
    out = []
    for b in layout.blocks:
        if not det.blocks:
            out.append((b, None, np.inf))
            continue
        d = [np.hypot(x.position[0] - b.x, x.position[1] - b.y) for x in det.blocks]
        j = int(np.argmin(d))
        out.append((b, det.blocks[j], d[j]))
    return out


@pytest.mark.parametrize("size", ["large", "small"])
def test_every_colour_is_found_with_position_size_and_yaw(world, size):
    rng = np.random.default_rng(1 if size == "large" else 2)
    blocks = [PlacedBlock(BlockSpec("cube", size, c), -350 + 140 * i, y, yaw=rng.uniform(-0.78, 0.78))
              for i, c in enumerate(COLOURS) for y in (-100, 150, 400)]
    layout = Layout.of(blocks)
    det = _detect(world, layout)
    assert len(det.blocks) == len(blocks)
    edge = 38.0 if size == "large" else 25.0
    for b, found, dist in _match(det, layout):
        assert dist < 2.0, (b, found)
        assert found.colour == b.spec.colour and found.size == size
        assert abs(found.position[2] - edge) < 2.0
        assert found.level == 1
        assert _yaw_err(found.yaw, b.yaw) < math.radians(3)


def test_stacks_report_the_top_block_with_height_and_level(world):
    specs = [BlockSpec("cube", "small", c) for c in COLOURS]
    layout = Layout.of(Layout.stack(specs[:2], -200, 250) + Layout.stack(specs[:4], 0, 175)
                       + Layout.stack(specs, 250, 100))
    det = _detect(world, layout)
    tops = {2: (-200, 250, specs[1].colour), 4: (0, 175, specs[3].colour), 6: (250, 100, specs[5].colour)}
    for level, (x, y, colour) in tops.items():
        cand = [b for b in det.blocks if np.hypot(b.position[0] - x, b.position[1] - y) < 3]
        assert len(cand) == 1, (level, det.blocks)
        assert cand[0].colour == colour and cand[0].level == level
        assert abs(cand[0].height - 25 * level) < 2.0


def test_same_coloured_stacks_report_their_top_block(world):
    layout = Layout.of(Layout.stack([BlockSpec("cube", "large", "yellow"), BlockSpec("cube", "small", "yellow")],
                                    -200, 100) + Layout.stack([BlockSpec("cube", "large", "blue")] * 2, 150, 250))
    det = _detect(world, layout)
    assert len(det.blocks) == 2
    tops = sorted(det.blocks, key=lambda b: b.position[0])
    assert (tops[0].colour, tops[0].size, tops[0].level) == ("yellow", "small", 2)
    assert abs(tops[0].height - 63) < 2
    assert (tops[1].colour, tops[1].size, tops[1].level) == ("blue", "large", 2)


def test_touching_blocks_are_separated(world):
    layout = Layout.of([
        PlacedBlock(BlockSpec("cube", "large", "red"), 0, 250),
        PlacedBlock(BlockSpec("cube", "large", "blue"), 38, 250),
        PlacedBlock(BlockSpec("cube", "small", "green"), -200, 150),
        PlacedBlock(BlockSpec("cube", "small", "green"), -175, 150),
    ])
    det = _detect(world, layout)
    assert len(det.blocks) == 4
    for b, found, dist in _match(det, layout):
        assert dist < 3.0 and found.colour == b.spec.colour


def test_distractors_are_never_reported_as_cubes(world):
    layout = Layout.of([PlacedBlock(BlockSpec(kind, colour=c), -250 + 120 * i, 200, yaw=0.3 * i)
                        for i, (kind, c) in enumerate([("arch", "yellow"), ("semicircle", "green"),
                                                       ("cylinder", "violet"), ("arch", "red"),
                                                       ("cylinder", "blue")])])
    det = _detect(world, layout)
    assert det.blocks == []
    assert len(det.rejected) >= 5


def test_the_arm_in_view_gives_no_false_positives(world):
    layout = Layout.of([PlacedBlock(BlockSpec("cube", "large", "orange"), 150, 250)])
    det = _detect(world, layout, q0=np.array([0.3, 0.4, 0.2, 1.0, 0.0]))  # arm reaching over the board
    assert len(det.blocks) == 1 and det.blocks[0].colour == "orange"


def test_an_empty_board_gives_nothing(world):
    det = _detect(world, Layout())
    assert det.blocks == []


def test_bad_input_is_explained(world):
    world.reset(Layout())
    rgb, depth, cam = world.render_rgb(), world.render_depth(), world.camera_model()
    with pytest.raises(ValueError, match="uint8"):
        detect_blocks(rgb.astype(float), depth, cam, world.board)
    with pytest.raises(ValueError, match="aligned"):
        detect_blocks(rgb, depth[:100], cam, world.board)
    with pytest.raises(ValueError, match="at_resolution"):
        detect_blocks(rgb, depth, cam.at_resolution(320, 180), world.board)


def test_malformed_detection_config(tmp_path):
    data = yaml.safe_load(config_path("vision/detection.yaml").read_text())
    data["hsv_thresholds"]["red"]["min"] = [190, 0, 0]
    with pytest.raises(ConfigError, match=r"hsv_thresholds.red.min"):
        parse_detection_params(data, tmp_path / "d.yaml")
    data = yaml.safe_load(config_path("vision/detection.yaml").read_text())
    data["median_filter"] = 4
    with pytest.raises(ConfigError, match="odd"):
        parse_detection_params(data, tmp_path / "d.yaml")


def test_stack_heights():
    h = stack_heights((25.0, 38.0), 80)
    np.testing.assert_allclose(h, [25, 38, 50, 63, 75, 76])
