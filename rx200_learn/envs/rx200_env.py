"""RX200Env: a gymnasium env = one SimWorld + one Task, observed and driven like the real arm.

Observation (LeRobot's env convention):
  pixels/overhead    uint8 (H, W, 3) overhead camera at obs_width x obs_height
  agent_pos          float32 (6,): measured joint angles (rad) + measured gripper opening (0 closed .. 1 open)
  environment_state  float32, layout in rx200_learn.envs.state_layout. env_state="perceived" (default): the object
                     state the camera pipeline sees (rx200_learn.vision.object_state: calibrated from the tags at the
                     first reset, cubes detected on a 640x360 RGB-D render every 6th step and tracked in between),
                     the goal as the camera locates it, the slots' [seen, held, large] flags and the tool features.
                     env_state="truth" (an ablation): the simulator's block poses [x, y, z (mm, centre), yaw (rad),
                     present] per layout block, zero-padded to max_blocks (default 16), then the task's goal_vector;
                     with tool_state=True the tool features (rx200_learn.envs.tool_state), with near_field=True
                     their near-field group. Either kind with grasp_state=True: the grasp-pose features last
                     (rx200_learn.envs.grasp_state: the joints of a straight-down grasp at each slot and goal point).
  depth/overhead     uint16 (H, W, 1) depth in mm, only with include_depth=True
info["truth_state"]: the truth layout (slots + goal) at every step, whatever env_state is (for analysis).
Action: float32 (6,) absolute targets: 5 joint angles (rad, clipped to the joint limits) + gripper command in
[0, 1]. Reward: the increase of the task score since the last step (or the score itself, reward="score").
obs_crop=True renders the centre crop of the camera's 16:9 view at obs_width x obs_height (e.g. 320x240).
With render_pixels=False the overhead frame is all zeros (no render): for policies that do not look at it, e.g.
the scripted expert, which renders its own calibrated camera; it saved 55 % of an expert episode's time here.
The score and success are judged from the simulator's truth; scripted experts see only pixels and agent_pos.
"""

from __future__ import annotations

import dataclasses
import functools
import inspect
import math
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from rx200_learn.envs.grasp_state import grasp_state
from rx200_learn.envs.registration import extra_task_path, load_class
from rx200_learn.envs.state_layout import check_env_state, default_tool_state, environment_state_size
from rx200_learn.envs.tool_state import check_near_field, tool_state
from rx200_learn.schema import CAMERA
from rx200_learn.sim.camera_realism import RealismProfile
from rx200_learn.sim.world import Randomization, SimConfig, SimWorld
from rx200_learn.tasks.base import Episode, Task, TaskError, TaskResult, observe_world
from rx200_learn.vision.object_state import SLOT_FIELDS, STREAM_SIZE, ObjectStatePerception

MAX_BLOCKS = 16  # default block slots in environment_state (level 4 layouts have up to 15 blocks)
BLOCK_FIELDS = SLOT_FIELDS  # [x, y, z, yaw, present] per block slot, the truth's and the perceived layout's
STATE_BOUND = 1e5  # mm: |environment_state| bound declared in the observation space
REWARDS = ("delta", "score")


def resolve_task(task: str | type[Task] | Task, level: int | None = None) -> Task:
    """A Task from a registry name (``pick_and_sort``), a ``module:Class`` path, a Task subclass or an instance,
    at ``level`` (default 1; an instance keeps its own level, which ``level`` must then match)."""
    if isinstance(task, Task):
        if level is not None and level != task.level:
            raise TaskError(f"{task.name}: the task instance has level {task.level}, not {level}")
        return task
    level = 1 if level is None else level
    if isinstance(task, type) and issubclass(task, Task):
        return task(level=level)
    if not isinstance(task, str):
        raise TaskError(f"task must be a task name, a 'module:Class' path or a Task, got {task!r}")
    task = extra_task_path(task) or task
    if ":" in task:
        cls = load_class(task)
        if not (isinstance(cls, type) and issubclass(cls, Task)):
            raise TaskError(f"{task!r} is not a rx200_learn.tasks.Task subclass")
        return cls(level=level)
    try:
        from rx200_learn.tasks.registry import TASKS, make_task
    except ModuleNotFoundError as e:
        if e.name != "rx200_learn.tasks.registry":
            raise
        raise TaskError(f"task {task!r}: the task registry (rx200_learn.tasks.registry) is not available; pass a "
                        f"Task subclass or a 'module:Class' path instead") from e
    if task not in TASKS:
        raise TaskError(f"unknown task {task!r}; expected one of {sorted(TASKS)}")
    return make_task(task, level)


