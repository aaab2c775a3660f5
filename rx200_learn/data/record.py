"""The work of ``rx200-record`` (its command line: ``rx200_learn.scripts.rx200_record``): record demonstration episodes
into a LeRobotDataset v3.

Episode i is seeded seed + i. Successful episodes are committed to DIR one by one (``rx200_learn.data.store``):
at any moment DIR loads with every finished episode. Failed episodes are dropped (their seed and reason kept in
``meta/rx200_dropped.jsonl``) or, with ``--keep_failures=true``, written to DIR-failures. With ``--workers=N``
(local processes, one render context each) or ``--ray_address`` (a Ray cluster sharing DIR's file system) the
seeds are split into contiguous shards recorded side by side in ``DIR.rx200-work/shards`` and merged into DIR in
seed order with LeRobot's ``aggregate_datasets``. ``--resume=true`` merges what an interrupted run left and
records the seeds still missing. In Python: ``record(RecordConfig(...)) -> summary dict``.
"""

from __future__ import annotations

import contextlib
import fcntl
import importlib.metadata
import json
import math
import multiprocessing as mp
import os
import shutil
import sys
import threading
import time
import warnings
from concurrent.futures import ProcessPoolExecutor, wait
from dataclasses import asdict, dataclass, field
from pathlib import Path

from rx200_learn.cpu import share_cpu, stop_workers
from rx200_learn.data.backend import BACKENDS, REAL_REALISM, BackendSpec, make_backend
from rx200_learn.data.episode import run_episode
from rx200_learn.data.files import replace_whole
from rx200_learn.data.integrity import check_dataset, read_info
from rx200_learn.data.merge import compact, merge_into
from rx200_learn.data.progress import Progress
from rx200_learn.data.sources import ExpertSourceConfig, SourceConfig
from rx200_learn.data.store import EpisodeStore, is_dataset, read_records
from rx200_learn.envs.state_layout import check_env_state
from rx200_learn.errors import ConfigError, RX200Error, check_writable
from rx200_learn.policies.replay import ReplayPolicy
from rx200_learn.schema import ENV_STATE_KEY, ROBOT_TYPE, dataset_features
from rx200_learn.stops import install, raise_interrupt, restore, shielded

RECORDING_FILE = "meta/rx200_recording.json"
VCODECS = ("libsvtav1", "h264", "hevc")
COMPACT_EVERY = 40  # a store packs its per-episode files once it has this many (each commit re-reads them all)


@dataclass
class DatasetConfig:
    repo_id: str = "local/rx200"
    root: str = ""  # the dataset folder (required); failures go to ROOT-failures
    fps: int = 30  # control and dataset rate (Hz)
    vcodec: str = "libsvtav1"  # RGB video codec: libsvtav1 (LeRobot's default), h264, hevc
    preset: str | None = None  # encoder speed preset: 0..13 for libsvtav1, ultrafast..veryslow for h264/hevc; None:
    # DEFAULT_PRESETS for the codec, else LeRobot's
    encoder_threads: int | None = None  # threads per video encoder (libsvtav1 lp, h264 threads); None: the codec's
    include_depth: bool = False  # also observation.images.overhead_depth (uint16 mm, lossless video)
    environment_state: bool = True  # observation.environment_state (see --env_state; the real arm: perceived only)
    compact: bool = True  # at the end, pack the one-file-per-episode commits into LeRobot's default file sizes


