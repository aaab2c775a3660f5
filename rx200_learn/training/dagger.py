"""The work of ``rx200-dagger`` (its command line: ``rx200_learn.scripts.rx200_dagger``): DAgger with the scripted
expert as the oracle, round over round on the same evaluation seeds.

Round r (1..rounds), from the checkpoint of round r-1 (round 0: --policy.path):
1. ``rx200-record --source.type=dagger``: the learned policy drives each episode for k ~ U[prefix_steps] steps
   (not recorded), then the camera-based expert takes over from that state; its (state, action) pairs are appended
   to OUT/dataset (a copy of --dataset.root made once; the original is never written);
2. ``rx200-train --policy.path=<previous checkpoint>``: fine-tunes on the aggregate for --train_steps (with
   --train_cosine_lr=PEAK: warm-up and cosine decay from PEAK, ``rx200-train --cosine_lr``; else the checkpoint's
   optimiser, a constant lr for ACT);
3. ``rx200-eval`` of the new checkpoint on --eval_episodes seeds from --eval_seed (round 0 evaluates the starting
   checkpoint), the same seeds every round.
Each step is the platform's own command (printed as it runs), so any round can be re-run or resumed by hand.
OUT/dagger.json: per round the checkpoint, dataset size, success rate with its Wilson 95 % interval, mean score;
finished rounds are skipped when the command is run again with the same OUT.
"""

from __future__ import annotations

import json
import math
import shlex
import shutil
import sys
from dataclasses import asdict, dataclass, field
from pathlib import Path

from rx200_learn.data.integrity import check_dataset
from rx200_learn.data.sources import DaggerSourceConfig
from rx200_learn.errors import ConfigError, check_writable
from rx200_learn.schema import ENV_STATE_KEY
from rx200_learn.stops import run_child
from rx200_learn.tasks.registry import task_names
from rx200_learn.training.train import GRASP_GROUP, NEAR_GROUP, TOOL_GROUP


@dataclass
class DaggerPolicy:
    path: str = ""  # the starting LeRobot checkpoint (a pretrained_model folder)
    device: str = "cpu"
    n_action_steps: int | None = None  # actions executed per predicted chunk, in takeovers and evaluation
    temporal_ensemble_coeff: float | None = None  # ACT: predict every step, average the chunks (takeovers, evaluation)


@dataclass
class DaggerDataset:
    root: str = ""  # the expert dataset the policy was trained on (copied to OUT/dataset, then aggregated)


@dataclass
class DaggerConfig:
    policy: DaggerPolicy = field(default_factory=DaggerPolicy)
    dataset: DaggerDataset = field(default_factory=DaggerDataset)
    task: str = "click_to_grab"
    level: int = 1
    rounds: int = 2
    episodes: int = 40  # takeover episodes recorded per round
    seed: int = 20000  # round r records seeds seed + (r - 1) * episodes + i (keep them clear of training/eval seeds)
    prefix_steps: list[int] = field(default_factory=lambda: [15, 150])  # learned-policy steps before the takeover
    train_steps: int = 1000  # fine-tuning steps per round
    batch_size: int = 0  # 0: the checkpoint's training batch size
    train_cosine_lr: float = 0.0  # > 0: fine-tune with warm-up + cosine decay from this lr (rx200-train --cosine_lr)
    inputs: str = ""  # rx200-train --inputs for fine-tuning (default: the checkpoint's input features)
    eval_episodes: int = 50
    eval_seed: int = 100000  # the held-out seeds of configs/eval/learning.yaml
    eval_max_episode_seconds: float | None = None  # rx200-eval --max_episode_seconds (default: the task's limit)
    workers: int = 1  # for recording and evaluation
    output_dir: str = "outputs/dagger"


def _run(cmd: list[str]) -> None:
    """Run one step; a stop signal is passed on to it (it ends as after a Ctrl-C) and then raised here."""
    print("rx200-dagger: $", shlex.join(cmd), flush=True)
    rc = run_child(cmd, "rx200-dagger")
    if rc is None:
        raise KeyboardInterrupt
    if rc != 0:
        raise RuntimeError(f"step failed with exit code {rc}: {shlex.join(cmd)}")


def _tool(module: str) -> list[str]:
    return [sys.executable, "-m", module]


