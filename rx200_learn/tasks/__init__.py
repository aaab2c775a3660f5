"""Task specs (layout samplers, levels, success and score from the world state) and their registry.

The names below load ``rx200_learn.tasks.base`` on first use (it brings MuJoCo and OpenCV), so that
``rx200_learn.tasks.catalog`` (the built-in tasks by name, imported by ``import rx200_learn``) stays cheap."""

import importlib

__all__ = ["LEVELS", "BlockObservation", "Episode", "Task", "TaskError", "TaskResult", "WorldState",
           "observe_world"]


def __getattr__(name: str):
    if name in __all__:
        return getattr(importlib.import_module("rx200_learn.tasks.base"), name)
    raise AttributeError(f"module 'rx200_learn.tasks' has no attribute {name!r}")
