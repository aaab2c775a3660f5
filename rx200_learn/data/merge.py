"""Merging recorded shards into one dataset with LeRobot's ``aggregate_datasets``, rx200 records included."""

from __future__ import annotations

import shutil
import uuid
from pathlib import Path

from rx200_learn.data.files import (
    DROPPED_FILE,
    RECORDS_FILE,
    append_lines,
    is_dataset,
    quiet_writers,
    read_records,
    replace_whole,
    swap_in,
)


def _key(r: dict) -> tuple:
    return r.get("task"), r.get("level"), r["seed"]


def _unique_by_seed(records: list[dict]) -> list[dict]:
    seen, out = set(), []
    for r in records:
        if _key(r) not in seen:
            seen.add(_key(r))
            out.append(r)
    return out


def fix_episode_file_indices(root: Path) -> None:
    """Make every row's ``meta/episodes/chunk_index`` / ``file_index`` name the file it is in. LeRobot 0.6.1's
    aggregate_datasets copies the sources' values, so a later resume or aggregate looks for files that do not
    exist; call it on a freshly aggregated dataset (its files are new, not shared with a committed version)."""
    import pandas as pd

    for path in sorted((Path(root) / "meta" / "episodes").glob("chunk-*/file-*.parquet")):
        chunk, file = int(path.parent.name.split("-")[1]), int(path.stem.split("-")[1])
        df = pd.read_parquet(path)
        if (df["meta/episodes/chunk_index"] == chunk).all() and (df["meta/episodes/file_index"] == file).all():
            continue
        df["meta/episodes/chunk_index"], df["meta/episodes/file_index"] = chunk, file
        df.to_parquet(path, index=False)


def file_count(root: Path) -> int:
    """Data parquet files of a dataset (one per committed episode until compacted)."""
    return len(list((Path(root) / "data").glob("*/*.parquet")))


