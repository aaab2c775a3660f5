"""The realism profile of the simulated camera: each effect seeded and deterministic and moving frame statistics
the expected way; the lens round-trips through the calibration; off is the ideal camera, bit for bit."""

import dataclasses

import cv2
import numpy as np
import pytest

from rx200_learn.sim import BlockSpec, Layout, PlacedBlock, SimConfig, SimWorld
from rx200_learn.sim.camera_realism import (
    EpisodeDraw,
    RealismProfile,
    SetupDraw,
    degrade_colour,
    degrade_depth,
    lens_maps,
    motion_blur,
    warp_colour,
    warp_depth,
)
from rx200_learn.vision.board import load_board
from rx200_learn.vision.calibration import calibrate_intrinsics
from rx200_learn.vision.camera import CameraModel, Intrinsics, apply_distortion, load_camera

K720 = load_camera().intrinsics
QUIET = RealismProfile(exposure_sigma=0, exposure_jitter=0, white_balance_sigma=0, read_noise_dn=0,
                       shot_noise_gain=0, vignetting=0, jpeg_quality=100)


def _grey(value=128, shape=(180, 320)):
    return np.full((*shape, 3), value, np.uint8)


# ------------------------------------------------------------------------------------------------ colour

def test_colour_effects_are_seeded():
    p = RealismProfile()
    img = _grey()
    draw = p.draw_episode(np.random.default_rng(3))
    a = degrade_colour(img, p, draw, np.random.default_rng(5))
    b = degrade_colour(img, p, draw, np.random.default_rng(5))
    c = degrade_colour(img, p, draw, np.random.default_rng(6))
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)
    assert draw == p.draw_episode(np.random.default_rng(3))


def test_sensor_noise_raises_the_variance_of_a_flat_patch():
    img = _grey()
    clean = degrade_colour(img, QUIET, EpisodeDraw(), np.random.default_rng(0))
    assert clean.std() == 0
    noisy = degrade_colour(img, dataclasses.replace(QUIET, read_noise_dn=1.5, shot_noise_gain=0.04), EpisodeDraw(),
                           np.random.default_rng(0)).astype(float)
    expected = np.sqrt(1.5 ** 2 + 0.04 * 128)  # the Poisson-Gaussian sigma at mid-grey
    assert abs(noisy.std() - expected) < 0.15 * expected
    assert abs(noisy.mean() - 128) < 0.2


def test_vignetting_darkens_the_corners_not_the_centre():
    k = K720.scaled(320, 180)
    maps = lens_maps(k, QUIET)
    out = degrade_colour(_grey(200), dataclasses.replace(QUIET, vignetting=0.15), EpisodeDraw(),
                         np.random.default_rng(0), maps.radius2).astype(float)
    centre = out[85:95, 155:165].mean()
    corners = np.mean([out[:5, :5].mean(), out[:5, -5:].mean(), out[-5:, :5].mean(), out[-5:, -5:].mean()])
    assert centre > 198
    assert corners < 0.9 * centre


def test_exposure_and_white_balance_scale_the_channels():
    p = dataclasses.replace(QUIET)
    out = degrade_colour(_grey(100), p, EpisodeDraw(1.1, (1.0, 0.9, 1.2)), np.random.default_rng(0))
    assert out[0, 0].tolist() == [110, 99, 132]
    draws = [RealismProfile().draw_episode(np.random.default_rng(s)) for s in range(200)]
    gains = np.log([d.exposure for d in draws])
    assert abs(gains.std() - 0.08) < 0.02


def test_jpeg_round_trip_smooths_noise_and_keeps_the_mean():
    noisy = np.random.default_rng(0).integers(0, 256, (180, 320, 3)).astype(np.uint8)
    out = degrade_colour(noisy, dataclasses.replace(QUIET, jpeg_quality=50), EpisodeDraw(), np.random.default_rng(0))
    assert out.std() < noisy.std()
    assert abs(float(out.mean()) - float(noisy.mean())) < 3


# ------------------------------------------------------------------------------------------------- depth

def _step_depth():
    z = np.full((120, 160), 1000.0)
    z[:, 80:] = 950.0  # a 50 mm step: a depth edge along column 80
    return z


def test_depth_effects_are_seeded():
    p = RealismProfile()
    z = _step_depth()
    a = degrade_depth(z, p, np.random.default_rng(1))
    assert np.array_equal(a, degrade_depth(z, p, np.random.default_rng(1)))
    assert not np.array_equal(a, degrade_depth(z, p, np.random.default_rng(2)))
    assert a.dtype == np.uint16


