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

from rx200_learn.schema import (
    ACTION_KEY,
    ACTION_NAMES,
    CAMERA,
    DEPTH_KEY,
    ENV_STATE_KEY,
    IMAGE_KEY,
    STATE_KEY,
    TRUTH_KEY,
)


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
