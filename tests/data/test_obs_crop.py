"""Centre-cropped observations (4:3 images such as 240x320 from the 16:9 camera)."""

import dataclasses

import gymnasium as gym
import numpy as np
import pytest

import rx200_learn  # noqa: F401
from rx200_learn.envs.registration import env_id
from rx200_learn.sim.world import SimConfig, SimWorld
from rx200_learn.vision.camera import load_camera


def test_intrinsics_of_a_centre_crop_match_the_scaled_camera():
    k = load_camera().intrinsics
    crop, render_w, render_h, x0, y0 = k.centre_cropped(320, 240)
    full = k.scaled(render_w, 240)
    assert (render_w, render_h, x0, y0) == (427, 240, 53, 0)
    assert (crop.width, crop.height, crop.fx, crop.fy, crop.cy) == (320, 240, full.fx, full.fy, full.cy)
    assert crop.cx == pytest.approx(full.cx - 53)
    # 96 rows have no exact 16:9 width: the next exact size (176x99) is rendered and cropped in both directions
    crop, render_w, render_h, x0, y0 = k.centre_cropped(128, 96)
    full = k.scaled(176, 99)
    assert (render_w, render_h, x0, y0) == (176, 99, 24, 1)
    assert (crop.cx, crop.cy, crop.fx) == (pytest.approx(full.cx - 24), pytest.approx(full.cy - 1), full.fx)
    with pytest.raises(ValueError, match="centre crop needs width"):
        k.centre_cropped(500, 240)


@pytest.mark.parametrize("width, height", [(320, 240), (128, 96)])
def test_cropped_observation_is_the_centre_of_the_aspect_correct_render(width, height):
    """The crop's own frustum rendered at the crop's size gives the centre crop of the 16:9 render: the same pixels
    but for a few on object edges (rasterised from a frustum computed another way), and leaves the camera as it was."""
    from rx200_learn.tasks.registry import make_task

    w = SimWorld(SimConfig(obs_width=width, obs_height=height, obs_crop=True))
    try:
        w.reset(make_task("pick_and_sort", 1).sample_episode(np.random.default_rng(0)).layout, seed=0)
        full = w.render_rgb()
        img = w.render_observation()
        assert img.shape == (height, width, 3) and img.flags["C_CONTIGUOUS"]
        ref = w.render_observation_cropped()
        diff = np.abs(img.astype(int) - ref).max(axis=-1)
        assert (diff > 0).mean() < 0.01 and (diff > 8).mean() < 1e-3, f"{(diff > 0).sum()} pixels differ"
        assert np.abs(np.roll(img, 1, axis=1).astype(int) - ref).mean() > 20 * np.abs(img.astype(int) - ref).mean()
        np.testing.assert_array_equal(w.render_rgb(), full)  # the 1280x720 stream is unchanged
        assert (w.model.cam_resolution[w._cam_id] == (1280, 720)).all()
    finally:
        w.close()
    w = SimWorld(SimConfig(obs_width=320, obs_height=240, obs_crop=True))
    try:
        from rx200_learn.sim.layout import Layout

        w.reset(Layout(), seed=0)
        depth = w.render_observation_depth()
        assert depth.shape == (240, 320)
        clean = w.render_observation_depth  # noiseless: the direct render against the 16:9 render cropped
        w.config = dataclasses.replace(w.config, depth_noise=False)
        crop_ref = w._depth(427, 240, noise=False, rng=None, coarse=True)[:, 53:373].astype(int)
        assert (np.abs(clean().astype(int) - crop_ref) > 1).mean() < 1e-3
        # a world point lands on the same pixel through the crop's intrinsics as through the full render's, shifted
        cam = w.camera_model()
        p = np.array([[100.0, 250.0, 0.0]])
        from dataclasses import replace

        uv_crop, _ = replace(cam, intrinsics=w.observation_intrinsics()).project(p)
        uv_full, _ = cam.at_resolution(427, 240).project(p)
        np.testing.assert_allclose(uv_crop[0], uv_full[0] - [53, 0])
    finally:
        w.close()


def test_env_crop_flag_and_the_strict_default():
    env = gym.make(env_id("click_to_grab"), obs_width=320, obs_height=240, obs_crop=True, include_depth=True)
    try:
        obs, _ = env.reset(seed=0)
        assert obs["pixels"]["overhead"].shape == (240, 320, 3)
        assert obs["depth"]["overhead"].shape == (240, 320, 1)
        assert env.observation_space.contains(obs)
    finally:
        env.close()
    with pytest.raises(ValueError, match="aspect ratio"):
        SimWorld(SimConfig(obs_width=320, obs_height=240))
