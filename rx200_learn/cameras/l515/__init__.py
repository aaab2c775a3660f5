"""Camera type ``rx200_l515``: the L515 with depth aligned to colour in mm (``config_rx200_l515.RX200L515Config``,
``rx200_l515.RX200L515``; ``rx200_l515.open_l515`` / ``L515Source`` for the recorder and the expert)."""

from __future__ import annotations


def _import_realsense_camera():
    """LeRobot's camera_realsense module and the ImportError of pyrealsense2 (None when it loads). LeRobot imports
    pyrealsense2 whenever the package is installed; where its native libraries do not load (no libusb-1.0 on the
    machine) that import fails, and the module is imported again with pyrealsense2 treated as absent, so that
    opening the camera is a clear CameraError rather than a failed import."""
    try:
        from lerobot.cameras.realsense import camera_realsense
        return camera_realsense, None
    except ImportError as exc:
        import lerobot.utils.import_utils as import_utils

        import_utils._pyrealsense2_available = False
        from lerobot.cameras.realsense import camera_realsense
        return camera_realsense, exc


camera_realsense, REALSENSE_LOAD_ERROR = _import_realsense_camera()  # before any module of this package
