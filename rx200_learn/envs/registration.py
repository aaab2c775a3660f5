"""Gymnasium ids of the RX200 task envs: ``rx200_learn/<EnvName>-v0`` for every task.

Imported by ``import rx200_learn``, so it stays cheap: only ``gymnasium.register`` calls with string entry points
(no MuJoCo, no task modules). The env itself is built by ``rx200_learn.envs.rx200_env:make_env``; registered
without Gymnasium's OrderEnforcing wrapper, so that the outermost env (``EpisodeLimit``) is the one that exposes
``task_description`` to LeRobot.
"""

from __future__ import annotations

import importlib

import gymnasium as gym

from rx200_learn.tasks import catalog

NAMESPACE = "rx200_learn"
ENTRY_POINT = "rx200_learn.envs.rx200_env:make_env"

# snake_case task name -> CamelCase env name, derived from the task catalog (the tests check each class's
# ``name`` and ``env_name`` against it)
TASK_ENV_NAMES: dict[str, str] = {name: catalog.env_name(path) for name, path in catalog.BUILTIN_TASKS.items()}
_EXTRA_TASKS: dict[str, str] = {}  # name -> "module:Class" of tasks added with register_task


def env_id(task: str) -> str:
    """The gym id of a task given by its name (``pick_and_sort``), its env name (``PickAndSort``) or the
    ``module:Class`` path of a Task subclass (registered on first use)."""
    if ":" in task:
        return register_task(task)
    if task in TASK_ENV_NAMES:
        return f"{NAMESPACE}/{TASK_ENV_NAMES[task]}-v0"
    if task in TASK_ENV_NAMES.values():
        return f"{NAMESPACE}/{task}-v0"
    if task in _EXTRA_TASKS:
        return register_task(_EXTRA_TASKS[task])
    raise KeyError(f"unknown rx200 task {task!r}; expected one of {task_names()} or a 'module:Class' path to a "
                   f"rx200_learn.tasks.Task subclass")


def task_names() -> list[str]:
    """Names of the built-in tasks and of those added with ``register_task``."""
    return [*TASK_ENV_NAMES, *_EXTRA_TASKS]


def extra_task_path(name: str) -> str | None:
    """The ``module:Class`` path of a task added with ``register_task`` (None for others)."""
    return _EXTRA_TASKS.get(name)


def task_path(cls: type) -> str:
    """The ``module:Class`` import path of a class."""
    return f"{cls.__module__}:{cls.__qualname__}"


def load_class(path: str) -> type:
    """Import ``module:Class``."""
    module, _, qualname = path.partition(":")
    obj = importlib.import_module(module)
    for part in qualname.split("."):
        obj = getattr(obj, part)
    return obj


def register_task(task: type | str) -> str:
    """Register a Task subclass (or its ``module:Class`` path) as ``rx200_learn/<env_name>-v0`` and under its
    ``name`` for ``env_id`` and the LeRobot config; idempotent. Returns the gym id. The class must be importable
    by that path so that subprocess envs (AsyncVectorEnv) can build it."""
    cls = load_class(task) if isinstance(task, str) else task
    path = task if isinstance(task, str) else task_path(cls)
    gid = f"{NAMESPACE}/{cls.env_name}-v0"
    if gid not in gym.registry:
        gym.register(gid, entry_point=ENTRY_POINT, kwargs={"task": path}, order_enforce=False)
    elif gym.registry[gid].kwargs.get("task") not in (path, cls.name):
        raise ValueError(f"{gid} is already registered for task {gym.registry[gid].kwargs.get('task')!r}, not "
                         f"{path!r}: give the class another env_name")
    if cls.name not in TASK_ENV_NAMES:
        _EXTRA_TASKS[cls.name] = path
    return gid


def register_envs() -> None:
    """Register ``rx200_learn/<EnvName>-v0`` for the built-in tasks (idempotent)."""
    for name, env_name in TASK_ENV_NAMES.items():
        gid = f"{NAMESPACE}/{env_name}-v0"
        if gid not in gym.registry:
            gym.register(gid, entry_point=ENTRY_POINT, kwargs={"task": name}, order_enforce=False)


register_envs()
