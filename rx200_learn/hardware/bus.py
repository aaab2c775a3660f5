"""RX200Bus: the RX200's seven servos on LeRobot's SerialMotorsBus (rustypot), in joint units (rad, normalised
gripper).

What it takes care of, so that nothing above it can get it wrong:
- EEPROM set-up with the shadow shoulder detached first (Secondary_ID off, so writes to id 2 cannot leak into
  id 3), every register written only when it differs and read back, then the shadow re-attached to id 2.
- Position mode with time-based profiles on the arm, PWM (effort) mode on the gripper; Min/Max_Position_Limit
  from the model's joint limits; goals clipped to those limits and non-finite goals refused.
- Goals, profiles and torque for the shoulder go to id 2 only; the shadow follows through Secondary_ID.
- Hardware_Error_Status checked on request (overload, overheating, voltage, encoder, shock) -> ServoError.
Positions always travel raw (``normalize=False``): rad = (ticks - 2048) * 2 pi / 4096 after the servo's own
Homing_Offset and Drive_Mode.
"""

from __future__ import annotations

import importlib.util
import logging
import math
import os
import stat
from collections.abc import Mapping

import numpy as np

from rx200_learn.hardware.errors import HardwareError, ServoError, UnsafeMotionError
from rx200_learn.hardware.servos import (
    GRIPPER,
    NO_SECONDARY_ID,
    POSITION_MODE,
    PWM_MODE,
    SHADOW,
    SHADOW_MASTER,
    Servo,
    gripper_command_from_ticks,
    gripper_pwm,
    gripper_ticks_from_command,
    joint_limit_ticks,
    profile_registers,
    rad_to_ticks,
    servo_chain,
    ticks_to_rad,
)
from rx200_learn.kinematics.model import JOINT_NAMES, RobotModel, default_model

logger = logging.getLogger(__name__)

HARDWARE_ERROR_BITS = {0: "input voltage", 2: "overheating", 3: "motor encoder", 4: "electrical shock",
                       5: "overload"}
SHADOW_TOLERANCE_TICKS = 40  # shoulder and its shadow must agree within ~3.5 deg, or they fight each other
RETRIES = 2
GRIP_DEADBAND = 0.01  # normalised opening
GRIP_SATURATION = 0.1  # full grip PWM this far from the command


def _open_fds() -> list[str]:
    """This process's open file descriptors (Linux, macOS)."""
    for folder in ("/proc/self/fd", "/dev/fd"):
        try:
            return os.listdir(folder)
        except OSError:
            continue
    return []


def describe_hardware_error(status: int) -> str:
    """Human-readable Hardware_Error_Status bits."""
    names = [name for bit, name in HARDWARE_ERROR_BITS.items() if status & (1 << bit)]
    return ", ".join(names) or f"unknown bits 0x{status:02x}"


def warn_latency_timer(port: str) -> int | None:
    """Warn when the USB-serial adapter's latency timer (FTDI default 16 ms, per read!) would slow the 30 Hz loop;
    returns the timer (ms) when it can be read."""
    name = os.path.basename(os.path.realpath(port))
    path = f"/sys/bus/usb-serial/devices/{name}/latency_timer"
    try:
        with open(path) as f:
            ms = int(f.read().strip())
    except (OSError, ValueError):
        return None
    if ms > 1:
        logger.warning("%s: USB latency timer is %d ms (each servo read waits for it); set it to 1: "
                       "echo 1 | sudo tee %s (or Interbotix's udev rule)", port, ms, path)
    return ms


def default_calibration(servos: tuple[Servo, ...], model: RobotModel):
    """Factory calibration (Interbotix arms leave the factory with 2048 = zero pose): Homing_Offset 0, limits
    from the model, Drive_Mode from the chain. Gripper limits: the finger travel's horn angles."""
    from lerobot.motors import MotorCalibration

    limits = joint_limit_ticks(model)
    closed, opened = (int(t) for t in gripper_ticks_from_command(np.array([0.0, 1.0]), model.gripper))
    limits[GRIPPER] = (min(closed, opened), max(closed, opened))
    return {s.name: MotorCalibration(id=s.id, drive_mode=s.drive_mode, homing_offset=0,
                                     range_min=limits[s.joint][0], range_max=limits[s.joint][1]) for s in servos}


