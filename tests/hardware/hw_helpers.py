"""Helpers for the hardware tests (a module of its own: ``from conftest import ...`` would find another
folder's conftest when the whole suite runs)."""

import json

import numpy as np
from fake_dynamixel import PORT, FakeRX200

__all__ = ["PORT", "ZeroPoseHelper", "expert_like_episode", "joints_of", "report_of", "write_dataset"]


class ZeroPoseHelper:
    """Plays the person at the calibration prompts: zero pose + closed gripper, then the sleep pose + open."""

    def __init__(self, arm: FakeRX200, sleep=(0.0, -1.80, 1.55, 0.8, 0.0)):
        self.arm, self.sleep, self.calls = arm, sleep, 0

    def __call__(self, message: str):
        joints = ("waist", "shoulder", "elbow", "wrist_angle", "wrist_rotate")
        if "zero pose" not in message and "sleep pose" not in message:
            return ""
        if "zero pose" in message:
            for j in joints:
                self.arm.move_by_hand(j, 0.0)
            self.arm.move_by_hand("gripper", self.arm.gripper_limits[0])
        else:
            for j, q in zip(joints, self.sleep, strict=True):
                self.arm.move_by_hand(j, q)
            self.arm.move_by_hand("gripper", self.arm.gripper_limits[1])
        self.calls += 1


def joints_of(arm: FakeRX200) -> np.ndarray:
    with arm.lock:
        arm.update()
    return np.array([arm.q[j] for j in ("waist", "shoulder", "elbow", "wrist_angle", "wrist_rotate")])


def write_dataset(root, episodes, fps: int = 30):
    """A LeRobotDataset v3 (no images) whose episodes are (actions (N, 6), states (N, 6)) in ACTION_NAMES order."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from rx200_learn.schema import ACTION_NAMES

    vec = {"dtype": "float32", "shape": (6,), "names": list(ACTION_NAMES)}
    ds = LeRobotDataset.create("local/test", fps, {"action": dict(vec), "observation.state": dict(vec)}, root=root,
                               robot_type="rx200_follower", use_videos=False)
    for actions, states in episodes:
        for a, s in zip(actions, states, strict=True):
            ds.add_frame({"action": np.asarray(a, np.float32), "observation.state": np.asarray(s, np.float32),
                          "task": "replay test"})
        ds.save_episode()
    ds.finalize()
    return root


def expert_like_episode(fps: int = 30):
    """From the sleep pose over the board to a low pose above a block, and back (plan_fast at 60 % speed)."""
    from rx200_learn.kinematics import inverse, plan_fast

    sleep = np.array([0.0, -1.80, 1.55, 0.8, 0.0])
    above = inverse([100.0, 250.0, 80.0], -np.pi / 2, 0.0)[0]
    low = inverse([100.0, 250.0, 15.0], -np.pi / 2, 0.0)[0]
    _, q = plan_fast([sleep, above, low, above], velocity_scale=0.6, acceleration_scale=0.6).sample(fps)
    grip = np.where(np.arange(len(q)) > len(q) * 0.7, 0.0, 1.0)
    actions = np.column_stack([q, grip])
    states = np.vstack([actions[:1], actions[:-1]])
    return actions, states


def report_of(stdout: str) -> dict:
    """The JSON report a CLI prints last (after any progress lines)."""
    return json.loads(stdout[stdout.index("{\n"):])
