"""The scene: blocks at rest where the layout says, stacks that stand, pool limits, determinism."""

import math

import numpy as np
import pytest

from rx200_learn.sim import BlockSpec, Layout, PlacedBlock
from rx200_learn.sim.params import COLOURS, default_block_catalog

CAT = default_block_catalog()


def test_blocks_start_where_the_layout_puts_them(world):
    layout = Layout.of([
        PlacedBlock(BlockSpec("cube", "large", "red"), 100, 200, yaw=0.4),
        PlacedBlock(BlockSpec("cube", "small", "green"), -150, 300, yaw=-0.2),
        PlacedBlock(BlockSpec("semicircle", colour="yellow"), -100, 50),
    ])
    world.reset(layout, seed=0)
    world.step(0.5)
    for s, b in zip(world.block_states(), layout.blocks, strict=True):
        assert np.linalg.norm(s.position - b.centre()) < 0.5
        assert abs(s.yaw - b.yaw) < 1e-3
        assert s.tilt < 1e-3


@pytest.mark.parametrize("size", ["small", "large"])
def test_a_stack_of_six_stands_for_ten_seconds(world, size):
    specs = [BlockSpec("cube", size, c) for c in COLOURS]
    layout = Layout.of(Layout.stack(specs, 0, 175, yaw=0.3))
    world.reset(layout, seed=0)
    world.step(10.0)
    for s, b in zip(world.block_states(), layout.blocks, strict=True):
        assert np.linalg.norm(s.position[:2] - [b.x, b.y]) < 0.5
        assert abs(s.position[2] - b.centre()[2]) < 0.5
        assert s.tilt < math.radians(0.5)


def test_the_pool_limit_is_explained(world):
    layout = Layout.of([PlacedBlock(BlockSpec("cylinder", colour="red"), -300 + 60 * i, 300) for i in range(3)])
    with pytest.raises(ValueError, match="only 2 bodies of kind cylinder"):
        world.reset(layout)


def test_unused_pool_bodies_do_not_collide_or_fall(world):
    world.reset(Layout(), seed=0)
    world.step(1.0)
    m = world.model
    assert np.all(m.geom_contype[np.concatenate(world._slot_geoms)] == 0)
    z = world.data.xpos[world._slot_bodies][:, 2]
    assert np.allclose(z, 0.5, atol=1e-6)  # parked at 500 mm, gravity-compensated


def test_same_seed_same_episode(world):
    layout = Layout.of([PlacedBlock(BlockSpec("cube", "large", "orange"), 150, 250, yaw=0.3)])

    def run():
        world.reset(layout, seed=5)
        world.set_joint_targets([0.4, 0.2, 0.3, 1.0, 0.0])
        world.step(0.7)
        return world.joint_positions(), world.render_observation(), world.render_depth(320, 180)

    a, b = run(), run()
    for x, y in zip(a, b, strict=True):
        assert np.array_equal(x, y)


def test_one_rgbd_render_gives_the_colour_and_depth_renders(world):
    """render_rgbd (the perceived state's frames) reads the depth of its colour pass: the same pixels and, with the
    same noise stream, the same uint16 depth as the two separate renders; noiseless depth too."""
    world.reset(Layout.of([PlacedBlock(BlockSpec("cube", "large", "red"), 100, 200),
                           PlacedBlock(BlockSpec("cube", "small", "blue"), -120, 260, yaw=0.3)]), seed=3)
    world.step(0.2)
    rgb, depth = world.render_rgbd(640, 360, rng=np.random.default_rng(7))
    np.testing.assert_array_equal(rgb, world.render_rgb(640, 360))
    np.testing.assert_array_equal(depth, world.render_depth(640, 360, rng=np.random.default_rng(7)))
    assert depth.dtype == np.uint16 and 0.9 < (depth > 0).mean() < 1.0  # dropouts, and returns everywhere else
    clean = world.render_depth(640, 360, noise=False)
    assert np.abs(depth.astype(int) - clean)[(depth > 0) & (clean > 0)].mean() > 0.1  # the noise is there


