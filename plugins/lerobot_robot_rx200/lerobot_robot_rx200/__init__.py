"""LeRobot plugin: registers ``--robot.type=rx200_follower`` and the ``rx200_l515`` camera type."""

from rx200_learn.cameras.l515.config_rx200_l515 import RX200L515Config
from rx200_learn.robots.rx200_follower.config_rx200_follower import RX200FollowerConfig
from rx200_learn.robots.rx200_follower.rx200_follower import RX200Follower

__all__ = ["RX200Follower", "RX200FollowerConfig", "RX200L515Config"]
