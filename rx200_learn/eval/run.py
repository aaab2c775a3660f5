"""rx200-eval: run a policy on seeded task episodes and write lerobot-eval-style results.

    rx200-eval --policy.type=expert --task=pick_and_sort --level=1 --episodes=20 --seed=0 --output_dir=DIR
    rx200-eval --policy.type=expert --policy.oracle=true --task=all --level=all --episodes=30 --workers=2

Episode i of a cell is seeded seed + i (as lerobot-eval does). Writes DIR/eval_info.json (lerobot-eval's
layout: per_task, per_group, overall) with a Wilson 95 % interval per cell, DIR/episodes.jsonl (seed,
success, score, steps, simulated and wall seconds, failure reason) and prints a table.
"""

from __future__ import annotations

import json
import multiprocessing as mp
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict, dataclass, field
from pathlib import Path

import draccus
from tqdm import tqdm

from rx200_learn.eval.metrics import wilson_interval
from rx200_learn.tasks.base import LEVELS

POLICY_TYPES = ("expert",)


@dataclass
class PolicySpec:
    type: str = "expert"  # expert (learned-policy adapters come with the policy work)
    oracle: bool = False  # expert only: true block poses instead of the camera (ablation)


@dataclass
class EvalConfig:
    policy: PolicySpec = field(default_factory=PolicySpec)
    task: str = "pick_and_sort"  # a task name or "all"
    level: str = "1"  # 1..4 or "all"
    episodes: int = 20  # per task and level
    seed: int = 0
    output_dir: str = "outputs/eval"
    workers: int = 1  # parallel processes (one render context each)


def _cells(cfg: EvalConfig) -> list[tuple[str, int]]:
    from rx200_learn.tasks.registry import task_names

    names = task_names()
    tasks = list(names) if cfg.task == "all" else [cfg.task]
    for t in tasks:
        if t not in names:
            raise ValueError(f"unknown task {t!r}; expected one of {sorted(names)} or 'all'")
    lv = str(cfg.level)
    if lv == "all":
        levels = list(LEVELS)
    else:
        try:
            levels = [int(lv)]
        except ValueError:
            raise ValueError(f"--level must be one of {list(LEVELS)} or 'all', got {cfg.level!r}") from None
        if levels[0] not in LEVELS:
            raise ValueError(f"--level must be one of {list(LEVELS)} or 'all', got {cfg.level!r}")
    if cfg.policy.type not in POLICY_TYPES:
        raise ValueError(f"--policy.type must be one of {list(POLICY_TYPES)}, got {cfg.policy.type!r}")
    if cfg.episodes < 1:
        raise ValueError(f"--episodes must be >= 1, got {cfg.episodes}")
    return [(t, lvl) for t in tasks for lvl in levels]


def _run_chunk(task: str, level: int, seeds: list[int], oracle: bool) -> list[dict]:
    """Worker: one env, several seeds of one cell."""
    import gymnasium as gym

    import rx200_learn  # noqa: F401  (registers the envs)
    from rx200_learn.envs.registration import env_id
    from scripted_experts.runner import run_episode

    env = gym.make(env_id(task), level=level, render_pixels=False)  # the expert renders its own camera
    out = []
    try:
        for s in seeds:
            r = run_episode(env, s, oracle)
            out.append({"task": task, "level": level, **asdict(r)})
    finally:
        env.close()
    return out