def goal_vector(task: Task, episode: Episode) -> np.ndarray:
    """The task's goal_vector(episode) as float32 (empty when the task has none)."""
    fn = getattr(task, "goal_vector", None)
    return np.zeros(0, np.float32) if fn is None else np.asarray(fn(episode), np.float32).ravel()


def goal_size(task: Task) -> int:
    """Length of the task's goal vector (measured on the episode of seed 0)."""
    return len(goal_vector(task, task.sample_episode(np.random.default_rng(0))))


def state_size(task: Task, max_blocks: int = MAX_BLOCKS) -> int:
    """Length of the truth layout for a task: 5 per block slot + the goal vector."""
    return len(BLOCK_FIELDS) * max_blocks + goal_size(task)


def observed_goal_vector(task: Task, episode: Episode, locate) -> np.ndarray:
    """The goal vector as a real arm knows it: tasks with a goal given by clicks (``observed_goal_vector``) locate
    the clicked pixels with ``locate(uv) -> (x, y, z)`` mm; for the others the goal is part of the task's rules."""
    fn = getattr(task, "observed_goal_vector", None)
    if fn is None:
        return goal_vector(task, episode)
    return np.asarray(fn(episode, locate), np.float32).ravel()


def observation_space(height: int, width: int, state_size: int | None, include_depth: bool) -> spaces.Dict:
    """The observation space of an rx200 env or the real arm: pixels (height, width, 3) uint8, agent_pos (6,),
    environment_state (state_size,) unless None, depth (height, width, 1) uint16 mm with include_depth."""
    two_pi = 2 * math.pi
    obs = {"pixels": spaces.Dict({CAMERA: spaces.Box(0, 255, (height, width, 3), np.uint8)}),
           "agent_pos": spaces.Box(np.array([-two_pi] * 5 + [0.0], np.float32),
                                   np.array([two_pi] * 5 + [1.0], np.float32), dtype=np.float32)}
    if state_size is not None:
        obs["environment_state"] = spaces.Box(-STATE_BOUND, STATE_BOUND, (state_size,), np.float32)
    if include_depth:
        obs["depth"] = spaces.Dict({CAMERA: spaces.Box(0, 65535, (height, width, 1), np.uint16)})
    return spaces.Dict(obs)


