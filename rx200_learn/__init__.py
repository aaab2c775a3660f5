"""rx200-learn: learning-data and policy-evaluation platform for the ReactorX-200 arm.

Layers (imports point down only): scripts (the console entry points) -> demo / calibrate / gui / training -> eval
/ data / policies -> scripted_experts -> hardware's backend, replay, teach -> robots / teleoperators / cameras (the
LeRobot devices) -> envs / hardware's errors, servos, bus, calibration, motion, safety -> tasks -> sim -> vision /
robot. Units: millimetres and radians in every public API.
"""

from rx200_learn.envs import registration as _env_registration  # noqa: F401  (gym ids rx200_learn/*-v0)

__version__ = "0.1.0"
