"""The Policy protocol every source of actions implements (expert, teleop, LeRobot checkpoint, replay)."""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np


@runtime_checkable
class Policy(Protocol):
    """``reset(seed)`` at the start of an episode, then ``select_action(obs)`` once per control step with the env
    observation (``pixels/overhead`` HWC uint8, ``agent_pos`` (6,) rad + gripper 0..1); returns the action (6,)
    float32: 5 absolute joint targets (rad) + the gripper command (0 closed .. 1 open). An optional ``done``
    attribute (True when the policy has nothing left to do) lets recorders and evaluators end the episode."""

    def reset(self, seed: int | None = None) -> None: ...

    def select_action(self, obs: dict[str, Any]) -> np.ndarray: ...


def is_done(policy: Policy) -> bool:
    """The policy's ``done`` flag (False for policies without one)."""
    return bool(getattr(policy, "done", False))