def test_composited_renders_follow_the_arm_and_each_episodes_camera_and_lights():
    """The static table and board are rendered once per episode: after the arm moves, and after a reset that moves
    the camera and changes the lights (domain randomisation), the composite equals one render of everything."""
    from rx200_learn.sim import SimConfig, SimWorld
    from rx200_learn.sim.world import Randomization

    w = SimWorld(SimConfig(randomization=Randomization(lighting=0.3, camera_position_mm=5, camera_rotation_deg=1,
                                                       board_tint=0.1)))
    try:
        w.render_rgbd(320, 180)  # before any reset nothing is placed yet: no background is kept from it
        w.step(0.1)
        np.testing.assert_array_equal(w.render_rgbd(320, 180)[0], w.render_rgb(320, 180))
        layout = Layout.of([PlacedBlock(BlockSpec("cube", "large", "green"), 60, 230)])
        images = []
        for seed in (1, 2):
            w.reset(layout, seed=seed)
            for q in (w.robot.sleep_pose, np.array([0.3, -0.2, 0.3, 0.6, 0.0])):
                w.set_joint_targets(q)
                w.step(1.0)
                rgb, _ = w.render_rgbd(320, 180)
                np.testing.assert_array_equal(rgb, w.render_rgb(320, 180))
            images.append(rgb)
        assert not np.array_equal(*images)  # the second episode's camera and lights differ
    finally:
        w.close()


def test_observation_images_draw_the_round_links_coarser_and_nothing_else():
    """The dataset camera's images draw cylinders and capsules with OBSERVATION_SLICES sides: they differ from the
    full-quality render of the same frustum only on a few arm-edge pixels, its composite equals its own plain
    render, and every other render (the perceived state's RGB-D frames) keeps MuJoCo's default quality."""
    from rx200_learn.sim import SimConfig, SimWorld

    w = SimWorld(SimConfig(obs_width=320, obs_height=180, obs_crop=False))
    try:
        layout = Layout.of([PlacedBlock(BlockSpec("cube", "large", "green"), 60, 230)])
        w.reset(layout, seed=0)
        w.set_joint_targets(np.array([0.3, -0.2, 0.3, 0.6, 0.0]))
        w.step(1.0)
        obs, full = w.render_observation().astype(int), w.render_rgb(320, 180).astype(int)
        differ = np.abs(obs - full).max(axis=-1) > 0
        assert 0 < differ.sum() < 0.01 * differ.size  # the coarse links are there, on edge pixels only
        np.testing.assert_array_equal(w.render_observation(), w.render_observation_cropped())
        np.testing.assert_array_equal(w.render_rgbd(320, 180)[0], full)
        assert (w.model.vis.quality.numslices, w.model.vis.quality.numstacks) == (28, 16)  # the model as it was
    finally:
        w.close()


def test_the_recorders_renderer_setting_gives_the_same_pixels_and_state():
    """rx200-record runs Mesa's llvmpipe without rasterizer threads (LP_NUM_THREADS=0, ``quiet()``); the observation
    images and the perceived object state of an episode's first steps equal those of the default thread count."""
    import os
    import subprocess
    import sys

    from rx200_learn.data.record import quiet

    probe = ("import hashlib, numpy as np; from rx200_learn.envs.rx200_env import RX200Env; "
             "env = RX200Env('pick_and_sort', level=1, obs_height=96, obs_width=128, obs_crop=True); "
             "obs, _ = env.reset(seed=3); h = hashlib.sha256(); "
             "[h.update(o['pixels']['overhead'].tobytes() + np.asarray(o['environment_state']).tobytes()) "
             " for o in (env.step(obs['agent_pos'] + [0.01 * i, 0, 0, 0, 0, 0])[0] for i in range(8))]; "
             "print(h.hexdigest())")
    digests = []
    for threads in ("0", None):
        env = {k: v for k, v in os.environ.items() if k != "LP_NUM_THREADS"}
        env["MUJOCO_GL"] = "egl"
        if threads is not None:
            env["LP_NUM_THREADS"] = threads
        out = subprocess.run([sys.executable, "-c", probe], env=env, capture_output=True, text=True, timeout=300)
        assert out.returncode == 0, out.stderr[-2000:]
        digests.append(out.stdout.split()[-1])
    assert digests[0] == digests[1]
    saved = os.environ.pop("LP_NUM_THREADS", None)
    try:
        quiet()
        assert os.environ["LP_NUM_THREADS"] == "0"
        os.environ["LP_NUM_THREADS"] = "2"
        quiet()
        assert os.environ["LP_NUM_THREADS"] == "2"  # a user's own setting is kept
    finally:
        os.environ.pop("LP_NUM_THREADS", None)
        if saved is not None:
            os.environ["LP_NUM_THREADS"] = saved