def check(cfg: DaggerConfig) -> None:
    """ConfigError for anything that would fail later (before any work)."""
    from rx200_learn.policies.lerobot_policy import checkpoint_config

    ckpt = Path(cfg.policy.path)
    checkpoint_config(ckpt)
    if not (ckpt / "train_config.json").is_file():
        raise ConfigError(f"--policy.path={cfg.policy.path}: no train_config.json (rx200-dagger fine-tunes; pass a "
                          f"checkpoint written by rx200-train / lerobot-train)")
    if not (Path(cfg.dataset.root) / "meta" / "info.json").is_file():
        raise ConfigError(f"--dataset.root={cfg.dataset.root!r} is not a LeRobot dataset (no meta/info.json)")
    check_dataset(cfg.dataset.root)  # copied and trained on: a damaged file would fail a round later
    check_writable("--output_dir", cfg.output_dir)
    if cfg.task not in task_names():
        raise ConfigError(f"--task={cfg.task!r}: unknown; expected one of {task_names()}")
    if cfg.level not in (1, 2, 3, 4):
        raise ConfigError(f"--level must be 1..4, got {cfg.level}")
    for name in ("rounds", "episodes", "train_steps", "eval_episodes", "workers"):
        if getattr(cfg, name) < 1:
            raise ConfigError(f"--{name} must be >= 1, got {getattr(cfg, name)}")
    limit = cfg.eval_max_episode_seconds
    if limit is not None and not (math.isfinite(limit) and limit > 0):
        raise ConfigError(f"--eval_max_episode_seconds must be a number of seconds > 0, got {limit!r}")
    if not cfg.train_cosine_lr >= 0:
        raise ConfigError(f"--train_cosine_lr must be >= 0 (0: the checkpoint's optimiser), got {cfg.train_cosine_lr}")
    DaggerSourceConfig(cfg.policy.path, cfg.policy.device, list(cfg.prefix_steps),  # the recorder's own check
                       cfg.policy.n_action_steps, cfg.policy.temporal_ensemble_coeff).check("sim")
    lo, hi = cfg.seed, cfg.seed + cfg.rounds * cfg.episodes
    if lo < cfg.eval_seed + cfg.eval_episodes and cfg.eval_seed < hi:
        raise ConfigError(f"the recorded seeds {lo}..{hi - 1} overlap the evaluation seeds {cfg.eval_seed}.."
                          f"{cfg.eval_seed + cfg.eval_episodes - 1}; move --seed")


def _dataset_image_size(root: Path) -> tuple[int, int]:
    """(height, width) of the dataset's camera frames: the takeover episodes are recorded at the same size."""
    info = json.loads((root / "meta" / "info.json").read_text())
    f = info["features"].get("observation.images.overhead")
    return (int(f["shape"][0]), int(f["shape"][1])) if f else (96, 128)


def _chunk_flag(prefix: str, cfg: DaggerConfig) -> list[str]:
    """How the policy executes its chunks (``prefix``: --source of the takeovers, --policy of the evaluations)."""
    n, te = cfg.policy.n_action_steps, cfg.policy.temporal_ensemble_coeff
    return ([] if n is None else [f"{prefix}.n_action_steps={n}"]) + \
        ([] if te is None else [f"{prefix}.temporal_ensemble_coeff={te}"])


def evaluate(cfg: DaggerConfig, ckpt: Path, out: Path) -> dict:
    """rx200-eval of ``ckpt`` on the round's fixed seeds -> {success_rate, wilson95, mean_score, episodes}."""
    if not (out / "eval_info.json").is_file():
        shutil.rmtree(out, ignore_errors=True)
        _run([*_tool("rx200_learn.scripts.rx200_eval"), "--policy.type=lerobot", f"--policy.path={ckpt}",
              f"--policy.device={cfg.policy.device}", f"--task={cfg.task}", f"--level={cfg.level}",
              f"--episodes={cfg.eval_episodes}", f"--seed={cfg.eval_seed}", f"--workers={cfg.workers}",
              *_chunk_flag("--policy", cfg), f"--output_dir={out}",
              *([] if cfg.eval_max_episode_seconds is None
                else [f"--max_episode_seconds={cfg.eval_max_episode_seconds}"])])
    overall = json.loads((out / "eval_info.json").read_text())["overall"]
    return {"success_rate": overall["pc_success"] / 100.0, "wilson95": [w / 100.0 for w in overall["wilson95"]],
            "mean_score": overall["avg_sum_reward"], "episodes": overall["n_episodes"], "eval_dir": str(out)}


