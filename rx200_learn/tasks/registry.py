"""The task registry: every course task by name, and ``make_task``."""

from __future__ import annotations

import importlib

from rx200_learn.tasks.base import Task, TaskError
from rx200_learn.tasks.catalog import BUILTIN_TASKS


def _load(path: str) -> type[Task]:
    module, _, name = path.partition(":")
    return getattr(importlib.import_module(module), name)


TASKS: dict[str, type[Task]] = {name: _load(path) for name, path in BUILTIN_TASKS.items()}


def task_names() -> list[str]:
    return list(TASKS)


def make_task(name: str, level: int = 1, **kw) -> Task:
    """The task ``name`` at ``level`` (keyword arguments go to its constructor: board, catalog, ...)."""
    try:
        cls = TASKS[name]
    except KeyError:
        raise TaskError(f"unknown task {name!r}; expected one of {task_names()}") from None
    return cls(level, **kw)
