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

Goal-relative tool actions (``rx200-train --action_space=goal``), for tasks whose goal vector starts with a pick
point and a place point (click_to_grab: ``[pick x, y, place x, y]`` mm, located from the clicked pixels):

    [pick.dx, pick.dy, place.dx, place.dy (mm: the tool point's xy less the pick / place point), tool.z,
     tool.pitch, tool.roll, gripper.pos, phase.pick (1: the move is about the pick point, 0: about the place)]

A joint-target or absolute tool policy has to output the cube's coordinates themselves (hundreds of mm) to a few mm;
here the label near a grasp or a place is an offset near zero from a point the policy sees as an input, so the
precision that matters is that of a small number. The tool point's xy decodes as ``phase * (pick + d_pick) +
(1 - phase) * (place + d_place)`` (``tool_from_goal_actions``). ``pick_phase`` labels each frame: 1 up to the
first frame after the first close command whose target is nearer the place point than the pick point, then 0.
At run time the goal comes from the observation: ``ObserveGoal`` (first in the preprocessor) keeps each batch row's
goal points from ``observation.environment_state``, ``GoalToJointAction`` (in the postprocessor, after the
unnormaliser) decodes the tool pose with them and solves the IK as ``ToolToJointAction`` does. The two steps share
a ``token`` written into both saved pipelines (a module-level table keyed by it), so a checkpoint is again a
joint-target policy to everything that runs it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from lerobot.processor.pipeline import ObservationProcessorStep, PolicyActionProcessorStep, ProcessorStepRegistry

from rx200_learn.envs import goal_cubes  # noqa: F401  (registers GoalCubesFirst, a goal checkpoint's first step)
from rx200_learn.kinematics import forward
from rx200_learn.kinematics.fk import tool_pitch, tool_roll
from rx200_learn.kinematics.ik import inverse_batch

TOOL_ACTION_NAMES = ("tool.x", "tool.y", "tool.z", "tool.pitch", "tool.roll", "gripper.pos")
GOAL_ACTION_NAMES = ("pick.dx", "pick.dy", "place.dx", "place.dy", "tool.z", "tool.pitch", "tool.roll",
                     "gripper.pos", "phase.pick")
ACTION_SPACES = ("joint", "tool", "goal")  # rx200-train --action_space
N_JOINTS = 5
STEP_NAME = "rx200_tool_to_joint_action"  # the step's name in LeRobot's ProcessorStepRegistry and saved pipelines
GOAL_STEP_NAME = "rx200_goal_to_joint_action"  # the goal-relative postprocessor step
OBSERVE_GOAL_STEP_NAME = "rx200_observe_goal"  # the preprocessor step that keeps the goal for it
CLOSED = 0.5  # a gripper command below this closes (0 closed .. 1 open)
_OBSERVED_GOALS: dict[str, np.ndarray] = {}  # token -> (B, 4) the last observed [pick x, y, place x, y] mm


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


def pick_phase(actions: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """(N,) 1.0 / 0.0 per frame of one episode: whether its move is about the pick point. ``actions`` (N, 6) joint
    targets, ``goal`` (N, >=4) mm, the pick and place points first. 1 up to the first frame after the first close
    command whose commanded tool point is nearer the place point than the pick point (the carry's start), 0 from
    there; all 1 in an episode that never closes or never leaves the pick point."""
    a, g = np.asarray(actions, float), np.asarray(goal, float)
    xy = forward(a[:, :N_JOINTS])[:, :2, 3]
    phase = np.ones(len(a))
    closes = np.flatnonzero(a[:, N_JOINTS] < CLOSED)
    if len(closes):
        nearer_place = np.linalg.norm(xy - g[:, 2:4], axis=1) < np.linalg.norm(xy - g[:, 0:2], axis=1)
        leave = np.flatnonzero(nearer_place & (np.arange(len(a)) >= closes[0]))
        if len(leave):
            phase[leave[0]:] = 0.0
    return phase


def goal_from_joint_actions(actions: np.ndarray, goal: np.ndarray, phase: np.ndarray) -> np.ndarray:
    """(N, 6) joint targets, (N, >=4) goal points (mm), (N,) phase -> (N, 9) goal-relative actions
    (``GOAL_ACTION_NAMES``)."""
    tool = tool_from_joint_actions(actions)
    g = np.asarray(goal, float)
    if g.ndim != 2 or g.shape[0] != len(tool) or g.shape[1] < 4:
        raise ValueError(f"goal must be (N, >=4) [pick x, y, place x, y, ...] mm for {len(tool)} actions; got "
                         f"shape {g.shape}")
    return np.concatenate([tool[:, :2] - g[:, 0:2], tool[:, :2] - g[:, 2:4], tool[:, 2:],
                           np.asarray(phase, float).reshape(-1, 1)], axis=1)


def tool_from_goal_actions(goal_actions: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """(N, 9) goal-relative actions and (N, >=4) goal points (mm) -> (N, 6) tool-space actions; the phase is
    clipped to 0..1 before it blends the two decodings of the tool point."""
    t, g = np.asarray(goal_actions, float), np.asarray(goal, float)
    if t.ndim != 2 or t.shape[1] != len(GOAL_ACTION_NAMES) or not np.all(np.isfinite(t)):
        raise ValueError(f"goal-relative actions must be finite, of shape (N, {len(GOAL_ACTION_NAMES)}) "
                         f"{list(GOAL_ACTION_NAMES)}; got shape {t.shape}")
    w = np.clip(t[:, 8:9], 0.0, 1.0)
    xy = w * (g[:, 0:2] + t[:, 0:2]) + (1.0 - w) * (g[:, 2:4] + t[:, 2:4])
    return np.concatenate([xy, t[:, 4:8]], axis=1)


@ProcessorStepRegistry.register(name=OBSERVE_GOAL_STEP_NAME)
@dataclass
class ObserveGoal(ObservationProcessorStep):
    """LeRobot preprocessor step: keeps each batch row's pick and place points (``observation.environment_state``
    [goal_start : goal_start + 4], mm) for the ``GoalToJointAction`` of the same ``token``; the observation passes
    unchanged."""

    token: str = ""
    goal_start: int = 0

    def observation(self, observation):
        from rx200_learn.schema import ENV_STATE_KEY

        env = observation.get(ENV_STATE_KEY)
        if env is None:
            raise ValueError(f"ObserveGoal: a goal-relative policy needs {ENV_STATE_KEY} (its goal points); the "
                             f"observation has {sorted(observation)}")
        x = env.detach().to("cpu").double().numpy() if hasattr(env, "detach") else np.asarray(env, float)
        x = x.reshape(-1, x.shape[-1])
        if x.shape[1] < self.goal_start + 4:
            raise ValueError(f"ObserveGoal: {ENV_STATE_KEY} has {x.shape[1]} values; the goal points are at "
                             f"{self.goal_start}..{self.goal_start + 3}")
        _OBSERVED_GOALS[self.token] = x[:, self.goal_start:self.goal_start + 4].copy()
        return observation

    def get_config(self) -> dict:
        return {"token": self.token, "goal_start": self.goal_start}

    def transform_features(self, features):
        return features


@ProcessorStepRegistry.register(name=GOAL_STEP_NAME)
@dataclass
class GoalToJointAction(ToolToJointAction):
    """LeRobot postprocessor step: a batch of goal-relative actions (B, 9) -> joint targets (B, 6), decoded with
    the goal points its ``ObserveGoal`` (same ``token``) saw in this step's observation."""

    token: str = ""

    def action(self, action):
        import torch

        goal = _OBSERVED_GOALS.get(self.token)
        t = action.detach().to("cpu", torch.float64).numpy()
        flat = t.reshape(-1, t.shape[-1])
        if goal is None or len(goal) != len(flat):
            raise ValueError("GoalToJointAction: no goal points observed for this batch; the policy's "
                             "preprocessor must start with its ObserveGoal step (load the checkpoint's "
                             "policy_preprocessor.json with its postprocessor)")
        tool = tool_from_goal_actions(flat, goal)
        return super().action(torch.as_tensor(tool, dtype=action.dtype, device=action.device))

    def get_config(self) -> dict:
        return {"token": self.token}


@ProcessorStepRegistry.register(name="rx200_goal_action_as_joints")
@dataclass
class GoalActionAsJoints(PolicyActionProcessorStep):
    """The rx200 env's postprocessor step (``RX200EnvConfig.get_env_processors``): passes the action through, and
    declares that a goal-relative prediction (9 values) reaches the env as 6 joint targets. A goal-relative
    checkpoint's own postprocessor (``GoalToJointAction``) does that conversion before the env's pipeline runs, but
    lerobot-eval checks a checkpoint's action size against the env through the env's pipelines only."""

    def action(self, action):
        return action

    def get_config(self) -> dict:
        return {}

    def transform_features(self, features):
        from lerobot.configs.types import PipelineFeatureType, PolicyFeature
        from lerobot.utils.constants import ACTION as ACTION_KEY

        feature = features.get(PipelineFeatureType.ACTION, {}).get(ACTION_KEY)
        if feature is not None and tuple(feature.shape) == (len(GOAL_ACTION_NAMES),):
            features[PipelineFeatureType.ACTION] = {**features[PipelineFeatureType.ACTION],
                                                    ACTION_KEY: PolicyFeature(feature.type, (N_JOINTS + 1,))}
        return features


def checkpoint_action_space(pretrained_path: str | Path) -> str:
    """``joint``, ``tool`` or ``goal``: what a pretrained_model folder's policy predicts, told by the steps of its
    saved postprocessor."""
    import json

    path = Path(pretrained_path) / "policy_postprocessor.json"
    try:
        steps = json.loads(path.read_text()).get("steps", []) if path.is_file() else []
    except (OSError, ValueError, AttributeError):
        steps = []
    names = {s.get("registry_name") for s in steps if isinstance(s, dict)}
    return "goal" if GOAL_STEP_NAME in names else "tool" if STEP_NAME in names else "joint"



def with_tool_action_step(postprocessor):
    """``postprocessor`` (a LeRobot pipeline) with a ToolToJointAction right after its unnormaliser (the
    pipeline itself, unchanged, when it has one already)."""
    if not any(isinstance(s, ToolToJointAction) for s in postprocessor.steps):
        _insert_after_unnormaliser(postprocessor, ToolToJointAction())
    return postprocessor


def _insert_after_unnormaliser(postprocessor, step) -> None:
    """Put ``step`` right after the pipeline's unnormaliser (first when it has none)."""
    steps = list(postprocessor.steps)
    names = [getattr(type(s), "_registry_name", "") for s in steps]
    at = names.index("unnormalizer_processor") + 1 if "unnormalizer_processor" in names else 0
    postprocessor.steps = [*steps[:at], step, *steps[at:]]


def with_goal_action_steps(preprocessor, postprocessor, goal_start: int, cubes=None):
    """The two pipelines with an ``ObserveGoal`` first in ``preprocessor`` (before any normaliser), preceded by a
    ``GoalCubesFirst`` of layout ``cubes`` (a ``goal_cubes.GoalCubesLayout``; None: none), and a
    ``GoalToJointAction`` right after ``postprocessor``'s unnormaliser, sharing a new token (each pipeline
    unchanged when it has its step already)."""
    import uuid

    pre = list(preprocessor.steps)
    have = [s for s in pre if isinstance(s, ObserveGoal)]
    token = have[0].token if have else uuid.uuid4().hex
    if not have:
        pre = [ObserveGoal(token=token, goal_start=int(goal_start)), *pre]
    if cubes is not None and not any(isinstance(s, goal_cubes.GoalCubesFirst) for s in pre):
        pre = [goal_cubes.GoalCubesFirst(cubes.max_blocks, cubes.goal_size, cubes.perceived, cubes.tool), *pre]
    preprocessor.steps = pre
    if not any(isinstance(s, GoalToJointAction) for s in postprocessor.steps):
        _insert_after_unnormaliser(postprocessor, GoalToJointAction(token=token))
    return preprocessor, postprocessor
