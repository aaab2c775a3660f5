"""The task registry: every course task by name, and ``make_task``."""

from __future__ import annotations

from rx200_learn.tasks.base import Task, TaskError
from rx200_learn.tasks.click_to_grab import ClickToGrab
from rx200_learn.tasks.line_them_up import LineThemUp
from rx200_learn.tasks.pick_and_sort import PickAndSort
from rx200_learn.tasks.pick_and_stack import PickAndStack
from rx200_learn.tasks.stack_them_high import StackThemHigh
from rx200_learn.tasks.teach_and_repeat import TeachAndRepeat
from rx200_learn.tasks.to_the_sky import ToTheSky

TASKS: dict[str, type[Task]] = {t.name: t for t in (
    TeachAndRepeat, ClickToGrab, PickAndSort, PickAndStack, LineThemUp, StackThemHigh, ToTheSky)}


def task_names() -> list[str]:
    return list(TASKS)


def make_task(name: str, level: int = 1, **kw) -> Task:
    """The task ``name`` at ``level`` (keyword arguments go to its constructor: board, catalog, ...)."""
    try:
        cls = TASKS[name]
    except KeyError:
        raise TaskError(f"unknown task {name!r}; expected one of {task_names()}") from None
    return cls(level, **kw)