def float_episode_stats(root: Path) -> int:
    """Store every per-episode stats column of ``root`` as floats (rewrites the meta/episodes files that hold
    booleans; returns how many; each file is replaced whole, so a stop mid-write leaves the old one). LeRobot keeps
    the stats of a boolean feature (next.done) as booleans for a one-frame episode and as floats otherwise, and
    aggregate_datasets cannot put both in one column, so a merge with a one-frame episode (e.g. a DAgger takeover
    that ended at once) failed."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    fixed = 0
    for path in sorted((Path(root) / "meta" / "episodes").glob("*/*.parquet")):
        table = pq.read_table(path)
        bools = [i for i, f in enumerate(table.schema) if f.name.startswith("stats/")
                 and pa.types.is_list(f.type) and pa.types.is_boolean(f.type.value_type)]
        if not bools:
            continue
        for i in bools:
            table = table.set_column(i, table.schema[i].name, table.column(i).cast(pa.list_(pa.float64())))
        replace_whole(path, lambda tmp, table=table: pq.write_table(table, tmp))
        fixed += 1
    return fixed


def compact(root: Path, repo_id: str, work: Path) -> None:
    """Rewrite a dataset with its episodes packed into LeRobot's default file sizes (aggregate_datasets of the
    dataset alone), swapped in like a commit."""
    root, work = Path(root), Path(work)
    if file_count(root) <= 1:
        return
    from lerobot.datasets.aggregate import aggregate_datasets

    work.mkdir(parents=True, exist_ok=True)
    packed = work / f"packed-{uuid.uuid4().hex[:8]}"
    float_episode_stats(root)
    try:
        with quiet_writers():
            aggregate_datasets(repo_ids=[repo_id], aggr_repo_id=repo_id, roots=[root], aggr_root=packed)
        fix_episode_file_indices(packed)
    except BaseException:  # e.g. a full disk: no half-written copy left behind
        shutil.rmtree(packed, ignore_errors=True)
        raise
    for name in (RECORDS_FILE, DROPPED_FILE, "meta/rx200_recording.json", "README.md"):
        if (root / name).is_file():
            shutil.copy2(root / name, packed / name)
    swap_in(root, work, packed)


def check_same_env_state(sources: list[Path]) -> None:
    """ConfigError when the datasets hold different kinds of environment_state (perceived / truth): a policy trained
    on the merge would see two meanings of one input."""
    import json

    from rx200_learn.envs.state_layout import env_state_of_names
    from rx200_learn.errors import ConfigError

    kinds = {}
    for src in sources:
        feature = json.loads((Path(src) / "meta" / "info.json").read_text())["features"].get(
            "observation.environment_state")
        if feature is not None:
            kinds[str(src)] = env_state_of_names(feature.get("names"))
    if len(set(kinds.values())) > 1:
        listed = ", ".join(f"{k} ({v})" for k, v in kinds.items())
        raise ConfigError(f"cannot merge datasets whose environment_state differs: {listed}. Record them with the "
                          f"same --env_state (perceived or truth)")


def check_same_camera(sources: list[Path]) -> None:
    """ConfigError when some datasets were recorded with --realism=true (the L515-like imperfect camera) and some
    with the ideal one (their episode records' ``realism``; records without it: the ideal camera)."""
    from rx200_learn.errors import ConfigError

    kinds = {str(src): any(bool(r.get("realism", False)) for r in read_records(src)) for src in sources}
    if len(set(kinds.values())) > 1:
        listed = ", ".join(f"{k} ({'realism' if v else 'ideal camera'})" for k, v in kinds.items())
        raise ConfigError(f"cannot merge datasets recorded with and without the realism camera: {listed}. Record "
                          f"them with the same --realism")


def _aggregate(root: Path, full: list[Path], repo_id: str, work: Path, merged: Path) -> None:
    """``root`` (if a dataset) and then the parts ``full`` aggregated into the new folder ``merged``; on failure
    (a full disk) nothing is left behind in ``work``."""
    from lerobot.datasets.aggregate import aggregate_datasets

    sources = ([root] if is_dataset(root) else []) + full
    for src in sources:
        float_episode_stats(src)
    joined = None
    try:
        if is_dataset(root) and len(full) > 1:
            # LeRobot appends each source to the destination's last file by rewriting that file (the video
            # remuxed, the parquet read and written again): the parts are joined first, so the dataset's own
            # large files are rewritten once, not once per part
            joined = work / f"parts-{uuid.uuid4().hex[:8]}"
            with quiet_writers():
                aggregate_datasets(repo_ids=[repo_id] * len(full), aggr_repo_id=repo_id, roots=full, aggr_root=joined)
            fix_episode_file_indices(joined)
            float_episode_stats(joined)
        roots = [root, joined] if joined is not None else sources
        with quiet_writers():
            aggregate_datasets(repo_ids=[repo_id] * len(roots), aggr_repo_id=repo_id, roots=roots, aggr_root=merged)
        fix_episode_file_indices(merged)
    except BaseException:
        shutil.rmtree(merged, ignore_errors=True)
        raise
    finally:
        if joined is not None:
            shutil.rmtree(joined, ignore_errors=True)


def merge_into(root: Path, repo_id: str, parts: list[Path], work: Path, dropped: list[dict] | None = None) -> int:
    """Append the datasets ``parts`` (in the order given) to the dataset at ``root`` (created when absent) and
    delete them; episode records are renumbered in the merged order, dropped-episode records joined. Returns
    the number of episodes added."""
    root, work = Path(root), Path(work)
    parts = [Path(p) for p in parts]
    have = {_key(r) for r in read_records(root)}
    full = [p for p in parts if is_dataset(p) and not {_key(r) for r in read_records(p)} <= have]  # not merged yet
    dropped_all = _unique_by_seed(read_records(root, DROPPED_FILE)
                                  + [r for p in parts for r in read_records(p, DROPPED_FILE)] + list(dropped or []))
    added = sum(len(read_records(p)) for p in full)
    if not full and not is_dataset(root):
        return 0
    sources = ([root] if is_dataset(root) else []) + full
    check_same_env_state(sources)
    check_same_camera(sources)
    work.mkdir(parents=True, exist_ok=True)
    merged = work / f"merged-{uuid.uuid4().hex[:8]}"
    if len(sources) == 1 and sources[0] != root:
        shutil.move(str(sources[0]), str(merged))
    else:
        if full:
            _aggregate(root, full, repo_id, work, merged)
        else:  # only dropped records to add
            from rx200_learn.data.files import link_tree

            link_tree(root, merged)
        records = []
        for src in sources:
            records += read_records(src)
        for i, r in enumerate(records):
            r["episode_index"] = i
        (merged / RECORDS_FILE).unlink(missing_ok=True)
        append_lines(merged / RECORDS_FILE, records)
        for name in ("meta/rx200_recording.json", "README.md"):
            if (sources[0] / name).is_file() and not (merged / name).exists():
                shutil.copy2(sources[0] / name, merged / name)
    (merged / DROPPED_FILE).unlink(missing_ok=True)
    if dropped_all:
        append_lines(merged / DROPPED_FILE, dropped_all)
    swap_in(root, work, merged)
    for p in parts:
        shutil.rmtree(p, ignore_errors=True)
        shutil.rmtree(Path(str(p) + ".work"), ignore_errors=True)
    return added