@dataclass
class RecordConfig:
    source: SourceConfig = field(default_factory=ExpertSourceConfig)
    dataset: DatasetConfig = field(default_factory=DatasetConfig)
    task: str = "pick_and_sort"
    level: int = 1  # 1..4
    episodes: int = 10
    seed: int = 0  # episode i is seeded seed + i
    backend: str = "sim"  # sim | real (rx200_learn.hardware.backend:RealArmBackend)
    # observation.environment_state: perceived (the object state the camera pipeline sees; the truth is kept under
    # truth.environment_state for analysis) | truth (the simulator's block poses: an ablation)
    env_state: str = "perceived"
    # sim: the camera as imperfect as the real L515 (rx200_learn.sim.camera_realism); every episode record says
    # which camera made it, and a dataset holds one kind only (resume and merge refuse the other)
    realism: bool = False
    obs_height: int = 180  # camera image (pixels); a 4:3 size such as 240x320 is centre-cropped from 16:9
    obs_width: int = 320
    episode_seconds: float | None = None  # time limit per episode (s); default the task's
    post_success_seconds: float = 1.0  # keep recording this long after the task is solved (the release, retreat)
    keep_failures: bool = False
    workers: int = 1  # local processes
    ray_address: str | None = None  # e.g. 127.0.0.1:6379 or "auto": shards run as Ray tasks
    port: str | None = None  # --backend=real: the arm's serial port (default $RX200_PORT or /dev/ttyDXL)
    robot_id: str | None = None  # --backend=real: the arm's calibration id (default $RX200_ROBOT_ID or rx200)
    resume: bool = False
    progress: bool = True


@dataclass(frozen=True)
class Plan:
    """Resolved paths and settings of a recording (checked before any work)."""

    root: Path
    failures_root: Path
    work: Path
    features: dict
    backend: BackendSpec
    version: str


@dataclass
class Job:
    """A contiguous run of (episode index, seed) recorded into ``root`` (and ``failures_root``)."""

    config: RecordConfig
    plan: Plan
    items: list[tuple[int, int]]
    root: Path
    failures_root: Path
    work: Path


# ------------------------------------------------------------------------------------------------- checks
def _crop_for(width: int, height: int) -> bool:
    """Whether the size needs a centre crop (not the camera's aspect); ConfigError when it cannot be made."""
    from rx200_learn.vision.camera import load_camera

    k = load_camera().intrinsics
    try:
        k.scaled(width, height)
        return False
    except ValueError:
        pass
    try:
        k.centre_cropped(width, height)
        return True
    except ValueError as exc:
        raise ConfigError(f"--obs_height={height} --obs_width={width}: {exc}") from None


