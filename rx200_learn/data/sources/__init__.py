"""Sources of actions for recording, chosen with ``--source.type`` (draccus choice, as LeRobot's configs):

- ``expert``   the scripted expert through the camera (``--source.oracle=true``: true poses, ablations only;
               ``--source.action_noise=0.03``: DART-style noise (rad) on the executed joint targets, sim, with
               ``noise_correlation_s`` (Ornstein-Uhlenbeck drift) and ``noise_fade_mm`` (none near the board))
- ``keyboard`` terminal end-effector teleop through the analytic IK (``rx200_learn.data.sources.teleop``)
- ``click``    pixel pick/place targets, executed by the expert's motions (``rx200_learn.data.sources.click``)
- ``policy``   a LeRobot checkpoint (``--source.path=.../pretrained_model``)
- ``skill``    the expert's task plan, each move carried out by a learned click_to_grab checkpoint (``--source.path``,
               default the shipped models/click_to_grab_act; sim)
- ``replay``   the actions of episodes of a dataset (``--source.root=DIR``), from the same seed when the dataset
               has rx200 episode records
- ``dagger``   DAgger's takeover episodes: a LeRobot checkpoint (``--source.path``) drives the arm for a random
               number of steps (not recorded), then the camera-based expert takes over and is recorded (sim)

``build()`` gives a Source: ``seed_for(i, seed)`` (the seed of the i-th episode to record), ``policy(backend,
seed)`` (a Policy for the episode, after ``backend.reset``), ``wrap(backend)`` (what the recorder drives: the backend
itself, or for dagger the backend behind the learned policy's prefix), ``episode_info()`` (extra fields of the
episode's record) and ``close()``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import draccus

from rx200_learn.data.backend import is_sim
from rx200_learn.data.sources.base import Source, require_sim  # noqa: F401  (Source: the sources' base class)
from rx200_learn.errors import ConfigError
from rx200_learn.policies.replay import ReplayPolicy, episode_actions


@dataclass
class SourceConfig(draccus.ChoiceRegistry):
    @property
    def type(self) -> str:
        return self.get_choice_name(self.__class__)

    def build(self):
        raise NotImplementedError

    def check(self, backend_type: str) -> None:
        """Raise ConfigError for a source that cannot drive this backend (before any work)."""

    def check_env_state(self, env_state: str) -> None:
        """Raise ConfigError for a source that cannot act on this kind of environment_state (before any work)."""


# ---------------------------------------------------------------------------------------------------- expert
@SourceConfig.register_subclass("expert")
@dataclass
class ExpertSourceConfig(SourceConfig):
    oracle: bool = False  # true block poses instead of the camera (ablations only; sim)
    action_noise: float = 0.0  # rad: std of Gaussian noise on the executed joint targets, DART-style (sim)
    noise_correlation_s: float = 0.0  # s: the noise's correlation time (0: independent per step)
    noise_fade_mm: list[float] | None = None  # [low, high] mm: no noise with the tool target below low, all above

    def check(self, backend_type: str) -> None:
        if backend_type != "sim" and self.oracle:
            raise ConfigError("--source.oracle=true reads the simulator's true poses; use --backend=sim")
        if not 0.0 <= self.action_noise <= MAX_ACTION_NOISE:
            raise ConfigError(f"--source.action_noise={self.action_noise}: the std (rad) of the noise on the executed "
                              f"joint targets must be in [0, {MAX_ACTION_NOISE}] (e.g. 0.02)")
        if not 0.0 <= self.noise_correlation_s <= MAX_CORRELATION_S:
            raise ConfigError(f"--source.noise_correlation_s={self.noise_correlation_s}: must be in "
                              f"[0, {MAX_CORRELATION_S}] s (0: independent per step)")
        fade = self.noise_fade_mm
        if fade is not None and (len(fade) != 2 or not 0.0 <= fade[0] < fade[1]):
            raise ConfigError(f"--source.noise_fade_mm={fade}: give '[low,high]' heights (mm) with 0 <= low < high")
        if backend_type != "sim" and self.action_noise > 0:
            raise ConfigError("--source.action_noise perturbs the executed motion; use it with --backend=sim only")

    def build(self):
        fade = tuple(self.noise_fade_mm) if self.noise_fade_mm is not None else None
        return ExpertSource(self.oracle, self.action_noise, self.noise_correlation_s, fade)


MAX_ACTION_NOISE = 0.2  # rad: more than this throws the arm around rather than off the expert's path
MAX_CORRELATION_S = 10.0  # s: longer is a constant offset for a whole episode


class ExpertSource(Source):
    """The scripted expert; with ``action_noise`` > 0 (rad) the arm executes its targets plus Gaussian noise
    (rx200_learn.data.noise.ExecutionNoise) while the dataset records the expert's own targets."""

    name = "expert"

    def __init__(self, oracle: bool = False, action_noise: float = 0.0, noise_correlation_s: float = 0.0,
                 noise_fade_mm: tuple[float, float] | None = None):
        self.oracle, self.action_noise, self.correlation_s = oracle, float(action_noise), float(noise_correlation_s)
        self.fade_mm = noise_fade_mm
        self.name = "expert_oracle" if oracle else "expert"
        if self.action_noise > 0:
            self.name += f"+noise{self.action_noise:g}" + (f"/{self.correlation_s:g}s" if self.correlation_s else "")

    def wrap(self, backend):
        if self.action_noise <= 0:
            return backend
        from rx200_learn.data.noise import ExecutionNoise

        world = getattr(getattr(backend, "unwrapped", backend), "world", None)  # its arm model, for the fade
        return ExecutionNoise(backend, self.action_noise, self.correlation_s, fade_mm=self.fade_mm,
                              robot=getattr(world, "robot", None))

    def episode_info(self) -> dict:
        if self.action_noise <= 0:
            return {}
        return {"action_noise_rad": self.action_noise, "noise_correlation_s": self.correlation_s,
                "noise_fade_mm": list(self.fade_mm) if self.fade_mm else None}

    def policy(self, backend, seed, index):
        """The camera-based expert: in sim through the env's world, on the arm through its L515."""
        if not is_sim(backend):
            from scripted_experts.real_arm import make_real_expert

            return make_real_expert(self.task, backend, self.level)
        from scripted_experts.runner import make_expert

        return make_expert(backend, self.oracle)


