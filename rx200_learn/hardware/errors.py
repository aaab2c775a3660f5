"""Typed errors of the real arm and camera. Each message says what was wrong and what to do."""

from rx200_learn.errors import RX200Error


class HardwareError(RX200Error):
    """Something about the real arm or camera is wrong (wiring, configuration, calibration)."""


class ServoError(HardwareError):
    """A servo reported a hardware error (overload, overheating, voltage, encoder) or stopped answering."""


class UnsafeMotionError(HardwareError, ValueError):
    """A command or a whole episode would leave the joint, velocity or board limits; nothing was moved."""


class CameraError(HardwareError):
    """The RealSense camera (or pyrealsense2) is missing or does not deliver the requested streams."""
