"""LeRobot plugin: registers ``--teleop.type=rx200_leader`` (a second RX200 with its torque off) and
``--teleop.type=rx200_keyboard`` (keyboard end-effector jogging through the analytic IK)."""

from rx200_learn.teleoperators.rx200_keyboard.config_rx200_keyboard import RX200KeyboardConfig
from rx200_learn.teleoperators.rx200_keyboard.rx200_keyboard import RX200Keyboard
from rx200_learn.teleoperators.rx200_leader.config_rx200_leader import RX200LeaderConfig
from rx200_learn.teleoperators.rx200_leader.rx200_leader import RX200Leader

__all__ = ["RX200Keyboard", "RX200KeyboardConfig", "RX200Leader", "RX200LeaderConfig"]
