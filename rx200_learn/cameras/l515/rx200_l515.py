"""The L515 overhead camera: LeRobot's RealSenseCamera with depth aligned to colour and converted to mm.

LeRobot's RealSenseCamera opens depth at the colour size and passes raw z16 units on; the L515 has neither (depth
1024x768 at most, 0.25 mm units). ``RX200L515`` (camera type ``rx200_l515``) opens colour and depth at their own
sizes, aligns depth to colour with ``rs.align``, converts it to uint16 mm with the device's depth scale, and
delivers frames at the dataset size (``width`` x ``height``, default the sim's 320x180); the full-resolution pair
and the device's colour intrinsics stay available for calibration and the expert. ``L515Source`` is that pair as
the expert's Camera protocol (``intrinsics``, ``colour()``, ``depth()``).
"""

from __future__ import annotations

import time

import cv2
import numpy as np

from rx200_learn.cameras.l515 import REALSENSE_LOAD_ERROR
from rx200_learn.cameras.l515 import camera_realsense as _base
from rx200_learn.cameras.l515.config_rx200_l515 import RX200L515Config
from rx200_learn.hardware.errors import CameraError
from rx200_learn.vision.camera import Intrinsics

INSTALL_HINT = "pip install 'lerobot[intelrealsense]' (pyrealsense2; or librealsense's own Python build)"


def _missing_library_message() -> str:
    """Why the camera cannot be opened when LeRobot's module has no pyrealsense2 (absent, or failing to load)."""
    if REALSENSE_LOAD_ERROR is not None:
        return (f"pyrealsense2 is not installed in a usable form, so the RealSense camera cannot be opened: it fails "
                f"to load ({REALSENSE_LOAD_ERROR}). Install the system library it names (Debian/Ubuntu: apt "
                f"install libusb-1.0-0), or {INSTALL_HINT}")
    return f"pyrealsense2 is not installed: {INSTALL_HINT}"


class RX200L515(_base.RealSenseCamera):
    """RealSenseCamera with aligned depth in mm, resized delivery, and the device's colour intrinsics."""

    def __init__(self, config: RX200L515Config):
        if _base.rs is None:
            raise CameraError(_missing_library_message())
        super().__init__(config)
        self.intrinsics_full: Intrinsics | None = None  # colour stream at capture size, from the device
        self.depth_unit_mm: float | None = None
        self._align = None

    def _reset_connection_settings(self) -> None:
        super()._reset_connection_settings()
        self.capture_width, self.capture_height = self.config.capture_width, self.config.capture_height

    def _configure_rs_pipeline_config(self, rs_config) -> None:
        rs, c = _base.rs, self.config
        rs.config.enable_device(rs_config, self.serial_number)
        rs_config.enable_stream(rs.stream.color, c.capture_width, c.capture_height, rs.format.rgb8, self.fps)
        rs_config.enable_stream(rs.stream.depth, c.depth_width, c.depth_height, rs.format.z16, self.fps)

    def _configure_capture_settings(self) -> None:
        super()._configure_capture_settings()
        rs = _base.rs
        stream = self.rs_profile.get_stream(rs.stream.color).as_video_stream_profile()
        i = stream.get_intrinsics()
        if (i.width, i.height) != (self.capture_width, self.capture_height):
            raise CameraError(f"{self}: colour stream is {i.width}x{i.height}, asked {self.capture_width}x"
                              f"{self.capture_height}")
        self.intrinsics_full = Intrinsics(int(i.width), int(i.height), float(i.fx), float(i.fy), float(i.ppx),
                                          float(i.ppy))
        self.depth_unit_mm = float(self.rs_profile.get_device().first_depth_sensor().get_depth_scale()) * 1000.0
        self._align = rs.align(rs.stream.color)

    def _read_from_hardware(self):
        return self._align.process(super()._read_from_hardware())

    def _postprocess_image(self, image, depth_frame: bool = False):
        out = super()._postprocess_image(image, depth_frame)
        if depth_frame:  # raw units -> mm (0 stays "no depth")
            out = np.clip(np.rint(out.astype(np.float64) * self.depth_unit_mm), 0, 65535).astype(np.uint16)
        return out

    def _resized(self, frame: np.ndarray, depth: bool) -> np.ndarray:
        size = (self.config.width, self.config.height)
        if frame.shape[1::-1] == size:
            return frame
        if depth:
            return cv2.resize(frame[..., 0], size, interpolation=cv2.INTER_NEAREST)[..., None]
        return cv2.resize(frame, size, interpolation=cv2.INTER_AREA)

    def _async_read(self, timeout_ms: float, read_depth: bool = False):
        return self._resized(super()._async_read(timeout_ms, read_depth), read_depth)

    def _read_latest(self, max_age_ms: int, read_depth: bool = False):
        return self._resized(super()._read_latest(max_age_ms, read_depth), read_depth)

    @property
    def intrinsics(self) -> Intrinsics:
        """Intrinsics of the delivered (resized) frames."""
        return self.intrinsics_full.scaled(self.config.width, self.config.height)

    def full_frames(self, timeout_s: float = 2.0) -> tuple[np.ndarray, np.ndarray]:
        """A colour (H, W, 3) uint8 and aligned depth (H, W, 1) uint16 mm pair at capture size, captured after this
        call began (so it shows the arm where it is now)."""
        t0 = time.perf_counter()
        while True:
            with self.frame_lock:
                stamp, colour, depth = self.latest_timestamp, self.latest_color_frame, self.latest_depth_frame
            if stamp is not None and stamp > t0 and colour is not None and depth is not None:
                return colour, depth
            if time.perf_counter() - t0 > timeout_s:
                raise CameraError(f"{self}: no new frame within {timeout_s} s (USB 3 cable? another program "
                                  f"using the camera?)")
            time.sleep(0.005)


