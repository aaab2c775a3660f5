"""Per-frame corrections against the board (rx200_learn.vision.frame_correction) on synthetic frames of the
default camera: a depth map of the board's plane with a known range scale error and offset is put back on the
plane, a frame with known channel gains is white-balanced back to the board's colour, and exact frames come back
untouched (the same object)."""

import numpy as np
import pytest

from rx200_learn.vision.board import load_board
from rx200_learn.vision.camera import load_camera
from rx200_learn.vision.detection import _depth_noise
from rx200_learn.vision.frame_correction import (
    board_colour_gains,
    correct_colour,
    correct_depth,
    fit_board_depth,
    normalise_colour,
    normalised_grid,
)


@pytest.fixture(scope="module")
def scene():
    """The camera at 640x360, the board, and per pixel: the depth of the plane z = 0 (mm along the optical axis),
    whether the ray meets the board, and the depth of a cube top 38 mm up where one stands."""
    cam = load_camera().at_resolution(640, 360)
    board = load_board()
    k = cam.intrinsics
    u, v = np.meshgrid(np.arange(k.width, dtype=float), np.arange(k.height, dtype=float))
    xy = cam.normalised(np.stack([u, v], -1))
    T = cam.camera_to_world
    rays = np.stack([xy[..., 0], xy[..., 1], np.ones_like(u)], -1) @ T[:3, :3].T
    origin = T[:3, 3]
    d_plane = -origin[2] / rays[..., 2]
    px, py = origin[0] + d_plane * rays[..., 0], origin[1] + d_plane * rays[..., 1]
    on_board = board.contains(px, py)
    # cubes: 40 mm squares on a 150 mm grid, tops at 38 mm (depth where the ray meets z = 38 over the square)
    d_top = (38.0 - origin[2]) / rays[..., 2]
    tx, ty = origin[0] + d_top * rays[..., 0], origin[1] + d_top * rays[..., 1]
    cube = on_board & (np.abs((tx + 75) % 150 - 75) < 20) & (np.abs((ty + 75) % 150 - 75) < 20)
    truth = np.where(cube, d_top, d_plane)
    return cam, board, truth, on_board, cube, d_plane


def _measured(truth, on_board, scale=1.0, offset=0.0, sigma=0.0, seed=0):
    rng = np.random.default_rng(seed)
    d = truth * scale + offset + sigma * rng.standard_normal(truth.shape)
    d = np.rint(np.where(on_board, d, 0.0))
    return np.clip(d, 0, 65535).astype(np.uint16)


def test_a_known_depth_scale_error_and_offset_are_removed(scene):
    cam, board, truth, on_board, cube, _ = scene
    depth = _measured(truth, on_board, scale=1.003, offset=2.0, sigma=2.5)
    corr = fit_board_depth(depth, cam, board)
    assert corr is not None
    assert corr.max_change_mm > 4.0  # (the board spans ~140 mm of depth: scale and offset trade off; their sum
    # at the board's depths is what is fitted, checked below)
    out = correct_depth(depth, cam, board)
    assert out.dtype == np.float32
    err = out - truth
    # the plane and the cube tops (not in the fit: they stand 38 mm up) are both back within a fraction of a mm
    assert abs(float(np.mean(err[on_board & ~cube]))) < 0.2
    assert abs(float(np.mean(err[cube]))) < 0.3
    before = depth.astype(float) - truth
    assert abs(float(np.mean(before[cube]))) > 4.0  # 0.3 % of ~1 m + 2 mm: the error that was there
    assert np.all(out[depth == 0] == 0)  # no return stays no return


def test_a_tilted_calibration_plane_is_removed(scene):
    """A camera pose a little tilted (the tags' print and placement errors) leaves the board's depth off by a plane
    in the normalised image coordinates: after the correction the board and the cube tops are back."""
    cam, board, truth, on_board, cube, _ = scene
    x, y = normalised_grid(cam, truth.shape)
    tilted = truth + 3.0 + 14.0 * x - 9.0 * y  # ~6-10 mm at the board's far edges
    depth = _measured(tilted, on_board, sigma=2.5)
    corr = fit_board_depth(depth, cam, board)
    assert corr is not None and corr.max_change_mm > 5.0
    err = correct_depth(depth, cam, board) - truth
    assert abs(float(np.mean(err[on_board & ~cube]))) < 0.2
    assert abs(float(np.mean(err[cube]))) < 0.3
    assert np.abs(err[on_board & ~cube]).mean() < 2.5  # no tilt left: the mean absolute error is the noise's