def test_depth_noise_grows_with_range_and_darkness_and_the_scale_is_off():
    p = dataclasses.replace(RealismProfile(), random_hole_rate=0.0, dark_hole_rate=0.0)
    rng = np.random.default_rng(0)
    near = degrade_depth(np.full((200, 200), 500.0), p, rng).astype(float)
    far = degrade_depth(np.full((200, 200), 2000.0), p, rng).astype(float)
    dark = degrade_depth(np.full((200, 200), 500.0), p, rng, np.zeros((200, 200), np.uint8)).astype(float)
    assert abs(near.std() - 2.5 * 0.5) < 0.3
    assert abs(far.std() - 2.5 * 2.0) < 0.4
    assert dark.std() > 2 * near.std()
    assert abs(far.mean() - 2000 * 1.003) < 0.5  # the range scale error


def test_holes_and_flying_pixels_at_depth_edges():
    p = dataclasses.replace(RealismProfile(), random_hole_rate=0.0, depth_noise_at_1m=0.0)
    d = degrade_depth(_step_depth(), p, np.random.default_rng(0)).astype(float)
    edge, flat = d[:, 79:81], np.concatenate([d[:, :70], d[:, 90:]], 1)
    assert (flat == 0).mean() == 0
    assert 0.2 < (edge == 0).mean() < 0.4  # edge_hole_rate 0.3
    between = (edge > 955) & (edge < 1000)  # flying pixels: mixed returns between the two surfaces
    assert between.mean() > 0.15


def test_dark_and_specular_pixels_drop_out():
    p = dataclasses.replace(RealismProfile(), random_hole_rate=0.0)
    value = np.full((100, 100), 128, np.uint8)
    value[:50, :50] = 5  # black
    value[50:, 50:] = 255  # a specular highlight
    d = degrade_depth(np.full((100, 100), 800.0), p, np.random.default_rng(0), value)
    assert 0.4 < (d[:50, :50] == 0).mean() < 0.6
    assert 0.2 < (d[50:, 50:] == 0).mean() < 0.4
    assert (d[:50, 50:] == 0).mean() == 0


def test_depth_is_misaligned_by_a_fraction_of_a_pixel():
    k = Intrinsics(1280, 720, 900.0, 900.0, 639.5, 359.5)
    p = dataclasses.replace(RealismProfile(), k1=0, k2=0, p1=0, p2=0, k3=0, depth_offset_px=(0.6, 0.0))
    maps = lens_maps(k, p)
    assert np.allclose(maps.colour_x[100, 100:110], np.arange(100, 110), atol=1e-4)
    assert np.allclose(maps.depth_x - maps.colour_x, 0.6, atol=1e-4)
    z = np.tile(np.arange(1280, dtype=float), (720, 1))
    zw = warp_depth(z, maps)
    assert np.allclose(zw[:, 10:-10] - z[:, 10:-10], 0.6, atol=0.02)  # a smooth surface: interpolated
    step = np.where(np.arange(1280) < 640, 1000.0, 900.0)[None].repeat(720, 0)
    moved = warp_depth(step, maps)
    assert moved[0, 639] == 900.0 and moved[0, 638] == 1000.0  # an edge: moved by the offset...
    assert set(np.unique(moved)) == {900.0, 1000.0}  # ...not mixed


# -------------------------------------------------------------------------------------------------- lens

def test_distortion_moves_a_point_by_the_predicted_amount():
    k = K720.scaled(640, 360)
    p = RealismProfile()
    maps = lens_maps(k, p)
    r = maps.render
    # a bright dot in the pinhole render at normalised (0.35, -0.2)
    xy = np.array([0.35, -0.2])
    img = np.zeros((k.height, k.width, 3), np.uint8)
    u0, v0 = xy[0] * r.fx + r.cx, xy[1] * r.fy + r.cy
    cv2.circle(img, (int(round(u0 * 16)), int(round(v0 * 16))), 3 * 16, (255, 255, 255), -1, cv2.LINE_AA, 4)
    out = warp_colour(img, maps)[..., 0].astype(float)
    ys, xs = np.nonzero(out > 0)
    w = out[ys, xs]
    found = np.array([np.sum(xs * w), np.sum(ys * w)]) / w.sum()
    xd = apply_distortion(xy, p.distortion)
    predicted = np.array([xd[0] * k.fx + k.cx, xd[1] * k.fy + k.cy])
    pinhole = np.array([xy[0] * k.fx + k.cx, xy[1] * k.fy + k.cy])
    assert np.linalg.norm(predicted - pinhole) > 2.0  # the lens moves it visibly
    assert np.linalg.norm(found - predicted) < 0.15


