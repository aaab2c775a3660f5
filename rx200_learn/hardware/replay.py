"""The work of ``rx200-replay`` (its command line: ``rx200_learn.scripts.rx200_replay``): replay one recorded episode's
actions on the real arm, safely (or in the sim first).

Before anything moves, every frame is checked against the joint limits, the velocity limits (at the chosen
speed) and the board (tool and wrist above it by FK), and so is the slow move from the arm's pose to the first
frame; an unsafe episode is refused with the reasons. The arm then moves slowly to the first frame and replays the
actions at the recorded rate times ``velocity_scale``. Ctrl-C or a servo error: stop and hold, go to the sleep
pose, torque off only once resting. Exit codes: 0 done, 1 stopped by an error, 2 refused, 130 Ctrl-C.
"""

from __future__ import annotations

import logging
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from rx200_learn.errors import RX200Error, check_writable
from rx200_learn.hardware.errors import HardwareError, UnsafeMotionError
from rx200_learn.hardware.motion import Clock, StopRequested, move_time
from rx200_learn.hardware.safety import SafetyLimits, check_trajectory
from rx200_learn.kinematics.model import default_model
from rx200_learn.kinematics.timing import Segment, plan_paper
from rx200_learn.robots.rx200_follower.rx200_follower import ACTION_KEYS, make_follower
from rx200_learn.stops import STOP_SIGNALS, install, restore

logger = logging.getLogger(__name__)


@dataclass
class DatasetRef:
    root: str = ""  # the LeRobotDataset v3 folder
    repo_id: str = "local/replay"  # any name: the dataset is read from root only


@dataclass
class ReplayConfig:
    dataset: DatasetRef = field(default_factory=DatasetRef)
    episode: int = 0
    backend: str = "real"  # real | sim (sim == dry run)
    port: str = "/dev/ttyDXL"
    robot_id: str = "rx200"  # calibration file name (lerobot-calibrate --robot.id)
    calibration_dir: str | None = None  # default: LeRobot's calibration folder
    velocity_scale: float = 1.0  # (0, 1]: replay this fraction of the recorded speed (time stretched)
    dry_run: bool = False  # replay in the sim only and report recorded vs reached joints
    start_slow_factor: float = 2.0  # the move to the first frame: the paper's timing x this
    rest_at_end: bool = True  # go to the sleep pose and torque off when done
    output: str | None = None  # write the report as JSON here
    limits: SafetyLimits = field(default_factory=SafetyLimits)


@dataclass(frozen=True)
class RecordedEpisode:
    """One episode's actions (N, 6) and recorded states (N, 6) or None, in ACTION_KEYS order, at fps Hz."""

    index: int
    fps: float
    actions: np.ndarray
    states: np.ndarray | None


def _column_order(names, key: str) -> list[int]:
    names = list(names or [])
    missing = [k for k in ACTION_KEYS if k not in names]
    if missing:
        raise RX200Error(f"dataset feature '{key}' is named {names}; expected the RX200's {list(ACTION_KEYS)} "
                         f"(missing {missing})")
    return [names.index(k) for k in ACTION_KEYS]