def plan(cfg: RecordConfig) -> Plan:
    """Check every argument and resolve the paths; raise ConfigError (nothing is written)."""
    from rx200_learn.tasks.base import LEVELS
    from rx200_learn.tasks.registry import task_names

    if cfg.task not in task_names():
        raise ConfigError(f"unknown task {cfg.task!r}; expected one of {task_names()}")
    if isinstance(cfg.level, bool) or cfg.level not in LEVELS:
        raise ConfigError(f"--level must be one of {list(LEVELS)}, got {cfg.level!r}")
    if cfg.episodes < 1:
        raise ConfigError(f"--episodes must be >= 1, got {cfg.episodes}")
    if cfg.workers < 1:
        raise ConfigError(f"--workers must be >= 1, got {cfg.workers}")
    if cfg.backend not in BACKENDS:
        raise ConfigError(f"--backend must be one of {list(BACKENDS)}, got {cfg.backend!r}")
    if cfg.backend == "real" and cfg.keep_failures:
        raise ConfigError("--keep_failures=true needs --backend=sim (failures are re-simulated from their actions)")
    if cfg.backend == "real" and (cfg.workers > 1 or cfg.ray_address):
        raise ConfigError("there is one real arm: --backend=real records with --workers=1 and no --ray_address")
    if cfg.source.type == "keyboard" and (cfg.workers > 1 or cfg.ray_address):
        raise ConfigError("there is one keyboard: --source.type=keyboard records with --workers=1 and no "
                          "--ray_address")
    d = cfg.dataset
    if not isinstance(d.fps, int) or d.fps <= 0:
        raise ConfigError(f"--dataset.fps must be a positive integer (Hz), got {d.fps!r}")
    if d.vcodec not in VCODECS:
        raise ConfigError(f"--dataset.vcodec must be one of {list(VCODECS)}, got {d.vcodec!r}")
    if cfg.obs_width < 32 or cfg.obs_height < 16:  # smaller frames crash the AV1 encoder (SIGFPE)
        raise ConfigError(f"--obs_height x --obs_width must be at least 16x32 pixels, got "
                          f"{cfg.obs_height}x{cfg.obs_width}")
    if cfg.episode_seconds is not None and not cfg.episode_seconds > 0:
        raise ConfigError(f"--episode_seconds must be > 0, got {cfg.episode_seconds}")
    if not cfg.post_success_seconds >= 0:
        raise ConfigError(f"--post_success_seconds must be >= 0 (0 ends an episode at success), got "
                          f"{cfg.post_success_seconds}")
    try:
        check_env_state(cfg.env_state)
    except ConfigError as exc:
        raise ConfigError(f"--{exc}") from None
    if not isinstance(cfg.realism, bool):
        raise ConfigError(f"--realism must be true or false, got {cfg.realism!r}")
    if cfg.realism and cfg.backend == "real":
        raise ConfigError(REAL_REALISM)
    crop = _crop_for(cfg.obs_width, cfg.obs_height)
    _check_encoder(d.vcodec, d.preset)
    if d.encoder_threads is not None and (isinstance(d.encoder_threads, bool) or not isinstance(d.encoder_threads, int)
                                          or d.encoder_threads < 1):
        raise ConfigError(f"--dataset.encoder_threads must be a whole number >= 1 (or left out: the codec "
                          f"decides), got {d.encoder_threads!r}")
    if not d.root:
        raise ConfigError("--dataset.root=DIR is required (the dataset folder to create)")
    root = Path(d.root).expanduser().absolute()
    failures_root = Path(f"{root}-failures")
    work = Path(f"{root}.rx200-work")
    if root.exists() and not cfg.resume:
        raise ConfigError(f"--dataset.root={root} already exists; pass --resume=true to add to it, or choose "
                          f"another folder")
    if cfg.resume and root.exists() and not is_dataset(root):
        raise ConfigError(f"--resume=true: {root} exists but is not a LeRobot dataset (no meta/info.json)")
    if not cfg.resume and work.exists():
        raise ConfigError(f"{work} is left from an interrupted recording; pass --resume=true to continue it, or "
                          f"delete it")
    check_writable("--dataset.root", root)
    if cfg.backend == "real":
        _check_real_backend()
        if d.environment_state:
            _check_real_env_state(cfg)
    cfg.source.check(cfg.backend)
    cfg.source.check_env_state(cfg.env_state)
    if cfg.ray_address:
        try:
            import ray  # noqa: F401
        except ImportError:
            raise ConfigError("--ray_address needs Ray: pip install 'ray>=2.40'") from None
    env_state = cfg.env_state if cfg.backend == "sim" or d.environment_state else None  # real: perceive if recorded
    spec = BackendSpec(cfg.backend, cfg.task, cfg.level, cfg.obs_width, cfg.obs_height, d.fps, d.include_depth,
                       crop, cfg.episode_seconds, cfg.port, cfg.robot_id, env_state, cfg.realism)
    sim_state = cfg.backend == "sim" and d.environment_state
    features = dataset_features(cfg.obs_height, cfg.obs_width, _env_state_names(cfg, cfg.env_state) if
                                d.environment_state else None, _env_state_names(cfg, "truth") if sim_state and
                                cfg.env_state == "perceived" else None, d.include_depth)
    if cfg.resume and is_dataset(root):
        check_dataset(root)  # a damaged dataset is refused before anything is recorded into it
        _check_compatible(root, features, d.fps)
    if cfg.resume:
        _check_same_camera(cfg.realism, [root, failures_root, *_shard_dirs(work / "shards")])
    return Plan(root, failures_root, work, features, spec, importlib.metadata.version("rx200-learn"))


def _check_real_backend() -> None:
    from rx200_learn.data.backend import REAL_BACKEND

    try:
        import rx200_learn.hardware.backend  # noqa: F401
    except ImportError as exc:
        raise ConfigError(f"--backend=real needs {REAL_BACKEND} (the real-arm work), which cannot be imported "
                          f"here: {exc}. Use --backend=sim, or install the hardware extras.") from exc


def _check_real_env_state(cfg: RecordConfig) -> None:
    """The real arm records the perceived state only, and only of tasks whose goal needs no clicks."""
    from rx200_learn.envs.rx200_env import resolve_task

    if cfg.env_state != "perceived":
        raise ConfigError(f"--backend=real --env_state={cfg.env_state}: the real arm has no simulator truth; record "
                          f"--env_state=perceived (the camera's object state) or --dataset.environment_state=false")
    if hasattr(resolve_task(cfg.task, cfg.level), "observed_goal_vector"):
        raise ConfigError(f"--backend=real --task={cfg.task}: environment_state's goal comes from clicks on the "
                          f"camera image, which rx200-record does not take; record with "
                          f"--dataset.environment_state=false (or give RealArmBackend goal={{'p1': .., 'p2': ..}})")


