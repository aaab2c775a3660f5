"""AprilTag detection and camera calibration: tags found where they are drawn, intrinsics recovered from simulated
checkerboard views, the one-click Calibrate recovering the simulated camera's pose, the rectifying homography,
clear errors on bad input, and calibration files that round-trip and fail loudly when corrupt."""

import math
from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml

from rx200_learn.errors import CalibrationError, ConfigError
from rx200_learn.sim import Layout, Randomization, SimConfig, SimWorld
from rx200_learn.sim.checkerboard import render_checkerboard_views
from rx200_learn.sim.textures import board_texture
from rx200_learn.vision import tags as tags_module
from rx200_learn.vision.board import TAG_FAMILIES, TagLayout, load_board
from rx200_learn.vision.calibration import (
    Calibration,
    calibrate,
    calibrate_extrinsics,
    calibrate_intrinsics,
    load_calibration,
    save_calibration,
    tag_correspondences,
)
from rx200_learn.vision.camera import load_camera
from rx200_learn.vision.tags import TagDetection, detect_tags

WORLD_CONFIGS = {
    "tagStandard41h12": SimConfig(),
    "tag36h11": SimConfig(tag_family="tag36h11"),
    "camera_randomised": SimConfig(randomization=Randomization(camera_position_mm=10, camera_rotation_deg=1)),
}


@pytest.fixture(scope="module")
def renders():
    """Per config: (board, 1280x720 render, true camera) after reset(Layout()); seeds 0 and 1 when randomised."""
    out = {}
    for name, cfg in WORLD_CONFIGS.items():
        with SimWorld(cfg) as w:
            for seed in (0, 1) if name == "camera_randomised" else (0,):
                w.reset(Layout(), seed=seed)
                out[f"{name}-{seed}"] = (w.board, w.render_rgb(), w.camera_model())
    return out


@pytest.fixture(scope="module")
def default_cal(renders):
    board, img, _ = renders["tagStandard41h12-0"]
    return calibrate(img, board, load_camera().intrinsics)


def _board_px(board, s, pts):
    """Board-texture pixel (OpenCV convention) of world points at s px/mm (row 0 = +y edge)."""
    p = np.asarray(pts, float)
    return np.stack([(p[..., 0] - board.x_range[0]) * s - 0.5, (board.y_range[1] - p[..., 1]) * s - 0.5], -1)


# ------------------------------------------------------------------------------------------------- detection

@pytest.mark.parametrize("family", TAG_FAMILIES)
def test_detect_tags_on_a_synthetic_board(family):
    board = load_board(family=family)
    s = 2.0
    img = board_texture(board, s)
    dets = detect_tags(img, family)
    assert [d.tag_id for d in dets] == list(board.tags.ids)
    for d in dets:
        assert isinstance(d, TagDetection) and d.family == family and d.hamming == 0 and d.decision_margin > 50
        assert d.corners.shape == (4, 2) and d.centre.shape == (2,)
        assert not d.corners.flags.writeable
        # OpenCV pixel convention and the TagLayout corner order (bottom-left first, counter-clockwise from above)
        np.testing.assert_allclose(d.corners, _board_px(board, s, board.tags.corners(d.tag_id)), atol=0.3)
        np.testing.assert_allclose(d.centre, _board_px(board, s, board.tags.centre(d.tag_id)), atol=0.3)
    grey = cv2.cvtColor(img, cv2.COLOR_RGB2GRAY)
    for a, b in zip(dets, detect_tags(grey, family), strict=True):
        np.testing.assert_array_equal(a.corners, b.corners)
    other = "tag36h11" if family != "tag36h11" else "tagStandard41h12"
    assert detect_tags(img, other) == []


