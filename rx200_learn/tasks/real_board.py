"""Episodes on the real board: its layout is unknown (the camera finds the blocks), so an episode carries only the
goal that a task's strategy needs (the sim samples both)."""

from __future__ import annotations

from rx200_learn.errors import RX200Error
from rx200_learn.sim.layout import Layout
from rx200_learn.tasks.base import Episode

CLICK_TASKS = ("click_to_grab", "click_to_stack")  # tasks whose goal is two clicked pixels
COURSE_SWAP = {"starts": [[-100.0, 225.0], [100.0, 225.0]], "via": [250.0, 75.0]}


def real_episode(task, goal: dict | None = None):
    """An Episode for the strategies: the real board's layout is unknown (the camera finds it), only the goal.
    The tasks that need a goal the sim samples: ``click_to_grab`` and ``click_to_stack`` (``{"p1": [u, v], "p2": [u,
    v]}``, pixels of the 1280x720 colour frame) and ``teach_and_repeat`` (default: the course's swap of (-100, 225)
    and (100, 225) via (250, 75))."""
    if task.name in CLICK_TASKS and not (goal and {"p1", "p2"} <= set(goal)):
        raise RX200Error(f"{task.name} on the real arm needs goal={{'p1': [u, v], 'p2': [u, v]}} (colour pixels)")
    if task.name == "teach_and_repeat":
        goal = {**COURSE_SWAP, **(goal or {})}
    return Episode(Layout(), dict(goal or {}))
