"""The real RX200 and its RealSense camera, with the sim env's names (LeRobot ``rx200_follower``, ``rx200_leader``).

Modules, one job each: ``errors``, ``servos`` (ids, models, units), ``bus`` (the servo chain on LeRobot's
Dynamixel bus), ``calibration`` (zero-pose fit), ``motion`` (timed moves, safe stop), ``config_rx200_follower`` /
``rx200_follower`` (the Robot), ``config_rx200_leader`` / ``rx200_leader`` (the leader-arm teleoperator),
``realsense`` (the L515 with aligned depth in mm), ``safety`` (episode checks), ``replay`` (rx200-replay),
``teach`` (rx200-teach), ``backend`` (RealArmBackend for recorders), ``expert`` (the scripted expert on the arm).
Importing this package is cheap; nothing here touches a port until ``connect()``.
"""

_LAZY = {
    "RX200Follower": "rx200_learn.hardware.rx200_follower",
    "RX200FollowerConfig": "rx200_learn.hardware.config_rx200_follower",
    "RX200Leader": "rx200_learn.hardware.rx200_leader",
    "RX200LeaderConfig": "rx200_learn.hardware.config_rx200_leader",
    "RX200L515": "rx200_learn.hardware.realsense",
    "RX200L515Config": "rx200_learn.hardware.realsense",
    "RealArmBackend": "rx200_learn.hardware.backend",
}

__all__ = sorted(_LAZY)


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'rx200_learn.hardware' has no attribute {name!r}")
