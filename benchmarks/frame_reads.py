"""Training-sample read benchmark -> JSON: milliseconds per LeRobot sample of a dataset without videos, read the
stock way (Arrow, one query per key per sample) and from rx200_learn.training.memory.FrameTable, with an ACT-style
30-step action chunk (the delta timestamps lerobot-train asks for with chunk_size 30).

    python benchmarks/frame_reads.py --dataset=../datasets/rx200_sample --output=outputs/benchmarks/frame_reads.json

The dataset is copied without its videos first (rx200_learn.training.views.lowdim_view), as rx200-train does.
"""

from __future__ import annotations

import os
import tempfile
import time
from dataclasses import dataclass
from importlib.metadata import version
from pathlib import Path

import numpy as np
from _results import write_result

from rx200_learn.errors import fail, parse_config

ROOT = Path(__file__).resolve().parents[1]
PROG = "benchmarks/frame_reads.py"


@dataclass
class FrameReadsConfig:
    """Training-sample read benchmark -> JSON: ms per LeRobot sample, Arrow against FrameTable."""

    dataset: str = str(ROOT / "datasets" / "rx200_sample")  # a recorded LeRobot dataset's root folder
    samples: int = 500  # random samples read per method
    chunk: int = 30  # action chunk length (steps) asked for by the delta timestamps
    output: str = "outputs/benchmarks/frame_reads.json"  # the result's JSON file


def _per_sample_ms(ds, rows: list[int]) -> float:
    t = time.perf_counter()
    for i in rows:
        ds[i]
    return (time.perf_counter() - t) / len(rows) * 1e3


def main(argv=None) -> int:
    args = parse_config(PROG, FrameReadsConfig, argv)
    if args.samples < 1 or args.chunk < 1:
        return fail(PROG, f"--samples={args.samples} --chunk={args.chunk}: both must be >= 1")
    if not (Path(args.dataset) / "meta" / "info.json").is_file():
        return fail(PROG, f"--dataset={args.dataset}: not a LeRobot dataset (no meta/info.json)")
    os.environ.setdefault("HF_HUB_OFFLINE", "1")
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from rx200_learn.training import memory
    from rx200_learn.training.views import lowdim_view

    load_before = os.getloadavg()
    with tempfile.TemporaryDirectory() as tmp:
        view = lowdim_view(args.dataset, Path(tmp) / "view")
        fps = LeRobotDataset("local/view", root=view).fps
        deltas = {"action": [i / fps for i in range(args.chunk)]}
        arrow = LeRobotDataset("local/view", root=view, delta_timestamps=deltas)
        with memory.installed():
            mem = LeRobotDataset("local/view", root=view, delta_timestamps=deltas)
        rows = np.random.default_rng(0).integers(0, len(arrow), args.samples).tolist()
        _per_sample_ms(mem, rows[:20])  # warm both
        _per_sample_ms(arrow, rows[:20])
        a, m = _per_sample_ms(arrow, rows), _per_sample_ms(mem, rows)
    write_result({"benchmark": "frame_reads", "dataset": str(args.dataset), "frames": len(arrow),
                  "samples": args.samples, "action_chunk": args.chunk, "arrow_ms_per_sample": round(a, 3),
                  "frame_table_ms_per_sample": round(m, 3), "speedup": round(a / m, 1),
                  "lerobot": version("lerobot"), "load_average_before": [round(x, 2) for x in load_before],
                  "load_average_after": [round(x, 2) for x in os.getloadavg()]}, args.output)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