def test_detect_tags_rejects_bad_images_and_families():
    img = np.zeros((72, 128, 3), np.uint8)
    for bad, what in [(img.astype(np.float32), "uint8"), (np.zeros((72, 128, 4), np.uint8), "alpha"),
                      (np.zeros((72, 128, 1), np.uint8), "shape"), (np.zeros(100, np.uint8), "shape"),
                      (np.zeros((0, 0, 3), np.uint8), "empty")]:
        with pytest.raises(ValueError, match=what):
            detect_tags(bad, "tag36h11")
    with pytest.raises(ValueError, match="unknown AprilTag family"):
        detect_tags(img, "tag99h1")
    with pytest.raises(ValueError, match="quad_decimate"):
        detect_tags(img, "tag36h11", quad_decimate=0.5)
    assert detect_tags(img, "tag36h11") == []  # black: nothing, no error


def test_detector_is_built_once_per_family_and_parameters():
    img = np.full((64, 64), 255, np.uint8)
    detect_tags(img, "tag36h11", quad_sigma=0.1)
    before = tags_module._detector.cache_info()
    detect_tags(img, "tag36h11", quad_sigma=0.1)
    after = tags_module._detector.cache_info()
    assert after.hits == before.hits + 1 and after.misses == before.misses
    assert tags_module._detector("tag36h11", 1, 1.0, 0.1, True, 0.25) is not \
        tags_module._detector("tag36h11", 1, 2.0, 0.1, True, 0.25)


# ------------------------------------------------------------------------------------------------- intrinsics

def test_intrinsics_from_simulated_checkerboard_views():
    true = load_camera().intrinsics
    views = render_checkerboard_views(15, np.random.default_rng(0))
    cal = calibrate_intrinsics(views, pattern=(9, 6), square_mm=25.0)
    k = cal.intrinsics
    assert (k.width, k.height) == (1280, 720) and cal.n_views == 15
    err = {n: (getattr(k, n) - getattr(true, n)) / getattr(true, n) for n in ("fx", "fy", "cx", "cy")}
    print("intrinsics error %:", {n: round(100 * e, 3) for n, e in err.items()}, f"rms {cal.rms_px:.3f} px",
          "distortion", np.round(cal.distortion, 4))
    assert all(abs(e) < 0.005 for e in err.values()), err
    assert cal.rms_px < 0.3
    assert cal.distortion.shape == (5,) and np.all(np.abs(cal.distortion) < 0.05)  # the truth is zero
    assert cal.per_view_rms_px.shape == (15,)


def test_intrinsics_need_three_views_with_the_pattern():
    views = render_checkerboard_views(2, np.random.default_rng(1))
    black = np.zeros_like(views[0])
    with pytest.raises(CalibrationError, match=r"found in 2 of 4 views.*at least 3"):
        calibrate_intrinsics([views[0], black, views[1], black])
    with pytest.raises(CalibrationError, match="no images"):
        calibrate_intrinsics([])
    with pytest.raises(ValueError, match="one camera mode"):
        calibrate_intrinsics([views[0], views[1][:360]])
    with pytest.raises(CalibrationError, match="found in 0 of 2"):  # 9x6 inner corners, not the 10x7 squares
        calibrate_intrinsics(views, pattern=(10, 7))


# ------------------------------------------------------------------------------------------------- extrinsics

@pytest.mark.parametrize("case", ["tagStandard41h12-0", "tag36h11-0", "camera_randomised-0", "camera_randomised-1"])
def test_calibrate_recovers_the_simulated_camera_pose(renders, case):
    board, img, truth = renders[case]
    cal = calibrate(img, board, load_camera().intrinsics)
    dt, dr = cal.camera_pose_error(truth)
    print(f"{case}: camera pose error {dt:.3f} mm, {dr:.4f} deg; reprojection rms {cal.reprojection_rms_px:.3f} "
          f"max {cal.reprojection_max_px:.3f} px")
    assert dt < 2.0 and dr < 0.2
    assert cal.reprojection_rms_px < 0.5 and cal.reprojection_max_px < 1.0
    assert cal.tag_ids == (1, 2, 3, 4) and cal.tag_family == board.tags.family
    assert len(cal.detections) == 4
    if case.startswith("camera_randomised"):  # the truth is not the configured camera
        assert np.linalg.norm(truth.position - load_camera().position) > 1.0
    assert cal.camera_pose_error(cal.camera) == pytest.approx((0.0, 0.0), abs=1e-6)


