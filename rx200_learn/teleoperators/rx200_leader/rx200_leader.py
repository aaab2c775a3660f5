"""RX200Leader: a second RX200 with its torque off; ``get_action`` reads it in the follower's action keys."""

from __future__ import annotations

import logging

from lerobot.teleoperators.teleoperator import Teleoperator

from rx200_learn.hardware.bus import RX200Bus
from rx200_learn.hardware.calibration import calibrate_arm
from rx200_learn.hardware.errors import HardwareError
from rx200_learn.kinematics.model import default_model
from rx200_learn.robots.rx200_follower.rx200_follower import ACTION_KEYS, JOINT_KEYS
from rx200_learn.teleoperators.rx200_leader.config_rx200_leader import RX200LeaderConfig

logger = logging.getLogger(__name__)


class RX200Leader(Teleoperator):
    """Leader arm: joints (rad) and the gripper opening (0 closed .. 1 open) as moved by hand."""

    config_class = RX200LeaderConfig
    name = "rx200_leader"

    def __init__(self, config: RX200LeaderConfig, prompt=input):
        super().__init__(config)
        self.config = config
        self.prompt = prompt
        self.model = default_model()
        self._configured = False
        self.arm = RX200Bus(config.port, self.calibration or None, self.model, config.wrist_angle_model,
                            tuple(config.reversed_joints))

    @property
    def action_features(self) -> dict[str, type]:
        return dict.fromkeys(ACTION_KEYS, float)

    @property
    def feedback_features(self) -> dict[str, type]:
        return {}

    @property
    def is_connected(self) -> bool:
        return self.arm.is_connected

    @property
    def is_calibrated(self) -> bool:
        return set(self.calibration) == {s.name for s in self.arm.servos}

    def connect(self, calibrate: bool = True) -> None:
        """Open the bus, calibrate if needed, write the set-up with the torque off (it stays off)."""
        if self.arm.is_connected:
            raise HardwareError(f"{self} is already connected")
        self.arm.connect()
        self._configured = False
        if not self.is_calibrated:
            if not calibrate:  # lerobot-calibrate connects so, then calls calibrate()
                logger.warning("%s is not calibrated: %s", self, self._hint())
                return
            self.calibrate()
        self.configure()

    def calibrate(self) -> None:
        self.calibration = calibrate_arm(self.arm, self.config.calibration_mode, self.model.sleep_pose, self.prompt)
        self._save_calibration()
        print(f"Calibration saved to {self.calibration_fpath}")

    def configure(self) -> None:
        """The follower's servo set-up, torque off (the shadow is only read, so it cannot fight)."""
        self.arm.calibration = dict(self.calibration)
        self.arm.configure(torque=False, check_shadow=False)
        self._configured = True

    def _hint(self) -> str:
        return (f"run lerobot-calibrate --teleop.type=rx200_leader --teleop.port={self.config.port} "
                f"--teleop.id={self.id}")

    def get_action(self) -> dict[str, float]:
        """The leader's pose in the follower's action keys; raises ServoError on a servo hardware error."""
        if not self._configured:
            raise HardwareError(f"{self} is not set up: {self._hint()}")
        ticks = self.arm.present_ticks()
        self.arm.check_errors()
        action = dict(zip(JOINT_KEYS, (float(x) for x in self.arm.joints(ticks)), strict=True))
        action["gripper.pos"] = self.arm.gripper(ticks)
        return action

    def send_feedback(self, feedback: dict[str, float]) -> None:
        """No force feedback (``feedback_features`` is empty): nothing to send."""

    def disconnect(self) -> None:
        if self.arm.is_connected:
            self.arm.disconnect(torque_off=True)
