"""The layout of ``environment_state``: one home for its parts, sizes and feature names.

Two kinds (``env_state``, the same name in the envs, the LeRobot env config, rx200-record and rx200-eval):
- ``perceived`` (default): what the camera pipeline sees (``rx200_learn.vision.object_state``), computable on the
  real arm:
  ``[slots 5B][goal G][status 3B][tool 3 + 3B + G]`` and with ``near_field`` the near-field group after it;
- ``truth``: the simulator's true block poses (an ablation; the layout of datasets recorded before the perceived
  state): ``[slots 5B][goal G]`` and, with ``tool_state``, the tool features after it.
B = max_blocks slots of [x, y, z (mm, centre), yaw (rad), present]; G = the task's goal vector (xy points, mm);
status = [seen, held, large] per slot; tool = the tool point and each block and goal point relative to it
(``rx200_learn.envs.tool_state``). Either kind with ``grasp_state``: the grasp-pose features last, 5 joints per slot
and per goal point (``rx200_learn.envs.grasp_state``). Datasets keep the truth beside a perceived state under
``rx200_learn.schema.TRUTH_KEY`` (outside the ``observation.`` prefix, so no stock policy reads it as an input).
"""

from __future__ import annotations

from rx200_learn.envs.grasp_state import grasp_state_names
from rx200_learn.envs.tool_state import tool_state_names
from rx200_learn.errors import ConfigError
from rx200_learn.vision.object_state import SLOT_FIELDS, STATUS_FIELDS

ENV_STATES = ("perceived", "truth")


def check_env_state(env_state: str) -> str:
    if env_state not in ENV_STATES:
        raise ConfigError(f"env_state must be one of {list(ENV_STATES)} (perceived: the object state the camera "
                          f"pipeline sees; truth: the simulator's block poses, an ablation), got {env_state!r}")
    return env_state


def default_tool_state(env_state: str, tool_state: bool | None, goal_size: int) -> bool:
    """The tool features are part of the perceived layout (for tasks whose goal vector is xy points, as every
    registered task's is); with the truth they are an option (default off)."""
    if tool_state is None:
        return env_state == "perceived" and goal_size % 2 == 0
    return bool(tool_state)


def environment_state_names(max_blocks: int, goal_size: int, env_state: str = "truth", tool_state: bool = False,
                            near_field: bool = False, grasp_state: bool = False) -> list[str]:
    """Feature names: ``block{i}.{x,y,z,yaw,present}``, ``goal{j}``, (perceived) ``block{i}.{seen,held,large}``,
    then the tool features' names (``tool.x`` ...), then the grasp poses' (``grasp.block0.waist`` ...)."""
    check_env_state(env_state)
    names = [f"block{i}.{f}" for i in range(max_blocks) for f in SLOT_FIELDS]
    names += [f"goal{j}" for j in range(goal_size)]
    if env_state == "perceived":
        names += [f"block{i}.{f}" for i in range(max_blocks) for f in STATUS_FIELDS]
    if tool_state:
        names += tool_state_names(max_blocks, goal_size, near_field)
    if grasp_state:
        names += grasp_state_names(max_blocks, goal_size)
    return names


def environment_state_size(max_blocks: int, goal_size: int, env_state: str = "truth", tool_state: bool = False,
                           near_field: bool = False, grasp_state: bool = False) -> int:
    return len(environment_state_names(max_blocks, goal_size, env_state, tool_state, near_field, grasp_state))


def env_state_of_names(names) -> str:
    """``perceived`` or ``truth``: which kind a recorded environment_state holds, told by its feature names."""
    return "perceived" if any(str(n).endswith(".seen") for n in names or []) else "truth"
