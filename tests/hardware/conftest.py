"""Fixtures: a fake RX200 (protocol level) behind a pty, and followers calibrated against it in virtual time."""

import numpy as np
import pytest
from fake_dynamixel import FakeRX200, VirtualClock, close_all, install
from hw_helpers import PORT, ZeroPoseHelper

from rx200_learn.hardware.motion import Clock

FAKE_TIMEOUT_MS = 500  # the product waits 50 ms for a status packet; the fake's thread may be late on a busy CI box


@pytest.fixture(autouse=True)
def fake_ports(monkeypatch):
    """A longer status timeout for the fake arm (tests only), and every fake arm's pty closed after the test."""
    from lerobot.motors import SerialMotorsBus

    monkeypatch.setattr(SerialMotorsBus, "default_timeout", FAKE_TIMEOUT_MS)
    yield
    close_all()


@pytest.fixture
def vclock():
    return VirtualClock()


@pytest.fixture
def fake_arm(vclock, monkeypatch):
    arm = FakeRX200(vclock)
    install(monkeypatch, {PORT: arm})
    return arm


@pytest.fixture
def make_follower(fake_arm, vclock, tmp_path):
    """Factory: an RX200Follower on the fake arm (calibrated at the zero pose on first connect)."""
    from rx200_learn.robots.rx200_follower.config_rx200_follower import RX200FollowerConfig
    from rx200_learn.robots.rx200_follower.rx200_follower import RX200Follower

    def make(**kw):
        cfg = RX200FollowerConfig(port=PORT, id="test", calibration_dir=tmp_path / "cal", **kw)
        return RX200Follower(cfg, clock=Clock(vclock.now, vclock.sleep), prompt=ZeroPoseHelper(fake_arm))

    return make


@pytest.fixture
def follower(make_follower):
    robot = make_follower()
    robot.connect()
    yield robot
    if robot.is_connected:
        robot.config.sleep_on_disconnect = False
        robot.disconnect()


@pytest.fixture(scope="session")
def board_scene():
    """The sim's overhead view of a pick_and_sort level-1 board (seed 3): 1280x720 colour, aligned depth (mm),
    intrinsics, camera model, the layout's block count."""
    from rx200_learn.sim import SimWorld
    from rx200_learn.tasks.registry import make_task

    episode = make_task("pick_and_sort", 1).sample_episode(np.random.default_rng(3))
    with SimWorld() as world:
        world.reset(episode.layout, seed=0)
        return world.render_rgb(), world.render_depth(), world.camera.intrinsics, world.camera_model(), \
            len(episode.layout.blocks)


@pytest.fixture
def l515(board_scene, monkeypatch):
    """A fake L515 (fake pyrealsense2) looking at board_scene."""
    from fake_realsense import FakeL515
    from fake_realsense import install as install_rs

    rgb, depth, k = board_scene[:3]
    device = FakeL515(rgb, depth, k.fx, k.fy, k.cx, k.cy)
    install_rs(monkeypatch, device)
    return device


