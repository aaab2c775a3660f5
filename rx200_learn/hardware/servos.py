"""The RX200's servo chain and its units: ids, models, directions, tick <-> rad, gripper geometry, profiles.

Pure functions and tables (no bus, no I/O). Facts from ../shared/reference/rx200-facts.md: Dynamixel protocol 2.0
at 1 Mbps; 4096 ticks a turn with 2048 = 0 rad once the servo's Homing_Offset and Drive_Mode are applied, so every
joint reads ``rad = (Present_Position - 2048) * 2 pi / 4096``. The shoulder has a second, mirrored servo (id 3)
that listens to id 2 through Secondary_ID and is never commanded on its own.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rx200_learn.kinematics.model import JOINT_NAMES, GripperSpec, RobotModel

TICKS_PER_TURN = 4096
CENTRE_TICK = 2048
RAD_PER_TICK = 2.0 * math.pi / TICKS_PER_TURN
MAX_TICK = TICKS_PER_TURN - 1

SHADOW = "shoulder_shadow"
GRIPPER = "gripper"
SHADOW_MASTER = "shoulder"
NO_SECONDARY_ID = 255  # Secondary_ID >= 253 disables it

# Drive_Mode register (address 10) bits on X-series servos.
DRIVE_REVERSE = 0x01  # bit 0: reverse direction
DRIVE_TIME_BASED = 0x04  # bit 2: time-based profile (Profile_Velocity / _Acceleration in ms)

# Operating_Mode register values.
POSITION_MODE = 3
PWM_MODE = 16

# Gripper crank-slider (facts sheet): finger position x = r sin(t) + sqrt(L^2 - (r cos t)^2) mm, t the horn angle.
CRANK_RADIUS_MM = 14.0
CRANK_LINK_MM = 24.0
PWM_MAX = 885  # XL430 PWM_Limit / Goal_PWM range


@dataclass(frozen=True)
class Servo:
    """One servo on the bus. ``reversed`` sets Drive_Mode bit 0; ``joint`` is the feature it serves."""

    name: str
    id: int
    model: str
    reversed: bool
    joint: str

    @property
    def drive_mode(self) -> int:
        """The Drive_Mode register value: time-based profile, plus reverse where mounted mirrored."""
        return DRIVE_TIME_BASED | (DRIVE_REVERSE if self.reversed else 0)


def servo_chain(wrist_angle_model: str = "xl430-w250",
                reversed_joints: tuple[str, ...] = ("elbow", "wrist_angle")) -> tuple[Servo, ...]:
    """The RX200's seven servos in bus order (ids 1..7). The shadow shoulder is always reversed (it faces the
    shoulder servo); ``reversed_joints`` lists the other reversed ones (facts sheet: elbow and wrist_angle)."""
    unknown = set(reversed_joints) - set(JOINT_NAMES) - {GRIPPER}
    if unknown:
        raise ValueError(f"reversed_joints: unknown joint(s) {sorted(unknown)}; expected names from "
                         f"{[*JOINT_NAMES, GRIPPER]}")
    if wrist_angle_model not in ("xl430-w250", "xm430-w350"):
        raise ValueError(f"wrist_angle_model must be xl430-w250 or xm430-w350 (course arms), got {wrist_angle_model!r}")
    rev = set(reversed_joints)
    rows = [
        ("waist", 1, "xl430-w250", "waist"),
        ("shoulder", 2, "xm430-w350", "shoulder"),
        (SHADOW, 3, "xm430-w350", "shoulder"),
        ("elbow", 4, "xm430-w350", "elbow"),
        ("wrist_angle", 5, wrist_angle_model, "wrist_angle"),
        ("wrist_rotate", 6, "xl430-w250", "wrist_rotate"),
        (GRIPPER, 7, "xl430-w250", GRIPPER),
    ]
    return tuple(Servo(n, i, m, n == SHADOW or n in rev, j) for n, i, m, j in rows)


def rad_to_ticks(q: float | np.ndarray) -> np.ndarray:
    """Joint angle (rad) -> servo ticks (nearest integer), 0 rad = 2048."""
    return np.rint(CENTRE_TICK + np.asarray(q, float) / RAD_PER_TICK).astype(np.int64)


def ticks_to_rad(ticks: float | np.ndarray) -> np.ndarray:
    """Servo ticks -> joint angle (rad)."""
    return (np.asarray(ticks, float) - CENTRE_TICK) * RAD_PER_TICK


def limit_ticks(lower: float, upper: float) -> tuple[int, int]:
    """Min/Max_Position_Limit ticks for a joint range (rad), rounded inward so the servo never allows more
    than the model, clipped to one turn."""
    lo = math.ceil(CENTRE_TICK + lower / RAD_PER_TICK - 1e-9)
    hi = math.floor(CENTRE_TICK + upper / RAD_PER_TICK + 1e-9)
    return max(0, lo), min(MAX_TICK, hi)


def joint_limit_ticks(model: RobotModel) -> dict[str, tuple[int, int]]:
    """Per arm joint (Min_Position_Limit, Max_Position_Limit) ticks from the model's joint limits."""
    return {n: limit_ticks(lo, hi) for n, lo, hi in zip(JOINT_NAMES, model.joint_lower, model.joint_upper,
                                                        strict=True)}


