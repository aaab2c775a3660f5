"""LeRobot plugin: registers ``--teleop.type=rx200_leader`` (a second RX200 with its torque off)."""

from rx200_learn.hardware.config_rx200_leader import RX200LeaderConfig
from rx200_learn.hardware.rx200_leader import RX200Leader

__all__ = ["RX200Leader", "RX200LeaderConfig"]
