"""LeRobot config ``rx200_keyboard``: the keyboard end-effector teleoperator, in a plain terminal or over SSH.

``lerobot-record --robot.type=sim --robot.env.type=rx200 --robot.env.task=pick_and_sort --teleop.type=rx200_keyboard
--display_data=true ...`` (or ``--robot.type=rx200_follower``): its action keys are the follower's
(``waist.pos .. gripper.pos``). The keys: ``rx200_learn.teleoperators.rx200_keyboard.keyboard``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from lerobot.teleoperators.config import TeleoperatorConfig


@TeleoperatorConfig.register_subclass("rx200_keyboard")
@dataclass
class RX200KeyboardConfig(TeleoperatorConfig):
    """Jog steps per key press (mm, deg). ``terminal``: read the keys from this terminal device instead of stdin,
    e.g. ``/dev/pts/3`` (``tty`` in a second SSH session, which then runs ``sleep infinity`` so that its shell
    reads nothing): ``lerobot-rollout --strategy.type=dagger`` reads its own controls (space, tab, Enter, Esc) from
    stdin. ``script``: keys per control step instead of a terminal (tests, scripted demos), e.g.
    ``'["w", "", "w", " "]'``."""

    step_mm: float = 5.0
    step_deg: float = 3.0
    terminal: str = ""
    script: list[str] = field(default_factory=list)
    readout: bool = True  # the one-line readout (tool target, gripper) on stderr

    def __post_init__(self):
        if not (self.step_mm > 0 and self.step_deg > 0):
            raise ValueError(f"teleop.step_mm and teleop.step_deg must be > 0, got {self.step_mm}, {self.step_deg}")
        if self.terminal and self.script:
            raise ValueError("teleop.terminal and teleop.script are two key sources: give one")
