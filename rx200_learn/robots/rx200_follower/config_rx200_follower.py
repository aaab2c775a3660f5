"""LeRobot config ``rx200_follower``: ``lerobot-record --robot.type=rx200_follower --robot.port=/dev/ttyDXL``.

Imports only LeRobot's config classes, so discovery stays cheap; the robot class is RX200Follower in
``rx200_learn.robots.rx200_follower.rx200_follower`` (LeRobot finds it by name).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from lerobot.cameras import CameraConfig
from lerobot.robots.config import RobotConfig


@RobotConfig.register_subclass("rx200_follower")
@dataclass
class RX200FollowerConfig(RobotConfig):
    """The real RX200. Units: rad, s. ``cameras``: e.g. ``{overhead: {type: rx200_l515, serial_number_or_name:
    L515, width: 320, height: 180, fps: 30}}`` (the sim's camera key and size)."""

    port: str = "/dev/ttyDXL"  # the U2D2's port (Interbotix's udev rule names it ttyDXL)
    cameras: dict[str, CameraConfig] = field(default_factory=dict)
    wrist_angle_model: str = "xl430-w250"  # xm430-w350 on the course arms
    reversed_joints: list[str] = field(default_factory=lambda: ["elbow", "wrist_angle"])  # + the shadow, always
    gripper_pressure: float = 0.5  # grip PWM 150 + 200 p (of 885)
    # Each streamed goal (send_action) is one time-based profile of this length: smooth at 30 Hz, lag ~ 1 period.
    stream_move_time_s: float = 0.1
    stream_accel_time_s: float = 0.03
    # Slow-down of single moves (to the start pose, to sleep) relative to the paper's timing rule.
    move_slow_factor: float = 1.5
    calibration_mode: str = "zero_pose"  # zero_pose: fit the offsets at the zero pose; factory: offsets 0
    sleep_on_disconnect: bool = True  # go to the sleep pose, then torque off (never drop the arm mid-air)

    def __post_init__(self):
        super().__post_init__()
        if self.calibration_mode not in ("zero_pose", "factory"):
            raise ValueError(f"robot.calibration_mode must be zero_pose or factory, got {self.calibration_mode!r}")
        if not 0.0 <= self.gripper_pressure <= 1.0:
            raise ValueError(f"robot.gripper_pressure must lie in [0, 1], got {self.gripper_pressure}")
        if not 0.0 < 2 * self.stream_accel_time_s <= self.stream_move_time_s:
            raise ValueError("robot.stream_accel_time_s must be > 0 and at most half of stream_move_time_s")
        if self.move_slow_factor < 1.0:
            raise ValueError(f"robot.move_slow_factor must be >= 1, got {self.move_slow_factor}")
