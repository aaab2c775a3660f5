"""The simulated calibration checkerboard: seeded views through the overhead camera in which the whole 9x6
inner-corner pattern is found where the pinhole model puts it, at the promised distances and tilts."""

import math

import numpy as np
import pytest

from rx200_learn.sim.checkerboard import Checkerboard, CheckerboardScene, render_checkerboard_views
from rx200_learn.vision.calibration import find_checkerboard
from rx200_learn.vision.camera import load_camera


def test_checkerboard_geometry_and_texture():
    b = Checkerboard()
    assert b.pattern == (9, 6) and b.size_mm == (300.0, 225.0)
    corners = b.inner_corners()
    assert corners.shape == (54, 3)
    np.testing.assert_allclose(corners.mean(0), 0.0, atol=1e-9)
    np.testing.assert_allclose(corners[1] - corners[0], [25, 0, 0])
    np.testing.assert_allclose(corners[9] - corners[0], [0, 25, 0])
    tex = b.texture()
    assert tex.shape == (900, 1200, 3) and tex.dtype == np.uint8 and set(np.unique(tex)) == {0, 255}
    assert np.all(tex[:100] == 255) and np.all(tex[:, -100:] == 255)  # white margin
    assert tex[150, 150, 0] == 0 and tex[150, 250, 0] == 255  # squares of 100 texels
    with pytest.raises(ValueError, match="3 x 3"):
        Checkerboard(squares=(2, 7))


def test_views_are_seeded_and_show_every_corner_where_the_camera_model_says():
    views = render_checkerboard_views(5, np.random.default_rng(3))
    again = render_checkerboard_views(5, np.random.default_rng(3))
    assert all(np.array_equal(a, b) for a, b in zip(views, again, strict=True))
    assert not np.array_equal(views[0], render_checkerboard_views(1, np.random.default_rng(4))[0])
    rng = np.random.default_rng(3)
    with CheckerboardScene() as scene:
        poses = [scene.sample_pose(rng) for _ in range(5)]
        for img, pose in zip(views, poses, strict=True):
            assert img.shape == (720, 1280, 3) and img.dtype == np.uint8
            assert np.array_equal(img, scene.render(pose))
            found = find_checkerboard(img, (9, 6))
            assert found is not None and found.shape == (54, 2)
            truth = scene.corners_px(pose)
            gap = np.linalg.norm(found[:, None] - truth[None], axis=2).min(axis=1)  # order-free match
            assert np.max(gap) < 0.5, np.max(gap)


def test_sampled_poses_keep_the_board_in_view_at_the_promised_distances_and_tilts():
    rng = np.random.default_rng(0)
    with CheckerboardScene(width=640, height=360) as scene:
        cam = scene.camera
        assert (cam.intrinsics.width, cam.intrinsics.height) == (640, 360)
        axis = cam.camera_to_world[:3, 2]
        depths, tilts = [], []
        for _ in range(300):
            T = scene.sample_pose(rng)
            assert scene.visible(T)
            depths.append((T[:3, 3] - cam.position) @ axis)
            tilts.append(math.degrees(math.acos(np.clip(-T[:3, 2] @ axis, -1, 1))))
        assert 400 <= min(depths) < 500 and 900 < max(depths) <= 1000
        assert max(tilts) <= 45 + 1e-9 and max(tilts) > 35
        img = scene.render(T)
        assert img.shape == (360, 640, 3) and find_checkerboard(img, (9, 6)) is not None
    assert load_camera().intrinsics.width == 1280  # the shared camera is untouched
    with pytest.raises(ValueError, match="n must be"):
        render_checkerboard_views(-1, rng)
