"""What the control panel drives: the simulated arm (a task env) or the real arm. Both are
``rx200_learn.envs.backend.ArmBackend``s (the episode interface the recorder and the evaluator use: the panel's task
runs go through it) with frame-level access on top (``PanelBackend``): capture a frame, command joint targets, let
time pass, for the panel's clicks, teaching and jogging.

Every method is called from the panel's arm-loop thread only (a SimWorld's render context belongs to the thread
that made it). Units: mm and rad; gripper commands normalised (0 closed .. 1 open).
"""

from __future__ import annotations

import importlib
import time
from typing import Protocol, runtime_checkable

import numpy as np

from rx200_learn.envs.backend import ArmBackend
from rx200_learn.errors import RX200Error
from rx200_learn.kinematics.model import RobotModel
from rx200_learn.vision.board import BoardSpec
from rx200_learn.vision.camera import Intrinsics

REAL_BACKEND = "rx200_learn.hardware.backend:RealArmBackend"


class BackendUnavailable(RX200Error):
    """The requested backend cannot be used here (package missing, no arm or camera attached)."""


@runtime_checkable
class PanelBackend(ArmBackend, Protocol):
    """An ArmBackend with the frame-level access the panel needs. ``step(action)`` runs one control step of the
    episode interface; ``advance(dt)`` lets ``dt`` seconds pass with the targets last ``command``-ed."""

    name: str
    realtime: bool  # True: time passes on its own (a real arm); False: the loop may run it faster than real time
    robot: RobotModel
    board: BoardSpec
    intrinsics: Intrinsics  # of the frames capture() returns

    @property
    def time(self) -> float: ...  # s since the scene started

    def capture(self) -> tuple[np.ndarray, np.ndarray]: ...  # colour (H, W, 3) uint8, aligned depth (H, W) uint16 mm

    def joint_positions(self) -> np.ndarray: ...  # measured (5,) rad

    def gripper_position(self) -> float: ...  # measured opening, 0 closed .. 1 open

    def gripper_command(self) -> float: ...

    def command(self, q: np.ndarray, gripper: float) -> None: ...  # joint targets (5,) rad + gripper command

    def advance(self, dt: float) -> None: ...  # let dt seconds pass (sim: physics; real: send and wait)


class SimBackend:
    """The MuJoCo arm inside a task env (``rx200_learn/<Task>-v0``), so a scene is a seeded task episode and the
    scripted expert can run on it. Frames are rendered at ``width`` x ``height`` (same optics as the 1280x720
    colour stream, scaled)."""

    name = "sim"
    realtime = False

    def __init__(self, task: str = "click_to_grab", level: int = 2, seed: int = 0, width: int = 1280,
                 height: int = 720):
        self.width, self.height = int(width), int(height)
        self.env = None
        self.task_name, self.level, self.seed = "", 0, 0
        self.reset_scene(task, level, seed)

    @property
    def world(self):
        return self.env.unwrapped.world

    def reset_scene(self, task: str, level: int, seed: int) -> str:
        """A new seeded episode of ``task`` at ``level`` (a new env when the task or level changes); returns its
        instruction."""
        import gymnasium as gym

        import rx200_learn  # noqa: F401  (registers the envs)
        from rx200_learn.envs.registration import env_id

        if self.env is None or (task, level) != (self.task_name, self.level):
            env = gym.make(env_id(task), level=int(level), render_pixels=False)  # TaskError names bad values
            if self.env is not None:
                self.env.close()
            self.env = env
            self.task_name, self.level = task, int(level)
            w = self.world
            self.robot, self.board = w.robot, w.board
            self.intrinsics = w.camera.intrinsics.scaled(self.width, self.height)
        self.seed = int(seed)
        self.env.reset(seed=self.seed)
        return self.instruction

    @property
    def instruction(self) -> str:
        u = self.env.unwrapped
        return u.task.instruction(u.episode)

    @property
    def time(self) -> float:
        return self.world.time

    def capture(self) -> tuple[np.ndarray, np.ndarray]:
        w = self.world
        return w.render_rgb(self.width, self.height), w.render_depth(self.width, self.height)

    def joint_positions(self) -> np.ndarray:
        return self.world.joint_positions()

    def gripper_position(self) -> float:
        return self.world.gripper_position()

    def gripper_command(self) -> float:
        return self.world.gripper_command()

    def gripper_gap(self) -> float:
        """Measured jaw gap (mm)."""
        return self.world.gripper_gap()

    def command(self, q, gripper: float) -> None:
        self.world.set_joint_targets(q)
        self.world.set_gripper(float(gripper))

    def joint_targets(self) -> np.ndarray:
        return self.world.joint_targets()

    def advance(self, dt: float) -> None:
        self.world.step(dt)

    @property
    def unwrapped(self):
        return self.env.unwrapped

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[dict, dict]:
        """A new episode of the current task and level (``seed``: None keeps the scene's seed)."""
        self.seed = self.seed if seed is None else int(seed)
        return self.env.reset(seed=self.seed, options=options)

    def step(self, action) -> tuple[dict, float, bool, bool, dict]:
        """One control step of the task env (judged by its task)."""
        return self.env.step(action)

    def true_camera(self):
        """The simulator's true camera at the panel's resolution (to report the calibration's error only)."""
        return self.world.camera_model(self.width, self.height)

    def close(self) -> None:
        if self.env is not None:
            self.env.close()
            self.env = None


