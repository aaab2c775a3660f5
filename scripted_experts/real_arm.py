"""The scripted expert on the real arm: the same ScriptedExpert, strategies and camera perception as in the sim,
fed by the L515 (full-size colour + aligned depth, the device's intrinsics) and the arm's joint state.

    backend = RealArmBackend(task="pick_and_sort")
    obs, _ = backend.reset()
    expert = make_real_expert("pick_and_sort", backend)
    expert.reset()
    while not expert.done:
        obs, *_ = backend.step(expert.select_action(obs))

The episode it plans for is ``rx200_learn.tasks.real_board.real_episode`` (no layout: the camera finds the blocks;
only the goal that click_to_grab and teach_and_repeat need).
"""

from __future__ import annotations


def make_real_expert(task, backend, level: int = 1, goal: dict | None = None, config=None, board=None):
    """A ScriptedExpert for ``task`` (a name or Task) on a RealArmBackend; it calibrates the camera from the
    board's AprilTags on its first look."""
    from rx200_learn.envs.rx200_env import resolve_task
    from rx200_learn.kinematics import default_model
    from rx200_learn.tasks.real_board import real_episode
    from rx200_learn.vision.board import load_board
    from scripted_experts.expert import ExpertConfig, ScriptedExpert
    from scripted_experts.perception import CameraPerception
    from scripted_experts.strategies import strategy_for

    task = resolve_task(task, level)
    perception = CameraPerception(backend.camera_source, board or load_board())
    cfg = config or ExpertConfig(control_hz=float(backend.fps))
    return ScriptedExpert(strategy_for(task, real_episode(task, goal)), perception, cfg, default_model())
