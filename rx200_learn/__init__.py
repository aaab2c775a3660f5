"""rx200-learn: learning-data and policy-evaluation platform for the ReactorX-200 arm.

Layers (imports point down only): eval / data / policies -> scripted_experts -> envs / hardware -> tasks -> sim
-> vision / robot. Units: millimetres and radians in every public API.
"""

from rx200_learn.envs import registration as _env_registration  # noqa: F401  (gym ids rx200_learn/*-v0)

__version__ = "0.1.0"
