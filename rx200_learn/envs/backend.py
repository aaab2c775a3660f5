"""The one interface every arm backend offers: the RX200 and its overhead RGB-D camera driven in episodes at a
fixed control rate, with Gymnasium's ``reset`` / ``step`` / ``close``.

Implemented by the sim env (``rx200_learn/<Task>-v0``, ``rx200_learn.envs.rx200_env.RX200Env``), the real arm
(``rx200_learn.hardware.backend.RealArmBackend``) and the control panel's two backends
(``rx200_learn.gui.backend``, which add frame-level access on top). The recorder's sources, the rollout loop
(``rx200_learn.envs.rollout``: evaluation, the expert runner) and the panel's task runs drive them through it,
so none of them knows which arm it moves.

Observation (a dict): ``agent_pos`` (6,) float32, the 5 joints in rad and the measured gripper opening (0 closed ..
1 open); ``pixels`` / ``depth`` {camera name: (H, W, 3) uint8 / (H, W, 1) uint16 mm} where asked for;
``environment_state`` float32, the object state (``rx200_learn.envs.state_layout``) where asked for.
Action (6,): absolute joint targets in rad and the gripper command (0 closed .. 1 open). ``info`` carries
``is_success``, ``score`` and ``task`` at every step.
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np


@runtime_checkable
class ArmBackend(Protocol):
    """An arm driven in episodes (module docstring). ``unwrapped`` is the object itself or, for a wrapped gym env,
    the env inside (a sim env's has a ``world``)."""

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[dict, dict]: ...

    def step(self, action: np.ndarray) -> tuple[dict, float, bool, bool, dict[str, Any]]: ...

    def close(self) -> None: ...

    @property
    def unwrapped(self) -> Any: ...


def is_sim(backend: ArmBackend) -> bool:
    """True for the simulated arm (its env has a SimWorld)."""
    return hasattr(getattr(backend, "unwrapped", backend), "world")
