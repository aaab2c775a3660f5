"""RX200Follower: the real RX200 as a LeRobot ``Robot`` with the sim env's feature names.

Observation: ``waist.pos .. wrist_rotate.pos`` (rad), ``gripper.pos`` (0 closed .. 1 open, linear in jaw gap, as
in the sim) and one image per camera (``overhead``: (H, W, 3) uint8). Action: the same six ``.pos`` keys, absolute
targets. Each action is clipped to the joint limits and to what one streamed profile may cover within the
velocity limits; NaN / inf is refused before anything is sent.
"""

from __future__ import annotations

import logging
from functools import cached_property

import numpy as np
from lerobot.cameras import make_cameras_from_configs
from lerobot.robots.robot import Robot

from rx200_learn.hardware.bus import RX200Bus
from rx200_learn.hardware.calibration import calibrate_arm
from rx200_learn.hardware.errors import HardwareError, UnsafeMotionError
from rx200_learn.hardware.motion import Clock, StopReport, move_to, stop_and_rest
from rx200_learn.kinematics.model import default_model
from rx200_learn.robots.rx200_follower.config_rx200_follower import RX200FollowerConfig
from rx200_learn.schema import ACTION_NAMES, JOINT_FEATURES
from rx200_learn.stops import deferred, restore, unhandled_as_ctrl_c

logger = logging.getLogger(__name__)

JOINT_KEYS = JOINT_FEATURES  # waist.pos .. wrist_rotate.pos (rad), as the sim's
ACTION_KEYS = ACTION_NAMES  # + gripper.pos (0 closed .. 1 open)
STREAM_GAP_S = 0.5  # s: a longer pause between actions starts a new stream (from the present pose)


def camera_features(cameras: dict, configs: dict) -> dict[str, tuple]:
    """Image features of the cameras: ``name: (H, W, 3)`` (+ ``name_depth: (H, W, 1)`` where the config asks)."""
    out: dict[str, tuple] = {}
    for name in cameras:
        cfg = configs[name]
        out[name] = (cfg.height, cfg.width, 3)
        if getattr(cfg, "depth_in_observation", False):
            out[f"{name}_depth"] = (cfg.height, cfg.width, 1)
    return out


def action_vector(action: dict) -> np.ndarray:
    """The six ``.pos`` values of an action dict as a float vector (rad..., gripper); names every missing key."""
    missing = [k for k in ACTION_KEYS if k not in action]
    if missing:
        raise UnsafeMotionError(f"action lacks {missing}; expected exactly {list(ACTION_KEYS)}")
    v = np.array([float(action[k]) for k in ACTION_KEYS])
    if not np.all(np.isfinite(v)):
        bad = [k for k, x in zip(ACTION_KEYS, v, strict=True) if not np.isfinite(x)]
        raise UnsafeMotionError(f"action has non-finite {bad}: {v.tolist()}; nothing was sent")
    return v


def make_follower(port: str, robot_id: str, calibration_dir: str | None = None, clock: Clock | None = None,
                  sleep_on_disconnect: bool = True) -> RX200Follower:
    """An RX200Follower without cameras, for the CLIs and backends (calibration: ``calibration_dir/robot_id.json``,
    default LeRobot's folder)."""
    from pathlib import Path

    cfg = RX200FollowerConfig(port=port, id=robot_id, sleep_on_disconnect=sleep_on_disconnect,
                              calibration_dir=Path(calibration_dir) if calibration_dir else None)
    return RX200Follower(cfg, clock=clock)