# ---------------------------------------------------------------------------------------------------- policy
@SourceConfig.register_subclass("policy")
@dataclass
class PolicySourceConfig(SourceConfig):
    path: str = ""  # a pretrained LeRobot policy directory (lerobot-train's checkpoints/<step>/pretrained_model)
    device: str = "cpu"

    def check(self, backend_type: str) -> None:
        if not self.path:
            raise ConfigError("--source.type=policy needs --source.path=CHECKPOINT/pretrained_model")
        from rx200_learn.policies.lerobot_policy import checkpoint_config

        checkpoint_config(self.path, "--source.path")

    def build(self):
        return PolicySource(self.path, self.device)


class PolicySource(Source):
    name = "policy"

    def __init__(self, path: str, device: str = "cpu"):
        from rx200_learn.policies.lerobot_policy import LeRobotPolicy

        self.adapter = LeRobotPolicy(path, device)
        self.name = f"policy:{Path(path).resolve()}"

    def policy(self, backend, seed, index):
        self.adapter.task = getattr(backend.unwrapped, "task_description", "")
        return self.adapter


# ---------------------------------------------------------------------------------------------------- skill
@SourceConfig.register_subclass("skill")
@dataclass
class SkillSourceConfig(SourceConfig):
    path: str = ""  # the click_to_grab checkpoint that carries out each move (default: models/click_to_grab_act)
    device: str = "cpu"
    temporal_ensemble_coeff: float | None = None  # ACT: predict every step, average the chunks (default: as saved)

    def spec(self):
        from rx200_learn.policies.factory import PolicySpec

        return PolicySpec(type="skill", path=self.path, device=self.device,
                          temporal_ensemble_coeff=self.temporal_ensemble_coeff)

    def check(self, backend_type: str) -> None:
        if backend_type != "sim":
            raise ConfigError("--source.type=skill runs the expert's plan with the simulator's camera; use "
                              "--backend=sim")
        self.spec().check()

    def check_env_state(self, env_state: str) -> None:
        self.spec().env_kwargs(env_state)  # the skill reads the perceived object state

    def build(self):
        return SkillSource(self.spec())


