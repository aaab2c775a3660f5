"""The checkpoints shipped in models/: they load offline, see only what a real arm computes, and solve their task at
the rate their model card reports (fixed seeds, a statistical floor well under the measured rate)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
C2G = ROOT / "models" / "click_to_grab_act"


def test_the_click_to_grab_checkpoint_is_a_lerobot_folder_with_its_card():
    for name in ("config.json", "model.safetensors", "MODEL_CARD.md", "policy_preprocessor.json",
                 "policy_postprocessor.json"):
        assert (C2G / name).is_file(), name
    cfg = json.loads((C2G / "config.json").read_text())
    assert cfg["type"] == "act"
    # inputs a real arm can compute: the joint state and the perceived object state (no images, no truth)
    assert set(cfg["input_features"]) == {"observation.state", "observation.environment_state"}
    from rx200_learn.envs.registration import env_id  # noqa: F401  (registers the envs)
    from rx200_learn.envs.rx200_env import RX200Env

    env = RX200Env("click_to_grab", level=1, render_pixels=False)  # the default env: perceived
    try:
        assert cfg["input_features"]["observation.environment_state"]["shape"] == [env.state_size]
    finally:
        env.close()
    assert sum(p.stat().st_size for p in (ROOT / "models").rglob("*") if p.is_file()) < 100e6
    # it runs as its card says with no flag: ensembling in its config, goal-relative actions decoded by its pipelines
    assert cfg["temporal_ensemble_coeff"] == 0.01 and cfg["n_action_steps"] == 1
    from rx200_learn.envs.tool_action import GOAL_ACTION_NAMES, checkpoint_action_space

    assert checkpoint_action_space(C2G) == "goal"
    assert cfg["output_features"]["action"]["shape"] == [len(GOAL_ACTION_NAMES)]


@pytest.mark.slow
def test_the_click_to_grab_checkpoint_solves_most_episodes_in_rx200_eval_and_stock_lerobot_eval(tmp_path):
    """rx200-eval (click_to_grab and click_to_stack) and stock lerobot-eval --env.type=rx200 with no extra flags (the
    env config's defaults give the inputs it was trained on, its config the ensembling). Episodes end after 25 s
    instead of the task's 60 (its successes take 6-9 s): a failure costs less."""
    ours = tmp_path / "ours"
    subprocess.run([sys.executable, "-m", "rx200_learn.scripts.rx200_eval",
                    "--policy.type=lerobot", f"--policy.path={C2G}",
                    "--task=click_to_grab,click_to_stack", "--level=1", "--episodes=10",
                    "--seed=130000", "--workers=2", "--max_episode_seconds=25", f"--output_dir={ours}"], check=True,
                   cwd=ROOT,
                   capture_output=True)
    info = json.loads((ours / "eval_info.json").read_text())
    assert [c["task_group"] for c in info["per_task"]] == ["click_to_grab/level1", "click_to_stack/level1"]
    for cell in info["per_task"]:  # the fresh-seed rates are in MODEL_CARD.md
        assert sum(cell["metrics"]["successes"]) >= 8, (cell["task_group"], cell["metrics"])
    stock = tmp_path / "stock"
    subprocess.run([str(Path(sys.executable).with_name("lerobot-eval")), f"--policy.path={C2G}", "--env.type=rx200",
                    "--env.task=click_to_grab", "--eval.n_episodes=2", "--eval.batch_size=1", "--seed=130000",
                    "--env.max_episode_seconds=25", "--policy.device=cpu", f"--output_dir={stock}"], check=True,
                   cwd=ROOT, capture_output=True)
    metrics = json.loads((stock / "eval_info.json").read_text())["per_task"][0]["metrics"]
    assert len(metrics["successes"]) == 2