# The recorder's preset where it is not LeRobot's: x264's default (medium) costs 2.7 ms of CPU per 320x240 frame
# and veryfast 1.5, for a file 4 % larger with the same error at LeRobot's crf 30 (benchmarks/results/record).
DEFAULT_PRESETS = {"h264": "veryfast"}


def encoder_preset(vcodec: str, preset: str | int | None) -> str | int | None:
    """The preset a recording with ``--dataset.vcodec``/``--dataset.preset`` encodes with (digits as an int)."""
    preset = DEFAULT_PRESETS.get(vcodec) if preset is None else preset
    return int(preset) if isinstance(preset, str) and preset.isdigit() else preset


def _check_encoder(vcodec: str, preset) -> None:
    from lerobot.configs import RGBEncoderConfig

    kw = {} if preset is None else {"preset": int(preset) if str(preset).isdigit() else preset}
    try:
        RGBEncoderConfig(vcodec=vcodec, **kw)
    except (ValueError, TypeError) as exc:
        raise ConfigError(f"--dataset.vcodec={vcodec} --dataset.preset={preset}: {exc}") from None


def _env_state_names(cfg: RecordConfig, env_state: str) -> list[str]:
    """environment_state names of the sim env rx200-record builds (its default max_blocks and tool features)."""
    from rx200_learn.envs.rx200_env import MAX_BLOCKS, goal_size, resolve_task
    from rx200_learn.envs.state_layout import default_tool_state, environment_state_names

    goal = goal_size(resolve_task(cfg.task, cfg.level))
    return environment_state_names(MAX_BLOCKS, goal, env_state, default_tool_state(env_state, None, goal))


def _check_compatible(root: Path, features: dict, fps: int) -> None:
    from rx200_learn.envs.state_layout import env_state_of_names

    info = read_info(root)
    if info.get("fps") != fps:
        raise ConfigError(f"--resume=true: {root} was recorded at {info.get('fps')} fps, not {fps}")
    if ENV_STATE_KEY in info["features"] and ENV_STATE_KEY in features:
        theirs = env_state_of_names(info["features"][ENV_STATE_KEY].get("names"))
        ours = env_state_of_names(features[ENV_STATE_KEY]["names"])
        if theirs != ours:
            raise ConfigError(f"--resume=true: {root} holds the {theirs} object state in {ENV_STATE_KEY}; this "
                              f"recording would add the {ours} one. Resume with --env_state={theirs}, or record "
                              f"into another folder")
    theirs = {k: tuple(v["shape"]) for k, v in info["features"].items() if k in features}
    ours = {k: tuple(v["shape"]) for k, v in features.items()}
    if theirs != ours:
        raise ConfigError(f"--resume=true: {root} has features {theirs}; this recording would write {ours} "
                          f"(same task, image size, depth and environment_state needed)")


def _shard_dirs(shards: Path) -> list[Path]:
    return sorted(d for d in shards.iterdir() if d.is_dir()) if shards.is_dir() else []


def _check_same_camera(realism: bool, roots: list[Path]) -> None:
    """ConfigError when a dataset (or a shard an interrupted run left) under ``roots`` holds episodes recorded with
    the other camera (their records' ``realism``; records without it: the ideal camera)."""
    for root in roots:
        recs = read_records(root) + read_records(root, "meta/rx200_dropped.jsonl")
        if any(bool(r.get("realism", False)) != realism for r in recs):
            theirs = "with --realism=true (the L515-like imperfect camera)" if not realism else \
                "with the ideal camera (--realism=false)"
            raise ConfigError(f"--resume=true: {root} was recorded {theirs}; resume with "
                              f"--realism={str(not realism).lower()}, or record into another folder")


