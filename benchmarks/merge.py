"""Merge benchmark -> JSON: what appending recorded shards to a dataset costs (wall and CPU seconds).

    MUJOCO_GL=egl python benchmarks/merge.py --output=outputs/benchmarks/merge.json

It records (once, into ``--cache``) a base dataset of ``--base_episodes`` click_to_grab expert episodes and
``--shards`` shards of ``--shard_episodes`` each, as ``rx200-record --workers=N`` leaves them before its merge
(96x128 images, LeRobot's default AV1); ``--base=PATH`` appends to a copy of an existing dataset instead (e.g. a
700-episode recording: the cost grows with the size of the dataset's last files). Then, on fresh copies (the
copying is not timed):

- ``merge_into``: what rx200-record runs: the shards joined first, then appended to the base once;
- ``aggregate_all``: LeRobot's ``aggregate_datasets`` of the base and every shard in one call (which appends each
  source to the destination's last file by rewriting that file: the way merges ran before the join);
- ``compact``: the packing rx200-record runs after a recording, on the merged dataset.

Also checked: the merged dataset's video packets are the sources' byte for byte (no re-encoding), and its frame
count is the sum of the sources'.
"""

from __future__ import annotations

import json
import os
import platform
import resource
import shutil
import time
from dataclasses import dataclass
from pathlib import Path

from _results import write_result

from rx200_learn.data.record import DatasetConfig, RecordConfig, quiet, record
from rx200_learn.errors import fail, parse_config

PROG = "benchmarks/merge.py"
REPO_ID = "local/merge_bench"


@dataclass
class MergeBenchConfig:
    """Merge benchmark -> JSON: appending recorded shards to a dataset (wall and CPU seconds)."""

    output: str = "outputs/benchmarks/merge.json"  # the result's JSON file
    cache: str = "outputs/benchmarks/merge_cache"  # the recorded base and shards (reused when present)
    base: str | None = None  # an existing click_to_grab 96x128 dataset to append to instead of a recorded base
    base_episodes: int = 40  # episodes already in the dataset
    shards: int = 4  # shards to append (rx200-record --workers=N leaves N)
    shard_episodes: int = 10  # episodes per shard
    repeats: int = 2  # timed runs of each way (the median is reported)


def _cpu() -> float:
    s, c = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return s.ru_utime + s.ru_stime + c.ru_utime + c.ru_stime


def _record(root: Path, episodes: int, seed: int) -> Path:
    if (root / "meta" / "info.json").is_file():
        return root
    shutil.rmtree(root, ignore_errors=True)
    record(RecordConfig(task="click_to_grab", level=1, episodes=episodes, seed=seed, obs_height=96, obs_width=128,
                        workers=1, progress=False, dataset=DatasetConfig(repo_id=REPO_ID, root=str(root))))
    return root


def _frames(root: Path) -> int:
    return int(json.loads((root / "meta" / "info.json").read_text())["total_frames"])


def _packets(root: Path) -> list[bytes]:
    """Every video packet's bytes, in order over the dataset's files."""
    import av

    out = []
    for path in sorted((root / "videos").rglob("*.mp4")):
        with av.open(str(path)) as f:
            out += [bytes(p) for p in f.demux(f.streams.video[0]) if p.size]
    return out


def _timed(fn) -> tuple[float, float]:
    w0, c0 = time.perf_counter(), _cpu()
    fn()
    return time.perf_counter() - w0, _cpu() - c0


def _median(xs: list[float]) -> float:
    import numpy as np

    return round(float(np.median(xs)), 2)


def main(argv=None) -> int:
    args = parse_config(PROG, MergeBenchConfig, argv)
    if min(args.base_episodes, args.shards, args.shard_episodes, args.repeats) < 1:
        return fail(PROG, "--base_episodes, --shards, --shard_episodes and --repeats must be >= 1")
    quiet()
    import lerobot
    from lerobot.datasets.aggregate import aggregate_datasets

    from rx200_learn.data.files import quiet_writers
    from rx200_learn.data.merge import compact, merge_into

    cache = Path(args.cache)
    if args.base is not None and not (Path(args.base) / "meta" / "info.json").is_file():
        return fail(PROG, f"--base={args.base}: not a LeRobot dataset (no meta/info.json)")
    base = Path(args.base) if args.base is not None else _record(cache / "base", args.base_episodes, 0)
    shards = [_record(cache / f"shard{i}", args.shard_episodes, 1000 + 100 * i) for i in range(args.shards)]
    sources = [base, *shards]
    names = ["base", *(s.name for s in shards)]
    want_frames = sum(_frames(s) for s in sources)
    want_packets = [p for s in sources for p in _packets(s)]
    runs: dict[str, list[tuple[float, float]]] = {"merge_into": [], "aggregate_all": [], "compact": []}
    intact = True
    load0 = os.getloadavg()
    tmp = cache / "runs"
    for _ in range(args.repeats):
        shutil.rmtree(tmp, ignore_errors=True)
        for s, name in zip(sources, names, strict=True):
            shutil.copytree(s, tmp / name)
        root, parts = tmp / "base", [tmp / s.name for s in shards]
        runs["merge_into"].append(_timed(lambda root=root, parts=parts: merge_into(root, REPO_ID, parts,
                                                                                tmp / "work")))
        intact &= _frames(root) == want_frames and _packets(root) == want_packets
        runs["compact"].append(_timed(lambda root=root: compact(root, REPO_ID, tmp / "work")))
        intact &= _frames(root) == want_frames and _packets(root) == want_packets
        shutil.rmtree(tmp, ignore_errors=True)
        for s, name in zip(sources, names, strict=True):
            shutil.copytree(s, tmp / name)
        copies = [tmp / name for name in names]

        def aggregate_all(copies=copies):
            with quiet_writers():
                aggregate_datasets(repo_ids=[REPO_ID] * len(copies), aggr_repo_id=REPO_ID, roots=copies,
                                   aggr_root=tmp / "aggregated")

        runs["aggregate_all"].append(_timed(aggregate_all))
        intact &= _frames(tmp / "aggregated") == want_frames
    shutil.rmtree(tmp, ignore_errors=True)
    added = args.shards * args.shard_episodes
    result = {
        "benchmark": PROG,
        "base": str(base), "base_episodes": int(json.loads((base / "meta" / "info.json").read_text())
                                                ["total_episodes"]),
        "shards": args.shards, "shard_episodes": args.shard_episodes,
        "frames": want_frames, "repeats": args.repeats,
        "merge_into_wall_s": _median([w for w, _ in runs["merge_into"]]),
        "merge_into_cpu_s": _median([c for _, c in runs["merge_into"]]),
        "aggregate_all_wall_s": _median([w for w, _ in runs["aggregate_all"]]),
        "aggregate_all_cpu_s": _median([c for _, c in runs["aggregate_all"]]),
        "compact_wall_s": _median([w for w, _ in runs["compact"]]),
        "compact_cpu_s": _median([c for _, c in runs["compact"]]),
        "merge_into_wall_ms_per_added_episode": round(1000 * _median([w for w, _ in runs["merge_into"]]) / added, 1),
        "videos_not_reencoded_and_frames_kept": bool(intact),
        "runs_wall_cpu_s": {k: [[round(w, 2), round(c, 2)] for w, c in v] for k, v in runs.items()},
        "machine": {"cpus": os.cpu_count(), "platform": platform.platform(), "lerobot": lerobot.__version__,
                    "load_average_before": [round(x, 2) for x in load0],
                    "load_average_after": [round(x, 2) for x in os.getloadavg()]},
    }
    write_result(result, args.output)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
