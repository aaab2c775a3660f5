"""LeRobot ``EnvConfig`` ``rx200``: ``lerobot-eval --env.type=rx200 --env.task=pick_and_sort --env.level=2``.

Without the packaged plugin (a ``lerobot_env_*`` distribution), load it with
``--env.discover_packages_path=rx200_learn.envs`` (LeRobot imports that package and every submodule; it must be a
package, not a module). The stock ``EnvConfig.create_envs`` builds ``gym.make(gym_id, **gym_kwargs)``; this config
overrides ``gym_id`` (``rx200_learn/<EnvName>-v0`` instead of ``gym_rx200/<task>``) and ``package_name``.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass, field

from lerobot.configs import FeatureType, PolicyFeature
from lerobot.envs.configs import EnvConfig
from lerobot.utils.constants import ACTION

from rx200_learn.envs import registration, tool_action  # noqa: F401  (registers the tool-space actions' IK step)
from rx200_learn.envs.rx200_env import MAX_BLOCKS, goal_size, resolve_task
from rx200_learn.envs.state_layout import check_env_state, default_tool_state, environment_state_names
from rx200_learn.envs.tool_state import check_near_field
from rx200_learn.errors import ConfigError
from rx200_learn.schema import (
    ACTION_NAMES,
    CAMERA,
    ENV_STATE_KEY,
    IMAGE_KEY,
    ROBOT_TYPE,
    STATE_KEY,
    dataset_features,
)
from rx200_learn.sim.world import Randomization

PIXELS_KEY = f"pixels/{CAMERA}"


def _features_map() -> dict[str, str]:
    return {ACTION: ACTION, "agent_pos": STATE_KEY, "environment_state": ENV_STATE_KEY, PIXELS_KEY: IMAGE_KEY}


@EnvConfig.register_subclass("rx200")
@dataclass
class RX200EnvConfig(EnvConfig):
    """The RX200 sim envs for LeRobot. ``task``: a task name (``pick_and_sort``, ...) or a ``module:Class`` path to
    a Task subclass; ``fps`` is the control rate (Hz); camera obs_width x obs_height (16:9); episode length
    ``max_episode_seconds`` (default: the task's)."""

    task: str | None = "pick_and_sort"
    level: int = 1
    fps: int = 30
    obs_width: int = 320
    obs_height: int = 180
    shadows: bool = False
    multisample: int = 0
    max_episode_seconds: float | None = None
    max_blocks: int = MAX_BLOCKS  # block slots in environment_state
    # environment_state: perceived (the object state the camera pipeline sees, the default) | truth (the
    # simulator's block poses: an ablation); layout in rx200_learn.envs.state_layout
    env_state: str = "perceived"
    # the tool point, blocks and goal relative to it: part of the perceived layout; with env_state=truth off unless
    # set (a truth checkpoint trained with --inputs=...,tool)
    tool_state: bool | None = None
    near_field: bool = False  # with tool_state: also their near-field group (trained with --inputs=...,tool,near)
    grasp_state: bool = False  # the grasp poses of every slot and goal point, last (trained with --inputs=...,grasp)
    reward: str = "delta"  # "delta": score increase per step; "score": the score itself
    realism: bool = False  # the camera as imperfect as the real L515 (rx200_learn.sim.camera_realism); false: ideal
    render_mode: str = "rgb_array"
    randomization: Randomization = field(default_factory=Randomization)  # domain randomisation (off)
    features: dict[str, PolicyFeature] = field(default_factory=dict)
    features_map: dict[str, str] = field(default_factory=_features_map)

    def __post_init__(self):
        try:
            self._check_and_describe()
        except ConfigError as e:
            # draccus reports a config that fails inside a choice (``--robot.env.task=nope`` under
            # ``--robot.type=sim``) only as "Couldn't instantiate class RX200EnvConfig": say why on stderr first
            print(f"rx200 env config: {e}", file=sys.stderr)
            raise

    def _check_and_describe(self) -> None:
        if not self.task:
            raise ConfigError(f"env.task is required: one of {registration.task_names()} or 'module:Class'")
        try:
            self.gym_id  # noqa: B018  (registers module:Class tasks; fails early on unknown names)
        except KeyError as e:
            raise ConfigError(f"env.task: {e.args[0]}") from e
        task = resolve_task(self.task, self.level)
        check_env_state(self.env_state)
        for name in ("realism", "grasp_state"):
            if not isinstance(getattr(self, name), bool):
                raise ConfigError(f"env.{name} must be true or false, got {getattr(self, name)!r}")
        self._goal_size = goal_size(task)
        check_near_field(self._tool_state, self.near_field)
        size = len(self.environment_state_names(self._goal_size))
        self.features = {
            ACTION: PolicyFeature(type=FeatureType.ACTION, shape=(len(ACTION_NAMES),)),
            "agent_pos": PolicyFeature(type=FeatureType.STATE, shape=(len(ACTION_NAMES),)),
            "environment_state": PolicyFeature(type=FeatureType.ENV, shape=(size,)),
            PIXELS_KEY: PolicyFeature(type=FeatureType.VISUAL, shape=(self.obs_height, self.obs_width, 3)),
        }

    @property
    def _tool_state(self) -> bool:
        return default_tool_state(self.env_state, self.tool_state, self._goal_size)

    def environment_state_names(self, goal_len: int) -> list[str]:
        return environment_state_names(self.max_blocks, goal_len, self.env_state, self._tool_state, self.near_field,
                                       self.grasp_state)

    @property
    def package_name(self) -> str:
        return "rx200_learn.envs"

    @property
    def gym_id(self) -> str:
        """``rx200_learn/<EnvName>-v0`` (evaluated in every env worker, so ``module:Class`` tasks register there)."""
        return registration.env_id(self.task)

    @property
    def gym_kwargs(self) -> dict:
        return {"level": self.level, "control_hz": self.fps, "obs_width": self.obs_width,
                "obs_height": self.obs_height, "shadows": self.shadows, "multisample": self.multisample,
                "max_episode_seconds": self.max_episode_seconds, "max_blocks": self.max_blocks, "reward": self.reward,
                "env_state": self.env_state, "tool_state": self._tool_state, "near_field": self.near_field,
                "grasp_state": self.grasp_state, "render_mode": self.render_mode, "randomization": self.randomization,
                "realism": self.realism}

    def get_env_processors(self):
        """LeRobot's env pipelines: identity but for one declaration, ``GoalActionAsJoints`` (a goal-relative
        checkpoint's own postprocessor turns its 9 values into the 6 joint targets; lerobot-eval's checkpoint check
        reads only these pipelines' features)."""
        from lerobot.processor import PolicyProcessorPipeline

        from rx200_learn.envs.tool_action import GoalActionAsJoints

        return PolicyProcessorPipeline(steps=[]), PolicyProcessorPipeline(steps=[GoalActionAsJoints()])

    def sim_settings(self) -> dict:
        """LeRobot 0.7's simulator settings (``lerobot.sim``): this gym env with absolute joint-position actions
        (rad, gripper 0-1) named as the real follower's (``waist.pos`` ... ``gripper.pos``), so that
        ``--robot.type=sim --robot.env.type=rx200`` and ``--robot.type=rx200_follower`` take one policy and one
        teleoperator."""
        return {"type": "gym", "task": self.task, "fps": self.fps, "control_mode": "position",
                "semantics": "rx200-position-v1", "state_names": list(ACTION_NAMES),
                "action_names": list(ACTION_NAMES), "robot_type": ROBOT_TYPE,
                "kwargs": {"gym_id": self.gym_id, "gym_kwargs": self.gym_kwargs,
                           "disable_env_checker": self.disable_env_checker}}

    def dataset_features(self, use_video: bool = True) -> dict[str, dict]:
        """LeRobotDataset features with names (for recorders), from the one builder ``schema.dataset_features``."""
        return dataset_features(self.obs_height, self.obs_width, self.environment_state_names(self._goal_size),
                                video=use_video)