def test_an_exact_depth_comes_back_untouched(scene):
    cam, board, truth, on_board, _, _ = scene
    depth = _measured(truth, on_board)
    assert correct_depth(depth, cam, board) is depth


def test_no_board_in_view_gives_no_depth_correction(scene):
    cam, board, truth, on_board, _, _ = scene
    depth = _measured(truth - 100.0, on_board)  # everything 100 mm off the plane: nothing to fit
    assert fit_board_depth(depth, cam, board) is None
    assert correct_depth(depth, cam, board) is depth


def _frame(scene, gains=(1.0, 1.0, 1.0)):
    """The board in its own colour at 80 % brightness, dark grid lines, saturated cubes, times channel gains."""
    cam, board, truth, on_board, cube, _ = scene
    img = np.zeros(truth.shape + (3,))
    img[on_board] = np.asarray(board.colour) * 0.8 * 255
    img[::25, :] = 0.35 * 255  # grid lines: dark, left out of the white balance
    img[cube] = (200.0, 40.0, 50.0)
    img = np.clip(np.rint(img * np.asarray(gains)), 0, 255).astype(np.uint8)
    return img, _measured(truth, on_board)


def test_a_frame_with_known_channel_gains_is_white_balanced_back(scene):
    cam, board = scene[0], scene[1]
    clean, depth = _frame(scene)
    gains = (1.06, 0.97, 0.91)
    drifted, _ = _frame(scene, gains)
    est = board_colour_gains(drifted, depth, cam, board)
    assert est is not None
    # the gains undo the drift up to one common factor (the mean brightness is kept)
    ratio = est * np.asarray(gains)
    np.testing.assert_allclose(ratio / ratio.mean(), 1.0, atol=0.01)
    out = correct_colour(drifted, depth, cam, board)
    board_px = scene[3] & ~scene[4]
    board_px[::25, :] = False
    restored = out[board_px].astype(float).mean(0)
    target = clean[board_px].astype(float).mean(0)
    np.testing.assert_allclose(restored / restored.mean(), target / target.mean(), atol=0.01)
    # the cube's hue is back too: its channel ratios within 3 %
    cube_out, cube_clean = out[scene[4]].astype(float).mean(0), clean[scene[4]].astype(float).mean(0)
    np.testing.assert_allclose(cube_out / cube_out[0], cube_clean / cube_clean[0], atol=0.03)


def test_a_balanced_frame_comes_back_untouched(scene):
    cam, board = scene[0], scene[1]
    clean, depth = _frame(scene)
    assert correct_colour(clean, depth, cam, board) is clean


def test_normalise_colour_multiplies_each_channel_and_clips():
    img = np.array([[[100, 100, 100], [250, 10, 0]]], np.uint8)
    out = normalise_colour(img, (1.1, 0.5, 2.0))
    assert out.dtype == np.uint8
    np.testing.assert_array_equal(out, [[[110, 50, 200], [255, 5, 0]]])


def test_depth_noise_is_estimated_on_a_sloped_plane():
    rng = np.random.default_rng(3)
    v, u = np.mgrid[0:60, 0:80].astype(float)
    plane = 900.0 + 0.8 * u + 0.3 * v  # slope: second differences cancel it
    valid = np.ones(plane.shape, bool)
    for sigma, low in ((1.5, 1.0), (2.0, 0.98), (3.5, 0.85)):  # strong noise reads low (the edge cut trims it)
        d = plane + sigma * rng.standard_normal(plane.shape)
        assert _depth_noise(d, valid) == pytest.approx(sigma * low, rel=0.05)
    assert _depth_noise(plane, valid) == pytest.approx(0.0, abs=1e-9)
    valid[:, ::2] = False  # no three valid pixels in a row
    assert _depth_noise(plane, valid) == 0.0
