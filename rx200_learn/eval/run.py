"""The work of ``rx200-eval`` (its command line: ``rx200_learn.scripts.rx200_eval``): run a policy on seeded task
episodes and write lerobot-eval-style results.

Episode i of a cell is seeded seed + i (as lerobot-eval does). Writes DIR/eval_info.json (lerobot-eval's
layout: per_task, per_group, overall) with a Wilson 95 % interval per cell, DIR/episodes.jsonl (task, level,
seed, success, score, steps, simulated and wall seconds, failure reason), DIR/eval_table.md, videos of the first
``--videos`` episodes of each cell in DIR/videos/, and prints the table. Finished episodes are appended to
DIR/episodes.partial.jsonl while it runs, so an interrupted run keeps them.
"""

from __future__ import annotations

import json
import math
import multiprocessing as mp
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict, dataclass, field
from pathlib import Path

import yaml
from tqdm import tqdm

from rx200_learn.configio import yaml_problem
from rx200_learn.cpu import share_cpu, stop_workers
from rx200_learn.errors import ConfigError
from rx200_learn.eval.metrics import wilson_interval
from rx200_learn.policies.factory import PolicySpec
from rx200_learn.tasks.base import LEVELS


@dataclass
class EvalConfig:
    policy: PolicySpec = field(default_factory=PolicySpec)
    task: str = "pick_and_sort"  # a task name, several (comma-separated, run in that order) or "all"
    level: str = "1"  # 1..4 or "all"
    episodes: int = 20  # per task and level
    seed: int = 0
    suite: str = ""  # a YAML suite (configs/eval/*.yaml): its cells, episodes and seed replace the four above
    output_dir: str = "outputs/eval"
    workers: int = 1  # parallel processes (one render context each)
    videos: int = 0  # save the first N episodes of every cell as DIR/videos/<task>_level<L>/seed_<S>.mp4
    merge: str = ""  # DIR,DIR,...: combine finished runs of one policy on disjoint cells into output_dir (no runs)
    # what a learned policy sees as observation.environment_state: perceived (the camera pipeline's object state)
    # | truth (the simulator's block poses: an ablation, for checkpoints trained on it)
    env_state: str = "perceived"
    # the episode time limit (simulated s; default: each task's own, e.g. 60 s for click_to_grab): a shorter one
    # makes a quick check of a policy; results with different limits are not comparable (merge refuses them)
    max_episode_seconds: float | None = None
    # the sim camera as imperfect as the real L515 (rx200_learn.sim.camera_realism: lens, colour and depth effects);
    # false: the ideal rendered camera. Runs with and without it are not comparable (merge refuses to mix them)
    realism: bool = False


def _levels(value, where: str) -> list[int]:
    if str(value) == "all":
        return list(LEVELS)
    values = value if isinstance(value, list) else [value]
    out = []
    for v in values:
        try:
            lv = int(v)
        except (TypeError, ValueError):
            lv = None
        if lv not in LEVELS:
            raise ConfigError(f"{where}: level must be one of {list(LEVELS)} or 'all', got {v!r}")
        out.append(lv)
    return out


