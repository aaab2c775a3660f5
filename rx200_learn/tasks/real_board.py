"""Episodes on the real board: its layout is unknown (the camera finds the blocks), so an episode carries only the
goal that a task's strategy needs (the sim samples both)."""

from __future__ import annotations

from rx200_learn.errors import RX200Error
from rx200_learn.sim.layout import Layout
from rx200_learn.tasks.base import Episode

COURSE_SWAP = {"starts": [[-100.0, 225.0], [100.0, 225.0]], "via": [250.0, 75.0]}


def real_episode(task, goal: dict | None = None):
    """An Episode for the strategies: the real board's layout is unknown (the camera finds it), only the goal.
    Only two tasks need a goal that the sim samples: ``click_to_grab`` (``{"p1": [u, v], "p2": [u, v]}``, pixels of
    the 1280x720 colour frame) and ``teach_and_repeat`` (default: the course's swap of (-100, 225) and (100, 225)
    via (250, 75))."""
    if task.name == "click_to_grab" and not (goal and {"p1", "p2"} <= set(goal)):
        raise RX200Error("click_to_grab on the real arm needs goal={'p1': [u, v], 'p2': [u, v]} (colour pixels)")
    if task.name == "teach_and_repeat":
        goal = {**COURSE_SWAP, **(goal or {})}
    return Episode(Layout(), dict(goal or {}))