def test_camera_model_round_trips_through_the_lens():
    cam = load_camera()
    lens = CameraModel(cam.intrinsics, cam.world_to_camera, RealismProfile().distortion)
    pts = np.array([[-400.0, -125.0, 0.0], [400.0, 375.0, 38.0], [0.0, 175.0, 100.0]])
    uv, z = lens.project(pts)
    uv_cv, _ = cv2.projectPoints(pts @ cam.world_to_camera[:3, :3].T + cam.world_to_camera[:3, 3], np.zeros(3),
                                 np.zeros(3), cam.intrinsics.K, np.array(lens.distortion))
    assert np.allclose(uv, uv_cv.reshape(-1, 2), atol=1e-6)
    assert np.allclose(lens.backproject(uv, z), pts, atol=1e-6)
    assert not np.allclose(uv, cam.project(pts)[0], atol=1.0)
    assert not cam.has_distortion and lens.has_distortion


def test_distortion_round_trips_through_the_calibration():
    """Distort checkerboard corners with the profile's coefficients, calibrate, undistort: back to the pinhole."""
    from rx200_learn.sim.checkerboard import CheckerboardScene

    p = RealismProfile()
    rng = np.random.default_rng(0)
    with CheckerboardScene(realism=p, rng=rng) as scene:
        poses = [scene.sample_pose(rng) for _ in range(12)]
        views = [scene.render(T) for T in poses]
        true_cam = scene.camera
    ic = calibrate_intrinsics(views)
    assert ic.rms_px < 0.3
    est = CameraModel(ic.intrinsics, true_cam.world_to_camera, tuple(ic.distortion))
    # over the image, the estimated lens undistorts pixels to the rays the true one does (in pinhole pixels)
    u, v = np.meshgrid(np.linspace(20, 1260, 15), np.linspace(20, 700, 9))
    uv = np.stack([u.ravel(), v.ravel()], -1)
    k, ke = true_cam.intrinsics, ic.intrinsics
    true_px = true_cam.normalised(uv) * [k.fx, k.fy] + [k.cx, k.cy]
    est_px = est.normalised(uv) * [ke.fx, ke.fy] + [ke.cx, ke.cy]
    gap_px = np.linalg.norm(true_px - est_px, axis=1)
    assert gap_px.max() < 2.0  # the far corners: outside most views' boards, extrapolated
    assert np.median(gap_px) < 0.5
    assert abs(ic.distortion[0] - p.k1) < 0.01


def test_motion_blur_smears_the_moving_layer_along_its_motion_only():
    img = np.zeros((60, 80, 3), np.uint8)
    img[20:40, 30:40] = 255  # a bright link, 10 px wide
    img[5:8, 5:8] = 200  # a static mark on the board
    moving = np.zeros((60, 80), bool)
    moving[20:40, 30:40] = True
    out = motion_blur(img, moving, (6.0, 0.0))  # moved 6 px to the right during the exposure
    assert np.array_equal(out[5:8, 5:8], img[5:8, 5:8])  # out of the layer's reach: untouched
    row = out[30, :, 0].astype(int)
    assert row[24:30].min() > 0 and row[24] < row[29]  # a trail where the link was, fading to where it began
    assert row[41] == 0 and row[33] == 255 and row[38] < 255  # nothing ahead; covered all along: kept
    assert abs(int(out[30].astype(int).sum()) - int(img[30].astype(int).sum())) < 3 * 255 * 0.05  # light kept
    assert np.array_equal(motion_blur(img, moving, (0.2, 0.1)), img)  # still: no blur
    assert np.array_equal(motion_blur(img, np.zeros_like(moving), (6.0, 0.0)), img)


def test_the_setup_draw_moves_the_printed_tags_and_tilts_the_arm_base():
    from rx200_learn.kinematics.fk import forward

    p = RealismProfile()
    a, b = p.draw_setup(4), p.draw_setup(4)
    assert a == b and a != RealismProfile(setup_seed=1).draw_setup(4)  # one lab per seed
    board = load_board()
    printed = a.printed_tags(board.tags)
    assert printed.size == pytest.approx(board.tags.size * a.tag_scale) and printed.size != board.tags.size
    gaps = np.linalg.norm(np.subtract(printed.positions, board.tags.positions), axis=1)
    assert 0 < gaps.max() < 5 * p.tag_placement_mm
    assert 0 < np.degrees(np.linalg.norm(a.base_tilt)) < 5 * p.base_tilt_deg
    assert RealismProfile(tag_scale_sigma=0, tag_placement_mm=0, base_tilt_deg=0).draw_setup(4) == SetupDraw(
        1.0, ((0.0, 0.0),) * 4, (0.0, 0.0, 0.0))
    # in the world: the tool is where the nominal kinematics put it, turned by the base's tilt
    with SimWorld(SimConfig(realism=True)) as w:
        w.reset(_layout(), seed=0)
        tool = w.tool_pose()[:3, 3]
        nominal = forward(w.joint_positions(), w.robot)[:3, 3]
        angle = np.linalg.norm(a.base_tilt)
        assert 0.2 * angle * np.linalg.norm(nominal) < np.linalg.norm(tool - nominal) < 2 * angle * np.linalg.norm(
            nominal) + 0.1


