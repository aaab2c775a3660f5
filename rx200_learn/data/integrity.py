"""Whether a LeRobot v3 dataset on disk is whole: every metadata, parquet and video file readable, every episode's
rows where its metadata says, and each video holding one frame per row of its episode.

``verify(root)`` returns the problems found (empty: whole); ``check_dataset(root)`` raises DatasetError with the
first one, the file it is in and how to recover. rx200-dataset-info --verify=true and rx200-record --resume=true run it.
"""

from __future__ import annotations

import json
from pathlib import Path

from rx200_learn.data.files import RECOVER, DatasetError  # noqa: F401  (raised here; callers import them here)

INFO_FILE = "meta/info.json"
def read_info(root: str | Path) -> dict:
    """``meta/info.json`` of the dataset at ``root``; DatasetError naming the file when it is missing or damaged."""
    path = Path(root) / INFO_FILE
    if not path.is_file():
        raise DatasetError(f"{root}: not a LeRobot dataset (no {INFO_FILE})")
    try:
        info = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise DatasetError(f"{path}: damaged ({exc}); {RECOVER}") from None
    if not isinstance(info, dict):
        raise DatasetError(f"{path}: damaged (not a JSON object); {RECOVER}")
    return info


def _read_table(path: Path, problems: list[str]):
    import pyarrow.parquet as pq

    if not path.is_file():
        problems.append(f"{path}: missing")
        return None
    try:
        return pq.read_table(path)
    except Exception as exc:  # noqa: BLE001  (pyarrow raises several types for a damaged file)
        problems.append(f"{path}: not a readable parquet file ({type(exc).__name__}: {exc})")
        return None


def video_frame_times(path: Path) -> list[float]:
    """Presentation times (s) of every frame of a video file's first stream (demuxed, not decoded)."""
    import av

    with av.open(str(path)) as c:
        stream = c.streams.video[0]
        return sorted(float(p.pts * stream.time_base) for p in c.demux(stream) if p.pts is not None and p.size)


def verify(root: str | Path) -> list[str]:
    """Problems of the dataset at ``root`` (empty when whole): unreadable metadata, parquet or video files,
    an episode whose data rows or video frames differ from its length."""
    from rx200_learn.data.files import DROPPED_FILE, RECORDS_FILE, read_records

    root = Path(root)
    problems: list[str] = []
    try:
        info = read_info(root)
    except DatasetError as exc:
        return [str(exc)]
    missing = [k for k in ("features", "fps", "data_path", "total_episodes") if k not in info]
    if missing or not isinstance(info["features"], dict):
        return [f"{root / INFO_FILE}: damaged (no {missing or ['features']}); {RECOVER}"]
    for name in (RECORDS_FILE, DROPPED_FILE):
        try:
            read_records(root, name)
        except DatasetError as exc:
            problems.append(str(exc).split("; ")[0])
    for name in ("meta/stats.json", "meta/rx200_recording.json"):
        if (root / name).is_file():
            try:
                json.loads((root / name).read_text())
            except (UnicodeDecodeError, json.JSONDecodeError) as exc:
                problems.append(f"{root / name}: damaged ({exc})")
    _read_table(root / "meta" / "tasks.parquet", problems)
    episodes = []
    for path in sorted((root / "meta" / "episodes").glob("*/*.parquet")):
        table = _read_table(path, problems)
        if table is not None:
            episodes += table.select([c for c in table.column_names if not c.startswith("stats/")]).to_pylist()
    if len(episodes) != info.get("total_episodes"):
        problems.append(f"{root / 'meta' / 'episodes'}: {len(episodes)} episodes listed, {INFO_FILE} says "
                        f"{info.get('total_episodes')}")
    _check_data(root, info, episodes, problems)
    _check_videos(root, info, episodes, problems)
    return problems


def _data_path(root: Path, info: dict, ep: dict) -> Path:
    return root / info["data_path"].format(chunk_index=ep["data/chunk_index"], file_index=ep["data/file_index"])


def _check_data(root: Path, info: dict, episodes: list[dict], problems: list[str]) -> None:
    files = dict.fromkeys(_data_path(root, info, ep) for ep in episodes)
    files.update(dict.fromkeys(sorted((root / "data").glob("*/*.parquet"))))
    rows: dict[int, int] = {}
    broken = set()
    for path in files:
        table = _read_table(path, problems)
        if table is None:
            broken.add(path)
            continue
        for e in table.column("episode_index").to_pylist():
            rows[e] = rows.get(e, 0) + 1
    for ep in episodes:
        path, have = _data_path(root, info, ep), rows.get(ep["episode_index"], 0)
        if path not in broken and have != ep["length"]:
            problems.append(f"{path}: episode {ep['episode_index']} has {have} rows, its metadata says {ep['length']}")


def _check_videos(root: Path, info: dict, episodes: list[dict], problems: list[str]) -> None:
    fps = float(info["fps"])
    for key, feature in info["features"].items():
        if feature.get("dtype") != "video":
            continue
        times: dict[Path, list[float] | None] = {}
        for ep in episodes:
            path = root / info["video_path"].format(video_key=key, chunk_index=ep[f"videos/{key}/chunk_index"],
                                                    file_index=ep[f"videos/{key}/file_index"])
            if path not in times:
                times[path] = _frame_times(path, problems)
            if times[path] is None:
                continue
            lo, hi = ep[f"videos/{key}/from_timestamp"], ep[f"videos/{key}/to_timestamp"]
            frames = sum(lo - 0.5 / fps <= t < hi - 0.5 / fps for t in times[path])
            if frames != ep["length"]:
                problems.append(f"{path}: episode {ep['episode_index']} has {frames} video frames for its "
                                f"{ep['length']} rows")


def _frame_times(path: Path, problems: list[str]) -> list[float] | None:
    if not path.is_file():
        problems.append(f"{path}: missing")
        return None
    try:
        return video_frame_times(path)
    except Exception as exc:  # noqa: BLE001  (PyAV raises several types for a damaged file)
        problems.append(f"{path}: not a readable video ({type(exc).__name__}: {exc})")
        return None


def check_dataset(root: str | Path) -> None:
    """DatasetError naming the first damaged file of the dataset at ``root`` and how to recover."""
    problems = verify(root)
    if problems:
        more = (f" (and {len(problems) - 1} more problems: rx200-dataset-info --dataset.root={root} --verify=true "
                "lists them)") if len(problems) > 1 else ""
        first = problems[0] if RECOVER in problems[0] else f"{problems[0]}; {RECOVER}"
        raise DatasetError(f"dataset {root} is damaged: {first}{more}")
