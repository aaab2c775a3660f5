"""Sources of actions for recording, chosen with ``--source.type`` (draccus choice, as LeRobot's configs), one module
per family on ``base`` (``SourceConfig``, ``Source``):

- ``expert``   (``expert``) the scripted expert through the camera (``--source.oracle=true``: true poses, ablations
               only; ``--source.action_noise=0.03``: DART-style noise (rad) on the executed joint targets, sim, with
               ``noise_correlation_s`` (Ornstein-Uhlenbeck drift) and ``noise_fade_mm`` (none near the board))
- ``keyboard`` (``teleop``) terminal end-effector teleop through the analytic IK
- ``click``    (``click``) pixel pick/place targets, executed by the expert's motions
- ``policy``   (``policy``) a LeRobot checkpoint (``--source.path=.../pretrained_model``)
- ``skill``    (``policy``) the expert's task plan, each move carried out by a learned click_to_grab checkpoint
               (``--source.path``, default the shipped models/click_to_grab_act; sim)
- ``replay``   (``replay``) the actions of episodes of a dataset (``--source.root=DIR``), from the same seed when the
               dataset has rx200 episode records
- ``dagger``   (``policy``) DAgger's takeover episodes: a LeRobot checkpoint (``--source.path``) drives the arm for a
               random number of steps (not recorded), then the camera-based expert takes over and is recorded (sim)

``build()`` gives a Source: ``seed_for(i, seed)`` (the seed of the i-th episode to record), ``policy(backend,
seed)`` (a Policy for the episode, after ``backend.reset``), ``wrap(backend)`` (what the recorder drives: the backend
itself, or for dagger the backend behind the learned policy's prefix), ``episode_info()`` (extra fields of the
episode's record) and ``close()``.

Importing this package imports every family's module, and with it registers every ``--source.type`` choice.
"""

# The import order is the registration order: the --source.type choices in the order --help lists them.
# isort: off
from rx200_learn.data.sources.base import Source, SourceConfig, require_sim
from rx200_learn.data.sources.expert import MAX_ACTION_NOISE, MAX_CORRELATION_S, ExpertSource, ExpertSourceConfig
from rx200_learn.data.sources.policy import (
    DaggerSource,
    DaggerSourceConfig,
    PolicySource,
    PolicySourceConfig,
    SkillSource,
    SkillSourceConfig,
)
from rx200_learn.data.sources.replay import ReplaySource, ReplaySourceConfig
from rx200_learn.data.sources.teleop import KeyboardSource, KeyboardSourceConfig
from rx200_learn.data.sources.click import ClickSource, ClickSourceConfig
# isort: on

__all__ = [
    "MAX_ACTION_NOISE",
    "MAX_CORRELATION_S",
    "ClickSource",
    "ClickSourceConfig",
    "DaggerSource",
    "DaggerSourceConfig",
    "ExpertSource",
    "ExpertSourceConfig",
    "KeyboardSource",
    "KeyboardSourceConfig",
    "PolicySource",
    "PolicySourceConfig",
    "ReplaySource",
    "ReplaySourceConfig",
    "SkillSource",
    "SkillSourceConfig",
    "Source",
    "SourceConfig",
    "require_sim",
]
