"""How far off the expert's path a click_to_grab dataset's arm is just before each grasp, by the episodes' noise
setting -> JSON. Over the FRAMES frames before an episode's first close command, the horizontal distance (mm)
between the tool point of the measured joints (``observation.state``) and of the recorded target (``action``, the
expert's own target): ~0 for the expert as it acts, larger where DART-style noise on the executed targets
(``rx200-record --source.action_noise``) was still on during the descent. Offline: the frames as recorded.

    python benchmarks/dataset_offpath.py --dataset_root=data/c2g_perc_ou --output=outputs/benchmarks/offpath.json
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from _results import write_result

from rx200_learn.errors import fail, parse_config

PROG = "benchmarks/dataset_offpath.py"
CLOSED_BELOW = 0.5  # gripper command (0 closed .. 1 open) that counts as closing


@dataclass
class DatasetOffpathConfig:
    """How far the recorded arm is from the expert's targets before each grasp, by noise setting (mm)."""

    dataset_root: str = ""  # a click_to_grab dataset recorded by rx200-record
    frames: int = 20  # frames before the first close command that are measured
    output: str = "outputs/benchmarks/dataset_offpath.json"  # the result's JSON file


def _setting(record: dict) -> str:
    """The episode's noise setting as a name: "none", or "std/correlation s/fade [low, high] mm"."""
    std = record.get("action_noise_rad") or 0.0
    if not std:
        return "none"
    fade = record.get("noise_fade_mm")
    return f"{std:g} rad/{record.get('noise_correlation_s', 0):g} s/fade {fade if fade else 'none'}"


def main(argv=None) -> int:
    args = parse_config(PROG, DatasetOffpathConfig, argv)
    if args.frames < 1:
        return fail(PROG, f"--frames={args.frames}: must be >= 1")
    root = Path(args.dataset_root) if args.dataset_root else None
    files = sorted((root / "data").rglob("*.parquet")) if root else []
    records_file = root / "meta" / "rx200_episodes.jsonl" if root else None
    if not files or not records_file.is_file():
        return fail(PROG, f"--dataset_root={args.dataset_root!r}: no rx200-record dataset there (no data/*.parquet "
                          f"or meta/rx200_episodes.jsonl); pass a folder rx200-record wrote")
    import pandas as pd

    from rx200_learn.kinematics import default_model, forward
    from rx200_learn.schema import ACTION, STATE_KEY

    try:
        records = {int(r["episode_index"]): r for r in map(json.loads, records_file.read_text().splitlines())}
    except (ValueError, KeyError) as exc:
        return fail(PROG, f"{records_file}: not the records rx200-record writes ({exc})")
    frames = pd.concat([pd.read_parquet(f, columns=[ACTION, STATE_KEY, "episode_index"]) for f in files],
                       ignore_index=True)
    model = default_model()
    offsets: dict[str, list[float]] = {}
    for index, episode in frames.groupby("episode_index"):
        actions, states = np.stack(episode[ACTION].to_numpy()), np.stack(episode[STATE_KEY].to_numpy())
        opened = np.nonzero(actions[:, 5] >= CLOSED_BELOW)[0]
        closing = np.nonzero(actions[opened[0]:, 5] < CLOSED_BELOW)[0] if len(opened) else []
        if not len(closing):
            continue
        close = int(opened[0] + closing[0])
        d = [math.hypot(*(forward(states[k, :5].astype(float), model)[:2, 3]
                          - forward(actions[k, :5].astype(float), model)[:2, 3]))
             for k in range(max(close - args.frames, 0), close)]
        if d:
            offsets.setdefault(_setting(records.get(int(index), {})), []).append(float(np.median(d)))
    by_setting = {name: {"episodes": len(v), "median_mm": round(float(np.median(v)), 2),
                         "p90_mm": round(float(np.percentile(v, 90)), 2), "max_mm": round(float(np.max(v)), 2)}
                  for name, v in sorted(offsets.items())}
    write_result({"benchmark": "dataset_offpath", "dataset_root": args.dataset_root, "frames_before_close": args.frames,
                  "per_episode": "the median over its frames; then median / p90 / max over episodes",
                  "load_average": [round(v, 2) for v in os.getloadavg()], "by_noise_setting": by_setting},
                 args.output)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
