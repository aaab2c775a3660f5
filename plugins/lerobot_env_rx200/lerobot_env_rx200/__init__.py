"""LeRobot plugin: registers ``--env.type=rx200`` (the MuJoCo RX200 task envs)."""

from rx200_learn.envs.lerobot_config import RX200EnvConfig

__all__ = ["RX200EnvConfig"]
