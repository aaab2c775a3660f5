"""MuJoCo world of the RX200 on the Armlab board: arm, friction gripper, board, AprilTags, blocks, RGB-D camera.

mm and rad in the API; the conversion to MuJoCo's metres happens in ``mjcf`` and ``world`` only.
"""

from rx200_learn.sim.layout import BlockSpec, Layout, LayoutError, PlacedBlock
from rx200_learn.sim.world import BlockState, Randomization, SimConfig, SimWorld

__all__ = ["BlockSpec", "BlockState", "Layout", "LayoutError", "PlacedBlock", "Randomization", "SimConfig",
           "SimWorld"]
