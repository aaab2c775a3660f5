"""RX200 model and kinematics (numpy only): PoE forward kinematics, analytic IK, calibration, timing.

Millimetres and radians everywhere. The public names live here; each submodule does one job.
"""

from rx200_learn.errors import UnreachableError
from rx200_learn.kinematics.calibration import JointOffsetFit, estimate_joint_offsets, suggest_calibration_poses
from rx200_learn.kinematics.fk import (
    forward,
    forward_batch,
    position_jacobian,
    space_jacobian,
    tool_pitch,
    tool_roll,
)
from rx200_learn.kinematics.ik import BatchSolution, inverse, inverse_batch, top_down_roll
from rx200_learn.kinematics.model import RobotModel, default_model, load_robot_model
from rx200_learn.kinematics.numerical_ik import inverse_numerical, target_pose
from rx200_learn.kinematics.timing import (
    Segment,
    Trajectory,
    fast_move_time,
    paper_move_time,
    plan_fast,
    plan_paper,
)

__all__ = [
    "BatchSolution", "JointOffsetFit", "RobotModel", "Segment", "Trajectory", "UnreachableError",
    "default_model", "estimate_joint_offsets", "fast_move_time", "forward", "forward_batch", "inverse",
    "inverse_batch", "inverse_numerical", "load_robot_model", "paper_move_time", "plan_fast", "plan_paper",
    "position_jacobian", "space_jacobian", "suggest_calibration_poses", "target_pose", "tool_pitch",
    "tool_roll", "top_down_roll",
]