def load_episode(root: str | Path, episode: int, repo_id: str = "local/replay") -> RecordedEpisode:
    """Read one episode of a LeRobotDataset v3 (no video decoding)."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset, LeRobotDatasetMetadata

    from rx200_learn.data.integrity import check_dataset, read_info

    root = Path(root)
    if not (root / "meta" / "info.json").is_file():
        raise RX200Error(f"--dataset.root={root} is not a LeRobotDataset (no meta/info.json)")
    total = read_info(root).get("total_episodes", 0)
    if not 0 <= episode < total:
        raise RX200Error(f"--episode={episode}: the dataset has episodes 0..{total - 1}")
    try:
        meta = LeRobotDatasetMetadata(repo_id, root=root)
        ds = LeRobotDataset(repo_id, root=root, episodes=[episode], download_videos=False, video_backend="pyav")
    except Exception:  # LeRobot's error on a damaged dataset becomes one naming the file (DatasetError)
        check_dataset(root)
        raise
    order = _column_order(meta.features["action"].get("names"), "action")
    hf = ds.hf_dataset.with_format("numpy")
    rows = np.asarray(hf["episode_index"]) == episode
    actions = np.asarray(hf["action"], float)[rows][:, order]
    states = None
    if "observation.state" in meta.features:
        s_order = _column_order(meta.features["observation.state"].get("names"), "observation.state")
        states = np.asarray(hf["observation.state"], float)[rows][:, s_order]
    return RecordedEpisode(episode, float(meta.fps), actions, states)


def deviation(reached: np.ndarray, recorded: np.ndarray) -> dict:
    """Per-joint max and mean |reached - recorded| (rad) and the gripper's (normalised)."""
    d = np.abs(np.asarray(reached, float) - np.asarray(recorded, float))
    names = [k.removesuffix(".pos") for k in ACTION_KEYS]
    return {"max": dict(zip(names, np.round(d.max(0), 4).tolist(), strict=True)),
            "mean": dict(zip(names, np.round(d.mean(0), 4).tolist(), strict=True))}


def _report(ep: RecordedEpisode, reached: list, done: int) -> dict:
    out = {"episode": ep.index, "frames": len(ep.actions), "replayed": done}
    if done:
        r = np.array(reached)
        out["reached_vs_commanded"] = deviation(r, ep.actions[:done])
        if ep.states is not None and done > 1:  # the state recorded at frame k+1 follows action k
            out["reached_vs_recorded_state"] = deviation(r[:-1], ep.states[1:done])
    return out


# --------------------------------------------------------------------------------------------------- sim
def replay_sim(ep: RecordedEpisode, velocity_scale: float = 1.0, start_slow_factor: float = 2.0) -> dict:
    """Replay in the simulator (empty board): slow move to the first frame, then the actions at the recorded rate
    x velocity_scale. Returns the deviations of the reached joints."""
    from rx200_learn.sim import Layout, SimWorld

    dt = 1.0 / (ep.fps * velocity_scale)
    with SimWorld() as world:
        world.reset(Layout(), seed=0, gripper=float(ep.actions[0, 5]))
        _, path = plan_paper([world.joint_positions(), ep.actions[0, :5]]).sample(ep.fps / start_slow_factor)
        for q in path:
            world.set_joint_targets(q)
            world.step(dt)
        world.step(0.5)
        reached = []
        for a in ep.actions:
            world.set_joint_targets(a[:5])
            world.set_gripper(float(a[5]))
            world.step(dt)
            reached.append(np.append(world.joint_positions(), world.gripper_position()))
    return {"backend": "sim", **_report(ep, reached, len(reached))}


# -------------------------------------------------------------------------------------------------- real
class StopRequest:
    """Ctrl-C, SIGTERM or SIGHUP sets a flag (checked between bus transactions) instead of raising in the middle of
    one; a second one while stopping is noted and the stop goes on."""

    def __init__(self):
        self.requested = False
        self._previous: dict = {}

    def __enter__(self):
        self._previous = install(self._handle, STOP_SIGNALS)
        return self

    def _handle(self, signum, frame):
        if self.requested:  # a second Ctrl-C while stopping: still finish the stop, say so
            print("rx200-replay: already stopping (hold on: the arm is going to rest)", file=sys.stderr)
        self.requested = True

    def __exit__(self, *exc):
        restore(self._previous)
        return False


def check_start_move(robot, first: np.ndarray, slow_factor: float, limits: SafetyLimits) -> None:
    """The slow joint-space move from the arm's pose to the first frame must stay above the board too."""
    q0 = robot.joints()
    seg = Segment(q0, np.asarray(first, float), *move_time(q0, first, slow_factor))
    rate = 20.0
    path = seg.position(np.arange(int(seg.duration * rate) + 2) / rate)
    check_trajectory(np.column_stack([path, np.ones(len(path))]), rate, limits=limits,
                     what=f"the move from the arm's pose {np.round(q0, 2).tolist()} to the first frame")


