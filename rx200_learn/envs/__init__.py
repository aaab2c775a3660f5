"""Gymnasium envs (SimWorld + Task) registered as ``rx200_learn/<EnvName>-v0``, and the LeRobot ``rx200`` env
config (``rx200_learn.envs.lerobot_config``; ``--env.discover_packages_path=rx200_learn.envs`` loads it).

Importing this package is cheap (gymnasium registrations only); ``RX200Env`` and ``make_env`` load the sim lazily.
"""

from rx200_learn.envs.registration import NAMESPACE, TASK_ENV_NAMES, env_id, register_task, task_names

__all__ = ["NAMESPACE", "TASK_ENV_NAMES", "RX200Env", "env_id", "make_env", "register_task", "task_names"]


def __getattr__(name: str):
    if name in ("RX200Env", "make_env"):
        from rx200_learn.envs import rx200_env

        return getattr(rx200_env, name)
    raise AttributeError(f"module 'rx200_learn.envs' has no attribute {name!r}")
