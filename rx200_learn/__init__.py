"""rx200-learn: learning-data and policy-evaluation platform for the ReactorX-200 arm.

Layers (imports point down only; tests/test_layering.py checks them and that no import goes around a loop): scripts,
gui, demo -> eval, training, calibrate -> policies, data and the devices (robots, teleoperators, cameras, hardware) ->
scripted_experts -> envs -> tasks -> sim -> vision, kinematics, schema, configio, errors. Units: millimetres and
radians in every public API.
"""

from rx200_learn.envs import registration as _env_registration  # noqa: F401  (gym ids rx200_learn/*-v0)

__version__ = "0.1.0"