# ---------------------------------------------------------------------------------------------------- jobs
def _record_of(outcome, cfg: RecordConfig, plan_: Plan, source_name: str, index: int) -> dict:
    return {"seed": outcome.seed, "index": index, "task": cfg.task, "level": cfg.level,
            "success": outcome.success, "score": outcome.score, "source": source_name, "backend": cfg.backend,
            "package_version": plan_.version, "frames": outcome.frames, "sim_seconds": round(outcome.sim_seconds, 4),
            "wall_seconds": round(outcome.wall_seconds, 4), "reason": outcome.reason,
            "instruction": outcome.instruction}


def _store(root: Path, work: Path, cfg: RecordConfig, plan_: Plan, suffix: str = "") -> EpisodeStore:
    preset = encoder_preset(cfg.dataset.vcodec, cfg.dataset.preset)
    return EpisodeStore(root, cfg.dataset.repo_id + suffix, plan_.features, cfg.dataset.fps, work,
                        ROBOT_TYPE, cfg.dataset.vcodec, preset=preset, encoder_threads=cfg.dataset.encoder_threads,
                        pack_every=COMPACT_EVERY if cfg.dataset.compact else None)


def done_seeds(root: Path, failures_root: Path, task: str, level: int) -> set[int]:
    """Seeds of this task and level already recorded (kept, dropped or in the failures dataset)."""
    recs = read_records(root) + read_records(root, "meta/rx200_dropped.jsonl") + read_records(failures_root)
    return {int(r["seed"]) for r in recs if r.get("task") == task and r.get("level") == level}


def run_job(job: Job, queue=None, clock=None) -> list[dict]:
    """Record a job's episodes (skipping seeds it already has); returns one record per episode attempted. Runs in
    the calling process, a worker process or a Ray task; ``queue.put(record)`` after each episode if given.
    ``clock``: the real arm's (``make_backend``). On Ctrl-C, SIGTERM or SIGHUP the episode in progress is dropped,
    the arm rests (its safe stop) and the stores close; further stop signals are noted, not raised, meanwhile."""
    quiet()
    cfg, p = job.config, job.plan
    lock = _lock(job.work)
    cache = _datasets_cache(job.work / "hf-datasets-cache")  # metadata loads of staging copies stay in work/
    source = cfg.source.build()
    source.task, source.level = cfg.task, cfg.level
    made = make_backend(p.backend, clock)
    realism = _uses_realism(made)
    backend = source.wrap(made)
    store = _store(job.root, job.work, cfg, p)
    failures = _store(job.failures_root, job.work, cfg, p, "-failures") if cfg.keep_failures else None
    sim = cfg.backend == "sim"
    post_success = round(cfg.post_success_seconds * cfg.dataset.fps)  # frames kept after the task is solved
    have = done_seeds(job.root, job.failures_root, cfg.task, cfg.level)
    out: list[dict] = []
    try:
        for index, seed0 in job.items:
            seed = source.seed_for(index, seed0)
            if seed in have:
                continue
            outcome = run_episode(backend, lambda s=seed, i=index: source.policy(backend, s, i), seed,
                                  cfg.dataset.fps, p.features, store.add_frame, source.settle_steps, post_success)
            rec = {**_record_of(outcome, cfg, p, source.name, index), "realism": realism, **source.episode_info()}
            t = time.perf_counter()
            if outcome.success or not sim:
                rec = store.commit(rec)
                rec["kept"] = "dataset"
            else:
                store.discard()
                if failures is not None:
                    again = run_episode(backend, lambda a=outcome.actions: ReplayPolicy(a), seed, cfg.dataset.fps,
                                        p.features, failures.add_frame, settle_steps=0, post_success_steps=post_success)
                    rec = failures.commit({**rec, "replayed_success": again.success})
                    rec["kept"] = "failures"
                else:
                    store.note_dropped(rec)
                    rec = {**rec, "kept": "dropped"}
            rec["timing"] = {**outcome.timing, "commit_s": time.perf_counter() - t}
            have.add(seed)
            out.append(rec)
            if queue is not None:
                queue.put(rec)
    finally:  # on a stop too: the arm rests first, the episode in progress is dropped, the committed ones stay
        with shielded("rx200-record"):
            _close_all(backend.close, store.close, failures.close if failures is not None else None, source.close,
                       cache.close, lock.close)
    return out


