"""Servo calibration at the RX200's known zero pose, checked at its sleep pose (``lerobot-calibrate``).

Zero pose: every joint at 0 rad (upper arm up, forearm and gripper level and pointing forward, waist and wrist roll
centred) with the gripper closed. Each servo's Homing_Offset is set so it reads 2048 there (the gripper: the horn
angle of a closed finger, 15 mm); the shadow shoulder gets its own offset at the same pose, so both shoulder servos
agree. The check at the sleep pose then catches a servo counting the wrong way or a pose held badly.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from rx200_learn.hardware.bus import RX200Bus, default_calibration
from rx200_learn.hardware.errors import HardwareError
from rx200_learn.hardware.servos import GRIPPER, gripper_ticks_from_command, ticks_to_rad
from rx200_learn.kinematics.model import JOINT_NAMES

MAX_OFFSET_TICKS = 300  # ~26 deg: the horns are assembled at 2048, a larger offset means a badly held pose
SLEEP_TOLERANCE = 0.2  # rad: the sleep pose held by hand (on the arm's rest) is this close
ZERO_POSE_PROMPT = ("Torque is off. Hold the arm in its zero pose: upper arm straight up, forearm and gripper level "
                    "and pointing straight forward, waist and wrist roll centred; close the gripper fully. "
                    "Press Enter while holding it...")
SLEEP_POSE_PROMPT = ("Now lay the arm on its rest in the sleep pose (folded down, gripper level) and open the gripper "
                     "fully. Press Enter...")


def fit_zero_pose(arm: RX200Bus, raw_ticks: dict[str, int]) -> dict:
    """Calibration (name -> MotorCalibration) from the raw positions (Homing_Offset 0) read at the zero pose."""
    cal = default_calibration(arm.servos, arm.model)
    closed_tick = int(gripper_ticks_from_command(0.0, arm.model.gripper))
    bad = []
    for name, c in cal.items():
        target = closed_tick if name == GRIPPER else 2048
        offset = target - int(raw_ticks[name])
        if abs(offset) > MAX_OFFSET_TICKS:
            deg = np.degrees(offset * 2 * np.pi / 4096)
            bad.append(f"{name} reads {raw_ticks[name]} (offset {offset} ticks = {deg:.0f} deg)")
        c.homing_offset = offset
    if bad:
        raise HardwareError("the zero pose looks wrong, refusing to calibrate: " + "; ".join(bad) + f". Offsets beyond "
                            f"{MAX_OFFSET_TICKS} ticks mean the joint was not at its zero (or a horn is mounted off "
                            f"by a spline); hold the pose again.")
    return cal


def check_sleep_pose(arm: RX200Bus, sleep_pose) -> None:
    """Raise unless the calibrated arm reads the sleep pose (catches a reversed servo or a badly held pose)."""
    ticks = arm.present_ticks()
    q = arm.joints(ticks)
    problems = []
    for name, got, want in zip(JOINT_NAMES, q, sleep_pose, strict=True):
        if abs(got - want) <= SLEEP_TOLERANCE:
            continue
        if abs(want) > 0.3 and abs(got + want) <= SLEEP_TOLERANCE:
            problems.append(f"{name} reads {got:.2f} rad instead of {want:.2f}: it counts the wrong way; toggle it in "
                            f"--robot.reversed_joints")
        else:
            problems.append(f"{name} reads {got:.2f} rad instead of {want:.2f}")
    opening = arm.gripper(ticks)
    if opening < 0.8:
        horn = float(ticks_to_rad(ticks[GRIPPER]))
        problems.append(f"the open gripper reads {opening:.2f} (horn {horn:.2f} rad), expected ~1 (reversed gripper "
                        f"servo? toggle gripper in --robot.reversed_joints)")
    if problems:
        raise HardwareError("calibration check at the sleep pose failed: " + "; ".join(problems))


def calibrate_arm(arm: RX200Bus, mode: str, sleep_pose, prompt: Callable[[str], object] = input) -> dict:
    """Run the calibration on a connected arm (torque off throughout) and write it to the servos' EEPROM.

    ``mode="factory"`` keeps Homing_Offset 0 (Interbotix's factory assembly); ``"zero_pose"`` fits the offsets."""
    arm.calibration = default_calibration(arm.servos, arm.model)
    arm.configure(torque=False, check_shadow=False)
    if mode == "zero_pose":
        prompt(ZERO_POSE_PROMPT)
        arm.calibration = fit_zero_pose(arm, arm.present_ticks())
        arm.configure(torque=False)
        prompt(SLEEP_POSE_PROMPT)
        check_sleep_pose(arm, sleep_pose)
    elif mode != "factory":
        raise ValueError(f"calibration mode must be zero_pose or factory, got {mode!r}")
    return arm.calibration