def run(cfg: EvalConfig, journal: Path | None = None) -> dict:
    """Every cell's episodes (in parallel with workers > 1); each finished episode is also appended to
    ``journal`` (JSON lines) as it completes, so an interrupted run keeps what it did."""
    cells = _cells(cfg)
    seeds = [cfg.seed + i for i in range(cfg.episodes)]
    chunk = max(1, min(10, -(-cfg.episodes // max(1, cfg.workers))))
    jobs = [(t, lv, seeds[i:i + chunk]) for t, lv in cells for i in range(0, len(seeds), chunk)]
    t0 = time.perf_counter()
    records: list[dict] = []
    bar = tqdm(total=len(cells) * cfg.episodes, desc="episodes", unit="ep", disable=not sys.stderr.isatty())
    log = open(journal, "a") if journal is not None else None

    def done(got: list[dict]) -> None:
        records.extend(got)
        bar.update(len(got))
        bar.set_postfix(success=f"{sum(r['success'] for r in records)}/{len(records)}")
        if log:
            log.writelines(json.dumps(r) + "\n" for r in got)
            log.flush()

    try:
        if cfg.workers <= 1:
            for t, lv, ss in jobs:
                for s in ss:
                    done(_run_chunk(t, lv, [s], cfg.policy.oracle))
        else:
            with ProcessPoolExecutor(cfg.workers, mp_context=mp.get_context("spawn")) as pool:
                futs = [pool.submit(_run_chunk, t, lv, ss, cfg.policy.oracle) for t, lv, ss in jobs]
                for f in as_completed(futs):
                    done(f.result())
    finally:
        bar.close()
        if log:
            log.close()
    records.sort(key=lambda r: (r["task"], r["level"], r["seed"]))
    return summarise(cfg, records, time.perf_counter() - t0)


def summarise(cfg: EvalConfig, records: list[dict], seconds: float) -> dict:
    per_task, per_group = [], {}
    for t, lv in sorted({(r["task"], r["level"]) for r in records}):
        rs = [r for r in records if r["task"] == t and r["level"] == lv]
        k = sum(r["success"] for r in rs)
        lo, hi = wilson_interval(k, len(rs))
        group = f"{t}/level{lv}"
        per_task.append({"task_group": group, "task_id": 0, "metrics": {
            "sum_rewards": [r["score"] for r in rs], "max_rewards": [r["score"] for r in rs],
            "successes": [r["success"] for r in rs], "video_paths": []}})
        per_group[group] = {
            "pc_success": 100.0 * k / len(rs), "avg_sum_reward": sum(r["score"] for r in rs) / len(rs),
            "n_episodes": len(rs), "wilson95": [100 * lo, 100 * hi],
            "avg_sim_seconds": sum(r["sim_seconds"] for r in rs) / len(rs),
            "avg_wall_seconds": sum(r["wall_seconds"] for r in rs) / len(rs),
            "max_sim_seconds": max(r["sim_seconds"] for r in rs), "limit_seconds": _limit(t)}
    n = len(records)
    k = sum(r["success"] for r in records)
    lo, hi = wilson_interval(k, n)
    return {"per_task": per_task, "per_group": per_group, "overall": {
        "pc_success": 100.0 * k / n if n else 0.0, "avg_sum_reward": sum(r["score"] for r in records) / max(n, 1),
        "n_episodes": n, "wilson95": [100 * lo, 100 * hi], "eval_s": seconds, "eval_ep_s": seconds / max(n, 1)},
        "config": asdict(cfg), "episodes": records}


def _limit(task: str) -> float:
    """The task's episode time limit (simulated s; the course's 180 s sort, 600 s line-up)."""
    from rx200_learn.tasks.registry import TASKS

    return float(TASKS[task].max_episode_seconds)


def table(result: dict) -> str:
    lines = ["| task / level | success % | Wilson 95 % | score | sim s mean / max / limit | episodes |",
             "|---|---|---|---|---|---|"]
    for g, v in result["per_group"].items():
        lo, hi = v["wilson95"]
        lines.append(f"| {g} | {v['pc_success']:.1f} | {lo:.1f}-{hi:.1f} | {v['avg_sum_reward']:.3f} | "
                     f"{v['avg_sim_seconds']:.1f} / {v['max_sim_seconds']:.1f} / {v['limit_seconds']:.0f} | "
                     f"{v['n_episodes']} |")
    o = result["overall"]
    lines.append(f"| overall | {o['pc_success']:.1f} | {o['wilson95'][0]:.1f}-{o['wilson95'][1]:.1f} | "
                 f"{o['avg_sum_reward']:.3f} | | {o['n_episodes']} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    cfg = draccus.parse(EvalConfig, args=argv)
    out = Path(cfg.output_dir)
    journal = out / "episodes.partial.jsonl"
    try:
        _cells(cfg)
        out.mkdir(parents=True, exist_ok=True)
        journal.unlink(missing_ok=True)
        result = run(cfg, journal)
    except ValueError as exc:
        print(f"rx200-eval: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"rx200-eval: cannot write to {out}: {exc}", file=sys.stderr)
        return 2
    journal.unlink(missing_ok=True)
    episodes = result.pop("episodes")
    (out / "eval_info.json").write_text(json.dumps(result, indent=2))
    with open(out / "episodes.jsonl", "w") as f:
        for r in episodes:
            f.write(json.dumps(r) + "\n")
    md = table(result)
    (out / "eval_table.md").write_text(md + "\n")
    print(md)
    print(f"wrote {out / 'eval_info.json'} and episodes.jsonl")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