class RX200Follower(Robot):
    """The RX200 on a U2D2 (Dynamixel protocol 2.0, 1 Mbps), with optional cameras."""

    config_class = RX200FollowerConfig
    name = "rx200_follower"

    def __init__(self, config: RX200FollowerConfig, clock: Clock | None = None, prompt=input):
        super().__init__(config)
        self.config = config
        self.model = default_model()
        self.clock = clock or Clock()
        self.prompt = prompt
        self.arm = RX200Bus(config.port, self.calibration or None, self.model, config.wrist_angle_model,
                            tuple(config.reversed_joints), config.gripper_pressure)
        self.cameras = make_cameras_from_configs(config.cameras)
        self.max_lead = self.model.velocity_limits * config.stream_move_time_s  # rad a goal may lead the arm
        self._last_goal: np.ndarray | None = None
        self._last_time = 0.0
        self._configured = False  # servos set up from the calibration and torque on
        self._replaced_handlers: dict = {}  # signal handlers connect() replaced (stops.unhandled_as_ctrl_c)

    # ------------------------------------------------------------------------------------------ features
    @cached_property
    def observation_features(self) -> dict[str, type | tuple]:
        return {**dict.fromkeys(ACTION_KEYS, float), **camera_features(self.cameras, self.config.cameras)}

    @cached_property
    def action_features(self) -> dict[str, type]:
        return dict.fromkeys(ACTION_KEYS, float)

    @property
    def is_connected(self) -> bool:
        return self.arm.is_connected and all(c.is_connected for c in self.cameras.values())

    # ------------------------------------------------------------------------------ connect, calibrate
    def connect(self, calibrate: bool = True) -> None:
        """Open the bus; without a calibration file, run ``calibrate()`` if ``calibrate``, else stay connected with
        the servos untouched (what lerobot-calibrate wants; actions are refused until configured). Then write the
        set-up to the servos, torque on, connect the cameras."""
        if self.arm.is_connected:
            raise HardwareError(f"{self} is already connected")
        self.arm.connect()
        self._configured = False
        if not self.is_calibrated:
            if not calibrate:
                logger.warning("%s is not calibrated: %s", self, self._calibrate_hint())
                return
            self.calibrate()
        self.configure()
        for cam in self.cameras.values():
            cam.connect()
        self._replaced_handlers = unhandled_as_ctrl_c()
        logger.info("%s connected", self)

    def connect_calibrated(self) -> None:
        """connect(calibrate=False), refusing (and closing the port) when there is no calibration."""
        self.connect(calibrate=False)
        if not self._configured:
            self.arm.disconnect(torque_off=False)
            raise HardwareError(f"{self}: no calibration at {self.calibration_fpath}; {self._calibrate_hint()}")

    def _calibrate_hint(self) -> str:
        return (f"run lerobot-calibrate --robot.type=rx200_follower --robot.port={self.config.port} "
                f"--robot.id={self.id}")

    @property
    def is_calibrated(self) -> bool:
        """A calibration file for every servo exists (``configure`` writes it to the servos)."""
        return set(self.calibration) == {s.name for s in self.arm.servos}

    def calibrate(self) -> None:
        """Fit the servo offsets at the zero pose (``calibration_mode``), check them at the sleep pose, save.
        The torque is off from here until ``configure``."""
        if self._configured:
            self.prompt("The torque turns off for the calibration: support the arm (or rest it) and press Enter...")
        self._configured = False
        self.calibration = calibrate_arm(self.arm, self.config.calibration_mode, self.model.sleep_pose, self.prompt)
        self._save_calibration()
        print(f"Calibration saved to {self.calibration_fpath}")

    def configure(self) -> None:
        """Servo set-up from the calibration, then torque on with the streaming profile."""
        self.arm.calibration = dict(self.calibration)
        self.arm.configure(torque=True)
        self.arm.set_profile(self.config.stream_move_time_s, self.config.stream_accel_time_s)
        self._configured = True

    # ------------------------------------------------------------------------------------ observe, act
    def get_observation(self) -> dict:
        """Joints (rad), gripper opening and camera frames; raises ServoError on any servo hardware error."""
        self._require_connected()
        ticks = self.arm.present_ticks()
        self.arm.check_errors()
        obs = dict(zip(JOINT_KEYS, (float(x) for x in self.arm.joints(ticks)), strict=True))
        obs["gripper.pos"] = self.arm.gripper(ticks)
        for name, cam in self.cameras.items():
            obs[name] = cam.read_latest()
            if getattr(self.config.cameras[name], "depth_in_observation", False):
                obs[f"{name}_depth"] = cam.read_latest_depth()
        return obs

    def send_action(self, action: dict) -> dict:
        """Command absolute targets; returns what was sent: clipped to the joint limits, to the velocity limits
        from the previous goal (the stream never asks for more), and to ``max_lead`` (one streamed profile at the
        velocity limits) from the present pose (no jumps when the arm lags or was moved)."""
        self._require_connected()
        v = action_vector(action)
        ticks = self.arm.present_ticks()
        q_now = self.arm.joints(ticks)
        goal = self.arm.safe_goal(v[:5])
        now = self.clock.now()
        dt = now - self._last_time
        if self._last_goal is not None and dt <= STREAM_GAP_S:
            step = self.model.velocity_limits * max(dt, 1e-3)
            goal = np.clip(goal, self._last_goal - step, self._last_goal + step)
        goal = np.clip(goal, q_now - self.max_lead, q_now + self.max_lead)
        sent = self.arm.write_goal(goal)
        self._last_goal, self._last_time = sent, now
        self.arm.write_gripper(float(v[5]), self.arm.gripper(ticks))
        return {**dict(zip(JOINT_KEYS, (float(x) for x in sent), strict=True)),
                "gripper.pos": float(np.clip(v[5], 0.0, 1.0))}

    # --------------------------------------------------------------------------------- whole moves
    def joints(self) -> np.ndarray:
        """Measured joints (5,) rad."""
        self._require_connected()
        return self.arm.joints()

    def move_to(self, q, gripper: float | None = None, slow_factor: float | None = None,
                should_stop=None) -> np.ndarray:
        """One slow time-based move to q (5,) rad (the paper's timing x ``move_slow_factor``), blocking; then back
        to the streaming profile. Returns the reached joints."""
        self._require_connected()
        try:
            return move_to(self.arm, q, self.clock, slow_factor or self.config.move_slow_factor, gripper,
                           should_stop=should_stop)
        finally:
            self._last_goal = None  # the next action starts a new stream
            self.arm.set_profile(self.config.stream_move_time_s, self.config.stream_accel_time_s)

    def stop_and_rest(self) -> StopReport:
        """Hold, go to the sleep pose slowly, torque off once resting (see motion.stop_and_rest)."""
        report = stop_and_rest(self.arm, self.model.sleep_pose, self.clock, self.config.move_slow_factor)
        if report.torque_off:
            self._configured = False  # resting, torque off: configure() (or connect) before moving again
        (logger.info if report.torque_off else logger.error)("%s: %s", self, report.message)
        return report

    def set_torque(self, on: bool) -> None:
        """Torque off (move the arm by hand: teaching) or on again, holding the arm where the hand left it."""
        self._require_connected()
        if on:
            self.arm.hold()  # goals := present first: a servo that gets torque drives to its Goal_Position
            self.arm.torque_on()
            self._last_goal = None
        else:
            self.arm.torque_off()

    def torque_off_if_resting(self) -> bool:
        """Torque off without moving, if the arm already rests at the sleep pose; True when it did."""
        from rx200_learn.hardware.motion import REST_TOLERANCE

        if np.max(np.abs(self.arm.joints() - self.model.sleep_pose)) <= REST_TOLERANCE:
            self.arm.torque_off()
            return True
        return False

    def disconnect(self) -> None:
        """Go to the sleep pose and torque off (``sleep_on_disconnect``), close the bus and cameras. The torque
        stays on if the arm could not get to rest (never dropped mid-air).

        Called from the main thread, a Ctrl-C, SIGTERM or SIGHUP that arrives meanwhile (a second Ctrl-C in
        lerobot-record) is held back until the bus is closed, then raised as sent (``stops.deferred``), so it
        cannot cut the safe stop short. While connected, SIGTERM and SIGHUP raise KeyboardInterrupt where the host
        left them at their default action (``stops.unhandled_as_ctrl_c``; restored here): lerobot-record and
        lerobot-teleoperate reach this through their Ctrl-C path (their ``finally``) on all three; a host's own
        handlers are left alone (lerobot-rollout's ProcessSignalHandler disconnects on each)."""
        if not self.arm.is_connected:
            return
        restore(self._replaced_handlers)  # first: a signal held back below goes to the host's own handler
        self._replaced_handlers = {}
        with deferred(f"{self}"):
            try:
                if self.config.sleep_on_disconnect and self._configured:
                    self.stop_and_rest()
            finally:
                self.arm.disconnect(torque_off=False)
                for cam in self.cameras.values():
                    if cam.is_connected:
                        cam.disconnect()

    def _require_connected(self) -> None:
        if not self.arm.is_connected:
            from lerobot.utils.errors import DeviceNotConnectedError

            raise DeviceNotConnectedError(f"{self} is not connected; call connect() first")
        if not self._configured:
            raise HardwareError(f"{self} is not set up (not calibrated, or calibrating): {self._calibrate_hint()}")
