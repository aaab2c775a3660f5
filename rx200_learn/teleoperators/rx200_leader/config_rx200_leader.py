"""LeRobot config ``rx200_leader``: a second RX200 with its torque off, moved by hand, as a teleoperator.

``lerobot-record --robot.type=rx200_follower --robot.port=/dev/ttyDXL --teleop.type=rx200_leader
--teleop.port=/dev/ttyDXL_leader ...``: its action keys are the follower's (``waist.pos .. gripper.pos``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from lerobot.teleoperators.config import TeleoperatorConfig


@TeleoperatorConfig.register_subclass("rx200_leader")
@dataclass
class RX200LeaderConfig(TeleoperatorConfig):
    """The leader RX200 (same servo chain as the follower). Its calibration uses the same zero pose."""

    port: str = "/dev/ttyDXL_leader"
    wrist_angle_model: str = "xl430-w250"
    reversed_joints: list[str] = field(default_factory=lambda: ["elbow", "wrist_angle"])
    calibration_mode: str = "zero_pose"  # zero_pose | factory

    def __post_init__(self):
        if self.calibration_mode not in ("zero_pose", "factory"):
            raise ValueError(f"teleop.calibration_mode must be zero_pose or factory, got {self.calibration_mode!r}")
