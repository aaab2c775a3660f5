"""LeRobot dataset features of an RX200 recording and the frame written per control step.

Names follow DESIGN.md: ``observation.state`` / ``action`` named ``waist.pos ... gripper.pos`` (rad, gripper
0..1), ``observation.images.overhead`` (video, HWC uint8), optional ``observation.images.overhead_depth``
(video depth map, uint16 mm, lossless), ``observation.environment_state`` (sim only: block poses + goal, mm/rad),
``next.reward`` / ``next.done`` / ``next.success`` of the step that the action caused.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from rx200_learn.envs.rx200_env import ACTION_NAMES, BLOCK_FIELDS

CAMERA = "overhead"
IMAGE_KEY = f"observation.images.{CAMERA}"
DEPTH_KEY = f"observation.images.{CAMERA}_depth"
STATE_KEY = "observation.state"
ENV_STATE_KEY = "observation.environment_state"
ACTION_KEY = "action"
IMAGE_NAMES = ["height", "width", "channels"]


def environment_state_names(size: int, max_blocks: int) -> list[str]:
    """``block{i}.{x,y,z,yaw,present}`` for each block slot, then ``goal{j}``."""
    names = [f"block{i}.{f}" for i in range(max_blocks) for f in BLOCK_FIELDS]
    return names + [f"goal{j}" for j in range(size - len(names))]


def dataset_features(height: int, width: int, env_state_size: int | None, max_blocks: int = 0,
                     depth: bool = False) -> dict[str, dict]:
    """Feature spec for ``LeRobotDataset.create``. ``env_state_size=None`` leaves out environment_state (real
    arm)."""
    names = list(ACTION_NAMES)
    feats: dict[str, dict] = {
        IMAGE_KEY: {"dtype": "video", "shape": (height, width, 3), "names": IMAGE_NAMES},
        STATE_KEY: {"dtype": "float32", "shape": (len(names),), "names": names},
        ACTION_KEY: {"dtype": "float32", "shape": (len(names),), "names": names},
        "next.reward": {"dtype": "float32", "shape": (1,), "names": None},
        "next.done": {"dtype": "bool", "shape": (1,), "names": None},
        "next.success": {"dtype": "bool", "shape": (1,), "names": None},
    }
    if depth:
        feats[DEPTH_KEY] = {"dtype": "video", "shape": (height, width, 1), "names": IMAGE_NAMES,
                            "info": {"is_depth_map": True}}
    if env_state_size is not None:
        feats[ENV_STATE_KEY] = {"dtype": "float32", "shape": (env_state_size,),
                                "names": environment_state_names(env_state_size, max_blocks)}
    return feats


def make_frame(obs: dict[str, Any], action, reward: float, done: bool, success: bool, task: str,
               features: dict[str, dict]) -> dict[str, Any]:
    """One ``add_frame`` dict: the observation before the step, the action sent, and the step's outcome."""
    frame: dict[str, Any] = {
        IMAGE_KEY: obs["pixels"][CAMERA],
        STATE_KEY: np.asarray(obs["agent_pos"], np.float32),
        ACTION_KEY: np.asarray(action, np.float32).reshape(len(ACTION_NAMES)),
        "next.reward": np.array([reward], np.float32),
        "next.done": np.array([done], bool),
        "next.success": np.array([success], bool),
        "task": task,
    }
    if DEPTH_KEY in features:
        frame[DEPTH_KEY] = obs["depth"][CAMERA]
    if ENV_STATE_KEY in features:
        frame[ENV_STATE_KEY] = np.asarray(obs["environment_state"], np.float32)
    return frame