class RX200Env(gym.Env):
    """The RX200 on the Armlab board doing one task. One SimWorld (one render context) per instance.

    Experts and recorders use ``env.unwrapped.world`` (SimWorld), ``.episode`` (Episode), ``.task`` (Task) and
    ``.last_result`` (TaskResult). ``reset(seed)`` samples the episode with ``np.random.default_rng(seed)``;
    ``reset(options={"episode": ep})`` replays a given episode. Every step holds the action for 1/control_hz s
    (sim time advances on the 1/control_hz grid, to the nearest physics step)."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 30}

    def __init__(self, task: str | type[Task] | Task = "pick_and_sort", level: int | None = None, obs_width: int = 320,
                 obs_height: int = 180, shadows: bool = False, multisample: int = 0, control_hz: float = 30.0,
                 include_depth: bool = False, render_mode: str | None = "rgb_array", reward: str = "delta",
                 max_episode_seconds: float | None = None, max_blocks: int = MAX_BLOCKS,
                 randomization: Randomization | None = None, render_pixels: bool = True, obs_crop: bool = False,
                 env_state: str = "perceived", tool_state: bool | None = None, near_field: bool = False,
                 realism: bool = False, grasp_state: bool = False):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']} or None, got "
                             f"{render_mode!r}")
        if reward not in REWARDS:
            raise ValueError(f"reward must be one of {list(REWARDS)}, got {reward!r}")
        if not (isinstance(control_hz, int | float) and math.isfinite(control_hz) and control_hz > 0):
            raise ValueError(f"control_hz must be a positive number (Hz), got {control_hz!r}")
        self.task = resolve_task(task, level)
        self.control_hz = float(control_hz)
        seconds = self.task.max_episode_seconds if max_episode_seconds is None else float(max_episode_seconds)
        if not seconds > 0:
            raise ValueError(f"max_episode_seconds must be > 0, got {max_episode_seconds!r}")
        self.max_episode_seconds = seconds
        if not (isinstance(max_blocks, int) and max_blocks > 0):
            raise ValueError(f"max_blocks must be a positive int, got {max_blocks!r}")
        self.max_blocks = max_blocks
        self.env_state = check_env_state(env_state)
        self.goal_size = goal_size(self.task)
        self.tool_state = default_tool_state(env_state, tool_state, self.goal_size)
        check_near_field(self.tool_state, near_field)
        self.near_field = bool(near_field)
        self.grasp_state = _flag("grasp_state", grasp_state)
        self.max_episode_steps = math.ceil(round(seconds * self.control_hz, 6))
        self.include_depth = bool(include_depth)
        self.render_pixels = bool(render_pixels)
        self.render_mode = render_mode
        self.reward_type = reward
        self.metadata = {**type(self).metadata, "render_fps": control_hz}
        cfg = SimConfig(obs_width=int(obs_width), obs_height=int(obs_height), obs_crop=bool(obs_crop),
                        shadows=bool(shadows), multisample=int(multisample),
                        randomization=randomization or Randomization(), realism=_flag("realism", realism))
        self.world = SimWorld(cfg)
        physics_hz = 1.0 / self.world.model.opt.timestep
        if self.control_hz > physics_hz:
            self.world.close()
            raise ValueError(f"control_hz={control_hz} exceeds the physics rate ({physics_hz:g} Hz)")
        self.observation_space, self.action_space = self._spaces()
        self.perception = None
        if self.env_state == "perceived":
            intrinsics, distortion = self.world.camera.intrinsics, None
            if self.world.config.realism:  # a distorted lens: K and distortion from a checkerboard, as a user would
                intrinsics, distortion = checkerboard_intrinsics(self.world.realism)
            self.perception = ObjectStatePerception(self.world.board, intrinsics, max_blocks, distortion=distortion)
        self._goal = np.zeros(self.goal_size, np.float32)
        self._truth: np.ndarray | None = None
        self._perception_rng = np.random.default_rng(0)
        self.episode: Episode | None = None
        self.last_result: TaskResult | None = None
        self._steps = 0
        self._image: np.ndarray | None = None
        self._instruction = ""

    # ------------------------------------------------------------------------------------------- spaces
    def _spaces(self) -> tuple[spaces.Dict, spaces.Box]:
        r = self.world.robot
        obs = observation_space(self.world.config.obs_height, self.world.config.obs_width, self.state_size,
                                self.include_depth)
        act = spaces.Box(np.append(r.joint_lower, 0.0).astype(np.float32),
                         np.append(r.joint_upper, 1.0).astype(np.float32), dtype=np.float32)
        return obs, act

    @property
    def state_size(self) -> int:
        """Length of environment_state (rx200_learn.envs.state_layout)."""
        return environment_state_size(self.max_blocks, self.goal_size, self.env_state, self.tool_state,
                                      self.near_field, self.grasp_state)

    @property
    def task_description(self) -> str:
        """The episode's language instruction (LeRobot reads it as the frame's task)."""
        return self._instruction

    # ---------------------------------------------------------------------------------------------- api
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """New episode from the env's RNG (re-seeded with ``seed``), arm at the sleep pose, gripper open."""
        super().reset(seed=seed)
        rng = self.np_random  # == np.random.default_rng(seed) right after seeding
        episode = (options or {}).get("episode")
        if episode is None:
            episode = self.task.sample_episode(rng)
            if seed is not None and episode.seed is None:
                episode = dataclasses.replace(episode, seed=seed)
        if len(episode.layout.blocks) > self.max_blocks:
            raise TaskError(f"{self.task.name} level {self.task.level}: the episode has {len(episode.layout.blocks)}"
                            f" blocks but environment_state holds max_blocks={self.max_blocks}; make the env with a "
                            f"larger max_blocks (LeRobot: --env.max_blocks)")
        world_seed = int(rng.integers(2**63))  # depth noise and domain randomisation
        self.world.reset(episode.layout, seed=world_seed, gripper=1.0)
        # the perceived state's frames draw their depth noise from a stream of their own: an expert that renders
        # its own camera acts the same whatever env_state is
        self._perception_rng = np.random.default_rng([world_seed, 1])
        self.episode, self._steps = episode, 0
        self._instruction = self.task.instruction(episode)
        self.last_result = self.task.evaluate(episode, observe_world(self.world))
        if self.perception is not None:
            # calibrate once (as a user does), again when the camera pose is randomised per episode
            r = self.world.config.randomization
            moved = r.camera_position_mm > 0 or r.camera_rotation_deg > 0
            first = self.perception.calibration is None
            self.perception.start_episode(self.world.render_rgb() if first or moved else None, recalibrate=moved)
            self._perceive()
            self._goal = observed_goal_vector(self.task, episode, self.perception.locate)
            if self._goal.shape != (self.goal_size,) or not np.all(np.isfinite(self._goal)):
                raise TaskError(f"{self.task.name}: the camera could not locate the goal ({self._goal.tolist()}); "
                                f"is the clicked point in view and on the board?")
        else:
            self._goal = goal_vector(self.task, episode)
            if self._goal.shape != (self.goal_size,):
                raise TaskError(f"{self.task.name}.goal_vector returned {self._goal.shape[0]} values, expected "
                                f"{self.goal_size} (it must have a fixed length per task)")
        return self._observation(), self._info(self.last_result)

    def step(self, action):
        if self.episode is None:
            raise gym.error.ResetNeeded("call reset() before step()")
        a = np.asarray(action, dtype=np.float64)
        if a.shape != (6,) or not np.all(np.isfinite(a)):
            raise ValueError(f"action must be 6 finite values (5 joint angles in rad + gripper in [0, 1]), got "
                             f"{action!r}")
        w = self.world
        w.set_joint_targets(np.clip(a[:5], w.robot.joint_lower, w.robot.joint_upper))
        w.set_gripper(float(np.clip(a[5], 0.0, 1.0)))
        self._steps += 1
        w.step(self._steps / self.control_hz - w.time)
        if self.perception is not None:
            self._perceive()
        previous = self.last_result.score
        self.last_result = result = self.task.evaluate(self.episode, observe_world(w))
        reward = result.score - previous if self.reward_type == "delta" else result.score
        return self._observation(), float(reward), bool(result.success), False, self._info(result)

    def render(self) -> np.ndarray | None:
        """The last observation image (H, W, 3) uint8 (rgb_array mode)."""
        if self.render_mode is None:
            return None
        if self._image is None:
            self._image = self.world.render_observation()
        return self._image.copy()

    def close(self) -> None:
        self.world.close()

    # ------------------------------------------------------------------------------------------ helpers
    def _perceive(self) -> None:
        """One control step of the perceived object state (renders the 640x360 RGB-D stream on the steps it looks)."""
        w = self.world
        size = STREAM_SIZE

        def frames():
            return w.render_rgbd(*size, rng=self._perception_rng)
        self.perception.observe(self._steps, w.joint_positions(), w.gripper_position(), frames)

    def truth_state(self) -> np.ndarray:
        """The truth layout: the simulator's block poses per layout block, then the goal vector (float32)."""
        state = np.zeros(len(BLOCK_FIELDS) * self.max_blocks + self.goal_size, np.float32)
        for b in self.world.block_states():
            state[5 * b.index:5 * b.index + 5] = (*b.position, b.yaw, 1.0)
        state[len(BLOCK_FIELDS) * self.max_blocks:] = goal_vector(self.task, self.episode)
        return state

    def _observation(self) -> dict[str, Any]:
        w = self.world
        self._image = w.render_observation() if self.render_pixels else None
        # render_pixels=False: policies that never look at the env's camera (the scripted expert renders its own)
        pixels = self._image.copy() if self._image is not None else np.zeros(
            (w.config.obs_height, w.config.obs_width, 3), np.uint8)
        agent_pos = np.append(w.joint_positions(), w.gripper_position()).astype(np.float32)
        n_blocks = len(BLOCK_FIELDS) * self.max_blocks
        plain = n_blocks + self.goal_size
        self._truth = truth = self.truth_state()
        if self.perception is None:
            parts = [truth]
        else:
            t = self.perception.tracker
            parts = [t.slots_array(), self._goal, t.status_array()]
        base = np.concatenate(parts)
        if self.tool_state:
            parts.append(tool_state(agent_pos, base[:plain], self.max_blocks, self.near_field))
        if self.grasp_state:
            parts.append(grasp_state(base[:plain], self.max_blocks))
        state = np.concatenate(parts).astype(np.float32)
        obs = {"pixels": {CAMERA: pixels}, "agent_pos": agent_pos, "environment_state": state}
        if self.include_depth:
            obs["depth"] = {CAMERA: w.render_observation_depth()[..., None]}
        return obs

    def _info(self, result: TaskResult) -> dict[str, Any]:
        return {"is_success": bool(result.success), "score": float(result.score), "reason": str(result.reason),
                "task": self.task_description, "truth_state": self._truth}