def checkpoint_inputs(ckpt: Path, data: Path) -> str:
    """The checkpoint's input feature keys, comma-separated (rx200-train --inputs: a policy without images then
    fine-tunes on the dataset's no-video view), plus the groups that make its environment_state longer than the
    dataset's: ``tool`` (and ``near``, their near-field group) and / or ``grasp``, told apart by the length."""
    from rx200_learn.envs.grasp_state import grasp_state_size
    from rx200_learn.envs.tool_state import tool_state_size
    from rx200_learn.training.views import dataset_goal_size, dataset_max_blocks

    feats = json.loads((ckpt / "config.json").read_text())["input_features"]
    keys = list(feats)
    env = feats.get(ENV_STATE_KEY)
    info = json.loads((data / "meta" / "info.json").read_text())
    recorded = info["features"].get(ENV_STATE_KEY)
    if env is not None and recorded is not None and env["shape"][0] > recorded["shape"][0]:
        extra = env["shape"][0] - recorded["shape"][0]
        blocks, goal = dataset_max_blocks(info), dataset_goal_size(info)
        groups = {}
        if goal % 2 == 0:
            grasp = grasp_state_size(blocks, goal)
            groups[grasp] = [GRASP_GROUP]
            for near, names in ((False, [TOOL_GROUP]), (True, [TOOL_GROUP, NEAR_GROUP])):
                tool = tool_state_size(blocks, goal, near)
                groups.setdefault(tool, names)
                groups.setdefault(tool + grasp, [*names, GRASP_GROUP])
        keys += groups.get(extra, [TOOL_GROUP])  # an unknown length: rx200-train names the mismatch
    return ",".join(keys)


def _episodes(root: Path) -> int:
    return int(json.loads((root / "meta" / "info.json").read_text())["total_episodes"])


def _train_batch(ckpt: Path) -> int:
    return int(json.loads((ckpt / "train_config.json").read_text()).get("batch_size", 8))


def run(cfg: DaggerConfig) -> dict:
    check(cfg)
    out = Path(cfg.output_dir)
    out.mkdir(parents=True, exist_ok=True)
    data = out / "dataset"
    if not (data / "meta" / "info.json").is_file():
        shutil.rmtree(data, ignore_errors=True)
        shutil.copytree(cfg.dataset.root, data)
    report_path = out / "dagger.json"
    report = json.loads(report_path.read_text()) if report_path.is_file() else {"rounds": []}
    report["config"] = asdict(cfg)
    done = {r["round"]: r for r in report["rounds"]}
    ckpt = Path(cfg.policy.path).resolve()
    height, width = _dataset_image_size(data)
    for r in range(cfg.rounds + 1):
        rdir = out / f"round{r}"
        if r in done:
            ckpt = Path(done[r]["checkpoint"])
            continue
        if r > 0:
            lo = cfg.seed + (r - 1) * cfg.episodes
            _run([*_tool("rx200_learn.scripts.rx200_record"), "--source.type=dagger", f"--source.path={ckpt}",
                  f"--source.device={cfg.policy.device}", f"--source.prefix_steps={cfg.prefix_steps}",
                  *_chunk_flag("--source", cfg),
                  f"--task={cfg.task}", f"--level={cfg.level}", f"--episodes={cfg.episodes}", f"--seed={lo}",
                  f"--dataset.repo_id=local/{data.name}", f"--dataset.root={data}", f"--obs_height={height}",
                  f"--obs_width={width}", f"--workers={cfg.workers}", "--resume=true"])
            train_out = rdir / "train"
            shutil.rmtree(train_out, ignore_errors=True)
            shutil.rmtree(Path(f"{train_out}.lowdim_dataset"), ignore_errors=True)
            _run([*_tool("rx200_learn.scripts.rx200_train"), f"--policy.path={ckpt}", f"--dataset.root={data}",
                  f"--dataset.repo_id=local/{data.name}", f"--steps={cfg.train_steps}",
                  f"--batch_size={cfg.batch_size or _train_batch(ckpt)}", f"--save_freq={cfg.train_steps}",
                  f"--inputs={cfg.inputs or checkpoint_inputs(ckpt, data)}", f"--output_dir={train_out}",
                  *([f"--cosine_lr={cfg.train_cosine_lr}"] if cfg.train_cosine_lr > 0 else [])])
            ckpt = (train_out / "checkpoints" / "last" / "pretrained_model").resolve()
        result = evaluate(cfg, ckpt, rdir / "eval")
        row = {"round": r, "checkpoint": str(ckpt), "dataset_episodes": _episodes(data), **result}
        report["rounds"] = sorted([*report["rounds"], row], key=lambda x: x["round"])
        report_path.write_text(json.dumps(report, indent=2))
        print(f"rx200-dagger: round {r}: success {row['success_rate']:.0%} "
              f"(Wilson 95 % {row['wilson95'][0]:.0%}-{row['wilson95'][1]:.0%}) on {row['episodes']} seeds, "
              f"dataset {row['dataset_episodes']} episodes", flush=True)
    print(table(report))
    return report


def table(report: dict) -> str:
    lines = ["| round | dataset episodes | success | Wilson 95 % | mean score |", "|---|---|---|---|---|"]
    for r in report["rounds"]:
        lo, hi = r["wilson95"]
        lines.append(f"| {r['round']} | {r['dataset_episodes']} | {r['success_rate']:.0%} | {lo:.0%}-{hi:.0%} | "
                     f"{r['mean_score']:.2f} |")
    return "\n".join(lines)
