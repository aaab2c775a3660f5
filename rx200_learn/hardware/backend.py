"""RealArmBackend: the real RX200 + L515 behind the sim env's reset/step/close, for ``rx200-record --backend=real``.

Observations are the sim env's minus ``environment_state``: ``pixels/overhead`` (H, W, 3) uint8 (a 4:3 size is
centre-cropped from the camera's 16:9, like the sim's ``obs_crop``), ``agent_pos`` (6,) float32 (5 joints in rad +
the measured gripper opening), ``depth/overhead`` (H, W, 1) uint16 mm with ``include_depth``. ``step`` sends the
action, waits for the next control tick (1 / fps s after the previous one) and observes. Nothing judges success on
the real board: ``judge`` (a callable, e.g. asking the operator) may; otherwise ``is_success`` stays False.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable

import numpy as np

from rx200_learn.hardware.errors import UnsafeMotionError
from rx200_learn.hardware.motion import Clock
from rx200_learn.hardware.rx200_follower import ACTION_KEYS, make_follower

CAMERA = "overhead"
CAMERA_ASPECT = 16 / 9


def camera_size(obs_width: int, obs_height: int) -> tuple[tuple[int, int], bool]:
    """((width, height) to deliver from the 16:9 camera, whether to centre-crop to obs_width afterwards)."""
    if abs(obs_width / obs_height - CAMERA_ASPECT) < 1e-2:
        return (obs_width, obs_height), False
    width = int(round(obs_height * CAMERA_ASPECT))
    if obs_width > width:
        raise ValueError(f"{obs_width}x{obs_height} is wider than the camera's 16:9; use e.g. {width}x{obs_height}")
    return (width, obs_height), True


class RealArmBackend:
    """Gym-like backend on the real arm. ``robot`` / ``camera`` may be given (tests, the GUI); otherwise they are
    built from ``port``, ``robot_id``, ``calibration_dir`` and ``camera_name`` and connected here. Left out, those
    come from the environment (RX200_PORT, RX200_ROBOT_ID, RX200_CALIBRATION_DIR, RX200_CAMERA), so a recorder that
    passes only the sizes can still be pointed at the arm, else the defaults below. ``task``: a task name (its
    instruction becomes ``task_description``, the frames' task) or free text."""

    def __init__(self, obs_width: int = 320, obs_height: int = 180, fps: int = 30, include_depth: bool = False,
                 obs_crop: bool | None = None, max_episode_seconds: float | None = None, task: str = "",
                 level: int = 1,
                 port: str | None = None, robot_id: str | None = None, calibration_dir: str | None = None,
                 camera_name: str | None = None, robot=None, camera=None, clock: Clock | None = None,
                 on_reset: Callable[[], None] | None = None, judge: Callable[[], bool] | None = None):
        del obs_crop  # decided by the size (camera_size), as the sim does
        if not (isinstance(fps, int | float) and fps > 0):
            raise ValueError(f"fps must be positive, got {fps!r}")
        from rx200_learn.hardware.expert import instruction_for

        self.fps, self.include_depth = float(fps), bool(include_depth)
        self.task_description = instruction_for(task, level) if task else ""  # a task name -> its instruction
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
            from rx200_learn.hardware.realsense import open_l515

            self.camera = open_l515(camera_name, fps=int(fps), width=self.camera_size[0], height=self.camera_size[1])
        self._steps = 0
        self._tick = self.clock.now()

    @property
    def unwrapped(self):
        return self

    @property
    def camera_source(self):
        """The camera as the expert's Camera protocol (full-size colour + aligned depth, device intrinsics)."""
        from rx200_learn.hardware.realsense import L515Source

        return L515Source(self.camera)

    # -------------------------------------------------------------------------------------------- api
    def reset(self, seed: int | None = None, options: dict | None = None):
        """Arm to the sleep pose with the gripper open (slowly); ``on_reset`` lets the operator set the board."""
        del options
        self.robot.move_to(self.robot.model.sleep_pose, gripper=1.0)
        if self.on_reset is not None:
            self.on_reset()
        self._steps, self._tick = 0, self.clock.now()
        return self._observation(), {"is_success": False, "score": 0.0, "task": self.task_description, "seed": seed}

    def step(self, action):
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

    def _observation(self) -> dict:
        obs = self.robot.get_observation()  # raises ServoError on a servo error
        out = {"pixels": {CAMERA: np.ascontiguousarray(self._frame(self.camera.read_latest()))},
               "agent_pos": np.array([obs[k] for k in ACTION_KEYS], np.float32)}
        if self.include_depth:
            out["depth"] = {CAMERA: np.ascontiguousarray(self._frame(self.camera.read_latest_depth()))}
        return out
