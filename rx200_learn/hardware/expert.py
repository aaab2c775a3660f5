"""The scripted expert on the real arm: the same ScriptedExpert, strategies and camera perception as in the sim,
fed by the L515 (full-size colour + aligned depth, the device's intrinsics) and the arm's joint state.

    backend = RealArmBackend(task="pick_and_sort")
    obs, _ = backend.reset()
    expert = make_real_expert("pick_and_sort", backend)
    expert.reset()
    while not expert.done:
        obs, *_ = backend.step(expert.select_action(obs))

Only two tasks need a goal that the sim samples: ``click_to_grab`` (``{"p1": [u, v], "p2": [u, v]}``, pixels of
the 1280x720 colour frame) and ``teach_and_repeat`` (default: the course's swap of (-100, 225) and (100, 225) via
(250, 75)).
"""

from __future__ import annotations

from rx200_learn.errors import RX200Error

COURSE_SWAP = {"starts": [[-100.0, 225.0], [100.0, 225.0]], "via": [250.0, 75.0]}


def real_episode(task, goal: dict | None = None):
    """An Episode for the strategies: the real board's layout is unknown (the camera finds it), only the goal."""
    from rx200_learn.sim.layout import Layout
    from rx200_learn.tasks.base import Episode

    if task.name == "click_to_grab" and not (goal and {"p1", "p2"} <= set(goal)):
        raise RX200Error("click_to_grab on the real arm needs goal={'p1': [u, v], 'p2': [u, v]} (colour pixels)")
    if task.name == "teach_and_repeat":
        goal = {**COURSE_SWAP, **(goal or {})}
    return Episode(Layout(), dict(goal or {}))


def instruction_for(task: str, level: int = 1) -> str:
    """The task's language instruction for a real-board episode (the dataset frames' task); tasks whose
    instruction names blocks of the sampled layout (teach_and_repeat), and free text, give the text itself."""
    from rx200_learn.envs.rx200_env import resolve_task

    try:
        t = resolve_task(task, level)
        return t.instruction(real_episode(t))
    except (RX200Error, LookupError, ValueError, TypeError):
        return str(task)


def make_real_expert(task, backend, level: int = 1, goal: dict | None = None, config=None, board=None):
    """A ScriptedExpert for ``task`` (a name or Task) on a RealArmBackend; it calibrates the camera from the
    board's AprilTags on its first look."""
    from rx200_learn.envs.rx200_env import resolve_task
    from rx200_learn.robot import default_model
    from rx200_learn.vision.board import load_board
    from scripted_experts.expert import ExpertConfig, ScriptedExpert
    from scripted_experts.perception import CameraPerception
    from scripted_experts.strategies import strategy_for

    task = resolve_task(task, level)
    perception = CameraPerception(backend.camera_source, board or load_board())
    cfg = config or ExpertConfig(control_hz=float(backend.fps))
    return ScriptedExpert(strategy_for(task, real_episode(task, goal)), perception, cfg, default_model())
