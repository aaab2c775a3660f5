"""The expert's task x level grid as a Markdown table (benchmarks/results/expert), from rx200-eval outputs (camera,
realism-profile camera and oracle runs).

    rx200-eval --policy.type=expert --task=all --level=all --episodes=30 --seed=0 --workers=2 \\
        --output_dir=outputs/eval_grid_camera
    rx200-eval --policy.type=expert --policy.oracle=true --task=all --level=all --episodes=10 --seed=0 \\
        --workers=2 --output_dir=outputs/eval_grid_oracle
    rx200-eval --policy.type=expert --realism=true --task=all --level=all --episodes=10 --seed=0 --workers=2 \\
        --output_dir=outputs/eval_grid_realism
    python benchmarks/expert_grid.py --camera=outputs/eval_grid_camera --oracle=outputs/eval_grid_oracle \\
        --realism=outputs/eval_grid_realism --output=outputs/benchmarks/expert_grid.json

Prints a Markdown table (success % with Wilson 95 % interval per cell: the ideal camera, the realism profile's camera
and the oracle; mean / max simulated episode time of the camera run against the task's limit) and writes the same
numbers as JSON.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from rx200_learn.errors import ConfigError, fail, parse_config
from rx200_learn.eval.run import run_conditions

PROG = "benchmarks/expert_grid.py"

TASK_ORDER = ("click_to_grab", "teach_and_repeat", "pick_and_sort", "pick_and_stack", "line_them_up",
              "stack_them_high", "to_the_sky")


@dataclass
class ExpertGridConfig:
    """The expert's task x level grid as a Markdown table, from rx200-eval outputs (camera and oracle runs)."""

    camera: str = ""  # rx200-eval output folder of the camera run (this or --realism is required)
    oracle: str = ""  # rx200-eval output folder of the oracle run ("": no oracle columns)
    realism: str = ""  # rx200-eval output folder of a camera run with --realism=true ("": no realism columns)
    output: str = "outputs/benchmarks/expert_grid.json"  # the grid's JSON file


def load(folder: str | Path) -> dict:
    """The eval_info.json of an rx200-eval output folder; ConfigError (naming the file) if missing or broken."""
    path = Path(folder) / "eval_info.json"
    try:
        return json.loads(path.read_text())
    except OSError as exc:
        raise ConfigError(f"{path}: {exc.strerror}; give the --output_dir of an rx200-eval run") from None
    except json.JSONDecodeError as exc:
        raise ConfigError(f"{path}: not valid JSON ({exc.msg}); give the --output_dir of a finished rx200-eval "
                          "run") from None


def cell(info: dict, task: str, level: int) -> dict | None:
    return info["per_group"].get(f"{task}/level{level}")


def grid(camera: dict | None, oracle: dict | None, realism: dict | None = None) -> dict:
    if realism is not None and not run_conditions(realism)["realism"]:
        raise ConfigError("--realism: that rx200-eval run used the ideal camera; give a run with --realism=true")
    if camera is not None and run_conditions(camera)["realism"]:
        raise ConfigError("--camera: that rx200-eval run used the realism profile; give it as --realism and the "
                          "ideal camera's run as --camera")
    base = camera if camera is not None else realism
    out = {"cells": [], "overall_camera": camera["overall"] if camera else None,
           "overall_oracle": oracle["overall"] if oracle else None,
           "overall_realism": realism["overall"] if realism else None}
    for task in TASK_ORDER:
        for level in (1, 2, 3, 4):
            if cell(base, task, level) is None:
                continue
            c = cell(camera, task, level) if camera else None
            o = cell(oracle, task, level) if oracle else None
            r = cell(realism, task, level) if realism else None
            out["cells"].append({"task": task, "level": level, "camera": c, "realism": r, "oracle": o})
    return out


def _pc(c: dict, digits: int = 1) -> str:
    lo, hi = c["wilson95"]
    return f"{c['pc_success']:.{digits}f} ({lo:.{digits}f}-{hi:.{digits}f})"


def _cols(c: dict | None, digits: int) -> str:
    return "- | -" if c is None else f"{_pc(c, digits)} | {c['n_episodes']}"


def markdown(g: dict) -> str:
    lines = ["| task | level | camera: success % (Wilson 95 %) | n | realism camera: success % | n | oracle: success % "
             "| n | sim s mean / max | limit |", "|---|---|---|---|---|---|---|---|---|---|"]
    for e in g["cells"]:
        t = e["camera"] or e["realism"]  # the episode times of the camera run, else of the realism run
        lines.append(f"| {e['task']} | {e['level']} | {_cols(e['camera'], 1)} | {_cols(e.get('realism'), 0)} | "
                     f"{_cols(e['oracle'], 0)} | {t['avg_sim_seconds']:.0f} / {t['max_sim_seconds']:.0f} | "
                     f"{t['limit_seconds']:.0f} |")
    lines.append(f"| all | all | {_cols(g['overall_camera'], 1)} | {_cols(g.get('overall_realism'), 1)} | "
                 f"{_cols(g['overall_oracle'], 1)} | | |")
    return "\n".join(lines)


def main(argv=None) -> int:
    a = parse_config(PROG, ExpertGridConfig, argv)
    if not a.camera and not a.realism:
        return fail(PROG, "--camera (the rx200-eval output folder of the camera run) or --realism (of a run with "
                          "--realism=true) is required")
    try:
        g = grid(load(a.camera) if a.camera else None, load(a.oracle) if a.oracle else None,
                 load(a.realism) if a.realism else None)
    except ConfigError as exc:
        return fail(PROG, exc)
    Path(a.output).parent.mkdir(parents=True, exist_ok=True)
    Path(a.output).write_text(json.dumps(g, indent=2))
    print(markdown(g))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