def test_calibrate_with_lens_distortion(renders):
    """A render warped through a distortion model calibrates as well when the distortion is given."""
    board, img, truth = renders["tagStandard41h12-0"]
    k = truth.intrinsics
    dist = np.array([0.08, -0.15, 0.0005, -0.0004, 0.05])
    v, u = np.mgrid[0:k.height, 0:k.width].astype(np.float32)
    src = cv2.undistortPoints(np.stack([u, v], -1).reshape(-1, 1, 2), k.K, dist, P=k.K).reshape(k.height, k.width, 2)
    distorted = cv2.remap(img, src[..., 0], src[..., 1], cv2.INTER_LINEAR)
    cal = calibrate(distorted, board, k, dist)
    dt, dr = cal.camera_pose_error(truth)
    assert dt < 2.0 and dr < 0.2 and cal.reprojection_rms_px < 0.5
    ignored = calibrate(distorted, board, k)  # the pose absorbs most of it (small residuals) but is off
    assert ignored.camera_pose_error(truth)[0] > 3.0
    # rectifying the distorted frame gives the same top-down view as rectifying the pinhole one
    plain = calibrate(img, board, k)
    diff = np.abs(cal.rectify(distorted).astype(int) - plain.rectify(img).astype(int))
    assert np.median(diff) <= 2 and np.mean(diff) < 6
    # raw (distorted) pixels of board points map to their rectified place
    grid = np.array([[x, y, 0.0] for x in (-450, 0, 450) for y in (-150, 150, 450)])
    raw, _ = cv2.projectPoints(grid, cv2.Rodrigues(truth.world_to_camera[:3, :3])[0], truth.world_to_camera[:3, 3],
                               k.K, dist)
    rect = cal.image_to_rectified(raw.reshape(-1, 2))
    assert np.max(np.linalg.norm(rect - cal.world_to_rectified_px(grid), axis=1)) < 1.0


def test_homography_maps_tag_centres_to_the_rectified_board(renders, default_cal):
    board, img, truth = renders["tagStandard41h12-0"]
    cal = default_cal
    (x0, x1), (y0, y1) = board.x_range, board.y_range
    assert cal.rectified_size == (round((x1 - x0) * 0.6), round((y1 - y0) * 0.6)) == (600, 390)
    for d in cal.detections:
        want = cal.world_to_rectified_px(board.tags.centre(d.tag_id))
        assert np.linalg.norm(cal.image_to_rectified(d.centre) - want) < 1.0
    # the rectified-board mapping: +x right, +y up, board corners at the image corners
    np.testing.assert_allclose(cal.world_to_rectified_px([[x0, y1], [x1, y0]]), [[-0.5, -0.5], [599.5, 389.5]])
    np.testing.assert_allclose(cal.rectified_to_world(cal.world_to_rectified_px([[120.0, 40.0]])), [[120, 40, 0]])
    # against the true camera, over the whole board
    grid = np.array([[x, y, 0.0] for x in np.linspace(x0, x1, 5) for y in np.linspace(y0, y1, 5)])
    uv, _ = truth.project(grid)
    assert np.max(np.linalg.norm(cal.image_to_rectified(uv) - cal.world_to_rectified_px(grid), axis=1)) < 1.0
    # and the rectified picture itself: its tags sit where the mapping says
    cal1 = calibrate(img, board, truth.intrinsics, px_per_mm=1.0)
    top = cal1.rectify(img)
    assert top.shape == (650, 1000, 3)
    found = detect_tags(top, board.tags.family)
    assert [d.tag_id for d in found] == [1, 2, 3, 4]
    for d in found:
        assert np.linalg.norm(d.centre - cal1.world_to_rectified_px(board.tags.centre(d.tag_id))) < 1.0
    margin = calibrate(img, board, truth.intrinsics, px_per_mm=0.5, margin_mm=50)
    assert margin.rectified_size == (550, 375)


# ------------------------------------------------------------------------------------------------- bad input

