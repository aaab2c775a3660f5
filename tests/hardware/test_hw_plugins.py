"""The installed lerobot_* plugin distributions make the stock LeRobot tools know our types with no extra flag."""

import os
import subprocess
import sys
from pathlib import Path

import pytest


def test_register_third_party_plugins_adds_our_types():
    from lerobot.cameras.configs import CameraConfig
    from lerobot.envs.configs import EnvConfig
    from lerobot.robots.config import RobotConfig
    from lerobot.teleoperators.config import TeleoperatorConfig
    from lerobot.utils.import_utils import register_third_party_plugins

    register_third_party_plugins()
    assert "rx200_follower" in RobotConfig.get_known_choices()
    assert "rx200_leader" in TeleoperatorConfig.get_known_choices()
    assert "rx200" in EnvConfig.get_known_choices()
    assert "rx200_l515" in CameraConfig.get_known_choices()


def test_lerobot_calibrate_builds_an_rx200_follower(tmp_path):
    """The stock CLI parses --robot.type=rx200_follower, builds RX200Follower and reaches the port."""
    exe = Path(sys.executable).with_name("lerobot-calibrate")
    if not exe.exists():
        pytest.skip("lerobot-calibrate is not installed next to this interpreter")
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "HF_LEROBOT_CALIBRATION": str(tmp_path)}
    r = subprocess.run([str(exe), "--robot.type=rx200_follower", "--robot.port=/dev/no_such_port", "--robot.id=t"],
                       capture_output=True, text=True, timeout=120, env=env)
    out = r.stdout + r.stderr
    assert r.returncode != 0
    assert "invalid choice" not in out
    assert "shoulder_shadow=3 (xm430-w350)" in out and "/dev/no_such_port" in out  # our HardwareError
