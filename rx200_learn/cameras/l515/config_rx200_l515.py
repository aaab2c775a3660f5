"""``RX200L515Config``: LeRobot camera type ``rx200_l515``, the L515's colour and depth streams (the camera is
``rx200_l515.RX200L515``)."""

from __future__ import annotations

from dataclasses import dataclass

from lerobot.cameras.configs import CameraConfig, Cv2Rotation
from lerobot.cameras.realsense.configuration_realsense import RealSenseCameraConfig


@CameraConfig.register_subclass("rx200_l515")
@dataclass(kw_only=True)
class RX200L515Config(RealSenseCameraConfig):
    """L515 streams. ``width`` x ``height``: delivered frames (same aspect as the colour capture); colour captured at
    ``capture_width`` x ``capture_height`` (the course: 1280x720), depth at ``depth_width`` x ``depth_height``."""

    serial_number_or_name: str = "Intel RealSense L515"
    fps: int | None = 30
    width: int | None = 320
    height: int | None = 180
    use_depth: bool = True
    capture_width: int = 1280
    capture_height: int = 720
    depth_width: int = 1024
    depth_height: int = 768
    depth_in_observation: bool = False  # also put ``<name>_depth`` (H, W, 1) uint16 mm in robot observations

    def __post_init__(self) -> None:
        super().__post_init__()
        if not self.use_rgb or not self.use_depth:
            raise ValueError("rx200_l515 needs both colour and depth (use_rgb and use_depth true)")
        if Cv2Rotation(self.rotation) != Cv2Rotation.NO_ROTATION:
            raise ValueError("rx200_l515 does not rotate frames (the calibration expects the camera's own axes)")
        if abs(self.width / self.height - self.capture_width / self.capture_height) > 5e-3:  # rounded widths
            raise ValueError(f"delivered {self.width}x{self.height} must keep the capture's aspect "
                             f"{self.capture_width}x{self.capture_height}")