def _paint_over_tags(img, board, camera, ids):
    out = img.copy()
    colour = tuple(int(round(255 * c)) for c in board.colour)
    for tid in ids:
        c = np.array(board.tags.centre(tid))
        grown = c + (board.tags.corners(tid) - c) * 1.6  # the tag with its white surround
        uv, _ = camera.project(grown)
        cv2.fillConvexPoly(out, np.round(uv).astype(np.int32), colour)
    return out


def test_no_tags_and_a_single_tag_raise_calibration_errors(renders):
    board, img, truth = renders["tagStandard41h12-0"]
    k = truth.intrinsics
    no_tags = _paint_over_tags(img, board, truth, board.tags.ids)
    with pytest.raises(CalibrationError, match=r"found 0 of the board's tagStandard41h12 tags"):
        calibrate(no_tags, board, k)
    one = _paint_over_tags(img, board, truth, (1, 2, 4))
    assert [d.tag_id for d in detect_tags(one, board.tags.family)] == [3]
    with pytest.raises(CalibrationError, match=r"ids \[3\]\); expected at least 2 of ids \[1, 2, 3, 4\]"):
        calibrate(one, board, k)
    two = _paint_over_tags(img, board, truth, (2, 4))
    cal = calibrate(two, board, k)
    assert cal.tag_ids == (1, 3) and cal.camera_pose_error(truth)[0] < 10.0
    with pytest.raises(CalibrationError, match="found 0 of"):
        calibrate(np.zeros_like(img), board, k)  # black frame
    with pytest.raises(ValueError, match="empty"):
        calibrate(np.zeros((0, 0, 3), np.uint8), board, k)
    with pytest.raises(ValueError, match=r"intrinsics.scaled\(640, 360\)"):
        calibrate(cv2.resize(img, (640, 360)), board, k)


def test_extrinsics_ignore_unknown_tags_and_name_them(renders):
    board, img, truth = renders["tag36h11-0"]
    dets = detect_tags(img, "tag36h11")
    weak = TagDetection(3, "tag36h11", dets[2].centre + 5, dets[2].corners + 5, 1.0)
    stray = TagDetection(9, "tag36h11", dets[0].centre, dets[0].corners, 90.0)
    world, image, ids = tag_correspondences([*dets, weak, stray], board.tags)
    assert ids == (1, 2, 3, 4) and world.shape == (20, 3) and image.shape == (20, 2)
    np.testing.assert_array_equal(image[10:15], np.vstack([dets[2].corners, dets[2].centre]))  # best of the two 3s
    with pytest.raises(CalibrationError, match=r"ignored detections not on the board: \['tag36h11:9'\]"):
        calibrate_extrinsics([dets[0], stray], board.tags, truth.intrinsics)
    shifted = TagLayout(board.tags.family, board.tags.size, board.tags.ids,
                        tuple((x + 30.0 * (i % 2), y) for i, (x, y) in enumerate(board.tags.positions)))
    with pytest.raises(CalibrationError, match="do not match this image"):
        calibrate_extrinsics(dets, shifted, truth.intrinsics)
    with pytest.raises(ValueError, match="5 finite coefficients"):
        calibrate_extrinsics(dets, board.tags, truth.intrinsics, distortion=[0.1, 0.2])


# ------------------------------------------------------------------------------------------------- files