class L515Source:
    """The L515 as the expert's Camera: full-size colour and the aligned depth (mm) of the same frame pair."""

    distortion = None  # the colour stream as the device delivers it, rectified

    def __init__(self, camera: RX200L515):
        self.camera = camera
        self._depth: np.ndarray | None = None

    @property
    def intrinsics(self) -> Intrinsics:
        return self.camera.intrinsics_full

    def colour(self) -> np.ndarray:
        colour, depth = self.camera.full_frames()
        self._depth = depth[..., 0]
        return colour

    def depth(self) -> np.ndarray:
        """The depth of the last colour() frame (once), else of a fresh pair: (H, W) uint16 mm."""
        depth, self._depth = self._depth, None
        return depth if depth is not None else self.camera.full_frames()[1][..., 0]


def open_l515(serial_number_or_name: str = "Intel RealSense L515", fps: int = 30, width: int = 320,
              height: int = 180, capture_width: int = 1280, capture_height: int = 720) -> RX200L515:
    """Connect an L515 (clear CameraError when pyrealsense2 or the camera is missing)."""
    cfg = RX200L515Config(serial_number_or_name=serial_number_or_name, fps=fps, width=width, height=height,
                          capture_width=capture_width, capture_height=capture_height)
    try:
        cam = RX200L515(cfg)
        cam.connect()
    except CameraError:
        raise
    except (ValueError, ConnectionError, RuntimeError, TimeoutError) as e:
        raise CameraError(f"RealSense '{serial_number_or_name}': {e}. Is the L515 on a USB 3 port? "
                          f"`lerobot-find-cameras realsense` lists what is connected.") from e
    return cam


def capture_for_calibration(camera: str, tag_family: str | None = None):
    """(colour frame (H, W, 3) uint8, the device's colour intrinsics, the board spec) from a connected L515, for
    ``rx200-calibrate --backend=real``."""
    from rx200_learn.vision.board import load_board

    cam = open_l515(camera)
    try:
        colour, _ = cam.full_frames()
        return colour, cam.intrinsics_full, load_board(family=tag_family)
    finally:
        cam.disconnect()
