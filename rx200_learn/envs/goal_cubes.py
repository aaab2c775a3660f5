"""The goal's cubes first: a view of ``environment_state`` for goal-conditioned pick-and-place policies.

A click_to_grab-style goal names a pick point and a place point (``[pick x, y, place x, y]`` mm). The tracker's
slots (``rx200_learn.vision.object_state``) are in a canonical left-to-right order, so with more than one cube on
the board the cube to take can be in any slot, and what stands at the place point (the stack to put it on) in any
other. ``goal_cubes_first`` rewrites the slots so that

    slot 0 = the goal's cube: the held cube; else the highest cube within ``NEAR_GOAL_MM`` (xy) of the pick point;
             else (after the place) the highest within it of the place point;
    slot 1 = the support: the highest other cube within ``NEAR_GOAL_MM`` of the place point (the top of the stack
             the cube goes on; none for a place on the board);

and empties every other slot (their status and tool offsets too), so the policy's input says where the cube is and
how high the place surface stands, whatever else is on the board. Frame by frame and stateless: the same rule serves
the training view (``lowdim_view(goal_action=True)``), a goal-relative checkpoint's preprocessor (``GoalCubesFirst``,
first in it) and the skill (``scripted_experts.skill``), and applied twice it gives the same array.

Layout (``rx200_learn.envs.state_layout``): ``[slots 5B][goal G][status 3B][tool 3 + 3B + G]``; the status and tool
groups are optional (``perceived``, ``tool``); the near-field and grasp groups are not supported.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from lerobot.processor.pipeline import ObservationProcessorStep, ProcessorStepRegistry

from rx200_learn.envs.tool_state import BLOCK_STRIDE, OFFSET_FIELDS, TOOL_FIELDS
from rx200_learn.errors import ConfigError
from rx200_learn.vision.object_state import STATUS_FIELDS

NEAR_GOAL_MM = 30.0  # a cube this close (xy) to a goal point is at it
STEP_NAME = "rx200_goal_cubes_first"
_PRESENT, _HELD = 4, STATUS_FIELDS.index("held")


@dataclass(frozen=True)
class GoalCubesLayout:
    """Where the groups of an environment_state lie: ``max_blocks`` slots, a goal of ``goal_size`` values (the first
    four: pick and place points), then the status group (``perceived``) and the plain tool features (``tool``)."""

    max_blocks: int
    goal_size: int
    perceived: bool = True
    tool: bool = True

    @property
    def size(self) -> int:
        b, g = self.max_blocks, self.goal_size
        return (BLOCK_STRIDE * b + g + (len(STATUS_FIELDS) * b if self.perceived else 0)
                + (len(TOOL_FIELDS) + len(OFFSET_FIELDS) * b + g if self.tool else 0))

    @classmethod
    def from_names(cls, names) -> GoalCubesLayout:
        """The layout of environment_state feature names (``state_layout.environment_state_names``); ConfigError
        for a layout this view cannot rewrite."""
        names = [str(n) for n in names or []]
        b = sum(n.endswith(".present") for n in names)
        g = sum(n.startswith("goal") and not n.startswith("goal_point") for n in names)
        if b == 0 or g < 4:
            raise ConfigError(f"the goal's-cubes view needs block slots and a goal that starts with a pick and a "
                              f"place point; environment_state has {b} slots and a goal of {g} values")
        if any(n.startswith(("near.", "grasp.")) for n in names):
            raise ConfigError("the goal's-cubes view rewrites the block slots, their status and the plain tool "
                              "features; train without the near-field and grasp-pose groups")
        layout = cls(b, g, any(n.endswith(".seen") for n in names), "tool.x" in names)
        if layout.size != len(names):
            raise ConfigError(f"environment_state has {len(names)} values; the goal's-cubes view expects "
                              f"{layout.size} for {layout}")
        return layout


def goal_cube_slots(slots: np.ndarray, goal: np.ndarray, held: np.ndarray | None) -> tuple[int, int]:
    """(the goal's cube, the support) slot indices (-1: none) for one frame: ``slots`` (B, 5) [x, y, z, yaw, present],
    ``goal`` [pick x, y, place x, y, ...] mm, ``held`` (B,) the status flags (None: no status group)."""
    present = slots[:, _PRESENT] > 0.5
    z = np.where(present, slots[:, 2], -np.inf)

    def highest_near(xy, exclude: int = -1) -> int:
        near = present & (np.hypot(slots[:, 0] - xy[0], slots[:, 1] - xy[1]) <= NEAR_GOAL_MM)
        if 0 <= exclude:
            near[exclude] = False
        return int(np.argmax(np.where(near, z, -np.inf))) if near.any() else -1

    cube = -1
    if held is not None and (present & (held > 0.5)).any():
        cube = int(np.flatnonzero(present & (held > 0.5))[0])
    if cube < 0:
        cube = highest_near(goal[0:2])
    if cube < 0:
        cube = highest_near(goal[2:4])
    return cube, highest_near(goal[2:4], cube)


def goal_cubes_first(state: np.ndarray, layout: GoalCubesLayout) -> np.ndarray:
    """``state`` (..., layout.size) with the goal's cube in slot 0, the support in slot 1 and every other slot empty
    (module docstring); float32."""
    s = np.asarray(state, np.float32)
    if s.shape[-1] != layout.size:
        raise ValueError(f"goal_cubes_first: environment_state has {s.shape[-1]} values, the layout {layout} "
                         f"{layout.size}")
    flat = s.reshape(-1, layout.size)
    out = np.zeros_like(flat)
    b, g = layout.max_blocks, layout.goal_size
    n_slots, n_status = BLOCK_STRIDE * b, len(STATUS_FIELDS) * b
    status_at = n_slots + g
    tool_at = status_at + (n_status if layout.perceived else 0)
    out[:, n_slots:n_slots + g] = flat[:, n_slots:n_slots + g]
    if layout.tool:  # the tool point and the goal offsets stay; the block offsets follow their slots
        out[:, tool_at:tool_at + len(TOOL_FIELDS)] = flat[:, tool_at:tool_at + len(TOOL_FIELDS)]
        goal_offsets = tool_at + len(TOOL_FIELDS) + len(OFFSET_FIELDS) * b
        out[:, goal_offsets:goal_offsets + g] = flat[:, goal_offsets:goal_offsets + g]
    for x, y in zip(flat, out, strict=True):  # each frame: its source row and its view row
        slots = x[:n_slots].reshape(b, BLOCK_STRIDE)
        status = x[status_at:status_at + n_status].reshape(b, len(STATUS_FIELDS)) if layout.perceived else None
        picked = goal_cube_slots(slots, x[n_slots:n_slots + 4], None if status is None else status[:, _HELD])
        for new, old in enumerate(picked):
            if old < 0:
                continue
            y[BLOCK_STRIDE * new:BLOCK_STRIDE * (new + 1)] = slots[old]
            if layout.perceived:
                k = len(STATUS_FIELDS)
                y[status_at + k * new:status_at + k * (new + 1)] = status[old]
            if layout.tool:
                k, at = len(OFFSET_FIELDS), tool_at + len(TOOL_FIELDS)
                y[at + k * new:at + k * (new + 1)] = x[at + k * old:at + k * (old + 1)]
    return out.reshape(s.shape)


@ProcessorStepRegistry.register(name=STEP_NAME)
@dataclass
class GoalCubesFirst(ObservationProcessorStep):
    """LeRobot preprocessor step: ``observation.environment_state`` rewritten by ``goal_cubes_first`` (row by row;
    the training view wrote the same, so during training the step changes nothing)."""

    max_blocks: int = 0
    goal_size: int = 4
    perceived: bool = True
    tool: bool = True

    def observation(self, observation):
        import torch

        from rx200_learn.schema import ENV_STATE_KEY

        env = observation.get(ENV_STATE_KEY)
        if env is None:
            raise ValueError(f"GoalCubesFirst: the policy reads {ENV_STATE_KEY}; the observation has "
                             f"{sorted(observation)}")
        layout = GoalCubesLayout(self.max_blocks, self.goal_size, self.perceived, self.tool)
        if isinstance(env, torch.Tensor):
            new = goal_cubes_first(env.detach().to("cpu").numpy(), layout)
            env = torch.as_tensor(new, dtype=env.dtype, device=env.device)
        else:
            env = goal_cubes_first(env, layout)
        return {**observation, ENV_STATE_KEY: env}

    def get_config(self) -> dict:
        return {"max_blocks": self.max_blocks, "goal_size": self.goal_size, "perceived": self.perceived,
                "tool": self.tool}

    def transform_features(self, features):
        return features
