"""Which arm a recording or evaluation drives, built from its flags: ``sim``, the gym env
``rx200_learn/<Task>-v0``; ``real``, the arm through ``rx200_learn.hardware.backend:RealArmBackend`` (imported only
when asked for). Both are ``rx200_learn.envs.backend.ArmBackend``s (the one backend interface); the real arm's obs
have the sim's keys (``environment_state`` perceived from its camera, or left out with env_state None)."""

from __future__ import annotations

from dataclasses import dataclass

from rx200_learn.envs.backend import ArmBackend
from rx200_learn.errors import ConfigError

BACKENDS = ("sim", "real")
REAL_BACKEND = "rx200_learn.hardware.backend:RealArmBackend"
REAL_REALISM = ("--realism=true simulates the real camera's imperfections; --backend=real records the real camera "
                "itself: drop --realism (or use --backend=sim)")


@dataclass(frozen=True)
class BackendSpec:
    """What to build: task and level (sim), camera size (pixels), control rate (Hz), depth, episode limit (s)."""

    type: str
    task: str
    level: int
    obs_width: int
    obs_height: int
    fps: int
    include_depth: bool = False
    obs_crop: bool = False
    max_episode_seconds: float | None = None
    port: str | None = None  # real arm: the U2D2's serial port (None: the backend's default, $RX200_PORT)
    robot_id: str | None = None  # real arm: LeRobot calibration id (None: $RX200_ROBOT_ID or rx200)
    env_state: str | None = "perceived"  # perceived | truth (sim only; rx200_learn.envs.state_layout) | None (real)
    realism: bool = False  # sim: the L515-like imperfect camera (rx200_learn.sim.camera_realism); real: refused


def make_backend(spec: BackendSpec, clock=None) -> ArmBackend:
    """The backend of a spec; errors say what to change. ``clock``: the real arm's time and sleep
    (``rx200_learn.hardware.motion.Clock``; default the monotonic clock; the tests pass a virtual one)."""
    if spec.type == "sim":
        import gymnasium as gym

        import rx200_learn  # noqa: F401  (registers the envs)
        from rx200_learn.envs.registration import env_id

        kw = {"level": spec.level, "obs_width": spec.obs_width, "obs_height": spec.obs_height,
              "control_hz": float(spec.fps), "include_depth": spec.include_depth, "obs_crop": spec.obs_crop,
              "env_state": spec.env_state}
        if spec.max_episode_seconds is not None:
            kw["max_episode_seconds"] = float(spec.max_episode_seconds)
        if spec.realism:
            kw["realism"] = True
        return gym.make(env_id(spec.task), **kw)
    if spec.type == "real":
        if spec.realism:
            raise ConfigError(REAL_REALISM)
        try:
            from rx200_learn.hardware.backend import RealArmBackend
        except ImportError as exc:
            raise ConfigError(f"--backend=real needs {REAL_BACKEND} (the real-arm work), which cannot be imported "
                              f"here: {exc}. Use --backend=sim, or install the hardware extras.") from exc
        return RealArmBackend(obs_width=spec.obs_width, obs_height=spec.obs_height, fps=spec.fps,
                              include_depth=spec.include_depth, max_episode_seconds=spec.max_episode_seconds,
                              task=spec.task, level=spec.level, port=spec.port, robot_id=spec.robot_id,
                              env_state=spec.env_state, clock=clock)
    raise ConfigError(f"--backend must be one of {list(BACKENDS)}, got {spec.type!r}")

