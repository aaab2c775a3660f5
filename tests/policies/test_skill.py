"""The expert's task plan with a learned skill doing the moves (scripted_experts.skill, --policy.type=skill)."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import rx200_learn  # noqa: F401
from rx200_learn.envs.registration import env_id
from rx200_learn.envs.rollout import run_policy
from rx200_learn.envs.tool_state import tool_state
from rx200_learn.errors import ConfigError
from rx200_learn.policies.factory import SHIPPED_CHECKPOINT, PolicySpec
from scripted_experts.expert import PickPlace, ScriptedExpert
from scripted_experts.runner import make_expert
from scripted_experts.skill import SKILL_GOAL_SIZE, SkillExpert, perceived_parts, skill_observation

B = 16


def _perceived(slots, goal, status, joints):
    base = np.concatenate([np.asarray(slots, np.float32).ravel(), np.asarray(goal, np.float32)])
    tool = tool_state(joints, base, B)
    return np.concatenate([base, np.asarray(status, np.float32).ravel(), tool]).astype(np.float32)


def test_the_view_keeps_the_moves_cube_and_its_support_and_the_moves_goal():
    rng = np.random.default_rng(0)
    slots = np.zeros((B, 5), np.float32)
    status = np.zeros((B, 3), np.float32)
    for i in (0, 3, 7):
        slots[i] = (*rng.uniform(-200, 200, 2), 19.0, rng.uniform(-0.7, 0.7), 1.0)
        status[i] = (1.0, 0.0, float(i != 3))
    slots[7, :2] = (121.0, -79.0)  # a two-high stack at the place point: 5 on 7
    slots[5] = (120.0, -80.0, 57.0, 0.1, 1.0)
    status[5] = (1.0, 0.0, 1.0)
    joints = np.array([0.3, -0.2, 0.4, 0.9, 0.1, 1.0], np.float32)
    goal = rng.uniform(-250, 250, 8)  # a task goal vector of another length than click_to_grab's
    obs = {"agent_pos": joints, "environment_state": _perceived(slots, goal, status, joints)}
    view = skill_observation(obs, (slots[3, 0], slots[3, 1]), (120.0, -80.0), B, len(goal))
    v_slots, v_goal, v_status = perceived_parts(view["environment_state"], B, SKILL_GOAL_SIZE)
    np.testing.assert_array_equal(v_slots[0], slots[3])
    np.testing.assert_array_equal(v_slots[1], slots[5])  # the stack's top, not the cube under it
    assert not v_slots[2:].any() and not v_status[2:].any()
    np.testing.assert_array_equal(v_status[:2], status[[3, 5]])
    np.testing.assert_allclose(v_goal, [slots[3, 0], slots[3, 1], 120.0, -80.0])
    want = _perceived(v_slots, v_goal, v_status, joints)
    np.testing.assert_allclose(view["environment_state"], want, atol=1e-4)
    assert view["environment_state"].size == 187  # the shipped click_to_grab ACT's input
    with pytest.raises(ConfigError, match="perceived object state"):
        skill_observation({"agent_pos": joints, "environment_state": np.zeros(40, np.float32)}, (0, 0), (0, 0),
                          B, 4)


def test_on_click_to_grab_the_view_is_the_envs_own_observation():
    """The skill sees what it was trained on: in click_to_grab (one cube, slot 0) with the env's goal points the
    view equals the env's perceived environment_state to the bit."""
    env = gym.make(env_id("click_to_grab"), level=1, render_pixels=False)
    try:
        obs, _ = env.reset(seed=4)
        expert = make_expert(env)
        expert.reset()
        u = env.unwrapped
        for _ in range(40):
            obs, *_ = env.step(expert.select_action(obs))
        goal = perceived_parts(obs["environment_state"], u.max_blocks, u.goal_size)[1]
        view = skill_observation(obs, goal[:2], goal[2:], u.max_blocks, u.goal_size)
        np.testing.assert_array_equal(view["environment_state"], obs["environment_state"])
    finally:
        env.close()


class _OneMoveStrategy:
    """Moves the cube nearest the view's pick point to its place point, once."""

    def __init__(self, skill):
        self.skill, self.moved = skill, False

    def next_move(self, blocks, expert):
        goal = perceived_parts(self.skill.view["environment_state"], B, SKILL_GOAL_SIZE)[1]
        if self.moved or not blocks:
            return None
        self.moved = True
        best = min(blocks, key=lambda b: math.hypot(b.position[0] - goal[0], b.position[1] - goal[1]))
        return PickPlace(best, (float(goal[2]), float(goal[3])))


class _StandInSkill:
    """A skill that reads only the view and moves like the expert: stands in for a learned checkpoint so that the
    plan -> skill -> look again loop is tested apart from any checkpoint's quality."""

    def __init__(self, perception):
        self.perception, self.view, self.resets = perception, None, 0

    @property
    def done(self):
        return self._mover.done

    def reset(self, seed=None):
        self.resets += 1
        self._mover = ScriptedExpert(_OneMoveStrategy(self), self.perception)

    def select_action(self, view):
        self.view = view
        return self._mover.select_action(view)