class RealBackend:
    """The real RX200 and its RealSense through ``rx200_learn.hardware.backend.RealArmBackend`` (imported only
    when selected), used like the sim env: ``reset() -> (obs, info)`` (the arm goes to its sleep pose),
    ``step(action) -> (obs, ...)`` with obs["agent_pos"] (5 joints rad + gripper opening), obs["pixels"]["overhead"]
    and obs["depth"]["overhead"] (uint16 mm). Intrinsics from ``arm.camera.intrinsics`` (the device's, at the
    delivered size; else the factory K of rx200_learn/configs/scene/camera.yaml); torque through
    ``arm.set_torque(on)`` or the follower's bus (``arm.robot.arm``: ``torque_off()``, ``hold()`` + ``torque_on()``)."""

    name = "real"
    realtime = True

    def __init__(self, width: int = 1280, height: int = 720, fps: float = 30.0, **kwargs):
        from rx200_learn.kinematics.model import default_model
        from rx200_learn.vision.board import load_board
        from rx200_learn.vision.camera import load_camera

        module, _, cls_name = REAL_BACKEND.partition(":")
        try:
            cls = getattr(importlib.import_module(module), cls_name)
        except (ImportError, AttributeError) as exc:
            raise BackendUnavailable(
                f"the real-arm backend {REAL_BACKEND} is not available ({exc}); check the installation "
                f"(scripts/setup.sh installs the hardware extras), or use --backend=sim") from exc
        # the panel perceives the board itself (its own detections); the perceived object state, which calibrates
        # from the tags at every connect, only when asked for (a learned policy run on the arm needs it)
        kwargs.setdefault("env_state", None)
        try:
            self.arm = cls(obs_width=int(width), obs_height=int(height), fps=int(round(fps)), include_depth=True,
                           **kwargs)
            obs, _ = self.arm.reset()
        except TypeError as exc:
            raise BackendUnavailable(f"{REAL_BACKEND} does not take the panel's arguments: {exc}") from exc
        except RX200Error as exc:
            raise BackendUnavailable(f"could not connect to the real arm: {exc}") from exc
        except OSError as exc:
            raise BackendUnavailable(f"could not open the real arm's port or camera: {exc}. Check the USB cables, "
                                     f"the power and --real_port.") from exc
        self.robot = getattr(getattr(self.arm, "robot", None), "model", None) or default_model()
        self.board = load_board()
        k = getattr(getattr(self.arm, "camera", None), "intrinsics", None)
        self.intrinsics = k if k is not None else load_camera().intrinsics.scaled(int(width), int(height))
        self._obs = obs
        self._check(obs)
        self._targets = self.joint_positions()
        self._grip = self.gripper_position()
        self._torque_on = True
        self._t0 = time.monotonic()

    @staticmethod
    def _check(obs) -> None:
        if "depth" not in obs:
            raise BackendUnavailable(f"{REAL_BACKEND} gave no depth image (obs['depth']['overhead']); the panel "
                                     f"needs the aligned depth stream for the world coordinates")

    @property
    def time(self) -> float:
        return time.monotonic() - self._t0

    def capture(self) -> tuple[np.ndarray, np.ndarray]:
        depth = np.asarray(self._obs["depth"]["overhead"])
        return np.asarray(self._obs["pixels"]["overhead"]), (depth[..., 0] if depth.ndim == 3 else depth)

    @property
    def observation(self) -> dict:
        """The latest observation (what an expert or policy gets)."""
        return self._obs

    def joint_positions(self) -> np.ndarray:
        return np.asarray(self._obs["agent_pos"], float)[:5].copy()

    def gripper_position(self) -> float:
        return float(self._obs["agent_pos"][5])

    def gripper_command(self) -> float:
        return self._grip

    def gripper_gap(self) -> float:
        return float(self.robot.gripper.gap_from_command(self.gripper_position()))

    def command(self, q, gripper: float) -> None:
        self._targets, self._grip = np.asarray(q, float).copy(), float(gripper)

    def joint_targets(self) -> np.ndarray:
        return self._targets.copy()

    def advance(self, dt: float) -> None:
        """Send the targets and read the arm and camera (the backend keeps its own control period). With the
        torque off the targets follow the arm, so turning it on again holds the arm where the hand left it."""
        del dt
        if not self._torque_on:
            self._targets = self.joint_positions()
        self.step(np.append(self._targets, self._grip).astype(np.float32))

    @property
    def unwrapped(self):
        return self.arm

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[dict, dict]:
        """The real arm's reset: to the sleep pose, gripper open (slowly)."""
        obs, info = self.arm.reset(seed=seed, options=options)
        self._obs = obs
        self._targets, self._grip = self.joint_positions(), self.gripper_position()
        return obs, info

    def step(self, action) -> tuple[dict, float, bool, bool, dict]:
        """Send one action (5 joint targets rad + gripper) and read the arm and camera; the targets become the
        panel's."""
        a = np.asarray(action, np.float32).reshape(6)
        self._targets, self._grip = a[:5].astype(float), float(a[5])
        out = self.arm.step(a)
        self._obs = out[0]
        return out

    def set_torque(self, on: bool) -> None:
        """Torque on (hold where the arm is now) or off (move it by hand to teach)."""
        fn = getattr(self.arm, "set_torque", None)
        bus = getattr(getattr(self.arm, "robot", None), "arm", None)
        if fn is None and not all(hasattr(bus, n) for n in ("torque_on", "torque_off", "hold")):
            raise BackendUnavailable(f"{REAL_BACKEND} offers no torque switch (set_torque(on), or robot.arm's "
                                     f"torque_on / torque_off / hold): teaching by hand is not available")
        self._targets = self.joint_positions()
        if fn is not None:
            fn(bool(on))
        elif on:
            self._targets = np.asarray(bus.hold(), float)  # goals := where the hand left the arm, then hold it
            bus.torque_on()
        else:
            bus.torque_off()
        self._torque_on = bool(on)

    def true_camera(self):
        return None

    def close(self) -> None:
        self.arm.close()


def make_backend(name: str, **kwargs) -> PanelBackend:
    """``sim`` or ``real``; kwargs go to the backend's constructor."""
    if name == "sim":
        return SimBackend(**kwargs)
    if name == "real":
        return RealBackend(**kwargs)
    raise BackendUnavailable(f"unknown backend {name!r}; expected 'sim' or 'real'")
