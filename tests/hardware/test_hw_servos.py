"""The RX200's servo units: tick <-> rad, limits against the facts sheet, the gripper's crank, profiles."""

import math

import numpy as np
import pytest

from rx200_learn.hardware.servos import (
    finger_from_horn,
    gripper_command_from_ticks,
    gripper_ticks_from_command,
    horn_from_finger,
    joint_limit_ticks,
    limit_ticks,
    profile_registers,
    rad_to_ticks,
    servo_chain,
    ticks_to_rad,
)
from rx200_learn.kinematics import default_model


def test_ticks_and_radians():
    assert rad_to_ticks(0.0) == 2048 and rad_to_ticks(math.pi / 2) == 3072 and rad_to_ticks(-math.pi) == 0
    q = np.linspace(-3.0, 3.0, 101)
    assert np.max(np.abs(ticks_to_rad(rad_to_ticks(q)) - q)) <= math.pi / 4096 + 1e-12  # half a tick


def test_limits_match_the_facts_sheet_rounded_inward():
    lim = joint_limit_ticks(default_model())
    # facts sheet: shoulder 819-3333, elbow 819-3106, wrist_angle 910-3447 (ours never allow more than the model)
    assert lim["shoulder"] == (820, 3333) and lim["elbow"] == (820, 3106) and lim["wrist_angle"] == (911, 3447)
    assert lim["waist"] == (1, 4095)
    lo, hi = limit_ticks(-1.0, 1.0)
    assert ticks_to_rad(lo) >= -1.0 and ticks_to_rad(hi) <= 1.0


def test_chain_ids_models_and_directions():
    chain = servo_chain()
    assert [(s.name, s.id) for s in chain] == [("waist", 1), ("shoulder", 2), ("shoulder_shadow", 3), ("elbow", 4),
                                               ("wrist_angle", 5), ("wrist_rotate", 6), ("gripper", 7)]
    assert [s.drive_mode for s in chain] == [4, 4, 5, 5, 5, 4, 4]
    assert servo_chain("xm430-w350")[4].model == "xm430-w350"
    assert servo_chain(reversed_joints=())[2].reversed  # the shadow is always reversed
    with pytest.raises(ValueError, match="unknown joint"):
        servo_chain(reversed_joints=("elbo",))


def test_gripper_crank_and_normalised_opening():
    spec = default_model().gripper
    t = np.linspace(-1.2, 1.4, 50)
    np.testing.assert_allclose(horn_from_finger(finger_from_horn(t)), t, atol=1e-9)  # closed-form inverse
    closed, opened = gripper_ticks_from_command(np.array([0.0, 1.0]), spec)
    assert finger_from_horn(ticks_to_rad(closed)) == pytest.approx(15.0, abs=0.05)  # 12 mm jaw gap
    assert finger_from_horn(ticks_to_rad(opened)) == pytest.approx(37.0, abs=0.05)  # 56 mm
    c = np.linspace(0, 1, 11)
    np.testing.assert_allclose(gripper_command_from_ticks(gripper_ticks_from_command(c, spec), spec), c, atol=0.01)
    assert gripper_command_from_ticks(0, spec) == 0.0 and gripper_command_from_ticks(4095, spec) == 1.0  # clipped


def test_profile_registers():
    assert profile_registers(2.0, 1 / 3) == (2000, 333)
    assert profile_registers(0.1, 0.08) == (100, 50)  # the ramp stays within half the move
    assert profile_registers(1.0001, 0.1)[0] == 1001  # rounded up: never faster than planned
    with pytest.raises(ValueError):
        profile_registers(float("nan"), 0.1)