class SkillSource(Source):
    """The expert's task plan, each move carried out by a learned click_to_grab skill (scripted_experts.skill)."""

    def __init__(self, spec):
        self.spec, self.name = spec, spec.label
        self._made: tuple[int, object] | None = None  # (id of the backend, its policy factory)

    def policy(self, backend, seed, index):
        require_sim("skill", backend)
        if self._made is None or self._made[0] != id(backend):
            self._made = (id(backend), self.spec.factory(backend))
        return self._made[1]()


# ---------------------------------------------------------------------------------------------------- dagger
@SourceConfig.register_subclass("dagger")
@dataclass
class DaggerSourceConfig(SourceConfig):
    path: str = ""  # the learned policy whose states are labelled (a pretrained_model folder)
    device: str = "cpu"
    prefix_steps: list[int] = field(default_factory=lambda: [15, 150])  # the policy acts k ~ U[low, high] steps
    n_action_steps: int | None = None  # actions the policy executes per predicted chunk (default: the checkpoint's)

    def check(self, backend_type: str) -> None:
        if backend_type != "sim":
            raise ConfigError("--source.type=dagger runs the learned policy and the expert in the simulator; use "
                              "--backend=sim")
        PolicySourceConfig(self.path, self.device).check(backend_type)
        if len(self.prefix_steps) != 2 or not 0 <= self.prefix_steps[0] <= self.prefix_steps[1]:
            raise ConfigError(f"--source.prefix_steps='[low, high]' with 0 <= low <= high, got {self.prefix_steps}")
        if self.n_action_steps is not None:
            from rx200_learn.policies.factory import PolicySpec

            PolicySpec(type="lerobot", path=self.path, n_action_steps=self.n_action_steps).check()

    def build(self):
        return DaggerSource(self.path, self.device, tuple(self.prefix_steps), self.n_action_steps)


class DaggerSource(Source):
    """The expert recorded from where the learned policy left the arm (rx200_learn.policies.takeover)."""

    def __init__(self, path: str, device: str = "cpu", prefix_steps: tuple[int, int] = (15, 150),
                 n_action_steps: int | None = None):
        from rx200_learn.policies.lerobot_policy import LeRobotPolicy

        self.learner = LeRobotPolicy(path, device, n_action_steps=n_action_steps)
        self.n_action_steps = n_action_steps
        self.prefix_steps = prefix_steps
        self.name = f"dagger:{Path(path).resolve()}"
        self._wrapped = None

    def wrap(self, backend):
        from rx200_learn.policies.takeover import PolicyPrefix

        self.learner.task = getattr(backend.unwrapped, "task_description", "")
        self._wrapped = PolicyPrefix(backend, self.learner, self.prefix_steps)
        return self._wrapped

    def policy(self, backend, seed, index):
        require_sim("dagger", backend)
        from scripted_experts.runner import make_expert

        return make_expert(backend)

    def episode_info(self) -> dict:
        info = {"prefix_steps": self._wrapped.prefix_steps if self._wrapped is not None else 0}
        return info if self.n_action_steps is None else {**info, "n_action_steps": self.n_action_steps}