def _flag(name: str, value) -> bool:
    if not isinstance(value, bool | np.bool_):
        raise ValueError(f"{name} must be True or False, got {value!r}")
    return bool(value)


@functools.lru_cache(maxsize=4)
def checkerboard_intrinsics(profile: RealismProfile, views: int = 15, seed: int = 0):
    """(Intrinsics, distortion (5,)) from ``views`` checkerboard views rendered through ``profile``'s camera (once
    per process and profile: the lens does not change between episodes)."""
    from rx200_learn.sim.checkerboard import render_checkerboard_views
    from rx200_learn.vision.calibration import calibrate_intrinsics

    ic = calibrate_intrinsics(render_checkerboard_views(views, np.random.default_rng(seed), realism=profile))
    return ic.intrinsics, ic.distortion


_ENV_KWARGS = frozenset(inspect.signature(RX200Env.__init__).parameters) - {"self"}


class EpisodeLimit(gym.wrappers.TimeLimit):
    """TimeLimit that passes the episode's ``task_description`` through (Gymnasium 1.x wrappers forward no
    attributes; LeRobot's vector envs read it from the outermost env as the language prompt)."""

    @property
    def task_description(self) -> str:
        return self.env.unwrapped.task_description


def make_env(task: str | type[Task] | Task = "pick_and_sort", **kwargs) -> gym.Env:
    """The gym entry point: RX200Env wrapped in EpisodeLimit(ceil(max_episode_seconds * control_hz)).

    ``task`` is a registry name, a ``module:Class`` path, a Task subclass or instance; kwargs are RX200Env's."""
    unknown = sorted(set(kwargs) - _ENV_KWARGS)
    if unknown:
        raise TypeError(f"unknown rx200 env argument(s) {unknown}; valid: {sorted(_ENV_KWARGS - {'task'})}")
    env = RX200Env(task, **kwargs)
    return EpisodeLimit(env, env.max_episode_steps)
