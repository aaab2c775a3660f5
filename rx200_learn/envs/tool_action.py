"""Tool-space actions: a policy that predicts where the gripper should be rather than the joint angles that put it
there (``rx200-train --action_space=tool``).

The env, the recorder and the real arm all take absolute joint targets (``schema.ACTION_NAMES``: five joints, rad,
and the gripper command 0..1). A tool-space policy is trained on the same datasets with each recorded action turned
into the tool pose it commands, by forward kinematics of the nominal RX200 model:

    [tool.x, tool.y, tool.z (mm, world frame), tool.pitch, tool.roll (rad, ``fk.tool_pitch`` / ``fk.tool_roll``),
     gripper.pos (0..1, unchanged)]

and its checkpoint carries ``ToolToJointAction`` in its postprocessor (after the unnormaliser), which turns each
predicted tool pose back into joint targets with the analytic IK (``kinematics.ik.inverse_batch``, the solution
nearest the previous output, elbow-up first). So the checkpoint is a joint-target policy to everything that runs it:
``rx200-eval``, stock ``lerobot-eval --env.type=rx200`` and ``RealArmBackend``. The step is registered in LeRobot's
``ProcessorStepRegistry`` as ``rx200_tool_to_joint_action`` when this module is imported, which the rx200 env plugin
(``lerobot_config``) and the LeRobot policy adapter do; a saved pipeline names it so.
The conversion is exact on the expert's actions (IK of FK gives the joints back to 1e-7 rad: the expert uses the
elbow-up branch). A prediction the arm cannot reach at its pitch takes the steepest reachable pitch at that point;
one out of reach at every pitch holds the previous joint targets (``unreachable`` counts them).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from lerobot.processor.pipeline import PolicyActionProcessorStep, ProcessorStepRegistry

from rx200_learn.kinematics import forward
from rx200_learn.kinematics.fk import tool_pitch, tool_roll
from rx200_learn.kinematics.ik import inverse_batch

TOOL_ACTION_NAMES = ("tool.x", "tool.y", "tool.z", "tool.pitch", "tool.roll", "gripper.pos")
ACTION_SPACES = ("joint", "tool")  # rx200-train --action_space
N_JOINTS = 5
STEP_NAME = "rx200_tool_to_joint_action"  # the step's name in LeRobot's ProcessorStepRegistry and saved pipelines


def tool_from_joint_actions(actions: np.ndarray) -> np.ndarray:
    """(N, 6) joint-target actions (rad, gripper 0..1) -> (N, 6) tool-space actions (mm, rad, gripper 0..1)."""
    a = np.asarray(actions, dtype=float)
    if a.ndim != 2 or a.shape[1] != N_JOINTS + 1:
        raise ValueError(f"actions must be (N, {N_JOINTS + 1}): five joint targets (rad) and the gripper; got "
                         f"shape {a.shape}")
    T = forward(a[:, :N_JOINTS])
    pitch, roll = np.atleast_1d(tool_pitch(T)), np.atleast_1d(tool_roll(T))
    return np.concatenate([T[:, :3, 3], pitch[:, None], roll[:, None], a[:, N_JOINTS:]], axis=1)


def joint_from_tool_actions(tool: np.ndarray, q_ref: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(N, 6) tool-space actions -> ((N, 6) joint-target actions, (N,) bool: no solution at any pitch).

    The IK solution nearest ``q_ref`` ((N, 5) rad, e.g. the previous targets; None: elbow-up first). A row with no
    solution at its own pitch is solved at the steepest reachable pitch; a row out of reach at every pitch is NaN
    in the joints (the caller decides what to hold)."""
    t = np.asarray(tool, dtype=float)
    if t.ndim != 2 or t.shape[1] != len(TOOL_ACTION_NAMES) or not np.all(np.isfinite(t)):
        raise ValueError(f"tool actions must be finite, of shape (N, {len(TOOL_ACTION_NAMES)}) "
                         f"{list(TOOL_ACTION_NAMES)}; got shape {t.shape}")
    sol = inverse_batch(t[:, :3], t[:, 3], t[:, 4], q_ref=q_ref)
    q = sol.best().copy()
    missing = ~sol.reachable
    if missing.any():
        ref = None if q_ref is None else np.broadcast_to(np.asarray(q_ref, float), (len(t), N_JOINTS))[missing]
        again = inverse_batch(t[missing, :3], None, t[missing, 4], q_ref=ref)
        q[missing] = again.best()
        missing[np.nonzero(missing)[0][again.reachable]] = False
    return np.concatenate([q, t[:, N_JOINTS:]], axis=1), missing


@ProcessorStepRegistry.register(name=STEP_NAME)
@dataclass
class ToolToJointAction(PolicyActionProcessorStep):
    """LeRobot postprocessor step: a batch of predicted tool-space actions (B, 6) -> joint targets (B, 6), the same
    dtype and device. Remembers each row's last output (the IK branch nearest it, and what an unreachable
    prediction holds); ``reset()`` forgets it at an episode's start."""

    unreachable: int = 0  # predictions out of reach at every pitch since the last reset (held instead)
    _last: np.ndarray | None = field(default=None, repr=False)

    def action(self, action):
        import torch

        t = action.detach().to("cpu", torch.float64).numpy()
        flat = t.reshape(-1, t.shape[-1])
        last = self._last if self._last is not None and self._last.shape == flat.shape else None
        q, missing = joint_from_tool_actions(flat, None if last is None else last[:, :N_JOINTS])
        if missing.any():
            self.unreachable += int(missing.sum())
            hold = last if last is not None else np.full_like(q, np.nan)
            q[missing, :N_JOINTS] = hold[missing, :N_JOINTS]
            if not np.all(np.isfinite(q)):
                raise ValueError(f"ToolToJointAction: the policy's first tool target {flat[missing][0].round(1)} "
                                 f"(mm, rad) is out of the arm's reach at every pitch and there is no earlier "
                                 f"target to hold")
        self._last = q
        return torch.as_tensor(q.reshape(t.shape), dtype=action.dtype, device=action.device)

    def reset(self) -> None:
        self._last, self.unreachable = None, 0

    def get_config(self) -> dict:
        return {}

    def transform_features(self, features):
        return features


def has_tool_action_step(pretrained_path: str | Path) -> bool:
    """Whether a pretrained_model folder's saved postprocessor turns tool-space actions into joint targets."""
    import json

    path = Path(pretrained_path) / "policy_postprocessor.json"
    if not path.is_file():
        return False
    try:
        steps = json.loads(path.read_text()).get("steps", [])
    except (OSError, ValueError, AttributeError):
        return False
    return any(isinstance(s, dict) and s.get("registry_name") == STEP_NAME for s in steps)


def with_tool_action_step(postprocessor):
    """``postprocessor`` (a LeRobot pipeline) with a ToolToJointAction right after its unnormaliser (the
    pipeline itself, unchanged, when it has one already)."""
    steps = list(postprocessor.steps)
    if any(isinstance(s, ToolToJointAction) for s in steps):
        return postprocessor
    names = [getattr(type(s), "_registry_name", "") for s in steps]
    at = names.index("unnormalizer_processor") + 1 if "unnormalizer_processor" in names else 0
    postprocessor.steps = [*steps[:at], ToolToJointAction(), *steps[at:]]
    return postprocessor