class RX200Bus:
    """The servo chain of one RX200 (follower or leader) on ``port``."""

    def __init__(self, port: str, calibration: Mapping | None = None, model: RobotModel | None = None,
                 wrist_angle_model: str = "xl430-w250", reversed_joints: tuple[str, ...] = ("elbow", "wrist_angle"),
                 gripper_pressure: float = 0.5):
        if importlib.util.find_spec("rustypot") is None:
            raise HardwareError("rustypot (LeRobot's servo driver) is not installed: pip install 'lerobot[dynamixel]' "
                                "(scripts/setup.sh installs it)")
        from lerobot.motors import Motor, MotorNormMode, SerialMotorsBus

        self.model = model or default_model()
        self.servos = servo_chain(wrist_angle_model, tuple(reversed_joints))
        self.by_name = {s.name: s for s in self.servos}
        self.calibration = dict(calibration) if calibration else default_calibration(self.servos, self.model)
        self.gripper_pressure = float(gripper_pressure)
        motors = {s.name: Motor(s.id, s.model, MotorNormMode.DEGREES) for s in self.servos}
        self.bus = SerialMotorsBus(port=port, motors=motors, calibration=self.calibration)
        self.port = port
        self.arm = list(JOINT_NAMES)  # the commanded servos (the shadow is not among them)

    @property
    def _limits(self) -> np.ndarray:
        """(5, 2) Min/Max_Position_Limit ticks of the commanded joints."""
        return np.array([[self.calibration[n].range_min, self.calibration[n].range_max] for n in self.arm])

    # -------------------------------------------------------------------------------------- connection
    @property
    def is_connected(self) -> bool:
        return self.bus.is_connected

    def connect(self) -> None:
        """Open the port and check that ids 1..7 answer with the RX200's models."""
        warn_latency_timer(self.port)
        try:
            self.bus.connect(handshake=True)
        except (ConnectionError, RuntimeError) as e:
            expected = ", ".join(f"{s.name}={s.id} ({s.model})" for s in self.servos)
            raise HardwareError(f"RX200 on {self.port}: {e}\nExpected servos {expected} at 1 Mbps. Check the port "
                                f"(lerobot-find-port), the 12 V supply and the daisy chain.") from e

    def disconnect(self, torque_off: bool) -> None:
        """Close the port; torque off first only when asked (callers decide once the arm is resting)."""
        if not self.bus.is_connected:
            return
        self.bus.disconnect(disable_torque=torque_off)

    # ---------------------------------------------------------------------------------------- registers
    def _call(self, what: str, fn, *args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except (ConnectionError, RuntimeError) as e:
            raise ServoError(f"RX200 on {self.port}: {what} failed: {e}. Check the servo's LED and "
                             f"Hardware_Error_Status (rx200 hardware errors turn its torque off).") from e

    def read(self, register: str, names: list[str] | None = None) -> dict[str, int]:
        names = names or [s.name for s in self.servos]
        return self._call(f"reading {register}", self.bus.sync_read, register, names, normalize=False,
                          num_retry=RETRIES)

    def write(self, register: str, name: str, value: int) -> None:
        self._call(f"writing {register}={value} to {name}", self.bus.write, register, name, int(value),
                   normalize=False, num_retry=RETRIES)

    def _write_if_different(self, register: str, name: str, value: int) -> None:
        current = self._reads(register, name)
        if current != int(value):
            logger.info("%s: %s %s -> %s", name, register, current, value)
            self.write(register, name, value)

    def read_calibration(self) -> dict:
        """The calibration as stored in the servos' EEPROM (Drive_Mode masked to direction + profile bits)."""
        from lerobot.motors import MotorCalibration

        regs = {r: self.read(r) for r in ("Homing_Offset", "Min_Position_Limit", "Max_Position_Limit", "Drive_Mode")}
        return {s.name: MotorCalibration(id=s.id, drive_mode=int(regs["Drive_Mode"][s.name]) & 0x05,
                                         homing_offset=int(regs["Homing_Offset"][s.name]),
                                         range_min=int(regs["Min_Position_Limit"][s.name]),
                                         range_max=int(regs["Max_Position_Limit"][s.name])) for s in self.servos}

    def configure(self, torque: bool = True, check_shadow: bool = True) -> None:
        """Write modes, directions, offsets and limits (EEPROM, torque off), re-attach the shadow, check that
        shoulder and shadow agree, set goals to the present pose, then torque on if asked."""
        self.torque_off()
        self._write_if_different("Secondary_ID", SHADOW, NO_SECONDARY_ID)  # detach: id 2's writes stay on id 2
        for s in self.servos:
            cal = self.calibration[s.name]
            if cal.drive_mode != s.drive_mode:
                raise HardwareError(f"calibration of {s.name}: drive_mode {cal.drive_mode} but the chain expects "
                                    f"{s.drive_mode} (reversed={s.reversed}); re-run lerobot-calibrate")
            self._write_if_different("Return_Delay_Time", s.name, 0)
            self._write_if_different("Operating_Mode", s.name, PWM_MODE if s.name == GRIPPER else POSITION_MODE)
            self._write_if_different("Drive_Mode", s.name, s.drive_mode)
            self._write_if_different("Homing_Offset", s.name, cal.homing_offset)
            self._write_if_different("Min_Position_Limit", s.name, cal.range_min)
            self._write_if_different("Max_Position_Limit", s.name, cal.range_max)
        self._write_if_different("PWM_Limit", GRIPPER, 885)
        self.write("Secondary_ID", SHADOW, self.by_name[SHADOW_MASTER].id)
        stored = self.read_calibration()
        wrong = [n for n, c in self.calibration.items() if stored[n] != c]
        if wrong:
            raise HardwareError(f"servo EEPROM did not take the calibration for {wrong}: {[stored[n] for n in wrong]}")
        if check_shadow:
            self.check_shadow()
        self.hold(release_gripper=True)
        if torque:
            self.torque_on()

    def _reads(self, register: str, name: str) -> int:
        return int(self._call(f"reading {register} of {name}", self.bus.read, register, name, normalize=False,
                              num_retry=RETRIES))

    def check_shadow(self) -> None:
        """Raise unless the shoulder and its shadow report the same position (else they fight and overheat)."""
        p = self.read("Present_Position", [SHADOW_MASTER, SHADOW])
        if abs(p[SHADOW_MASTER] - p[SHADOW]) > SHADOW_TOLERANCE_TICKS:
            raise HardwareError(f"shoulder (id 2) reads {p[SHADOW_MASTER]} ticks but its shadow (id 3) reads "
                                f"{p[SHADOW]}: they would fight. Re-run lerobot-calibrate --robot.type=rx200_follower "
                                f"(the zero pose sets both) before enabling torque.")

    # ----------------------------------------------------------------------------------------- state
    def faulted(self) -> set[str]:
        """Names of the servos with a Hardware_Error_Status bit set (their torque is off)."""
        return {n for n, v in self.read("Hardware_Error_Status").items() if v}

    def check_errors(self, ignore: frozenset[str] = frozenset()) -> None:
        """Raise ServoError naming every servo (not in ``ignore``) with a Hardware_Error_Status bit set."""
        status = self.read("Hardware_Error_Status")
        bad = {n: v for n, v in status.items() if v and n not in ignore}
        if bad:
            detail = "; ".join(f"{n} (id {self.by_name[n].id}): {describe_hardware_error(v)}" for n, v in bad.items())
            raise ServoError(f"servo hardware error: {detail}. The servo has turned its torque off; find the cause "
                             f"(a blocked joint, a heavy load, the supply), then power-cycle the arm.")

    def present_ticks(self) -> dict[str, int]:
        return self.read("Present_Position")

    def joints(self, ticks: Mapping[str, int] | None = None) -> np.ndarray:
        """Measured joint angles (5,) rad."""
        ticks = ticks or self.present_ticks()
        return ticks_to_rad(np.array([ticks[n] for n in self.arm], float))

    def gripper(self, ticks: Mapping[str, int] | None = None) -> float:
        """Measured normalised gripper opening (0 closed .. 1 open)."""
        ticks = ticks or self.present_ticks()
        return float(gripper_command_from_ticks(ticks[GRIPPER], self.model.gripper))

    def moving(self) -> bool:
        """True while any arm servo's profile is still running."""
        return any(self.read("Moving", self.arm).values())

    # -------------------------------------------------------------------------------------- commands
    def safe_goal(self, q) -> np.ndarray:
        """Goal (5,) rad clipped to the joint limits; refuses a wrong shape or any NaN / inf."""
        q = np.asarray(q, float)
        if q.shape != (5,) or not np.all(np.isfinite(q)):
            raise UnsafeMotionError(f"joint goal must be 5 finite angles (rad), got {q!r}; nothing was sent")
        return np.clip(q, self.model.joint_lower, self.model.joint_upper)

    def write_goal(self, q) -> np.ndarray:
        """Send 5 joint goals (rad, clipped to the limits) to ids 1, 2, 4, 5, 6; returns what was sent (rad)."""
        q = self.safe_goal(q)
        ticks = np.clip(rad_to_ticks(q), self._limits[:, 0], self._limits[:, 1])
        self._call("writing Goal_Position", self.bus.sync_write, "Goal_Position",
                   {n: int(t) for n, t in zip(self.arm, ticks, strict=True)}, normalize=False)
        return ticks_to_rad(ticks)

    def set_profile(self, move_time_s: float, accel_time_s: float) -> None:
        """Time-based profile for the next goals (id 2 carries the shadow along)."""
        vel, acc = profile_registers(move_time_s, accel_time_s)
        self._call("writing Profile_Acceleration", self.bus.sync_write, "Profile_Acceleration",
                   dict.fromkeys(self.arm, acc), normalize=False)
        self._call("writing Profile_Velocity", self.bus.sync_write, "Profile_Velocity", dict.fromkeys(self.arm, vel),
                   normalize=False)

    def gripper_pwm_for(self, command: float, measured: float) -> int:
        """Goal_PWM driving the gripper toward ``command`` (normalised): proportional, saturating at the grip
        pressure's PWM 0.1 (4.4 mm of gap) away, 0 within 0.01; a command <= 0.01 keeps squeezing (the grip)."""
        if not math.isfinite(command):
            raise UnsafeMotionError(f"gripper command must be finite, got {command}; nothing was sent")
        pwm = gripper_pwm(self.gripper_pressure)
        command = min(1.0, max(0.0, command))
        if command <= GRIP_DEADBAND:
            return -pwm
        error = command - measured
        if abs(error) <= GRIP_DEADBAND:
            return 0
        return int(round(pwm * max(-1.0, min(1.0, error / GRIP_SATURATION))))

    def write_gripper(self, command: float, measured: float) -> int:
        pwm = self.gripper_pwm_for(command, measured)
        self._call("writing Goal_PWM", self.bus.sync_write, "Goal_PWM", {GRIPPER: pwm}, normalize=False)
        return pwm

    def hold(self, release_gripper: bool = False) -> np.ndarray:
        """Stop where the arm is: goals := present positions; the gripper keeps its grip (a held block is not
        dropped) unless ``release_gripper`` (PWM 0). Returns the held joints (rad)."""
        ticks = self.present_ticks()
        self._call("writing Goal_Position", self.bus.sync_write, "Goal_Position", {n: ticks[n] for n in self.arm},
                   normalize=False)
        if release_gripper:
            self._call("writing Goal_PWM", self.bus.sync_write, "Goal_PWM", {GRIPPER: 0}, normalize=False)
        return self.joints(ticks)

    def recover_port(self) -> None:
        """Make the port usable after an interrupted transaction: discard whatever waits in the port's input
        queue (a status packet, or part of one, that came after its timeout or whose reader was interrupted), so
        the next answer read is the next instruction's. rustypot holds the port exclusively (TIOCEXCL), so the
        queue is flushed through its own descriptor, found among this process's open files. Never raises."""
        if not self.bus.is_connected:
            return
        import termios  # POSIX only, as the U2D2's tty

        try:
            device = os.stat(self.port).st_rdev
        except OSError:
            return
        fds = []
        for name in _open_fds():
            try:
                st = os.fstat(int(name))
            except (OSError, ValueError):
                continue
            if stat.S_ISCHR(st.st_mode) and st.st_rdev == device:
                fds.append(int(name))
        for fd in fds:
            try:
                termios.tcflush(fd, termios.TCIFLUSH)
            except (OSError, termios.error) as e:
                logger.debug("%s: could not flush the input queue: %s", self.port, e)

    def torque_on(self) -> None:
        self._call("enabling torque", self.bus.enable_torque, num_retry=RETRIES)

    def torque_off(self) -> None:
        """Torque off on every servo, verified by reading it back. A sync write: one packet for seven servos and
        no status packet to wait for. (A faulted servo answers every instruction with the alert bit; LeRobot 0.7
        no longer treats it as a refusal, rustypot's ``refuses`` ignores it, but nothing here depends on that:
        the read-back decides.)"""
        names = [s.name for s in self.servos]
        for _ in range(1 + RETRIES):
            self._call("disabling torque", self.bus.sync_write, "Torque_Enable", dict.fromkeys(names, 0),
                       normalize=False)
            still = [n for n, v in self.read("Torque_Enable").items() if v]
            if not still:
                return
        raise ServoError(f"torque stays on for {still} after {1 + RETRIES} tries; switch the arm's power off "
                         f"(support it first)")