def replay_real(ep: RecordedEpisode, robot, velocity_scale: float, start_slow_factor: float,
                limits: SafetyLimits, stop: StopRequest, clock: Clock, rest_at_end: bool = True,
                on_frame=None) -> dict:
    """Replay on a connected RX200Follower. Always ends held or resting (see module doc)."""
    reached: list[np.ndarray] = []
    status, message = "done", ""
    try:
        try:
            check_start_move(robot, ep.actions[0, :5], start_slow_factor, limits)
        except UnsafeMotionError:
            robot.torque_off_if_resting()
            raise
        robot.move_to(ep.actions[0, :5], gripper=float(ep.actions[0, 5]), slow_factor=start_slow_factor,
                      should_stop=lambda: stop.requested)
        period = 1.0 / (ep.fps * velocity_scale)
        t0 = clock.now()
        for k, a in enumerate(ep.actions):
            if stop.requested:
                status, message = "interrupted", f"Ctrl-C at frame {k}"
                break
            if on_frame is not None:
                on_frame(k)
            wait = t0 + k * period - clock.now()
            if wait > 0:
                clock.sleep(wait)
            robot.send_action(dict(zip(ACTION_KEYS, a.tolist(), strict=True)))
            obs = robot.get_observation()  # raises ServoError on any hardware error
            reached.append(np.array([obs[key] for key in ACTION_KEYS]))
        else:
            clock.sleep(period)
    except StopRequested:
        status, message = "interrupted", "Ctrl-C during the move to the first frame"
    except UnsafeMotionError:
        raise
    except (HardwareError, RX200Error, ConnectionError, RuntimeError) as e:
        status, message = "error", str(e)
    report = {"backend": "real", "status": status, "message": message, **_report(ep, reached, len(reached))}
    if status != "done" or rest_at_end:
        rest = robot.stop_and_rest()
        report["stop"] = {"resting": rest.resting, "torque_off": rest.torque_off, "message": rest.message}
    return report


def make_robot(cfg, clock: Clock | None = None):
    """The follower of a CLI config with ``port``, ``robot_id``, ``calibration_dir`` (the CLI decides when it
    rests, so no sleep on disconnect)."""
    return make_follower(cfg.port, cfg.robot_id, cfg.calibration_dir, clock, sleep_on_disconnect=False)


def run(cfg: ReplayConfig, robot_factory=None, clock: Clock | None = None, on_frame=None) -> dict:
    """Load, check, then replay (sim or real). Raises UnsafeMotionError (refused) before anything moves."""
    if cfg.backend not in ("real", "sim"):
        raise RX200Error(f"--backend must be real or sim, got {cfg.backend!r}")
    if not 0.0 < cfg.velocity_scale <= 1.0:
        raise RX200Error(f"--velocity_scale must lie in (0, 1], got {cfg.velocity_scale}")
    if not cfg.dataset.root:
        raise RX200Error("--dataset.root=DIR is required (a LeRobotDataset v3 folder)")
    if cfg.output:
        check_writable("--output", Path(cfg.output).parent)
    ep = load_episode(cfg.dataset.root, cfg.episode, cfg.dataset.repo_id)
    check_trajectory(ep.actions, ep.fps, cfg.velocity_scale, default_model(), cfg.limits,
                     what=f"episode {cfg.episode} of {cfg.dataset.root}")
    if cfg.dry_run or cfg.backend == "sim":
        return replay_sim(ep, cfg.velocity_scale, cfg.start_slow_factor)
    clock = clock or Clock()
    robot = (robot_factory or make_robot)(cfg, clock)
    robot.connect_calibrated()
    try:
        with StopRequest() as stop:
            return replay_real(ep, robot, cfg.velocity_scale, cfg.start_slow_factor, cfg.limits, stop, clock,
                               cfg.rest_at_end, on_frame)
    finally:
        robot.disconnect()