def test_the_plan_runs_move_by_move_through_the_skill():
    env = gym.make(env_id("pick_and_stack"), level=1, render_pixels=False)
    try:
        made = []

        def policy():
            expert = make_expert(env)  # the env's camera perception, shared with the stand-in
            skill = _StandInSkill(expert.perception)
            made.append(SkillExpert(expert.strategy, expert.perception, skill, B, env.unwrapped.goal_size))
            return made[-1]
        r = run_policy(env, policy, 0)
    finally:
        env.close()
    expert = made[-1]
    assert r.success, (r.reason, expert.log)
    # one skill run per move (a last one may be under way when the episode ends on success)
    assert expert.moves >= 2 and expert.skill.resets in (expert.moves, expert.moves + 1), \
        (expert.moves, expert.skill.resets, expert.log)


def test_policy_spec_skill(tmp_path, tiny_act):
    spec = PolicySpec(type="skill")
    spec.check()  # the shipped checkpoint by default
    assert spec.checkpoint == str(SHIPPED_CHECKPOINT)
    assert spec.label == "skill:act:click_to_grab_act"
    assert spec.env_kwargs() == {"render_pixels": False, "env_state": "perceived"}
    with pytest.raises(ConfigError, match="perceived object state"):
        spec.env_kwargs("truth")
    with pytest.raises(ConfigError, match="a skill checkpoint reads"):
        PolicySpec(type="skill", path=str(tiny_act(tmp_path / "img"))).check()
    PolicySpec(type="skill", temporal_ensemble_coeff=0.01).check()


def test_a_skill_checkpoint_may_read_the_grasp_poses_too():
    from rx200_learn.envs.grasp_state import grasp_state_size
    from rx200_learn.policies.factory import _check_skill

    def cfg(n):
        return {"input_features": {"observation.state": {"type": "STATE", "shape": [6]},
                                   "observation.environment_state": {"type": "ENV", "shape": [n]}}}

    _check_skill("ckpt", cfg(187), 16)  # the shipped layout
    _check_skill("ckpt", cfg(187 + grasp_state_size(16, 4)), 16)  # trained with --inputs=...,grasp
    with pytest.raises(ConfigError, match="a skill checkpoint reads"):
        _check_skill("ckpt", cfg(186), 16)


def test_make_expert_refuses_a_skill_on_the_truth():
    env = gym.make(env_id("pick_and_sort"), level=1, render_pixels=False, env_state="truth")
    try:
        env.reset(seed=0)
        with pytest.raises(ConfigError, match="perceived object state"):
            make_expert(env, skill=object())
    finally:
        env.close()


def test_rx200_record_records_the_skill_and_refuses_it_on_the_truth(tmp_path):
    from rx200_learn.data.record import DatasetConfig, RecordConfig, record
    from rx200_learn.data.sources import SkillSourceConfig
    from rx200_learn.data.store import read_records

    def small_config(root, **kw):
        return RecordConfig(task="click_to_grab", level=1, obs_width=64, obs_height=36, progress=False, **kw,
                            dataset=DatasetConfig(repo_id="local/test", root=str(root)))

    with pytest.raises(ConfigError, match="perceived object state"):
        record(small_config(tmp_path / "truth", episodes=1, source=SkillSourceConfig(), env_state="truth"))
    assert not (tmp_path / "truth").exists()  # refused before anything was written
    root = tmp_path / "skill"
    record(small_config(root, episodes=1, seed=120000, source=SkillSourceConfig(temporal_ensemble_coeff=0.01)))
    (rec,) = read_records(root)
    assert rec["source"] == "skill:act:click_to_grab_act:te0.01" and rec["seed"] == 120000


@pytest.mark.slow
def test_the_shipped_checkpoint_stacks_under_the_plan(tmp_path):
    """rx200-eval --policy.type=skill on pick_and_stack level 1 (2-4 large cubes on tag 2): the shipped checkpoint,
    trained on click_to_stack too, puts the cubes on the stack (validation seeds 90000-90009: 10/10; fresh seeds in
    benchmarks/results/skill). Three seeds, a floor of two."""
    import json
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    out = tmp_path / "stack"
    subprocess.run([sys.executable, "-m", "rx200_learn.scripts.rx200_eval", "--policy.type=skill",
                    "--task=pick_and_stack", "--level=1", "--episodes=3", "--seed=90000", "--workers=1",
                    f"--output_dir={out}"], check=True, cwd=root, capture_output=True)
    metrics = json.loads((out / "eval_info.json").read_text())["per_task"][0]["metrics"]
    assert sum(metrics["successes"]) >= 2, metrics
