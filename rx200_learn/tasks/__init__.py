"""Task specs (layout samplers, levels, success and score from the world state) and their registry."""

from rx200_learn.tasks.base import (
    LEVELS,
    BlockObservation,
    Episode,
    Task,
    TaskError,
    TaskResult,
    WorldState,
    observe_world,
)

__all__ = ["LEVELS", "BlockObservation", "Episode", "Task", "TaskError", "TaskResult", "WorldState",
           "observe_world"]