# ------------------------------------------------------------------------------------------------ gripper
def finger_from_horn(t: float | np.ndarray) -> np.ndarray:
    """Finger position (mm from the gripper centre line) for a horn angle t (rad)."""
    t = np.asarray(t, float)
    r, L = CRANK_RADIUS_MM, CRANK_LINK_MM
    return r * np.sin(t) + np.sqrt(L**2 - (r * np.cos(t)) ** 2)


def horn_from_finger(x: float | np.ndarray) -> np.ndarray:
    """Horn angle (rad, in [-pi/2, pi/2]) that puts the finger at x mm: sin t = (x^2 - L^2 + r^2) / (2 x r)."""
    x = np.asarray(x, float)
    r, L = CRANK_RADIUS_MM, CRANK_LINK_MM
    if np.any(x < L - r) or np.any(x > L + r):
        raise ValueError(f"finger position {x} mm outside the crank's reach [{L - r}, {L + r}] mm")
    return np.arcsin(np.clip((x**2 - L**2 + r**2) / (2 * x * r), -1.0, 1.0))


def gripper_command_from_ticks(ticks: float | np.ndarray, spec: GripperSpec) -> np.ndarray:
    """Measured gripper servo ticks -> the normalised opening (0 closed .. 1 open, linear in jaw gap), clipped."""
    t = np.clip(ticks_to_rad(ticks), -math.pi / 2, math.pi / 2)
    gap = 2.0 * (finger_from_horn(t) - spec.pad_inset)
    return np.asarray(spec.command_from_gap(gap), float)


def gripper_ticks_from_command(command: float | np.ndarray, spec: GripperSpec) -> np.ndarray:
    """Normalised opening (clipped to [0, 1]) -> gripper servo ticks."""
    finger = spec.finger_from_gap(spec.gap_from_command(command))
    return rad_to_ticks(horn_from_finger(finger))


def gripper_pwm(pressure: float) -> int:
    """Goal_PWM magnitude for a grip pressure in [0, 1] (facts sheet: 150 + 200 p, of 885)."""
    if not 0.0 <= pressure <= 1.0:
        raise ValueError(f"gripper pressure must lie in [0, 1], got {pressure}")
    return int(round(150 + 200 * pressure))


# ----------------------------------------------------------------------------------------------- profiles
def profile_registers(move_time_s: float, accel_time_s: float) -> tuple[int, int]:
    """Time-based profile (Profile_Velocity, Profile_Acceleration) in ms for a trapezoidal move of
    ``move_time_s`` with ``accel_time_s`` ramps. The move time is rounded up (never faster than planned) and the
    ramp kept within half of it, as the servo requires."""
    if not (math.isfinite(move_time_s) and math.isfinite(accel_time_s)) or move_time_s < 0 or accel_time_s < 0:
        raise ValueError(f"profile times must be finite and >= 0 s, got {move_time_s}, {accel_time_s}")
    vel = min(32767, math.ceil(move_time_s * 1000.0 - 1e-9))
    acc = min(vel // 2, int(round(accel_time_s * 1000.0)))
    return vel, acc
