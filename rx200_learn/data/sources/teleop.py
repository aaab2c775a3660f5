"""rx200-record's keyboard source: the keys of ``rx200_learn.teleoperators.rx200_keyboard.keyboard`` (a plain terminal,
SSH too) jog the tool target, and a one-line readout shows the target, the gripper and the task's score. Actions
have the expert's format (5 joint targets, rad + gripper 0..1), so datasets from any source mix."""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field

import numpy as np

from rx200_learn.data.sources.base import Source, SourceConfig
from rx200_learn.envs.rx200_env import BLOCK_FIELDS
from rx200_learn.errors import ConfigError
from rx200_learn.schema import ACTION_NAMES, CAMERA
from rx200_learn.teleoperators.rx200_keyboard.keyboard import HELP, KeyboardJog, ScriptedKeys, TerminalKeys


def scene_note(env_state, tool_xyz, max_blocks: int, goal_size: int) -> str:
    """Where things are, from the observation's object state (perceived or truth layout): the present cube nearest
    the tool target (x, y, z mm and its distance) and each goal point (x, y mm and the xy distance)."""
    state, tool, width = np.asarray(env_state, float), np.asarray(tool_xyz, float), len(BLOCK_FIELDS)
    slots = state[:width * max_blocks].reshape(max_blocks, width)
    parts = []
    present = slots[slots[:, BLOCK_FIELDS.index("present")] > 0.5]
    if len(present):
        d = np.linalg.norm(present[:, :3] - tool, axis=1)
        x, y, z = present[int(np.argmin(d)), :3]
        parts.append(f"cube ({x:.0f}, {y:.0f}, {z:.0f}) {d.min():.0f} mm")
    goal = state[width * max_blocks:width * max_blocks + goal_size]
    for gx, gy in goal[:len(goal) // 2 * 2].reshape(-1, 2):
        parts.append(f"goal ({gx:.0f}, {gy:.0f}) {np.hypot(gx - tool[0], gy - tool[1]):.0f} mm")
    return "  ".join(parts)


class LiveView:
    """The overhead camera, the joints and the commanded action, streamed to LeRobot's viewer (``mode`` rerun or
    foxglove, as ``--display_data``) at every control step."""

    def __init__(self, mode: str, ip: str | None = None, port: int | None = None):
        from lerobot.utils.visualization_utils import init_visualization

        self.mode = mode
        init_visualization(mode, session_name="rx200_keyboard", ip=ip, port=port)

    def show(self, obs: dict, action) -> None:
        from lerobot.utils.visualization_utils import log_visualization_data

        q = np.asarray(obs["agent_pos"], float)
        observation = {**dict(zip(ACTION_NAMES, map(float, q), strict=True)), CAMERA: obs["pixels"][CAMERA]}
        log_visualization_data(self.mode, observation=observation,
                               action=dict(zip(ACTION_NAMES, map(float, action), strict=True)))

    def close(self) -> None:
        from lerobot.utils.visualization_utils import shutdown_visualization

        shutdown_visualization(self.mode)


class KeyboardTeleop:
    """Policy: a KeyboardJog driven by key presses, one command per control step (paced to ``fps`` when
    ``realtime``). With ``layout`` (max_blocks, goal_size) the readout also says where the nearest cube and the goal
    points are (``scene_note``)."""

    def __init__(self, keys, step_mm: float = 5.0, step_deg: float = 3.0, fps: float = 30.0,
                 realtime: bool = True, score=None, out=None, layout: tuple[int, int] | None = None,
                 view: LiveView | None = None):
        self.keys, self.fps, self.realtime, self.layout, self.view = keys, fps, realtime, layout, view
        self.score = score or (lambda: float("nan"))
        self.out = out if out is not None else sys.stderr
        self.jog = KeyboardJog(step_mm, step_deg)
        self._started = False
        self._t = None

    def reset(self, seed=None) -> None:
        self.jog.reset()
        self._started, self._t = False, None

    @property
    def done(self) -> bool:
        return self.jog.done

    @property
    def target(self) -> np.ndarray:
        return self.jog.target

    def select_action(self, obs) -> np.ndarray:
        if not self._started:
            self.jog.reset(q_ref=np.asarray(obs["agent_pos"], float)[:5])
            self._started = True
        self.jog.press(self.keys.read())
        line = self.jog.readout(self.score())
        if self.layout is not None and "environment_state" in obs:
            line = line.rstrip() + "  " + scene_note(obs["environment_state"], self.jog.target[:3], *self.layout)
        self.out.write(line.ljust(110))
        self.out.flush()
        if self.realtime:
            now = time.perf_counter()
            if self._t is not None:
                time.sleep(max(0.0, self._t + 1.0 / self.fps - now))
            self._t = time.perf_counter()
        command = self.jog.command()
        if self.view is not None:
            self.view.show(obs, command)
        return command


class KeyboardSource(Source):
    name = "keyboard"

    def __init__(self, keys, step_mm: float = 5.0, step_deg: float = 3.0, realtime: bool = True, out=None,
                 view: LiveView | None = None):
        self.keys, self.step_mm, self.step_deg, self.realtime, self.out = keys, step_mm, step_deg, realtime, out
        self.view = view

    def policy(self, backend, seed, index):
        u = backend.unwrapped
        fps = float(getattr(u, "control_hz", 30.0))
        last = getattr(u, "last_result", None)
        score = (lambda: float(u.last_result.score)) if last is not None else None
        out = self.out if self.out is not None else sys.stderr
        print(f"\nepisode {index} (seed {seed}): {getattr(u, 'task_description', '')}\n{HELP}", file=out)
        layout = (u.max_blocks, u.goal_size) if hasattr(u, "max_blocks") and hasattr(u, "goal_size") else None
        return KeyboardTeleop(self.keys, self.step_mm, self.step_deg, fps, self.realtime, score, out, layout,
                              self.view)

    def close(self) -> None:
        self.keys.close()
        if self.view is not None:
            self.view.close()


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
        if self.display not in ("", "rerun", "foxglove"):
            raise ConfigError(f"--source.display must be rerun or foxglove (or empty: no live view), got "
                              f"{self.display!r}")
        if not self.script and not sys.stdin.isatty():
            raise ConfigError("--source.type=keyboard needs a terminal on stdin (run rx200-record in a shell), or "
                              "--source.script='[keys per step, ...]'")

    def build(self):
        keys = ScriptedKeys(self.script) if self.script else TerminalKeys()
        view = LiveView(self.display, self.display_ip, self.display_port) if self.display else None
        return KeyboardSource(keys, self.step_mm, self.step_deg, self.realtime and not self.script, view=view)
