"""rx200-dataset-info DIR [--json] [--verify]: what a recorded dataset holds (LeRobot info + rx200 episode records).

    rx200-dataset-info datasets/rx200_sample
    rx200-dataset-info datasets/rx200_sample --verify   # also read every file: exit 2 naming what is damaged
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from rx200_learn.data.integrity import RECOVER, DatasetError, read_info, verify
from rx200_learn.data.store import DROPPED_FILE, read_records
from rx200_learn.errors import RX200Error, fail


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


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="rx200-dataset-info", description=__doc__)
    ap.add_argument("root", help="the dataset folder")
    ap.add_argument("--json", action="store_true", help="print JSON instead of a table")
    ap.add_argument("--verify", action="store_true", help="read every file and check each episode's rows and "
                    "video frames (exit 2 naming the damaged file)")
    a = ap.parse_args(argv)
    try:
        d = dataset_info(a.root)
        problems = verify(a.root) if a.verify else []
    except RX200Error as exc:
        return fail("rx200-dataset-info", exc)
    if a.verify:
        d["verified"] = {"ok": not problems, "problems": problems}
    print(json.dumps(d, indent=2) if a.json else format_info(d))
    if problems:
        for p in problems:
            print(f"rx200-dataset-info: damaged: {p}", file=sys.stderr)
        return fail("rx200-dataset-info", f"{a.root} is damaged ({len(problems)} problems above); {RECOVER}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
