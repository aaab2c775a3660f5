"""The LeRobot ``rx200`` EnvConfig: registration, features, lerobot's env factory, plugin discovery, lerobot-eval."""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from lerobot.configs import FeatureType, PolicyFeature
from lerobot.envs.configs import EnvConfig
from lerobot.envs.factory import make_env
from lerobot.envs.utils import env_to_policy_features, prepare_canonical_observation
from stock_helpers import stock_tasks_env

from rx200_learn.envs.lerobot_config import RX200EnvConfig
from rx200_learn.envs.rx200_env import MAX_BLOCKS
from rx200_learn.errors import ConfigError
from rx200_learn.schema import ACTION_NAMES

HERE = Path(__file__).parent
REACH = "rx200_testtasks:ReachTask"


def test_registered_choice_and_features():
    assert EnvConfig.get_choice_class("rx200") is RX200EnvConfig
    cfg = RX200EnvConfig(task=REACH, level=1, fps=15)
    assert cfg.type == "rx200" and cfg.gym_id == "rx200_learn/TestReach-v0"
    assert cfg.features_map == {"action": "action", "agent_pos": "observation.state",
                                "environment_state": "observation.environment_state",
                                "pixels/overhead": "observation.images.overhead"}
    assert cfg.features == {
        "action": PolicyFeature(FeatureType.ACTION, (6,)),
        "agent_pos": PolicyFeature(FeatureType.STATE, (6,)),
        "environment_state": PolicyFeature(FeatureType.ENV, (5 * MAX_BLOCKS + 1 + 3 * MAX_BLOCKS,)),  # perceived
        "pixels/overhead": PolicyFeature(FeatureType.VISUAL, (180, 320, 3)),
    }
    truth = RX200EnvConfig(task=REACH, level=1, env_state="truth")
    assert truth.features["environment_state"].shape == (5 * MAX_BLOCKS + 1,)
    assert truth.gym_kwargs["env_state"] == "truth" and cfg.gym_kwargs["env_state"] == "perceived"
    with pytest.raises(ConfigError, match="env_state must be one of"):
        RX200EnvConfig(task=REACH, env_state="oracle")
    policy = env_to_policy_features(cfg)
    assert policy["observation.images.overhead"].shape == (3, 180, 320)
    assert cfg.gym_kwargs["control_hz"] == 15 and cfg.gym_kwargs["render_mode"] == "rgb_array"
    ds = cfg.dataset_features()
    assert ds["action"]["names"] == ds["observation.state"]["names"] == list(ACTION_NAMES)
    assert ACTION_NAMES == ("waist.pos", "shoulder.pos", "elbow.pos", "wrist_angle.pos", "wrist_rotate.pos",
                            "gripper.pos")
    names = ds["observation.environment_state"]["names"]
    assert names[:5] == ["block0.x", "block0.y", "block0.z", "block0.yaw", "block0.present"]
    assert names[5 * MAX_BLOCKS] == "goal0" and names[5 * MAX_BLOCKS + 1:5 * MAX_BLOCKS + 4] == [
        "block0.seen", "block0.held", "block0.large"]


def test_builtin_task_config():
    cfg = RX200EnvConfig(task="pick_and_sort", level=2, obs_width=640, obs_height=360)
    assert cfg.gym_id == "rx200_learn/PickAndSort-v0"
    assert cfg.features["pixels/overhead"].shape == (360, 640, 3)
    assert cfg.features["environment_state"].shape[0] >= 5 * MAX_BLOCKS


def test_realism_reaches_the_gym_kwargs_and_the_env():
    import gymnasium as gym

    assert RX200EnvConfig(task="click_to_grab").gym_kwargs["realism"] is False
    cfg = RX200EnvConfig(task="click_to_grab", obs_width=64, obs_height=36, env_state="truth", realism=True)
    assert cfg.gym_kwargs["realism"] is True
    env = gym.make(cfg.gym_id, **cfg.gym_kwargs)
    try:
        assert env.unwrapped.world.config.realism is True
    finally:
        env.close()
    with pytest.raises(ConfigError, match="env.realism must be true or false"):
        RX200EnvConfig(task="click_to_grab", realism="maybe")


def test_bad_task_is_a_config_error():
    with pytest.raises(ConfigError, match="unknown rx200 task 'nope'"):
        RX200EnvConfig(task="nope")
    with pytest.raises(ConfigError, match="required"):
        RX200EnvConfig(task=None)


