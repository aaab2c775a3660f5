"""The overhead RGB-D camera: the paper's intrinsics and extrinsics, renders that match the pinhole model,
metric aligned depth with a noise model, detectable AprilTags, colours inside the paper's HSV bands."""

import math

import cv2
import numpy as np
import pytest

from rx200_learn.sim import BlockSpec, Layout, PlacedBlock, Randomization, SimConfig, SimWorld
from rx200_learn.sim.params import COLOURS
from rx200_learn.vision.camera import load_camera
from rx200_learn.vision.tags import detect_tags

# The paper's Table I (OpenCV HSV): min and max per colour
TABLE_I = {
    "red": ((150, 0, 0), (185, 255, 255)), "orange": ((5, 50, 100), (15, 255, 200)),
    "yellow": ((15, 100, 100), (35, 255, 255)), "green": ((60, 75, 50), (85, 255, 255)),
    "blue": ((100, 25, 75), (110, 255, 255)), "violet": ((110, 50, 50), (150, 255, 255)),
}


def _blue_top_centroid(img):
    hsv = cv2.cvtColor(img, cv2.COLOR_RGB2HSV)
    mask = (hsv[..., 0] > 95) & (hsv[..., 0] < 115) & (hsv[..., 1] > 100)
    top = mask & (hsv[..., 2] >= 0.6 * hsv[..., 2][mask].max())  # the lit top face, not the darker sides
    ys, xs = np.nonzero(top)
    return np.array([xs.mean(), ys.mean()])


def test_camera_is_the_papers(world):
    cam = world.camera_model()
    k = cam.intrinsics
    assert (k.width, k.height, k.fx, k.fy, k.cx, k.cy) == (1280, 720, 902.19, 902.39, 662.35, 372.23)
    assert 950 < cam.position[2] < 1050  # about 1 m above the board
    optical_axis = cam.camera_to_world[:3, 2]
    tilt = math.degrees(math.acos(-optical_axis[2]))
    assert 10 < tilt < 14
    H_cal = np.array([[0.9999, -0.0090, -0.0078, 48.64], [-0.0070, -0.9765, 0.215, 122.74],
                      [-0.0096, -0.215, -0.9765, 1040.29], [0, 0, 0, 1]])
    np.testing.assert_allclose(cam.world_to_camera, H_cal, atol=2e-3)


@pytest.mark.parametrize("width, height", [(1280, 720), (320, 180)])
def test_render_matches_the_pinhole_model(world, width, height):
    cam = world.camera_model(width, height)
    residuals = []
    for x, y in [(0, 150), (-400, -100), (400, 400), (-400, 400), (300, -120), (-150, 300)]:
        world.reset(Layout.of([PlacedBlock(BlockSpec("cube", "small", "blue"), x, y)]), seed=0)
        uv, _ = cam.project([[x, y, 25.0]])
        residuals.append(_blue_top_centroid(world.render_rgb(width, height)) - uv[0])
    r = np.array(residuals)
    assert np.max(np.abs(r)) < 0.6 * max(1.0, width / 1280)
    assert np.max(np.abs(r.mean(0))) < 0.25


def test_depth_is_metric_and_aligned(world):
    layout = Layout.of([PlacedBlock(BlockSpec("cube", "large", "green"), 100, 200)])
    world.reset(layout, seed=0)
    depth = world.render_depth(noise=False)
    assert depth.dtype == np.uint16 and depth.shape == (720, 1280)
    cam = world.camera_model()
    v, u = np.mgrid[40:700:20, 200:1100:20]
    pts = cam.backproject(np.stack([u, v], -1).reshape(-1, 2), depth[v, u].reshape(-1).astype(float))
    on_board = (np.abs(pts[:, 0]) < 480) & (pts[:, 1] > -160) & (pts[:, 1] < 460)
    on_block = (np.abs(pts[:, 0] - 100) < 15) & (np.abs(pts[:, 1] - 200) < 15)
    board_pts = pts[on_board & ~on_block & (pts[:, 2] < 10)]
    assert len(board_pts) > 500
    assert np.max(np.abs(board_pts[:, 2])) < 1.0  # mm, rounding to whole mm only
    (uv,), _ = cam.project([[100, 200, 38]])
    top = cam.backproject(uv, depth[int(round(uv[1])), int(round(uv[0]))])
    assert abs(top[2] - 38) < 1.0