def _uses_realism(backend) -> bool:
    """Whether the backend's camera is the sim's realism profile (the real arm: False, its camera is real)."""
    world = getattr(getattr(backend, "unwrapped", backend), "world", None)
    return bool(world is not None and world.config.realism)


def _close_all(*closers) -> None:
    """Call each closer in order (None skipped), every one even if an earlier one raised; the first error is
    raised at the end."""
    error = None
    for close in closers:
        if close is None:
            continue
        try:
            close()
        except Exception as exc:  # noqa: BLE001 - raised below, once the rest are closed
            error = error or exc
    if error is not None:
        raise error


@contextlib.contextmanager
def _cache_dir(path: Path):
    import datasets

    saved = datasets.config.HF_DATASETS_CACHE
    datasets.config.HF_DATASETS_CACHE = path
    try:
        yield
    finally:
        datasets.config.HF_DATASETS_CACHE = saved


def _datasets_cache(path: Path):
    """Point the datasets library's cache at ``path`` until ``.close()`` (each resumed staging copy would leave
    an Arrow cache in ~/.cache otherwise)."""
    stack = contextlib.ExitStack()
    stack.enter_context(_cache_dir(path))
    return stack


def quiet() -> None:
    """Headless and offline defaults; silence the AV1 encoder's banner and the datasets progress bars. Mesa's
    software renderer draws on the calling thread (``LP_NUM_THREADS=0`` unless set): its rasterizer threads cost
    more CPU than they save at these image sizes (benchmarks/results/record/README.md) and give the same pixels."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    os.environ.setdefault("LP_NUM_THREADS", "0")
    os.environ.setdefault("HF_HUB_OFFLINE", "1")
    os.environ.setdefault("SVT_LOG", "1")
    os.environ.setdefault("HF_DATASETS_DISABLE_PROGRESS_BARS", "1")  # LeRobot re-enables them after each load
    warnings.filterwarnings("ignore", message="Cannot enable progress bars")
    import datasets

    datasets.disable_progress_bars()


def _lock(work: Path):
    """An exclusive lock on ``work`` (held while the returned file is open)."""
    work.mkdir(parents=True, exist_ok=True)
    f = open(work / "lock", "w")
    try:
        fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        f.close()
        raise ConfigError(f"{work} is in use by another rx200-record; wait for it or stop it") from None
    f.write(str(os.getpid()))
    f.flush()
    return f


def _chunks(items: list, n: int) -> list[list]:
    size = math.ceil(len(items) / n)
    return [items[i:i + size] for i in range(0, len(items), size)]


# -------------------------------------------------------------------------------------------------- record
def record(cfg: RecordConfig, clock=None) -> dict:
    """Record ``cfg.episodes`` episodes; returns a summary (paths, counts, success rate, throughput, records).
    Raises ConfigError before any work when an argument is wrong. ``clock``: the real arm's (``make_backend``)."""
    quiet()
    p = plan(cfg)
    t0 = time.perf_counter()
    shards = p.work / "shards"
    main_lock = None
    records: list[dict] = []
    interrupted = False
    previous = install(raise_interrupt)  # SIGTERM, SIGHUP: as Ctrl-C
    bar = Progress(cfg.episodes, cfg.progress)
    cache = _datasets_cache(p.work / "hf-datasets-cache")
    try:
        main_lock = _lock(p.work / "main")
        for stale in [*p.work.glob("parts-*"), *p.work.glob("packed-*")]:  # copies of a merge or packing cut short
            shutil.rmtree(stale, ignore_errors=True)
        _merge_shards(cfg, p, shards)  # what an interrupted parallel run left
        have = done_seeds(p.root, p.failures_root, cfg.task, cfg.level)
        bar.skip(len(have & {cfg.seed + i for i in range(cfg.episodes)}))
        items = [(i, cfg.seed + i) for i in range(cfg.episodes) if cfg.seed + i not in have]
        if not items:
            pass
        elif cfg.workers == 1 and not cfg.ray_address:  # records fill as episodes end: Ctrl-C keeps the count
            run_job(Job(cfg, p, items, p.root, p.failures_root, p.work / "direct"), _Callback(bar, records), clock)
        else:
            jobs = [Job(cfg, p, chunk, shards / f"{chunk[0][1]:08d}", shards / f"{chunk[0][1]:08d}-failures",
                        shards / f"{chunk[0][1]:08d}.work") for chunk in _chunks(items, cfg.workers * 2)]
            runner = _run_ray if cfg.ray_address else _run_pool
            try:
                runner(cfg, jobs, bar, records)
            finally:
                _merge_shards(cfg, p, shards)
    except KeyboardInterrupt:
        interrupted = True
    except RX200Error:  # e.g. the arm did not answer: drop the work folder unless shards wait there for a resume
        if not shards.exists():
            shutil.rmtree(p.work, ignore_errors=True)
        raise
    finally:
        restore(previous)
        bar.close()
        if main_lock is not None:
            main_lock.close()
    try:
        if not interrupted and cfg.dataset.compact and records:
            compact(p.root, cfg.dataset.repo_id, p.work)
            if cfg.keep_failures:
                compact(p.failures_root, cfg.dataset.repo_id + "-failures", p.work)
    finally:
        cache.close()
    if not interrupted:
        shutil.rmtree(p.work, ignore_errors=True)
    summary = summarise(cfg, p, records, time.perf_counter() - t0, interrupted)
    _note_run(cfg, p, summary)
    return summary


