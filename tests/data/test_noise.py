"""DART-style execution noise: the env executes the expert's joint targets plus N(0, std^2) (gripper untouched,
clipped to the action space, repeatable per seed) while the recorder keeps the expert's own targets; bad values
are refused before any work."""

import gymnasium as gym
import numpy as np
import pytest

from rx200_learn.data.noise import ExecutionNoise
from rx200_learn.data.sources import ExpertSource, ExpertSourceConfig
from rx200_learn.errors import ConfigError
from rx200_learn.scripts.rx200_record import _default_source


class _Echo(gym.Env):
    """Records the actions it is stepped with."""

    action_space = gym.spaces.Box(-3.0, 3.0, (6,), np.float32)
    observation_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)

    def __init__(self):
        self.seen = []

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return np.zeros(1, np.float32), {}

    def step(self, action):
        self.seen.append(np.array(action))
        return np.zeros(1, np.float32), 0.0, False, False, {}


def _run(std, seed, n=2000, action=(0.5, -1.0, 1.0, 0.8, 0.0, 0.3)):
    env = ExecutionNoise(_Echo(), std)
    env.reset(seed=seed)
    a = np.array(action, np.float32)
    for _ in range(n):
        env.step(a)
    return np.stack(env.env.seen) - a


def test_noise_has_the_asked_std_on_the_joints_only():
    d = _run(0.02, seed=3)
    assert np.allclose(d[:, :5].std(axis=0), 0.02, rtol=0.08)
    assert np.abs(d[:, :5].mean(axis=0)).max() < 0.003
    assert np.all(d[:, 5] == 0.0)  # the gripper command is executed as given
    assert np.abs(np.corrcoef(d[:-1, 0], d[1:, 0])[0, 1]) < 0.1  # independent from step to step


def test_noise_repeats_per_seed_and_zero_std_changes_nothing():
    assert np.array_equal(_run(0.02, 7, 50), _run(0.02, 7, 50))
    assert not np.array_equal(_run(0.02, 7, 50), _run(0.02, 8, 50))
    assert np.all(_run(0.0, 7, 50) == 0.0)


def test_noise_stays_inside_the_action_space():
    d = _run(0.05, 1, 500, action=(2.99, -2.99, 0.0, 0.0, 0.0, 0.0))
    assert d[:, 0].max() <= 0.01 + 1e-6 and d[:, 1].min() >= -0.01 - 1e-6


def test_expert_source_wraps_the_backend_only_with_noise():
    env = _Echo()
    assert ExpertSource().wrap(env) is env and ExpertSource().episode_info() == {}
    noisy = ExpertSource(action_noise=0.01)
    assert isinstance(noisy.wrap(env), ExecutionNoise) and noisy.wrap(env).joint_std == 0.01
    assert noisy.episode_info()["action_noise_rad"] == 0.01 and noisy.name == "expert+noise0.01"


@pytest.mark.parametrize("std,backend,match", [(-0.01, "sim", r"\[0, 0.2\]"), (0.5, "sim", r"\[0, 0.2\]"),
                                               (0.01, "real", "backend=sim only")])
def test_bad_noise_is_refused(std, backend, match):
    with pytest.raises(ConfigError, match=match):
        ExpertSourceConfig(action_noise=std).check(backend)
    with pytest.raises(ValueError):
        ExecutionNoise(_Echo(), -1.0)


def test_source_options_without_a_type_mean_the_expert():
    assert _default_source(["--source.action_noise=0.01"]) == ["--source.type=expert", "--source.action_noise=0.01"]
    assert _default_source(["--source.type=policy", "--source.path=p"]) == ["--source.type=policy", "--source.path=p"]
    assert _default_source(["--episodes=2"]) == ["--episodes=2"]


def test_correlated_noise_drifts_with_the_asked_correlation_time():
    env = ExecutionNoise(_Echo(), 0.03, correlation_s=0.3, control_hz=30)
    env.reset(seed=5)
    a = np.zeros(6, np.float32)
    for _ in range(20000):
        env.step(a)
    d = np.stack(env.env.seen)[:, :5]
    assert np.allclose(d.std(axis=0), 0.03, rtol=0.15)
    lag1 = np.mean([np.corrcoef(d[:-1, j], d[1:, j])[0, 1] for j in range(5)])
    assert lag1 == pytest.approx(np.exp(-1 / 9), abs=0.02)  # exp(-dt / tau), dt = 1/30 s, tau = 0.3 s
    with pytest.raises(ValueError, match="correlation"):
        ExecutionNoise(_Echo(), 0.03, correlation_s=-1)


def test_noise_fades_out_near_the_board():
    from rx200_learn.kinematics import default_model, inverse

    robot = default_model()
    env = ExecutionNoise(_Echo(), 0.05, fade_mm=(50.0, 110.0), robot=robot)
    env.reset(seed=2)
    low = np.r_[inverse([0.0, 250.0, 20.0], -np.pi / 2, 0.0, model=robot)[0], 0.5].astype(np.float32)
    mid = np.r_[inverse([0.0, 250.0, 80.0], -np.pi / 2, 0.0, model=robot)[0], 0.5].astype(np.float32)
    high = np.r_[inverse([0.0, 250.0, 200.0], -np.pi / 2, 0.0, model=robot)[0], 0.5].astype(np.float32)
    assert env.scale(low) == 0.0 and env.scale(high) == 1.0 and env.scale(mid) == pytest.approx(0.5, abs=0.02)
    env.step(low)
    assert np.array_equal(env.executed, low)  # at the grasp the expert's own target is executed
    env.step(high)
    assert np.abs(env.executed - high)[:5].max() > 0
    with pytest.raises(ValueError, match="fade"):
        ExecutionNoise(_Echo(), 0.05, fade_mm=(110.0, 50.0))
    with pytest.raises(ConfigError, match="noise_fade_mm"):
        ExpertSourceConfig(action_noise=0.03, noise_fade_mm=[110.0, 50.0]).check("sim")
    with pytest.raises(ConfigError, match="noise_correlation_s"):
        ExpertSourceConfig(action_noise=0.03, noise_correlation_s=-1.0).check("sim")
