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
    from rx200_learn.cameras.l515 import camera_realsense  # LeRobot's, imported where pyrealsense2 cannot load too
    from rx200_learn.cameras.l515.rx200_l515 import open_l515
    from rx200_learn.scripts.rx200_calibrate import main

    install(monkeypatch, None)
    with pytest.raises(CameraError, match="USB 3"):
        open_l515("123456789")
    monkeypatch.setattr(camera_realsense, "rs", None)
    assert main(["--backend=real", "--output_dir=/tmp/none"]) == 2
    assert "pyrealsense2 is not installed" in capsys.readouterr().err


def test_a_pyrealsense2_that_cannot_load_its_libraries_is_a_clear_error(monkeypatch):
    """pyrealsense2 installed but failing at import (no libusb-1.0 on the machine): LeRobot's RealSense module is
    imported with pyrealsense2 treated as absent, and opening the camera names the missing library."""
    import importlib.abc
    import sys

    import lerobot.utils.import_utils as import_utils

    import rx200_learn.cameras.l515 as l515
    from rx200_learn.cameras.l515 import rx200_l515

    class Unloadable(importlib.abc.MetaPathFinder):
        def find_spec(self, name, path=None, target=None):
            if name == "pyrealsense2":
                raise ImportError("libusb-1.0.so.0: cannot open shared object file: No such file or directory")
            return None

    stale = ("pyrealsense2", "lerobot.cameras.realsense", "lerobot.cameras.realsense.camera_realsense")
    for name in [m for m in sys.modules if m in stale or m.startswith("pyrealsense2.")]:
        monkeypatch.delitem(sys.modules, name)  # the config module stays: its camera type is registered once
    monkeypatch.setattr(import_utils, "_pyrealsense2_available", True)
    monkeypatch.setattr(sys, "meta_path", [Unloadable(), *sys.meta_path])
    module, error = l515._import_realsense_camera()
    assert module.rs is None and "libusb" in str(error)
    monkeypatch.setattr(rx200_l515, "_base", module)
    monkeypatch.setattr(rx200_l515, "REALSENSE_LOAD_ERROR", error)
    with pytest.raises(CameraError, match="libusb-1.0.*apt install libusb-1.0-0"):
        rx200_l515.open_l515("123456789")
