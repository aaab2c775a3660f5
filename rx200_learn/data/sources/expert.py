"""The ``expert`` source: the scripted expert through the camera, or the true poses with ``--source.oracle=true``
(ablations only); ``--source.action_noise`` adds DART-style noise (rad) to the executed joint targets in the sim."""

from __future__ import annotations

from dataclasses import dataclass

from rx200_learn.data.sources.base import Source, SourceConfig
from rx200_learn.envs.backend import is_sim
from rx200_learn.errors import ConfigError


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

