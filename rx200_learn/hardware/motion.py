"""Timed moves on the real arm and the safe stop: hold, go to the sleep pose, torque off only once resting.

A move is one Dynamixel time-based profile timed by the paper's rule (``plan_paper``: at least 2 s, 1/6 ramps),
scaled slower if asked. The clock is injectable so the fake bus can run in virtual time in the tests.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field

import numpy as np

from rx200_learn.hardware.errors import HardwareError, ServoError
from rx200_learn.hardware.servos import SHADOW, SHADOW_MASTER
from rx200_learn.kinematics.timing import paper_move_time

logger = logging.getLogger(__name__)

LIFT_BELOW_MM = 80.0  # a stop first lifts the tool straight up when it is lower than this (clear of the blocks)
LIFT_MM = 60.0
REST_TOLERANCE = 0.08  # rad: the arm counts as resting at a pose within this of it
SETTLE_TIMEOUT_S = 3.0  # extra time a move may take beyond its profile before it counts as blocked
POLL_S = 0.02


@dataclass
class Clock:
    """Monotonic time (s) and sleep; the tests substitute a virtual one."""

    now: callable = field(default=time.monotonic)
    sleep: callable = field(default=time.sleep)


def move_time(q0, q1, slow_factor: float = 1.0) -> tuple[float, float]:
    """(move time, ramp time) s for a move q0 -> q1 (rad): the paper's rule, stretched by ``slow_factor`` >= 1."""
    if not slow_factor >= 1.0:
        raise ValueError(f"slow_factor must be >= 1, got {slow_factor}")
    T, ta = paper_move_time(q0, q1)
    return T * slow_factor, ta * slow_factor


class StopRequested(HardwareError):
    """The operator asked to stop (Ctrl-C) during a move; the arm is held where it was."""


def move_to(arm, q_goal, clock: Clock, slow_factor: float = 1.0, gripper: float | None = None,
            tolerance: float = REST_TOLERANCE, should_stop=None, limp: frozenset[str] = frozenset()) -> np.ndarray:
    """Move the arm (an RX200Bus) to ``q_goal`` (5,) rad in one time-based profile and wait until it is there.

    Raises ServoError on a servo error, HardwareError when the arm does not arrive (blocked, too weak) and
    StopRequested when ``should_stop()`` turns true; the arm is then held where it is. Servos in ``limp`` (already
    faulted, torque off) are not waited for. Returns the reached joints."""
    live = np.array([not ({n, SHADOW} & limp if n == SHADOW_MASTER else {n} & limp) for n in arm.arm])
    q0 = arm.joints()
    goal = arm.safe_goal(q_goal)
    T, ta = move_time(q0, goal, slow_factor)
    arm.set_profile(T, ta)
    arm.write_goal(goal)
    t0 = clock.now()
    while True:
        clock.sleep(POLL_S)
        if should_stop is not None and should_stop():
            arm.hold()
            raise StopRequested("stop requested during a move; holding the arm")
        ticks = arm.present_ticks()
        if gripper is not None:
            arm.write_gripper(gripper, arm.gripper(ticks))
        q = arm.joints(ticks)
        elapsed = clock.now() - t0
        err = np.where(live, np.abs(q - goal), 0.0)
        if elapsed >= T and np.max(err) <= tolerance and not arm.moving():
            return q
        if elapsed > T + SETTLE_TIMEOUT_S:
            arm.check_errors(limp)
            arm.hold()
            worst = int(np.argmax(err))
            raise HardwareError(f"the arm did not reach its goal within {T + SETTLE_TIMEOUT_S:.1f} s: joint "
                                f"{arm.arm[worst]} is at {q[worst]:.3f} rad, goal {goal[worst]:.3f} rad (blocked or "
                                f"overloaded?); holding it there")
        arm.check_errors(limp)


def lift_pose(q, model=None) -> np.ndarray | None:
    """Joints (5,) that put the tool LIFT_MM straight above where it is, same pitch and roll, when it is below
    LIFT_BELOW_MM; None when it is high enough or the lift is out of reach."""
    from rx200_learn.errors import UnreachableError
    from rx200_learn.kinematics import forward, inverse, tool_pitch, tool_roll

    T = forward(np.asarray(q, float), model)
    if T[2, 3] >= LIFT_BELOW_MM:
        return None
    target = T[:3, 3] + np.array([0.0, 0.0, LIFT_MM])
    try:
        return inverse(target, float(tool_pitch(T)), float(tool_roll(T)), q_ref=np.asarray(q, float), model=model)[0]
    except UnreachableError:
        return None


@dataclass(frozen=True)
class StopReport:
    """What the safe stop did: where it held, whether it reached the sleep pose, whether torque is off."""

    held_at: np.ndarray
    resting: bool
    torque_off: bool
    message: str


def stop_and_rest(arm, sleep_pose, clock: Clock, slow_factor: float = 1.5) -> StopReport:
    """Stop and hold, lift the tool if it is low, move slowly to the sleep pose, and turn the torque off only once
    the arm rests there.

    Servos that already faulted (limp) are left out; the others still take the arm to rest. Never raises: if the
    arm cannot get to rest (a new error, blocked), torque stays on where it can hold, and the report says to
    support the arm before powering it off."""
    try:
        arm.recover_port()
        held = arm.hold()
        limp = frozenset(arm.faulted())
    except Exception as e:  # the bus itself failed: nothing more can be done from here
        return StopReport(np.full(5, np.nan), False, False,
                          f"could not even hold the arm ({e}); support the arm and switch its power off")
    try:
        up = None if limp else lift_pose(held, arm.model)
        if up is not None:  # straight up first, so a low tool does not sweep through the blocks
            move_to(arm, up, clock, slow_factor=slow_factor, gripper=None)
        move_to(arm, sleep_pose, clock, slow_factor=slow_factor, gripper=None, limp=limp)
    except (HardwareError, ServoError) as e:
        try:
            arm.hold()
        except Exception:  # noqa: BLE001 - best effort, the report says what to do
            pass
        return StopReport(held, False, False, f"could not reach the sleep pose ({e}); torque left on where the "
                                              f"servos still hold: support the arm, then switch its power off")
    arm.torque_off()
    note = f" ({', '.join(sorted(limp))} limp after a servo error)" if limp else ""
    return StopReport(held, True, True, f"stopped, moved to the sleep pose and turned the torque off{note}")