def test_depth_noise_model(world):
    world.reset(Layout(), seed=1)
    clean = world.render_depth(noise=False).astype(float)
    noisy = world.render_depth(noise=True).astype(float)
    valid = (noisy > 0) & (clean > 0)
    err = (noisy - clean)[valid]
    z = clean[valid]
    sigma = world.depth_model.noise_at_1m * np.mean((z / 1000) ** 2)
    assert abs(err.mean()) < 0.1
    assert np.std(err) == pytest.approx(np.sqrt(sigma**2 + 1 / 12), rel=0.15)  # + rounding to 1 mm
    dropped = (noisy == 0) & (clean > 0)
    assert 0.0002 < dropped.mean() < 0.01
    world.reset(Layout(), seed=1)
    assert np.array_equal(world.render_depth(noise=True), noisy.astype(np.uint16))


def test_depth_drops_out_at_edges(world):
    world.reset(Layout.of([PlacedBlock(BlockSpec("cube", "large", "red"), 0, 200)]), seed=2)
    clean = world.render_depth(noise=False).astype(float)
    noisy = world.render_depth(noise=True)
    edge = np.zeros(clean.shape, bool)
    edge[:, 1:] |= np.abs(np.diff(clean, axis=1)) > world.depth_model.edge_jump
    dropped_at_edges = (noisy[edge] == 0).mean()
    assert dropped_at_edges == pytest.approx(world.depth_model.edge_dropout, abs=0.12)


@pytest.mark.parametrize("family", ["tagStandard41h12", "tag36h11"])
def test_apriltags_are_detected_where_the_camera_model_says(family):
    world = SimWorld(SimConfig(tag_family=family))
    try:
        world.reset(Layout(), seed=0)
        dets = detect_tags(world.render_rgb(), family)
        found = {d.tag_id: d for d in dets}
        assert set(found) == {1, 2, 3, 4}
        cam = world.camera_model()
        for tid, det in found.items():
            uv, _ = cam.project([world.board.tags.centre(tid)])
            assert np.linalg.norm(det.centre - uv[0]) < 1.0
            corners_uv, _ = cam.project(world.board.tags.corners(tid))
            assert np.max(np.linalg.norm(det.corners - corners_uv, axis=1)) < 1.5
    finally:
        world.close()


def test_block_colours_render_inside_the_papers_hsv_bands(world):
    blocks = [PlacedBlock(BlockSpec("cube", "large", c), -250 + 100 * i, 250) for i, c in enumerate(COLOURS)]
    world.reset(Layout.of(blocks), seed=0)
    hsv = cv2.cvtColor(world.render_rgb(), cv2.COLOR_RGB2HSV).astype(int)
    cam = world.camera_model()
    for b in blocks:
        (u, v), _ = cam.project([[b.x, b.y, 38.0]])[0][0], None
        patch = hsv[int(v) - 3:int(v) + 4, int(u) - 3:int(u) + 4].reshape(-1, 3)
        lo, hi = TABLE_I[b.spec.colour]
        inside = np.all((patch >= lo) & (patch <= hi), axis=1)
        assert inside.mean() > 0.9, (b.spec.colour, np.median(patch, 0))


def test_randomization_is_off_by_default_and_seeded_when_on():
    layout = Layout.of([PlacedBlock(BlockSpec("cube", "large", "red"), 0, 200)])
    plain = SimWorld()
    dr = SimWorld(SimConfig(randomization=Randomization(lighting=0.3, colour_hue=3, camera_position_mm=5,
                                                        camera_rotation_deg=0.5, board_tint=0.1)))
    try:
        plain.reset(layout, seed=0)
        a = plain.render_observation()
        plain.reset(layout, seed=1)
        assert np.array_equal(a, plain.render_observation())
        dr.reset(layout, seed=0)
        b0, cam0 = dr.render_observation(), dr.camera_model()
        dr.reset(layout, seed=1)
        b1, cam1 = dr.render_observation(), dr.camera_model()
        assert not np.array_equal(b0, b1)
        assert not np.allclose(cam0.world_to_camera, cam1.world_to_camera)
        dr.reset(layout, seed=0)
        assert np.array_equal(b0, dr.render_observation())
        shift = np.linalg.norm(cam0.position - load_camera().position)
        assert 0 < shift <= 5 * math.sqrt(3) + 1e-9
    finally:
        plain.close()
        dr.close()
