"""How closely a LeRobot checkpoint reproduces the recorded targets of a click_to_grab dataset near the grasp, by
where the cube is -> JSON. At three frames of each sampled episode (12 and 4 frames before the expert's first close
command, and at it) the checkpoint predicts a chunk from the recorded observation; the distance (mm, horizontal)
between the tool points (forward kinematics) of its first action and of the recorded action is the miss. Episodes
are split by the waist angle of that grasp: beside and behind the base (|waist| > REAR_WAIST_DEG) or in front.
Offline and deterministic: no simulator, the frames as recorded (the fit on the training data itself when given
the training dataset).

    python benchmarks/training_fit.py --policy_path=models/click_to_grab_act --dataset_root=data/c2g_perc_ou \\
        --output=outputs/benchmarks/training_fit.json
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from _results import write_result

from rx200_learn.errors import RX200Error, fail, parse_config

PROG = "benchmarks/training_fit.py"
REAR_WAIST_DEG = 100.0  # |waist| beyond this: the cube beside or behind the base
FRAMES_BEFORE_CLOSE = (12, 4, 0)  # frames before the expert's first close command that are measured
CLOSED_BELOW = 0.5  # gripper command (0 closed .. 1 open) that counts as closing


@dataclass
class TrainingFitConfig:
    """A checkpoint's miss (mm) of a dataset's recorded targets near the grasp, in front of / beside the base."""

    policy_path: str = ""  # a LeRobot pretrained_model folder (rx200-train output or models/<name>)
    dataset_root: str = ""  # a click_to_grab dataset recorded by rx200-record (e.g. the checkpoint's training data)
    every: int = 4  # measure every n-th episode
    output: str = "outputs/benchmarks/training_fit.json"  # the result's JSON file


def _first_close(actions: np.ndarray) -> int | None:
    """Index of the first frame whose gripper command closes after having been open (None: never)."""
    opened = np.nonzero(actions[:, 5] >= CLOSED_BELOW)[0]
    if not len(opened):
        return None
    closing = np.nonzero(actions[opened[0]:, 5] < CLOSED_BELOW)[0]
    return int(opened[0] + closing[0]) if len(closing) else None


def _summary(misses: list[float], episodes: int) -> dict:
    m = np.asarray(misses, float)
    if not len(m):
        return {"episodes": episodes, "frames": 0}
    return {"episodes": episodes, "frames": int(len(m)), "median_mm": round(float(np.median(m)), 1),
            "p90_mm": round(float(np.percentile(m, 90)), 1), "max_mm": round(float(m.max()), 1)}


def main(argv=None) -> int:
    args = parse_config(PROG, TrainingFitConfig, argv)
    if args.every < 1:
        return fail(PROG, f"--every={args.every}: must be >= 1")
    files = sorted((Path(args.dataset_root) / "data").rglob("*.parquet")) if args.dataset_root else []
    if not files:
        return fail(PROG, f"--dataset_root={args.dataset_root!r}: no LeRobot dataset there (no data/*.parquet); "
                          f"pass a folder rx200-record wrote")
    try:
        from rx200_learn.policies.lerobot_policy import LeRobotPolicy

        policy = LeRobotPolicy(args.policy_path, task="click_to_grab", goal_size=4)
    except RX200Error as exc:
        return fail(PROG, exc)
    import pandas as pd
    import torch
    from lerobot.envs.utils import preprocess_observation

    from rx200_learn.kinematics import default_model, forward
    from rx200_learn.schema import ACTION, ENV_STATE_KEY, STATE_KEY

    columns = [ACTION, STATE_KEY, ENV_STATE_KEY, "episode_index"]
    frames = pd.concat([pd.read_parquet(f, columns=columns) for f in files], ignore_index=True)
    model = default_model()
    misses = {"rear": [], "front": []}
    episodes = {"rear": 0, "front": 0}
    for index, episode in frames.groupby("episode_index"):
        if int(index) % args.every:
            continue
        actions = np.stack(episode[ACTION].to_numpy())
        close = _first_close(actions)
        if close is None:
            continue
        states, envs = np.stack(episode[STATE_KEY].to_numpy()), np.stack(episode[ENV_STATE_KEY].to_numpy())
        region = "rear" if abs(math.degrees(actions[close, 0])) > REAR_WAIST_DEG else "front"
        episodes[region] += 1
        for back in FRAMES_BEFORE_CLOSE:
            k = max(close - back, 0)
            obs = policy.with_appended_features({"agent_pos": states[k].astype(np.float32),
                                           "environment_state": envs[k].astype(np.float32)})
            batch = {key: v for key, v in preprocess_observation(obs).items() if key in policy.input_keys}
            batch["task"] = ["click_to_grab"]
            with torch.inference_mode():
                chunk = policy.policy.predict_action_chunk(policy.pre(batch))
                predicted = np.asarray(policy.post(chunk[:, 0]).cpu().numpy(), float).reshape(-1)
            tip = forward(predicted[:5], model)[:3, 3]
            target = forward(actions[k, :5].astype(float), model)[:3, 3]
            misses[region].append(math.hypot(*(tip[:2] - target[:2])))
    import os

    write_result({"benchmark": "training_fit", "policy_path": args.policy_path, "dataset_root": args.dataset_root,
                  "every": args.every, "frames_before_close": list(FRAMES_BEFORE_CLOSE),
                  "rear_waist_deg": REAR_WAIST_DEG, "load_average": [round(v, 2) for v in os.getloadavg()],
                  "beside_or_behind_base": _summary(misses["rear"], episodes["rear"]),
                  "in_front": _summary(misses["front"], episodes["front"])}, args.output)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
