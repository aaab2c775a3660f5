"""The work of ``rx200-teach`` (its command line: ``rx200_learn.scripts.rx200_teach``): the paper's Teach and Repeat on
the real arm.

Teach: the torque goes off (support the arm), you move the arm and the gripper by hand; Enter records the pose
(5 joints in rad + the gripper opening), ``u`` Enter undoes the last one, ``q`` Enter saves. Repeat: the whole
timed path (from the arm's pose through every waypoint) is checked against the limits and the board first; then
each waypoint is reached in one time-based profile timed by the paper's rule, and the gripper is set there.
Ctrl-C or a servo error: stop, hold, go to the sleep pose, torque off once resting.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from rx200_learn.errors import RX200Error, check_writable
from rx200_learn.hardware.errors import HardwareError, UnsafeMotionError
from rx200_learn.hardware.motion import Clock, StopRequested, move_time
from rx200_learn.hardware.replay import StopRequest
from rx200_learn.hardware.safety import SafetyLimits, check_trajectory
from rx200_learn.kinematics.timing import Segment
from rx200_learn.stops import stops_as_ctrl_c

TEACH_HELP = ("Teach: Enter records the pose, 'u' + Enter undoes the last waypoint, 'q' + Enter saves and quits. "
              "Support the arm: the torque goes off now. Press Enter to start...")
GRIP_SECONDS = 0.6


@dataclass
class TeachConfig:
    port: str = "/dev/ttyDXL"
    robot_id: str = "rx200"
    calibration_dir: str | None = None
    output: str = "outputs/taught.json"  # teach: where the waypoints go
    repeat: str | None = None  # a waypoints file: repeat it instead of teaching
    cycles: int = 1
    slow_factor: float = 1.0  # >= 1: slower than the paper's timing rule
    limits: SafetyLimits = field(default_factory=SafetyLimits)


def save_waypoints(path: str | Path, waypoints: list[np.ndarray]) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    data = {"units": "5 joints in rad (waist, shoulder, elbow, wrist_angle, wrist_rotate) + gripper (0 closed .. 1 "
                     "open)", "waypoints": [np.round(w, 5).tolist() for w in waypoints]}
    path.write_text(json.dumps(data, indent=2))
    return path


def load_waypoints(path: str | Path) -> np.ndarray:
    """(K, 6) waypoints from a teach file; RX200Error with what is wrong otherwise."""
    try:
        w = np.asarray(json.loads(Path(path).read_text())["waypoints"], float)
    except (OSError, ValueError, KeyError) as e:
        raise RX200Error(f"{path}: not a waypoints file from rx200-teach ({e})") from e
    if w.ndim != 2 or w.shape[1] != 6 or len(w) == 0:
        raise RX200Error(f"{path}: waypoints must be K x 6 (5 joints + gripper), got shape {w.shape}")
    return w


def timed_path(q0: np.ndarray, waypoints: np.ndarray, slow_factor: float, rate: float = 20.0) -> np.ndarray:
    """The repeat's joint path sampled at ``rate`` Hz (N, 6), each move timed as move_to will time it."""
    rows, q, g = [], np.asarray(q0, float), float(waypoints[0, 5])
    for w in waypoints:
        seg = Segment(q, w[:5], *move_time(q, w[:5], slow_factor))
        t = np.arange(int(seg.duration * rate) + 2) / rate
        rows.append(np.column_stack([seg.position(t), np.full(len(t), g)]))
        q, g = w[:5], float(w[5])
    return np.vstack(rows)


def teach(robot, prompt: Callable[[str], str] = input) -> list[np.ndarray]:
    """Record waypoints from a connected RX200Follower moved by hand (its torque is turned off); Ctrl-C or end of
    input saves what was recorded."""
    prompt(TEACH_HELP)
    robot.arm.torque_off()
    waypoints: list[np.ndarray] = []
    while True:
        try:
            answer = prompt(f"[{len(waypoints)} waypoints] Enter = record, u = undo, q = save and quit: ")
        except (KeyboardInterrupt, EOFError):  # Ctrl-C / Ctrl-D: keep what was taught
            print("\nstopped: saving the waypoints recorded so far")
            return waypoints
        answer = answer.strip().lower()
        if answer == "q":
            return waypoints
        if answer == "u":
            if waypoints:
                waypoints.pop()
            continue
        ticks = robot.arm.present_ticks()
        robot.arm.check_errors()
        w = np.append(robot.arm.joints(ticks), robot.arm.gripper(ticks))
        waypoints.append(w)
        print(f"  waypoint {len(waypoints)}: joints {np.round(w[:5], 3).tolist()} rad, gripper {w[5]:.2f}")


def repeat(robot, waypoints: np.ndarray, cycles: int, slow_factor: float, limits: SafetyLimits,
           stop: StopRequest) -> dict:
    """Check, then move through the waypoints ``cycles`` times; always ends resting (or held, if it cannot)."""
    path = timed_path(robot.joints(), np.vstack([waypoints] * cycles), slow_factor)
    try:
        check_trajectory(path, 20.0, limits=limits, what="the taught path")
    except UnsafeMotionError:
        robot.torque_off_if_resting()
        raise
    status, message, reached = "done", "", 0
    try:
        for _ in range(cycles):
            for w in waypoints:
                robot.move_to(w[:5], slow_factor=slow_factor, should_stop=lambda: stop.requested)
                _grip(robot, float(w[5]), stop)
                reached += 1
    except StopRequested:
        status, message = "interrupted", "Ctrl-C"
    except (HardwareError, ConnectionError, RuntimeError) as e:
        status, message = "error", str(e)
    rest = robot.stop_and_rest()
    return {"status": status, "message": message, "waypoints_reached": reached, "resting": rest.resting,
            "torque_off": rest.torque_off, "stop": rest.message}


def _grip(robot, command: float, stop: StopRequest) -> None:
    """Drive the gripper toward ``command`` for GRIP_SECONDS while the arm holds."""
    clock = robot.clock
    t0 = clock.now()
    while clock.now() - t0 < GRIP_SECONDS:
        if stop.requested:
            raise StopRequested("stop requested while gripping")
        ticks = robot.arm.present_ticks()
        robot.arm.check_errors()
        robot.arm.write_gripper(command, robot.arm.gripper(ticks))
        clock.sleep(0.02)


def run(cfg: TeachConfig, robot_factory=None, clock: Clock | None = None, prompt=input) -> dict:
    from rx200_learn.hardware.replay import make_robot

    waypoints = load_waypoints(cfg.repeat) if cfg.repeat else None
    if cfg.cycles < 1 or cfg.slow_factor < 1.0:
        raise RX200Error("--cycles must be >= 1 and --slow_factor >= 1")
    if waypoints is None:
        check_writable("--output", Path(cfg.output).parent)  # before the arm's torque goes off for teaching
    robot = (robot_factory or make_robot)(cfg, clock or Clock())
    robot.connect_calibrated()
    try:
        if waypoints is None:
            with stops_as_ctrl_c():  # SIGTERM / SIGHUP save what was taught, as Ctrl-C does
                taught = teach(robot, prompt)
            path = save_waypoints(cfg.output, taught)
            return {"status": "taught", "waypoints": len(taught), "file": str(path),
                    "note": "torque is off: put the arm on its rest"}
        with StopRequest() as stop:
            return repeat(robot, waypoints, cfg.cycles, cfg.slow_factor, cfg.limits, stop)
    finally:
        robot.arm.disconnect(torque_off=False)