class _Callback:
    """A queue-like sink that updates the progress bar in-process and collects the records."""

    def __init__(self, bar: Progress, records: list[dict]):
        self.bar, self.records = bar, records

    def put(self, rec: dict) -> None:
        self.bar.update(rec)
        self.records.append(rec)


def _merge_shards(cfg: RecordConfig, p: Plan, shards: Path) -> None:
    if not shards.is_dir():
        return
    parts = sorted(d for d in shards.iterdir() if d.is_dir() and d.name.isdigit())
    merge_into(p.root, cfg.dataset.repo_id, parts, p.work)
    fparts = sorted(d for d in shards.iterdir() if d.is_dir() and d.name.endswith("-failures"))
    if fparts:
        merge_into(p.failures_root, cfg.dataset.repo_id + "-failures", fparts, p.work)
    shutil.rmtree(shards, ignore_errors=True)


def _run_pool(cfg: RecordConfig, jobs: list[Job], bar: Progress, records: list[dict]) -> None:
    """Run the jobs in worker processes; ``records`` fills as episodes end (in the order they end)."""
    ctx = mp.get_context(_start_method())
    sink = _Callback(bar, records)
    with ctx.Manager() as manager:
        queue = manager.Queue()
        pool = ProcessPoolExecutor(cfg.workers, mp_context=ctx, initializer=share_cpu, initargs=(cfg.workers,))
        try:
            futures = [pool.submit(run_job, job, queue) for job in jobs]
            pending = set(futures)
            while pending:
                _, pending = wait(pending, timeout=0.5)
                while not queue.empty():
                    sink.put(queue.get())
            for f in futures:
                f.result()  # a worker's exception, raised here
            while not queue.empty():
                sink.put(queue.get())
            records.sort(key=lambda r: r["index"])
        except BaseException:
            stop_workers(pool)  # shards are crash-safe: every committed episode stays
            raise
        pool.shutdown(wait=True)


def _start_method() -> str:
    """How worker processes start: ``fork`` from this process, which has imported LeRobot and the expert already
    (a spawned worker spends ~5 s of CPU importing them again), unless forking is unsafe here: a GL display was
    opened in this process (a forked child would share the driver's state) or other threads run. Then ``spawn``."""
    egl = sys.modules.get("mujoco.egl")
    gl_used = (egl is not None and getattr(egl, "EGL_DISPLAY", None) is not None) or any(
        f"mujoco.{gl}" in sys.modules for gl in ("osmesa", "glfw"))
    if gl_used or threading.active_count() > 1 or "fork" not in mp.get_all_start_methods():
        return "spawn"
    return "fork"


