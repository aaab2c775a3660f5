"""The work of ``rx200-dataset-info`` (its command line: ``rx200_learn.scripts.rx200_dataset_info``): what a recorded
dataset holds (LeRobot info + rx200 episode records).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

from rx200_learn.data.integrity import RECOVER, DatasetError, read_info
from rx200_learn.data.store import DROPPED_FILE, read_records


@dataclass
class InfoDataset:
    root: str = ""  # the dataset folder (required)


@dataclass
class DatasetInfoConfig:
    dataset: InfoDataset = field(default_factory=InfoDataset)
    json: bool = False  # print JSON instead of a table
    verify: bool = False  # also read every file and check each episode's rows and video frames (exit 2 if damaged)


def dataset_info(root: str | Path) -> dict:
    """fps, robot type, features (shape), totals, tasks, per-episode records, dropped episodes and recording runs."""
    root = Path(root)
    info = read_info(root)
    runs_path = root / "meta" / "rx200_recording.json"
    records = read_records(root)
    return {
        "root": str(root), "codebase_version": info.get("codebase_version"), "fps": info.get("fps"),
        "robot_type": info.get("robot_type"), "total_episodes": info.get("total_episodes"),
        "total_frames": info.get("total_frames"),
        "features": {k: {"dtype": v["dtype"], "shape": list(v["shape"])} for k, v in info["features"].items()},
        "tasks": sorted({r["instruction"] for r in records if r.get("instruction")}),
        "episodes": records, "dropped": read_records(root, DROPPED_FILE),
        "runs": _runs(runs_path),
    }


def _runs(path: Path) -> list[dict]:
    if not path.is_file():
        return []
    try:
        return json.loads(path.read_text())["runs"]
    except (UnicodeDecodeError, json.JSONDecodeError, KeyError, TypeError) as exc:
        raise DatasetError(f"{path}: damaged ({type(exc).__name__}: {exc}); {RECOVER}") from None


def format_info(d: dict) -> str:
    eps = d["episodes"]
    ok = sum(bool(r["success"]) for r in eps)
    lines = [f"{d['root']}: LeRobot {d['codebase_version']}, {d['total_episodes']} episodes, {d['total_frames']} "
             f"frames at {d['fps']} fps, robot {d['robot_type']}",
             "features: " + ", ".join(f"{k} {v['dtype']}{tuple(v['shape'])}" for k, v in d["features"].items()),
             f"episodes with rx200 records: {len(eps)} ({ok} successful); dropped failures: {len(d['dropped'])}; "
             f"recording runs: {len(d['runs'])}",
             *([f"verified: {'every file whole' if d['verified']['ok'] else 'DAMAGED'}"] if "verified" in d else []),
             "| episode | seed | task | level | source | success | score | frames | sim s |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in eps:
        lines.append(f"| {r['episode_index']} | {r['seed']} | {r['task']} | {r['level']} | {r['source']} | "
                     f"{r['success']} | {r['score']:.3f} | {r['frames']} | {r['sim_seconds']:.1f} |")
    return "\n".join(lines)