# ---------------------------------------------------------------------------------------------------- replay
@SourceConfig.register_subclass("replay")
@dataclass
class ReplaySourceConfig(SourceConfig):
    root: str = ""  # the dataset whose actions are replayed
    repo_id: str = "local/replay"
    episode: int = 0  # first episode replayed; recording episode i replays episode + i

    def check(self, backend_type: str) -> None:
        from rx200_learn.data.store import is_dataset

        if not self.root or not is_dataset(self.root):
            raise ConfigError(f"--source.root={self.root!r} is not a LeRobot dataset (no meta/info.json)")

    def build(self):
        return ReplaySource(self.root, self.repo_id, self.episode)


class ReplaySource(Source):
    name = "replay"
    settle_steps = 0  # the replayed episode already holds its settling steps

    def __init__(self, root: str, repo_id: str, first: int):
        from rx200_learn.data.store import read_records

        self.root, self.repo_id, self.first = root, repo_id, first
        self.records = {r["episode_index"]: r for r in read_records(root)}
        self.name = f"replay:{Path(root).resolve()}"

    def seed_for(self, index, seed):
        r = self.records.get(self.first + index)
        return int(r["seed"]) if r is not None else seed

    def policy(self, backend, seed, index):
        return ReplayPolicy(episode_actions(self.root, self.first + index, self.repo_id))


# -------------------------------------------------------------------------------------------- teleop / click
@SourceConfig.register_subclass("keyboard")
@dataclass
class KeyboardSourceConfig(SourceConfig):
    step_mm: float = 5.0  # per key press
    step_deg: float = 3.0  # pitch / roll per key press
    realtime: bool = True  # pace the sim at the control rate (for a person at the keys)
    script: list[str] = field(default_factory=list)  # instead of the terminal: the keys pressed at each step
    # the live view: "" (none), "rerun" (a desktop window) or "foxglove" (a WebSocket at display_ip:display_port for
    # the Foxglove app; over SSH: ssh -L 8765:localhost:8765), LeRobot's --display_data viewers
    display: str = ""
    display_ip: str = "127.0.0.1"
    display_port: int = 8765

    def check(self, backend_type: str) -> None:
        import sys

        if self.display not in ("", "rerun", "foxglove"):
            raise ConfigError(f"--source.display must be rerun or foxglove (or empty: no live view), got "
                              f"{self.display!r}")
        if not self.script and not sys.stdin.isatty():
            raise ConfigError("--source.type=keyboard needs a terminal on stdin (run rx200-record in a shell), or "
                              "--source.script='[keys per step, ...]'")

    def build(self):
        from rx200_learn.data.sources.teleop import KeyboardSource, LiveView
        from rx200_learn.teleoperators.rx200_keyboard.keyboard import ScriptedKeys, TerminalKeys

        keys = ScriptedKeys(self.script) if self.script else TerminalKeys()
        view = LiveView(self.display, self.display_ip, self.display_port) if self.display else None
        return KeyboardSource(keys, self.step_mm, self.step_deg, self.realtime and not self.script, view=view)


@SourceConfig.register_subclass("click")
@dataclass
class ClickSourceConfig(SourceConfig):
    mode: str = "prompt"  # prompt: type "u1 v1 u2 v2" per move; goal: the task's own clicks (click_to_grab); list
    clicks: list[list[float]] = field(default_factory=list)  # list mode: [[u1, v1, u2, v2], ...] per move
    frame_path: str = "outputs/click_frame.png"  # prompt mode: the current camera frame, to read pixels from

    def check(self, backend_type: str) -> None:
        from rx200_learn.data.sources.click import MODES

        if backend_type != "sim":
            raise ConfigError("--source.type=click uses the expert's motions in the simulator; use --backend=sim")
        if self.mode not in MODES:
            raise ConfigError(f"--source.mode must be one of {list(MODES)}, got {self.mode!r}")
        if self.mode == "list" and not self.clicks:
            raise ConfigError("--source.mode=list needs --source.clicks='[[u1,v1,u2,v2],...]' (pixels)")

    def build(self):
        from rx200_learn.data.sources.click import ClickSource

        return ClickSource(self.mode, [list(map(float, c)) for c in self.clicks], self.frame_path)