def test_bad_profile_values_are_refused():
    for kw in ({"vignetting": 1.5}, {"jpeg_quality": 0}, {"read_noise_dn": -1.0}, {"k1": float("nan")},
               {"flying_pixel_rate": 0.8, "edge_hole_rate": 0.5}, {"depth_offset_px": (0.1,)},
               {"exposure_ms": -1.0}, {"base_tilt_deg": -0.1}, {"setup_seed": -1}, {"tag_scale_sigma": 0.5}):
        with pytest.raises(ValueError, match="RealismProfile"):
            RealismProfile(**kw)
    with pytest.raises(ValueError, match="realism"):
        SimWorld(SimConfig(realism="yes"))


# ------------------------------------------------------------------------------------------------- world

def _layout():
    return Layout.of([PlacedBlock(BlockSpec("cube", "large", "blue"), 100.0, 175.0, 0.3),
                      PlacedBlock(BlockSpec("cube", "small", "red"), -200.0, 75.0, -0.2)])


def _frames(world, seed):
    world.reset(_layout(), seed=seed)
    world.step(0.05)
    rgb, depth = world.render_rgbd(640, 360)
    return rgb, depth, world.render_observation(), world.render_depth(320, 180), world.render_rgb()


@pytest.fixture(scope="module")
def realistic_world():
    w = SimWorld(SimConfig(realism=True))
    yield w
    w.close()


def test_off_is_bit_identical_to_the_default(world):
    with SimWorld(SimConfig(realism=False)) as off:
        for a, b in zip(_frames(world, 4), _frames(off, 4), strict=True):
            assert np.array_equal(a, b)
        assert not off.camera_model().has_distortion


def test_realism_frames_are_seeded_and_measurably_different(world, realistic_world):
    first = _frames(realistic_world, 4)
    again = _frames(realistic_world, 4)
    for a, b in zip(first, again, strict=True):
        assert np.array_equal(a, b)
    other = _frames(realistic_world, 5)
    assert not np.array_equal(first[0], other[0])
    ideal = _frames(world, 4)
    rgb_r, depth_r = first[0].astype(float), first[1].astype(float)
    rgb_i, depth_i = ideal[0].astype(float), ideal[1].astype(float)
    # the colour: noise (high-frequency energy up) and the lens (the frame moved)
    flat = np.s_[2:12, 20:120]  # the table, one colour in the ideal frame
    assert rgb_i[flat].std(axis=(0, 1)).max() == 0
    assert rgb_r[flat].std(axis=(0, 1)).min() > 1.0  # sensor noise
    assert np.abs(rgb_r - rgb_i).mean() > 3
    # the depth: noisier (flat board rows), more holes
    assert (depth_r == 0).mean() > (depth_i == 0).mean()
    both = (depth_r > 0) & (depth_i > 0)
    assert np.abs(depth_r - depth_i)[both].mean() > 1.0
    assert realistic_world.camera_model().distortion == RealismProfile().distortion
    assert first[2].shape == (180, 320, 3) and first[3].shape == (180, 320)


def test_the_env_kwarg_turns_realism_on_and_perception_undistorts():
    from rx200_learn.envs.rx200_env import make_env

    with pytest.raises(ValueError, match="realism"):
        make_env("pick_and_sort", realism="yes")
    env = make_env("pick_and_sort", realism=True, render_pixels=False)
    try:
        env.reset(seed=3)
        u = env.unwrapped
        assert u.world.config.realism
        assert u.perception.camera.has_distortion  # the checkerboard's estimate, used to calibrate and detect
        assert abs(u.perception.camera.distortion[0] - RealismProfile().k1) < 0.01
        slots = u.perception.tracker.slots_array().reshape(-1, 5)
        for b in u.world.block_states():
            gap = np.min(np.linalg.norm(slots[:, :2] - b.position[:2], axis=1))
            assert gap < 3.0
    finally:
        env.close()
