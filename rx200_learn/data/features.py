"""LeRobot dataset features of an RX200 recording and the frame written per control step.

Names follow DESIGN.md: ``observation.state`` / ``action`` named ``waist.pos ... gripper.pos`` (rad, gripper
0..1), ``observation.images.overhead`` (video, HWC uint8), optional ``observation.images.overhead_depth``
(video depth map, uint16 mm, lossless), ``observation.environment_state`` (the perceived object state + goal, or
the simulator's truth as an ablation),
``truth.environment_state`` (sim, beside a perceived state: the simulator's truth, for analysis only),
``next.reward`` / ``next.done`` / ``next.success`` of the step that the action caused. The environment_state's
layout and names: rx200_learn.envs.state_layout.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from rx200_learn.envs.rx200_env import ACTION_NAMES
from rx200_learn.envs.state_layout import TRUTH_KEY

CAMERA = "overhead"
IMAGE_KEY = f"observation.images.{CAMERA}"
DEPTH_KEY = f"observation.images.{CAMERA}_depth"
STATE_KEY = "observation.state"
ENV_STATE_KEY = "observation.environment_state"
ACTION_KEY = "action"
IMAGE_NAMES = ["height", "width", "channels"]


def dataset_features(height: int, width: int, env_state_names: list[str] | None = None,
                     truth_names: list[str] | None = None, depth: bool = False) -> dict[str, dict]:
    """Feature spec for ``LeRobotDataset.create``: environment_state named ``env_state_names`` (None: left out),
    the simulator's truth under TRUTH_KEY named ``truth_names`` (None: left out)."""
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
    for key, names in ((ENV_STATE_KEY, env_state_names), (TRUTH_KEY, truth_names)):
        if names is not None:
            feats[key] = {"dtype": "float32", "shape": (len(names),), "names": list(names)}
    return feats


def make_frame(obs: dict[str, Any], action, reward: float, done: bool, success: bool, task: str,
               features: dict[str, dict], truth=None) -> dict[str, Any]:
    """One ``add_frame`` dict: the observation before the step, the action sent, the step's outcome, and (when the
    features have TRUTH_KEY) ``truth``, the simulator's truth at the observation."""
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
    if TRUTH_KEY in features:
        if truth is None:
            raise ValueError(f"the dataset has {TRUTH_KEY} but the backend gave no truth_state for the frame")
        frame[TRUTH_KEY] = np.asarray(truth, np.float32)
    return frame