def test_lerobot_factory_builds_a_working_vector_env():
    cfg = RX200EnvConfig(task=REACH, max_episode_seconds=0.2)  # 6 steps at 30 Hz
    envs = make_env(cfg, n_envs=1)
    vec = envs[REACH][0]  # {task: {task_id: vector env}}
    try:
        obs, info = vec.reset(seed=[1000])
        assert vec.call("_max_episode_steps") == (6,)
        assert vec.unwrapped.metadata["render_fps"] == 30
        assert vec.call("task_description")[0].startswith("lift the ")
        batch = prepare_canonical_observation(obs)  # the vector env already speaks LeRobot keys
        assert batch["observation.images.overhead"].shape == (1, 3, 180, 320)
        assert batch["observation.state"].shape == (1, 6)
        assert batch["observation.environment_state"].shape == (1, 5 * MAX_BLOCKS + 1 + 3 * MAX_BLOCKS)
        for step in range(1, 7):
            obs, reward, terminated, truncated, info = vec.step(np.zeros((1, 6), np.float32))
            assert truncated[0] == (step == 6) and not terminated[0]
        assert info["is_success"].tolist() == [False] and vec.latest.truncated.tolist() == [True]
        assert vec.call("render")[0].shape == (180, 320, 3)
    finally:
        vec.close()


def test_discover_packages_path_registers_the_env_type():
    code = """
import sys
from lerobot.configs import parser
from lerobot.configs.eval import EvalPipelineConfig

@parser.wrap()
def main(cfg: EvalPipelineConfig):
    e = cfg.env
    print(type(e).__name__, e.gym_id, e.level, e.fps, e.randomization.lighting, e.gym_kwargs["randomization"].lighting,
          e.gym_kwargs["realism"])

assert "rx200_learn.envs.lerobot_config" not in sys.modules
main()
"""
    args = ["--env.discover_packages_path=rx200_learn.envs", "--env.type=rx200", f"--env.task={REACH}",
            "--env.level=2", "--env.fps=10", "--env.randomization.lighting=0.2", "--env.realism=true",
            "--output_dir=unused"]
    out = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True,
                         env=stock_tasks_env(), cwd=HERE)
    assert out.returncode == 0, out.stderr[-3000:]
    assert out.stdout.split()[-7:] == ["RX200EnvConfig", "rx200_learn/TestReach-v0", "2", "10", "0.2", "0.2",
                                       "True"]


@pytest.mark.slow
def test_lerobot_eval_runs_a_tiny_act(tmp_path):
    """Stock lerobot-eval on a randomly initialised, never-trained ACT (no backbone download)."""
    from lerobot.policies.act.configuration_act import ACTConfig
    from lerobot.policies.factory import make_policy, make_pre_post_processors

    ckpt = tmp_path / "act"
    cfg = RX200EnvConfig(task=REACH)
    act = ACTConfig(device="cpu", pretrained_backbone_weights=None, dim_model=32, n_heads=2, dim_feedforward=64,
                    n_encoder_layers=1, n_decoder_layers=1, n_vae_encoder_layers=1, chunk_size=10,
                    n_action_steps=10, push_to_hub=False)
    policy = make_policy(act, env_cfg=cfg)
    pre, post = make_pre_post_processors(act, dataset_stats=None)
    for obj in (policy, pre, post):
        obj.save_pretrained(ckpt)
    exe = shutil.which("lerobot-eval", path=str(Path(sys.executable).parent))
    out_dir = tmp_path / "eval"
    cmd = [exe, f"--policy.path={ckpt}", "--policy.device=cpu", "--env.discover_packages_path=rx200_learn.envs",
           "--env.type=rx200", f"--env.task={REACH}", "--env.max_episode_seconds=0.5", "--eval.n_episodes=2",
           "--eval.batch_size=2", "--eval.use_async_envs=false", f"--output_dir={out_dir}"]
    out = subprocess.run(cmd, capture_output=True, text=True, env=stock_tasks_env(), cwd=tmp_path, timeout=120)
    assert out.returncode == 0, out.stderr[-3000:]
    info = json.loads((out_dir / "eval_info.json").read_text())
    assert info["overall"]["n_episodes"] == 2 and info["overall"]["pc_success"] == 0.0
    assert len(list((out_dir / "videos").rglob("*.mp4"))) == 2
