"""The expert's task plan with a learned skill doing the moves (``--policy.type=skill``).

The expert looks and its task strategy chooses the next move (which cube, where to put it), as it does for itself;
instead of its own pick and place, a goal-conditioned policy trained on click_to_grab and click_to_stack ("take the
cube at A, put it at B", e.g. ``models/click_to_grab_act``) moves the arm until it has let the cube go; the expert
then goes back to its survey pose, looks again and re-plans. The skill sees a click_to_grab observation made from
the env's perceived object state (``skill_observation``): the goal [A, B], the tool features, and the goal's cubes
first (the cube at A in slot 0, the top of the stack at B, if any, in slot 1, no other cube). A real arm computes
the same from its camera and joints.
"""

from __future__ import annotations

import math
from collections.abc import Iterator

import numpy as np

from rx200_learn.envs.goal_cubes import GoalCubesLayout, goal_cubes_first
from rx200_learn.envs.tool_state import BLOCK_STRIDE, tool_state
from rx200_learn.errors import ConfigError
from rx200_learn.vision.object_state import STATUS_FIELDS
from scripted_experts.expert import PickPlace, ScriptedExpert

SKILL_GOAL_SIZE = 4  # click_to_grab's goal vector: pick x, y, place x, y (mm)
MOVE_SECONDS = 20.0  # a move the skill has not finished by then ends; the expert looks again and re-plans
AFTER_RELEASE_SECONDS = 1.0  # the skill goes on this long after letting go (its data show the release and the lift)
MATCH_MM = 30.0  # the cube a move names is the perceived slot nearest to it, if within this distance (mm)
HELD = STATUS_FIELDS.index("held")


def perceived_parts(state, max_blocks: int, goal_size: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The perceived environment_state's slots (B, 5), goal (G,) and status (B, 3) (layout:
    rx200_learn.envs.state_layout); ConfigError when ``state`` is too short for that layout."""
    s = np.asarray(state, np.float32).reshape(-1)
    b, status = BLOCK_STRIDE * max_blocks, len(STATUS_FIELDS) * max_blocks
    if s.size < b + goal_size + status:
        raise ConfigError(f"the skill reads the perceived object state ({b + goal_size + status} values or more "
                          f"for {max_blocks} slots and a goal of {goal_size}), got {s.size}: run it with "
                          f"env_state=perceived")
    return (s[:b].reshape(max_blocks, BLOCK_STRIDE), s[b:b + goal_size],
            s[b + goal_size:b + goal_size + status].reshape(max_blocks, len(STATUS_FIELDS)))


def skill_observation(obs: dict, pick_xy, place_xy, max_blocks: int, goal_size: int) -> dict:
    """The click_to_grab observation of one move: ``agent_pos`` as measured; environment_state = the perceived
    layout with the goal [pick x, y, place x, y] (mm) and the tool features, the goal's cubes first
    (``rx200_learn.envs.goal_cubes``: the cube at the pick point in slot 0, the top of what stands at the place point
    in slot 1, no other cube)."""
    slots, _goal, status = perceived_parts(obs["environment_state"], max_blocks, goal_size)
    goal = np.array([*pick_xy[:2], *place_xy[:2]], np.float32)
    base = np.concatenate([slots.ravel(), goal])
    tool = tool_state(obs["agent_pos"], base, max_blocks)
    state = np.concatenate([base, status.ravel(), tool]).astype(np.float32)
    state = goal_cubes_first(state, GoalCubesLayout(max_blocks, SKILL_GOAL_SIZE))
    return {"agent_pos": np.asarray(obs["agent_pos"], np.float32), "environment_state": state}


class SkillExpert(ScriptedExpert):
    """The scripted expert whose moves a learned ``skill`` (a Policy on click_to_grab observations) carries out.
    ``max_blocks`` and ``goal_size``: the env's perceived layout (slots, and the task's goal vector length)."""

    def __init__(self, strategy, perception, skill, max_blocks: int, goal_size: int, config=None, robot=None):
        super().__init__(strategy, perception, config, robot)
        self.skill, self.max_blocks, self.goal_size = skill, int(max_blocks), int(goal_size)

    def _parts(self):
        return perceived_parts(self._obs["environment_state"], self.max_blocks, self.goal_size)

    def _slot_of(self, xy) -> int | None:
        """The perceived slot of the cube at ``xy`` (mm): the nearest present one within MATCH_MM."""
        slots = self._parts()[0]
        d = np.hypot(slots[:, 0] - xy[0], slots[:, 1] - xy[1])
        d[slots[:, 4] < 0.5] = np.inf
        i = int(np.argmin(d))
        return i if d[i] <= MATCH_MM else None

    def _carry_out(self, move: PickPlace) -> Iterator[np.ndarray]:
        """The skill's actions for ``move`` until it has let the cube go (and AFTER_RELEASE_SECONDS more), it says
        it is done, or MOVE_SECONDS pass; returns True if the cube was held on the way."""
        x, y = move.block.position[:2]
        slot = self._slot_of((x, y))
        if slot is None:
            self.log.append(f"no perceived cube within {MATCH_MM:.0f} mm of ({x:.0f}, {y:.0f}) for the skill")
            return False
        hz = self.config.control_hz
        self.skill.reset()
        held_once, since_release = False, 0
        for _ in range(int(round(MOVE_SECONDS * hz))):
            view = skill_observation(self._obs, (x, y), move.place_xy, self.max_blocks, self.goal_size)
            action = np.asarray(self.skill.select_action(view), np.float64).reshape(-1)
            self._cmd, self._grip = action[:5].copy(), float(action[5])
            yield self._action()
            slots, _goal, status = self._parts()  # of the observation that answered this action
            held = status[slot, HELD] > 0.5
            held_once = held_once or held
            since_release = since_release + 1 if held_once and not held else 0
            if since_release >= AFTER_RELEASE_SECONDS * hz or getattr(self.skill, "done", False):
                break
        self._grip = 1.0  # open, as the expert transits to its survey pose (a cube still held drops here)
        if not held_once:
            self.log.append(f"the skill did not take the cube at ({x:.0f}, {y:.0f})")
        elif math.hypot(*(slots[slot, :2] - np.asarray(move.place_xy[:2]))) > MATCH_MM:
            self.log.append(f"the skill left the cube from ({x:.0f}, {y:.0f}) away from ({move.place_xy[0]:.0f}, "
                            f"{move.place_xy[1]:.0f})")
        return held_once
