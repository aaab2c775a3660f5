"""rx200-learn: learning-data and policy-evaluation platform for the ReactorX-200 arm.

Layers (imports point down only): eval / data / policies -> scripted_experts -> envs / hardware -> tasks -> sim
-> vision / robot. Units: millimetres and radians in every public API.
"""

__version__ = "0.1.0"
