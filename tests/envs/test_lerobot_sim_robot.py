"""The simulated arm through LeRobot 0.7's own tools: ``--robot.type=sim --robot.env.type=rx200`` is a Robot with
the real follower's observation and action names, and stock ``lerobot-rollout`` runs a checkpoint on it."""

import json
import shutil
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from lerobot.robots.sim_robot import SimRobot, SimRobotConfig
from stock_helpers import dataset_frames, stock_tasks_env

from rx200_learn.envs.lerobot_config import RX200EnvConfig
from rx200_learn.schema import ACTION_NAMES, ROBOT_TYPE

REACH = "rx200_testtasks:ReachTask"


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_sim_robot_speaks_the_followers_names():
    from rx200_learn.cameras.l515.config_rx200_l515 import RX200L515Config
    from rx200_learn.robots.rx200_follower.config_rx200_follower import RX200FollowerConfig
    from rx200_learn.robots.rx200_follower.rx200_follower import RX200Follower

    sim = SimRobot(SimRobotConfig(env=RX200EnvConfig(task=REACH, max_episode_seconds=0.2)))
    try:
        camera = RX200L515Config(serial_number_or_name="123456789012", width=320, height=180, fps=30)  # no lookup
        follower = RX200Follower(RX200FollowerConfig(port="/dev/null", cameras={"overhead": camera}))
        assert sim.observation_features == follower.observation_features
        assert sim.action_features == follower.action_features == dict.fromkeys(ACTION_NAMES, float)
        assert sim.robot_type == ROBOT_TYPE
        sim.connect()
        obs = sim.get_observation()
        assert obs["overhead"].shape == (180, 320, 3) and obs["overhead"].dtype == np.uint8
        start = np.array([obs[n] for n in ACTION_NAMES])
        goal = start + np.array([0.3, 0.0, 0.0, 0.0, 0.0, 0.0])
        for _ in range(6):  # 0.2 s at 30 Hz: the episode's limit
            sent = sim.send_action(dict(zip(ACTION_NAMES, goal, strict=True)))
        assert list(sent) == list(ACTION_NAMES)
        assert sim.episode_ended and sim.latest.truncated[0]
        assert sim.get_observation()["waist.pos"] > start[0] + 0.05  # the waist turned toward the goal
        with pytest.raises(ValueError, match="missing"):
            sim.send_action({"waist.pos": 0.0})
    finally:
        sim.disconnect()


@pytest.mark.slow
def test_lerobot_rollout_runs_a_checkpoint_on_the_sim_arm(tmp_path, tiny_act):
    ckpt = tiny_act(tmp_path / "act")
    exe = shutil.which("lerobot-rollout", path=str(Path(sys.executable).parent))
    cmd = [exe, "--strategy.type=base", f"--policy.path={ckpt}", "--policy.device=cpu", "--robot.type=sim",
           "--robot.env.type=rx200", f"--robot.env.task={REACH}", "--duration=1", "--fps=30"]
    out = subprocess.run(cmd, capture_output=True, text=True, env=stock_tasks_env(), cwd=tmp_path, timeout=300)
    assert out.returncode == 0, out.stderr[-3000:]


def test_keyboard_teleoperator_jogs_the_tool_through_the_ik():
    from rx200_learn.errors import ConfigError
    from rx200_learn.kinematics import forward
    from rx200_learn.teleoperators.rx200_keyboard.config_rx200_keyboard import RX200KeyboardConfig
    from rx200_learn.teleoperators.rx200_keyboard.keyboard import HOME
    from rx200_learn.teleoperators.rx200_keyboard.rx200_keyboard import RX200Keyboard

    teleop = RX200Keyboard(RX200KeyboardConfig(script=["", "ww", "r", " "], readout=False))
    assert teleop.action_features == dict.fromkeys(ACTION_NAMES, float) and teleop.feedback_features == {}
    teleop.connect()
    tools = []
    for _ in range(4):
        action = teleop.get_action()
        assert list(action) == list(ACTION_NAMES)
        tools.append(forward(np.array([action[n] for n in ACTION_NAMES[:5]]))[:3, 3])
    np.testing.assert_allclose(tools[0], HOME[:3], atol=0.5)  # starts above the board centre
    np.testing.assert_allclose(tools[1] - tools[0], [0, 10, 0], atol=0.5)  # two presses of w: +y 2 x 5 mm
    np.testing.assert_allclose(tools[2] - tools[1], [0, 0, 5], atol=0.5)  # r: up 5 mm
    assert action["gripper.pos"] == 0.0  # space closed the gripper
    teleop.disconnect()
    assert not teleop.is_connected
    with pytest.raises(ConfigError, match="terminal"):  # pytest's stdin is no terminal
        RX200Keyboard(RX200KeyboardConfig(readout=False)).connect()


@pytest.mark.slow
def test_lerobot_record_keyboard_episodes_in_the_sim(tmp_path):
    """Stock lerobot-record: keyboard episodes on the sim arm, with the live view served to Foxglove."""
    exe = shutil.which("lerobot-record", path=str(Path(sys.executable).parent))
    root = tmp_path / "kb"
    cmd = [exe, "--robot.type=sim", "--robot.env.type=rx200", f"--robot.env.task={REACH}",
           "--teleop.type=rx200_keyboard", '--teleop.script=["w", "w", "w", " "]', "--dataset.repo_id=local/kb",
           f"--dataset.root={root}", "--dataset.num_episodes=2", "--dataset.episode_time_s=1",
           "--dataset.reset_time_s=0", "--dataset.push_to_hub=false", "--dataset.single_task=reach",
           "--display_data=true", "--display_mode=foxglove", "--display_ip=127.0.0.1", f"--display_port={free_port()}"]
    out = subprocess.run(cmd, capture_output=True, text=True, env=stock_tasks_env(), cwd=tmp_path, timeout=300)
    assert out.returncode == 0, out.stderr[-3000:]
    info = json.loads((root / "meta" / "info.json").read_text())
    assert info["robot_type"] == ROBOT_TYPE and info["total_episodes"] == 2
    assert info["features"]["action"]["names"] == list(ACTION_NAMES)
    assert info["features"]["observation.images.overhead"]["shape"] == [180, 320, 3]
    frames = dataset_frames(root)
    assert len(frames) == info["total_frames"] >= 40
    actions = np.stack(frames["action"].to_numpy())
    assert actions[0, 5] == 1.0 and actions[3, 5] == 0.0  # the space bar closed the gripper on the 4th step


def test_an_unknown_task_under_the_sim_robot_is_named(tmp_path):
    exe = shutil.which("lerobot-rollout", path=str(Path(sys.executable).parent))
    out = subprocess.run([exe, "--strategy.type=base", "--policy.path=unused", "--robot.type=sim",
                          "--robot.env.type=rx200", "--robot.env.task=nope", "--duration=1"],
                         capture_output=True, text=True, env=stock_tasks_env(), cwd=tmp_path, timeout=300)
    assert out.returncode != 0
    assert "unknown rx200 task 'nope'; expected one of ['teach_and_repeat', 'click_to_grab'" in out.stderr
