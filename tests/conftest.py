"""Test-wide settings: offline, headless, no state written outside tmp dirs."""

import os
import signal
from pathlib import Path

os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("MUJOCO_GL", "egl")

# A suite started in the background by a non-interactive shell (`make test &`) inherits SIGINT ignored, so Python
# never turns it into KeyboardInterrupt, here or in the commands the tests start: the stop tests' Ctrl-C would do
# nothing. Ctrl-C means what it means at a terminal (children then start with the default action).
if signal.getsignal(signal.SIGINT) == signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)

import pytest  # noqa: E402

import rx200_learn.vision.tags  # noqa: E402, F401  (replaces pupil_apriltags' use-after-free destructor)

# Tests that run against the wall clock: the fake arm's real-time LeRobot loops (frames per episode follow the
# clock), stop signals timed against a running command, the control panel's live page. `make test` runs them in a
# second pass on their own, after the rest has run on two pytest-xdist workers (a busy second worker starved them).
WALL_CLOCK_TESTS = ("hardware/", "gui/", "envs/test_lerobot_sim_robot.py", "test_stops.py")
# Files whose tests are independent commands with no costly module fixture: xdist may spread them over its workers.
# Every other file's tests stay on one worker (its module fixtures, e.g. a recorded dataset or a pool run of the
# expert's slow cases, built once).
SPREAD_FILES = ("test_cli_bad_values.py", "test_cli_smoke.py", "policies/test_train.py")
TESTS_DIR = Path(__file__).resolve().parent


@pytest.hookimpl(tryfirst=True)  # before xdist's loadgroup reads the groups
def pytest_collection_modifyitems(config, items):
    for item in items:
        rel = Path(item.path).resolve().relative_to(TESTS_DIR).as_posix()
        if rel.startswith(WALL_CLOCK_TESTS):
            item.add_marker(pytest.mark.wall_clock)
        if rel not in SPREAD_FILES:
            item.add_marker(pytest.mark.xdist_group(rel))


@pytest.fixture
def tiny_act():
    """Factory: ``tiny_act(path, image=True)`` saves a randomly initialised, never-trained ACT (a LeRobot
    pretrained_model folder) on the joints (not with ``state=False``), the overhead image with ``image`` (what a
    LeRobot Robot observes) and an environment_state of ``env_state`` values when > 0."""

    def make(path, image: bool = True, state: bool = True, env_state: int = 0):
        from lerobot.configs import FeatureType, PolicyFeature
        from lerobot.policies.act.configuration_act import ACTConfig
        from lerobot.policies.act.modeling_act import ACTPolicy
        from lerobot.policies.factory import make_pre_post_processors

        act = ACTConfig(device="cpu", pretrained_backbone_weights=None, dim_model=32, n_heads=2, dim_feedforward=64,
                        n_encoder_layers=1, n_decoder_layers=1, n_vae_encoder_layers=1, chunk_size=10,
                        n_action_steps=10, push_to_hub=False)
        act.input_features = {"observation.state": PolicyFeature(FeatureType.STATE, (6,))} if state else {}
        if env_state:
            act.input_features["observation.environment_state"] = PolicyFeature(FeatureType.ENV, (env_state,))
        if image:
            act.input_features["observation.images.overhead"] = PolicyFeature(FeatureType.VISUAL, (3, 180, 320))
        act.output_features = {"action": PolicyFeature(FeatureType.ACTION, (6,))}
        pre, post = make_pre_post_processors(act, dataset_stats=None)
        for obj in (ACTPolicy(act), pre, post):
            obj.save_pretrained(path)
        return path

    return make