def _run_ray(cfg: RecordConfig, jobs: list[Job], bar: Progress, records: list[dict]) -> None:
    """Run the jobs as Ray tasks; ``records`` fills as each task ends (a task cut short reports none)."""
    import ray

    env = {"MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl"), "LP_NUM_THREADS": os.environ.get("LP_NUM_THREADS", "0"),
           "HF_HUB_OFFLINE": "1"}
    ray.init(address=cfg.ray_address, runtime_env={"env_vars": env}, log_to_driver=False,
             ignore_reinit_error=True)
    try:
        task = ray.remote(num_cpus=1)(run_job)
        refs = [task.remote(job) for job in jobs]
        try:
            while refs:
                ready, refs = ray.wait(refs, num_returns=1)
                for rec in ray.get(ready[0]):
                    records.append(rec)
                    bar.update(rec)
        except BaseException:
            for r in refs:
                ray.cancel(r, force=True)
            raise
        records.sort(key=lambda r: r["index"])
    finally:
        ray.shutdown()


def _note_run(cfg: RecordConfig, p: Plan, summary: dict) -> None:
    """Add this run (configuration, command, counts) to the dataset's meta/rx200_recording.json."""
    for root, records in ((p.root, "kept"), (p.failures_root, "to_failures")):
        if not is_dataset(root):
            continue
        path = root / RECORDING_FILE
        runs = json.loads(path.read_text())["runs"] if path.is_file() else []
        runs.append({"package_version": p.version, "command": " ".join(sys.argv), "source": cfg.source.type,
                     "config": _jsonable(asdict(cfg)), "added": summary[records],
                     "interrupted": summary["interrupted"], "finished_at": time.strftime("%Y-%m-%dT%H:%M:%S%z")})
        replace_whole(path, lambda tmp, runs=runs: tmp.write_text(json.dumps({"runs": runs}, indent=2)))


def _jsonable(x):
    return json.loads(json.dumps(x, default=str))


def summarise(cfg: RecordConfig, p: Plan, records: list[dict], seconds: float, interrupted: bool) -> dict:
    kept = [r for r in records if r.get("kept") == "dataset"]
    frames = sum(r["frames"] for r in records)
    sim_s = sum(r["sim_seconds"] for r in records)
    total = len(read_records(p.root))
    return {
        "root": str(p.root), "repo_id": cfg.dataset.repo_id,
        "failures_root": str(p.failures_root) if cfg.keep_failures else None,
        "episodes_in_dataset": total, "attempted": len(records), "kept": len(kept),
        "successes": sum(bool(r["success"]) for r in records),
        "dropped": sum(r.get("kept") == "dropped" for r in records),
        "to_failures": sum(r.get("kept") == "failures" for r in records),
        "interrupted": interrupted, "wall_seconds": seconds,
        "episodes_per_minute": 60 * len(records) / seconds if seconds > 0 else 0.0,
        "frames_per_second": frames / seconds if seconds > 0 else 0.0,
        "sim_seconds_per_wall_second": sim_s / seconds if seconds > 0 else 0.0,
        "records": records,
    }


def summary_line(s: dict) -> str:
    """The one-line report rx200-record prints."""
    return (f"{s['episodes_in_dataset']} episodes in {s['root']} ({s['kept']} new of {s['attempted']} attempted, "
            f"{s['successes']} successful; {s['dropped']} failures dropped, {s['to_failures']} to the failures "
            f"dataset) in {s['wall_seconds']:.1f} s: {s['episodes_per_minute']:.1f} episodes/min, "
            f"{s['frames_per_second']:.0f} frames/s, {s['sim_seconds_per_wall_second']:.1f} sim s per wall s")


def record_expert(root: str | Path, task: str = "pick_and_sort", level: int = 1, episodes: int = 3, seed: int = 0,
                  repo_id: str = "local/rx200_expert", obs_height: int = 180, obs_width: int = 320,
                  workers: int = 1, resume: bool = False, progress: bool = True) -> dict:
    """Record ``episodes`` scripted-expert episodes of ``task`` in sim into ``root`` (seeds seed..); returns the
    summary of ``record`` (root, episodes_in_dataset, successes, throughput, per-episode records)."""
    return record(RecordConfig(task=task, level=level, episodes=episodes, seed=seed, obs_height=obs_height,
                               obs_width=obs_width, workers=workers, resume=resume, progress=progress,
                               dataset=DatasetConfig(repo_id=repo_id, root=str(root))))