def test_save_and_load_round_trip(tmp_path, renders, default_cal):
    board, img, truth = renders["tagStandard41h12-0"]
    cal = default_cal
    path = save_calibration(cal, tmp_path / "cal" / "overhead.yaml")
    assert [p.name for p in path.parent.iterdir()] == ["overhead.yaml"]  # nothing half-written left over
    back = load_calibration(path)
    assert isinstance(back, Calibration)
    assert back.camera.intrinsics == cal.camera.intrinsics
    np.testing.assert_allclose(back.camera.world_to_camera, cal.camera.world_to_camera, atol=1e-12)
    np.testing.assert_allclose(back.homography, cal.homography, rtol=1e-12, atol=1e-15)
    np.testing.assert_array_equal(back.distortion, cal.distortion)
    np.testing.assert_array_equal(back.world_to_rectified, cal.world_to_rectified)
    assert (back.reprojection_rms_px, back.reprojection_max_px) == (cal.reprojection_rms_px, cal.reprojection_max_px)
    assert (back.tag_family, back.tag_ids, back.rectified_size, back.px_per_mm, back.timestamp) == \
        (cal.tag_family, cal.tag_ids, cal.rectified_size, cal.px_per_mm, cal.timestamp)
    assert np.array_equal(back.rectify(img), cal.rectify(img))
    assert back.camera_pose_error(truth) == pytest.approx(cal.camera_pose_error(truth), abs=1e-9)
    # the file is a camera config too
    np.testing.assert_allclose(load_camera(path).world_to_camera, cal.camera.world_to_camera, atol=1e-12)


def _edit(path: Path, change) -> Path:
    data = yaml.safe_load(path.read_text())
    change(data)
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def test_corrupt_calibration_files_raise_config_errors(tmp_path, default_cal):
    good = save_calibration(default_cal, tmp_path / "good.yaml")
    text = good.read_text()

    def variant(name, content):
        p = tmp_path / name
        p.write_text(content) if isinstance(content, str) else p.write_bytes(content)
        return p

    cases = [
        (variant("garbage.yaml", bytes(range(256)) * 4), r"garbage\.yaml"),
        (variant("truncated.yaml", text[: len(text) // 2] + "\n  - [1.0, "), r"truncated\.yaml: not valid YAML"),
        (variant("list.yaml", "- 1\n- 2\n"), "mapping"),
    ]
    edits = [
        ("missing", lambda d: d.pop("homography"), r"missing \['homography'\]"),
        ("shape", lambda d: d.__setitem__("homography", d["homography"][:2]), r"key 'homography'.*shape \(3, 3\)"),
        ("tamper", lambda d: d["homography"][0].__setitem__(2, d["homography"][0][2] + 5.0), "key 'homography'"),
        ("rotation", lambda d: d["world_to_camera"][0].__setitem__(0, 2.0), "key 'world_to_camera'"),
        ("distortion", lambda d: d.__setitem__("distortion", [0.0, "x", 0, 0, 0]), "key 'distortion'"),
        ("fx", lambda d: d["colour"].__setitem__("fx", -5), "key 'colour.fx'"),
        ("rms", lambda d: d["reprojection"].__setitem__("rms_px", "low"), "key 'reprojection.rms_px'"),
        ("family", lambda d: d.__setitem__("tag_family", "tag99h1"), "key 'tag_family'"),
        ("ids", lambda d: d.__setitem__("tag_ids", [1, -2]), "key 'tag_ids'"),
        ("width", lambda d: d["rectified"].__setitem__("width", 0), "key 'rectified.width'"),
        ("extra", lambda d: d.__setitem__("colour_typo", 1), r"unknown \['colour_typo'\]"),
    ]
    for name, change, what in edits:
        p = tmp_path / f"{name}.yaml"
        p.write_text(text)
        cases.append((_edit(p, change), what))
    for path, what in cases:
        with pytest.raises(ConfigError, match=what) as info:
            load_calibration(path)
        assert str(path) in str(info.value)
    with pytest.raises(ConfigError, match="cannot read"):
        load_calibration(tmp_path / "absent.yaml")


def test_pose_error_helper_measures_translation_and_rotation(default_cal):
    cam = default_cal.camera
    moved = np.array(cam.world_to_camera)
    R, _ = cv2.Rodrigues(np.array([0.0, 0.0, math.radians(0.5)]))
    moved[:3, :3] = R @ moved[:3, :3]
    moved[:3, 3] = R @ moved[:3, 3]  # rotate about the optical centre: translation error 0
    from rx200_learn.vision.camera import CameraModel

    dt, dr = default_cal.camera_pose_error(CameraModel(cam.intrinsics, moved))
    assert dt == pytest.approx(0.0, abs=1e-9) and dr == pytest.approx(0.5, abs=1e-6)
