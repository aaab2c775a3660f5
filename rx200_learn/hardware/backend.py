"""RealArmBackend: the real RX200 + L515 as an ``rx200_learn.envs.backend.ArmBackend`` (the sim env's reset / step /
close), for ``rx200-record --backend=real`` and the control panel.

Observations have the sim env's keys, shapes and dtypes: ``pixels/overhead`` (H, W, 3) uint8 (a 4:3 size is
centre-cropped from the camera's 16:9, like the sim's ``obs_crop``), ``agent_pos`` (6,) float32 (5 joints in rad +
the measured gripper opening), ``environment_state`` float32 (with ``env_state="perceived"``, the default) and
``depth/overhead`` (H, W, 1) uint16 mm with ``include_depth``. ``environment_state`` is the sim's perceived layout
(``rx200_learn.envs.state_layout``) made by the same ``ObjectStatePerception`` as in the sim: calibrated from the
board's AprilTags at the first reset (a PerceptionError when none are in view), cubes detected every 6th step on
the camera's full-resolution pair downscaled to 640x360, tracked in between from the measured joints and gripper.
The goal vector is the task's rule (empty for most tasks); click_to_grab's comes from its clicks, ``goal={"p1": [u,
v], "p2": [u, v]}`` (pixels of the 1280x720 colour stream), located on the depth. ``env_state=None`` leaves
``environment_state`` out (and the tags need not be in view). ``step`` sends the action, waits for the next control
tick (1 / fps s after the previous one) and observes. Nothing judges success on the real board: ``judge`` (a
callable, e.g. asking the operator) may; otherwise ``is_success`` stays False.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable

import cv2
import numpy as np

from rx200_learn.errors import ConfigError, RX200Error
from rx200_learn.hardware.errors import UnsafeMotionError
from rx200_learn.hardware.motion import Clock
from rx200_learn.robots.rx200_follower.rx200_follower import ACTION_KEYS, make_follower
from rx200_learn.schema import CAMERA
from rx200_learn.tasks.real_board import real_episode
from rx200_learn.vision.object_state import ObjectStatePerception, PerceptionError

CAMERA_ASPECT = 16 / 9


def camera_size(obs_width: int, obs_height: int) -> tuple[tuple[int, int], bool]:
    """((width, height) to deliver from the 16:9 camera, whether to centre-crop to obs_width afterwards)."""
    if abs(obs_width / obs_height - CAMERA_ASPECT) < 1e-2:
        return (obs_width, obs_height), False
    width = int(round(obs_height * CAMERA_ASPECT))
    if obs_width > width:
        raise ValueError(f"{obs_width}x{obs_height} is wider than the camera's 16:9; use e.g. {width}x{obs_height}")
    return (width, obs_height), True


def stream_frames(colour: np.ndarray, depth: np.ndarray, size: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """A colour (H, W, 3) uint8 + depth (H, W[, 1]) uint16 mm pair at ``size`` (width, height): colour by area
    averaging, depth by nearest neighbour (no depth mixed across an edge)."""
    depth = depth[..., 0] if depth.ndim == 3 else depth
    if colour.shape[1::-1] != tuple(size):
        colour = cv2.resize(colour, size, interpolation=cv2.INTER_AREA)
    if depth.shape[::-1] != tuple(size):
        depth = cv2.resize(depth, size, interpolation=cv2.INTER_NEAREST)
    return colour, depth


def instruction_for(task: str, level: int = 1) -> str:
    """The task's language instruction for a real-board episode (the dataset frames' task); tasks whose
    instruction names blocks of the sampled layout (teach_and_repeat), and free text, give the text itself."""
    from rx200_learn.envs.rx200_env import resolve_task

    try:
        t = resolve_task(task, level)
        return t.instruction(real_episode(t))
    except (RX200Error, LookupError, ValueError, TypeError):
        return str(task)


def _task_of(task, level: int):
    """The Task of a registry name, ``module:Class`` path or Task; None for free text or no task."""
    if not task:
        return None
    from rx200_learn.envs.rx200_env import resolve_task

    try:
        return resolve_task(task, level)
    except (RX200Error, LookupError, ValueError, TypeError, ImportError):
        return None


class RealArmBackend:
    """Gym-like backend on the real arm. ``robot`` / ``camera`` may be given (tests, the GUI); otherwise they are
    built from ``port``, ``robot_id``, ``calibration_dir`` and ``camera_name`` and connected here. Left out, those
    come from the environment (RX200_PORT, RX200_ROBOT_ID, RX200_CALIBRATION_DIR, RX200_CAMERA), so a recorder that
    passes only the sizes can still be pointed at the arm, else the defaults below. ``task``: a task name (its
    instruction becomes ``task_description``, the frames' task; its goal rule gives the goal vector) or free text
    (no goal). ``env_state``: "perceived" or None (module docstring); ``goal``: click_to_grab's clicks
    ``{"p1": [u, v], "p2": [u, v]}`` (1280x720 colour pixels; ``reset(options={"goal": ...})`` changes them);
    ``max_blocks`` (default 16), ``near_field`` and ``grasp_state`` as in the sim env; ``board``: the BoardSpec (default
    rx200_learn/configs/scene/board.yaml)."""

    def __init__(self, obs_width: int = 320, obs_height: int = 180, fps: int = 30, include_depth: bool = False,
                 obs_crop: bool | None = None, max_episode_seconds: float | None = None, task: str = "",
                 level: int = 1, env_state: str | None = "perceived", goal: dict | None = None,
                 max_blocks: int | None = None, near_field: bool = False, grasp_state: bool = False,
                 port: str | None = None, robot_id: str | None = None, calibration_dir: str | None = None,
                 camera_name: str | None = None, robot=None, camera=None, clock: Clock | None = None,
                 on_reset: Callable[[], None] | None = None, judge: Callable[[], bool] | None = None, board=None):
        del obs_crop  # decided by the size (camera_size), as the sim does
        if not (isinstance(fps, int | float) and fps > 0):
            raise ValueError(f"fps must be positive, got {fps!r}")
        self.fps, self.include_depth = float(fps), bool(include_depth)
        self.task_description = instruction_for(task, level) if task else ""  # a task name -> its instruction
        self.task = _task_of(task, level)
        self.grasp_state = bool(grasp_state)
        self._setup_state(env_state, goal, max_blocks, near_field)  # before connecting: a bad goal is refused here
        self.obs_size = (int(obs_width), int(obs_height))
        self.camera_size, self._crop = camera_size(*self.obs_size)
        self.max_episode_steps = None if max_episode_seconds is None else math.ceil(max_episode_seconds * fps)
        self.clock = clock or Clock()
        self.on_reset, self.judge = on_reset, judge
        env = os.environ.get
        port = port or env("RX200_PORT", "/dev/ttyDXL")
        camera_name = camera_name or env("RX200_CAMERA", "Intel RealSense L515")
        self.robot = robot or make_follower(port, robot_id or env("RX200_ROBOT_ID", "rx200"),
                                            calibration_dir or env("RX200_CALIBRATION_DIR"), self.clock)
        self.camera = camera
        if not self.robot.is_connected:
            self.robot.connect_calibrated()
        if self.camera is None:
            from rx200_learn.cameras.l515.rx200_l515 import open_l515

            self.camera = open_l515(camera_name, fps=int(fps), width=self.camera_size[0], height=self.camera_size[1])
        self.perception = None
        if self.env_state is not None:
            from rx200_learn.vision.board import load_board

            k = getattr(self.camera, "intrinsics_full", None)
            if k is None:
                self.close()
                raise PerceptionError("the camera gives no colour intrinsics (intrinsics_full): is it connected?")
            self.perception = ObjectStatePerception(board or load_board(), k, self.max_blocks)
        self._steps = 0
        self._tick = self.clock.now()

    def _setup_state(self, env_state: str | None, goal: dict | None, max_blocks: int | None, near_field: bool
                     ) -> None:
        from rx200_learn.envs.rx200_env import MAX_BLOCKS, goal_size
        from rx200_learn.envs.state_layout import check_env_state, default_tool_state
        from rx200_learn.envs.tool_state import check_near_field

        max_blocks = MAX_BLOCKS if max_blocks is None else max_blocks
        if env_state is not None and check_env_state(env_state) == "truth":
            raise ConfigError("env_state='truth' is the simulator's block poses: the real arm has none; use "
                              "env_state='perceived' (the camera's object state) or None (no environment_state)")
        if not (isinstance(max_blocks, int) and max_blocks > 0):
            raise ValueError(f"max_blocks must be a positive int, got {max_blocks!r}")
        self.env_state, self.max_blocks, self.near_field = env_state, max_blocks, bool(near_field)
        self.goal_size = 0
        if self.task is not None and env_state is not None:
            self.goal_size = goal_size(self.task)
        self.tool_state = env_state is not None and default_tool_state(env_state, None, self.goal_size)
        if env_state is not None:
            check_near_field(self.tool_state, self.near_field)
        self.episode = self._real_episode(goal)
        self._goal: np.ndarray | None = None

    def _real_episode(self, goal: dict | None):
        """The Episode the real arm knows (no layout; the goal), checked when environment_state needs the goal."""
        if self.task is None:
            return None
        if self.env_state is None:
            try:
                return real_episode(self.task, goal)
            except RX200Error:
                return None  # the goal is not needed without environment_state
        for key in ("p1", "p2"):
            uv = (goal or {}).get(key)
            if uv is not None and not (np.shape(uv) == (2,) and np.all(np.isfinite(np.asarray(uv, float)))):
                raise ConfigError(f"goal[{key!r}] must be a pixel [u, v] of the 1280x720 colour stream, got {uv!r}")
        try:
            return real_episode(self.task, goal)
        except RX200Error as exc:
            raise ConfigError(f"{exc}: environment_state holds the goal the camera locates from those clicks. Pass "
                              f"RealArmBackend(goal=...) (the GUI's clicks) or reset(options={{'goal': ...}}), or "
                              f"env_state=None (rx200-record: --dataset.environment_state=false)") from None

    @property
    def unwrapped(self):
        return self

    @property
    def camera_source(self):
        """The camera as the expert's Camera protocol (full-size colour + aligned depth, device intrinsics)."""
        from rx200_learn.cameras.l515.rx200_l515 import L515Source

        return L515Source(self.camera)

    @property
    def state_size(self) -> int:
        """Length of environment_state (0 with env_state=None)."""
        return len(self.environment_state_names)

    @property
    def environment_state_names(self) -> list[str]:
        """environment_state's feature names (rx200_learn.envs.state_layout); [] with env_state=None."""
        from rx200_learn.envs.state_layout import environment_state_names

        if self.env_state is None:
            return []
        return environment_state_names(self.max_blocks, self.goal_size, self.env_state, self.tool_state,
                                       self.near_field, self.grasp_state)

    @property
    def observation_space(self):
        """The sim env's observation space (gymnasium spaces) at this backend's sizes."""
        from rx200_learn.envs.rx200_env import observation_space

        w, h = self.obs_size
        return observation_space(h, w, self.state_size if self.perception is not None else None, self.include_depth)

    # -------------------------------------------------------------------------------------------- api
    def reset(self, seed: int | None = None, options: dict | None = None):
        """Arm to the sleep pose with the gripper open (slowly); ``on_reset`` lets the operator set the board; then
        (env_state) calibrate the camera from the tags if not yet, and start tracking the cubes.
        ``options={"goal": {...}}``: new clicks for this and later episodes."""
        if options and "goal" in options:
            self.episode = self._real_episode(options["goal"])
        self.robot.move_to(self.robot.model.sleep_pose, gripper=1.0)
        if self.on_reset is not None:
            self.on_reset()
        self._steps, self._tick = 0, self.clock.now()
        frames = None
        if self.perception is not None:
            colour, depth = self.camera.full_frames()
            try:
                self.perception.start_episode(colour if self.perception.calibration is None else None)
            except PerceptionError as exc:
                raise PerceptionError(f"{exc}. On the real arm, env_state=None (rx200-record: "
                                      f"--dataset.environment_state=false) leaves environment_state out") from exc
            self._goal = None  # located on the first look
            frames = lambda: stream_frames(colour, depth, self.perception.stream_size)  # noqa: E731
        return self._observation(frames), {"is_success": False, "score": 0.0, "task": self.task_description,
                                           "seed": seed}

    def step(self, action):
        if self.perception is not None and self._goal is None:
            raise PerceptionError("call reset() before step(): it calibrates the camera and starts the object state")
        a = np.asarray(action, dtype=np.float64).reshape(-1)
        if a.shape != (6,) or not np.all(np.isfinite(a)):
            raise UnsafeMotionError(f"action must be 6 finite values (5 joints in rad + gripper in [0, 1]), got "
                                    f"{action!r}; nothing was sent")
        self.robot.send_action(dict(zip(ACTION_KEYS, a.tolist(), strict=True)))
        self._tick += 1.0 / self.fps
        wait = self._tick - self.clock.now()
        if wait > 0:
            self.clock.sleep(wait)
        else:
            self._tick = self.clock.now()  # late: do not try to catch up
        self._steps += 1
        obs = self._observation()
        truncated = self.max_episode_steps is not None and self._steps >= self.max_episode_steps
        success = bool(self.judge()) if self.judge is not None and truncated else False
        return obs, 0.0, success, bool(truncated), {"is_success": success, "score": float(success),
                                                    "reason": "", "task": self.task_description}

    def set_torque(self, on: bool) -> None:
        """Torque off to move the arm by hand (teaching), on to hold it where it was left."""
        self.robot.set_torque(on)

    def close(self) -> None:
        """Rest (sleep pose, torque off once there) and disconnect."""
        try:
            if self.robot.is_connected:
                self.robot.disconnect()
        finally:
            if self.camera is not None and self.camera.is_connected:
                self.camera.disconnect()

    # ---------------------------------------------------------------------------------------- helpers
    def _frame(self, image: np.ndarray) -> np.ndarray:
        if not self._crop:
            return image
        x0 = (image.shape[1] - self.obs_size[0]) // 2
        return image[:, x0:x0 + self.obs_size[0]]

    def _stream(self) -> tuple[np.ndarray, np.ndarray]:
        """A fresh full-resolution pair at the perception's stream size (640x360)."""
        return stream_frames(*self.camera.full_frames(), self.perception.stream_size)

    def _goal_vector(self) -> np.ndarray:
        """The goal vector as the real arm knows it: the clicks located on the depth, else the task's rule."""
        from rx200_learn.envs.rx200_env import observed_goal_vector

        if self.task is None or self.goal_size == 0:
            return np.zeros(0, np.float32)
        try:
            goal = observed_goal_vector(self.task, self.episode, self.perception.locate)
        except (KeyError, IndexError) as exc:
            raise ConfigError(f"{self.task.name}: its goal vector needs the sampled layout ({exc!r}), which the real "
                              f"board does not have; use env_state=None") from exc
        if goal.shape != (self.goal_size,) or not np.all(np.isfinite(goal)):
            raise PerceptionError(f"{self.task.name}: the camera could not locate the goal ({goal.tolist()}); is "
                                  f"the clicked point in view, on the board, with depth under it?")
        return goal

    def _environment_state(self, agent_pos: np.ndarray) -> np.ndarray:
        """[slots 5B][goal G][status 3B][tool features][grasp poses], as the sim env's perceived layout (float32)."""
        from rx200_learn.envs.grasp_state import grasp_state
        from rx200_learn.envs.tool_state import tool_state

        t = self.perception.tracker
        parts = [t.slots_array(), self._goal, t.status_array()]
        plain = np.concatenate(parts[:2])
        if self.tool_state:
            parts.append(tool_state(agent_pos, plain, self.max_blocks, self.near_field))
        if self.grasp_state:
            parts.append(grasp_state(plain, self.max_blocks))
        return np.concatenate(parts).astype(np.float32)

    def _observation(self, frames: Callable[[], tuple[np.ndarray, np.ndarray]] | None = None) -> dict:
        obs = self.robot.get_observation()  # raises ServoError on a servo error
        measured = np.array([obs[k] for k in ACTION_KEYS], np.float64)
        agent_pos = measured.astype(np.float32)
        out = {"pixels": {CAMERA: np.ascontiguousarray(self._frame(self.camera.read_latest()))},
               "agent_pos": agent_pos}
        if self.perception is not None:
            self.perception.observe(self._steps, measured[:5], float(measured[5]), frames or self._stream)
            if self._goal is None:
                self._goal = self._goal_vector()
            out["environment_state"] = self._environment_state(agent_pos)
        if self.include_depth:
            out["depth"] = {CAMERA: np.ascontiguousarray(self._frame(self.camera.read_latest_depth()))}
        return out
