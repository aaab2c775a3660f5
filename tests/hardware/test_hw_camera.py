"""The L515 through LeRobot's RealSenseCamera: aligned depth in mm, device intrinsics, rx200-calibrate (real)."""

import json

import numpy as np
import pytest
from fake_realsense import install

from rx200_learn.hardware.errors import CameraError


def test_frames_are_aligned_resized_and_in_mm(l515, board_scene):
    from rx200_learn.cameras.l515.rx200_l515 import L515Source, open_l515

    cam = open_l515(l515.serial)
    try:
        colour = cam.read()
        depth = cam.read_depth()
        assert colour.shape == (180, 320, 3) and colour.dtype == np.uint8
        assert depth.shape == (180, 320, 1) and depth.dtype == np.uint16
        src = L515Source(cam)
        full, full_depth = src.colour(), src.depth()
        assert full.shape == (720, 1280, 3) and full_depth.shape == (720, 1280)
        np.testing.assert_array_equal(full, board_scene[0])
        assert np.max(np.abs(full_depth.astype(int) - board_scene[1].astype(int))) <= 1  # mm, after 0.25 mm units
        assert src.intrinsics.fx == pytest.approx(board_scene[2].fx) and src.intrinsics.width == 1280
        assert cam.intrinsics.width == 320 and cam.intrinsics.fx == pytest.approx(board_scene[2].fx / 4)
    finally:
        cam.disconnect()


def test_rx200_calibrate_backend_real(l515, board_scene, tmp_path):
    from rx200_learn.scripts.rx200_calibrate import main

    assert main(["--backend=real", f"--camera={l515.serial}", f"--output_dir={tmp_path}"]) == 0
    summary = json.loads((tmp_path / "calibration_summary.json").read_text())
    truth = board_scene[3].position
    assert np.linalg.norm(np.array(summary["camera_position_mm"]) - truth) < 5.0
    assert (tmp_path / "calibration.yaml").is_file() and (tmp_path / "tags.png").is_file()


def test_missing_camera_or_library_is_a_clear_error(monkeypatch, capsys):
    from lerobot.cameras.realsense import camera_realsense

    from rx200_learn.cameras.l515.rx200_l515 import open_l515
    from rx200_learn.scripts.rx200_calibrate import main

    install(monkeypatch, None)
    with pytest.raises(CameraError, match="USB 3"):
        open_l515("123456789")
    monkeypatch.setattr(camera_realsense, "rs", None)
    assert main(["--backend=real", "--output_dir=/tmp/none"]) == 2
    assert "pyrealsense2 is not installed" in capsys.readouterr().err