def load_suite(path: str | Path) -> dict:
    """A suite file: ``cells`` (list of {task: NAME or all, levels: L, [L..] or all}), ``episodes``, ``seed``."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"--suite={path}: no such file (suites live in configs/eval/)")
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: not valid YAML: {yaml_problem(exc)}") from None
    if not isinstance(data, dict) or not isinstance(data.get("cells"), list) or not data["cells"]:
        raise ConfigError(f"{path}: a suite needs a non-empty 'cells' list of {{task: ..., levels: ...}}")
    for key in ("episodes", "seed"):
        if not isinstance(data.get(key), int):
            raise ConfigError(f"{path}: '{key}' must be an integer, got {data.get(key)!r}")
    return data


def suite_cells(cfg: EvalConfig) -> list[tuple[str, int]]:
    """The (task, level) cells to run; applies the suite to cfg; ConfigError for anything invalid."""
    from rx200_learn.tasks.registry import task_names

    names = task_names()
    if cfg.suite:
        suite = load_suite(cfg.suite)
        cfg.episodes, cfg.seed = suite["episodes"], suite["seed"]
        specs = [(c.get("task"), c.get("levels", c.get("level", "all"))) for c in suite["cells"]]
        where = cfg.suite
    else:
        specs = [(cfg.task, cfg.level)]
        where = "--level"
    cells = []
    for task, levels in specs:
        tasks = list(names) if task == "all" else [t.strip() for t in str(task).split(",") if t.strip()]
        for t in tasks:
            if t not in names:
                raise ConfigError(f"unknown task {t!r}; expected one of {sorted(names)} or 'all'")
            cells += [(t, lv) for lv in _levels(levels, where) if (t, lv) not in cells]
    cfg.policy.check()
    from rx200_learn.envs.state_layout import check_env_state

    try:
        check_env_state(cfg.env_state)
    except ConfigError as exc:
        raise ConfigError(f"--{exc}") from None
    if cfg.episodes < 1:
        raise ConfigError(f"--episodes must be >= 1, got {cfg.episodes}")
    if cfg.workers < 1:
        raise ConfigError(f"--workers must be >= 1, got {cfg.workers}")
    limit = cfg.max_episode_seconds
    if limit is not None and not (isinstance(limit, (int, float)) and math.isfinite(limit) and limit > 0):
        raise ConfigError(f"--max_episode_seconds must be a number of seconds > 0, got {limit!r}")
    if not isinstance(cfg.realism, bool):
        raise ConfigError(f"--realism must be true or false, got {cfg.realism!r}")
    return cells


def _run_chunk(task: str, level: int, seeds: list[int], spec: PolicySpec, video_dir: str | None,
               video_seeds: tuple[int, ...], env_state: str = "perceived",
               max_episode_seconds: float | None = None, realism: bool = False) -> list[dict]:
    """Worker: one env and one policy, several seeds of one cell (``max_episode_seconds``: None = the task's;
    ``realism``: the L515-like imperfect camera)."""
    import gymnasium as gym

    import rx200_learn  # noqa: F401  (registers the envs)
    from rx200_learn.envs.registration import env_id
    from rx200_learn.envs.rollout import run_policy
    from rx200_learn.eval.video import VideoWriter

    limit = {} if max_episode_seconds is None else {"max_episode_seconds": float(max_episode_seconds)}
    camera = {"realism": True} if realism else {}
    env = gym.make(env_id(task), level=level, **spec.env_kwargs(env_state), **limit, **camera)
    out = []
    try:
        make_policy = spec.factory(env)
        for s in seeds:
            video = None
            if video_dir is not None and s in video_seeds:
                path = Path(video_dir) / f"{task}_level{level}" / f"seed_{s}.mp4"
                video = VideoWriter(path, fps=env.unwrapped.control_hz / 2)
            on_step = _every_other_frame(env, video) if video else None
            try:
                r = run_policy(env, make_policy, s, on_step=on_step)
            finally:
                if video:
                    video.close()
            out.append({"task": task, "level": level, **asdict(r),
                        "video": str(video.path) if video else None})
    finally:
        env.close()
    return out


def _every_other_frame(env, video):
    """on_step hook: every second env frame into the video (half the control rate)."""
    count = [0]

    def on_step(_obs, _action, _info):
        count[0] += 1
        if count[0] % 2 == 0:
            video.add(env.render())
    return on_step


def run(cfg: EvalConfig, journal: Path | None = None) -> dict:
    """Every cell's episodes (in parallel with workers > 1); each finished episode is also appended to
    ``journal`` (JSON lines) as it completes, so an interrupted run keeps what it did."""
    cells = suite_cells(cfg)
    seeds = [cfg.seed + i for i in range(cfg.episodes)]
    video_seeds = tuple(seeds[:max(0, cfg.videos)])
    video_dir = str(Path(cfg.output_dir) / "videos") if video_seeds else None
    chunk = max(1, min(10, -(-cfg.episodes // max(1, cfg.workers))))
    jobs = [(t, lv, seeds[i:i + chunk]) for t, lv in cells for i in range(0, len(seeds), chunk)]
    t0 = time.perf_counter()
    records: list[dict] = []
    bar = tqdm(total=len(cells) * cfg.episodes, desc=f"{cfg.policy.label} episodes", unit="ep",
               disable=not sys.stderr.isatty())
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
                    done(_run_chunk(t, lv, [s], cfg.policy, video_dir, video_seeds, cfg.env_state,
                                    cfg.max_episode_seconds, cfg.realism))
        else:
            pool = ProcessPoolExecutor(cfg.workers, mp_context=mp.get_context("spawn"), initializer=share_cpu,
                                       initargs=(cfg.workers,))
            try:
                futs = [pool.submit(_run_chunk, t, lv, ss, cfg.policy, video_dir, video_seeds, cfg.env_state,
                                    cfg.max_episode_seconds, cfg.realism) for t, lv, ss in jobs]
                for f in as_completed(futs):
                    done(f.result())
            except BaseException:
                stop_workers(pool)  # a stop or a worker's error: not after the chunks in flight (minutes)
                raise
            pool.shutdown(wait=True)
    finally:
        bar.close()
        if log:
            log.close()
    records.sort(key=lambda r: (r["task"], r["level"], r["seed"]))
    return summarise(cfg, records, time.perf_counter() - t0)


def _limit(task: str, cfg: EvalConfig) -> float:
    """The run's episode time limit (simulated s): --max_episode_seconds, else the task's (the course's 180 s sort,
    600 s line-up)."""
    from rx200_learn.tasks.registry import TASKS

    if cfg.max_episode_seconds is not None:
        return float(cfg.max_episode_seconds)
    return float(TASKS[task].max_episode_seconds)


def summarise(cfg: EvalConfig, records: list[dict], seconds: float) -> dict:
    per_task, per_group = [], {}
    for t, lv in sorted({(r["task"], r["level"]) for r in records}):
        rs = [r for r in records if r["task"] == t and r["level"] == lv]
        k = sum(r["success"] for r in rs)
        lo, hi = wilson_interval(k, len(rs))
        group = f"{t}/level{lv}"
        per_task.append({"task_group": group, "task_id": 0, "metrics": {
            "sum_rewards": [r["score"] for r in rs], "max_rewards": [r["score"] for r in rs],
            "successes": [r["success"] for r in rs], "video_paths": [r["video"] for r in rs if r.get("video")]}})
        per_group[group] = {
            "pc_success": 100.0 * k / len(rs), "avg_sum_reward": sum(r["score"] for r in rs) / len(rs),
            "n_episodes": len(rs), "wilson95": [100 * lo, 100 * hi],
            "avg_sim_seconds": sum(r["sim_seconds"] for r in rs) / len(rs),
            "avg_wall_seconds": sum(r["wall_seconds"] for r in rs) / len(rs),
            "max_sim_seconds": max(r["sim_seconds"] for r in rs), "limit_seconds": _limit(t, cfg)}
    n = len(records)
    k = sum(r["success"] for r in records)
    lo, hi = wilson_interval(k, n)
    return {"per_task": per_task, "per_group": per_group, "overall": {
        "pc_success": 100.0 * k / n if n else 0.0, "avg_sum_reward": sum(r["score"] for r in records) / max(n, 1),
        "n_episodes": n, "wilson95": [100 * lo, 100 * hi], "eval_s": seconds, "eval_ep_s": seconds / max(n, 1)},
        "policy": cfg.policy.label, "config": asdict(cfg), "episodes": records}


def table(result: dict) -> str:
    lines = [f"policy: {result.get('policy', '?')}", "",
             "| task / level | success % | Wilson 95 % | score | sim s mean / max / limit | episodes |",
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


def write_results(out: Path, result: dict) -> None:
    """DIR/eval_info.json (without the episodes), DIR/episodes.jsonl and DIR/eval_table.md (DIR made if missing)."""
    result = dict(result)
    episodes = result.pop("episodes")
    out.mkdir(parents=True, exist_ok=True)
    (out / "eval_info.json").write_text(json.dumps(result, indent=2))
    with open(out / "episodes.jsonl", "w") as f:
        for r in episodes:
            f.write(json.dumps(r) + "\n")
    (out / "eval_table.md").write_text(table(result) + "\n")


def run_conditions(info: dict) -> dict:
    """What must agree for two rx200-eval runs (their eval_info.json) to be combined or compared: the episode limit
    (None: each task's own) and the camera (realism; runs from before these flags: None and False)."""
    config = info.get("config", {})
    return {"max_episode_seconds": config.get("max_episode_seconds"), "realism": bool(config.get("realism", False))}


def merge(folders: list[str], cfg: EvalConfig) -> dict:
    """One result from several finished runs of the same policy on disjoint (task, level, seed) episodes (e.g. cells
    split across processes or machines)."""
    records, labels, conditions, seen = [], set(), [], set()
    for f in folders:
        info, eps = Path(f) / "eval_info.json", Path(f) / "episodes.jsonl"
        if not info.is_file() or not eps.is_file():
            raise ConfigError(f"--merge: {f} is not a finished rx200-eval run (no eval_info.json / episodes.jsonl)")
        meta = json.loads(info.read_text())
        labels.add(meta.get("policy"))
        conditions.append(run_conditions(meta))
        for line in eps.read_text().splitlines():
            r = json.loads(line)
            key = (r["task"], r["level"], r["seed"])
            if key in seen:
                raise ConfigError(f"--merge: {key} appears in more than one folder; merge disjoint runs only")
            seen.add(key)
            records.append(r)
    if len(labels) != 1:
        raise ConfigError(f"--merge: the folders hold different policies {sorted(map(str, labels))}")
    limits = {c["max_episode_seconds"] for c in conditions}
    if len(limits) != 1:
        raise ConfigError(f"--merge: the folders ran with different --max_episode_seconds "
                          f"{sorted(map(str, limits))} (None: the task's own limit); merge runs of one limit only")
    if len({c["realism"] for c in conditions}) != 1:
        raise ConfigError("--merge: some folders ran with --realism=true (the L515-like imperfect camera) and some "
                          "with the ideal camera; merge runs of one camera only")
    cfg.max_episode_seconds, cfg.realism = conditions[0]["max_episode_seconds"], conditions[0]["realism"]
    records.sort(key=lambda r: (r["task"], r["level"], r["seed"]))
    result = summarise(cfg, records, 0.0)
    result["policy"], result["merged_from"] = labels.pop(), list(folders)
    return result
