"""Views of a recorded dataset for training. ``lowdim_view(src, dst)``: the same LeRobot v3 dataset without its
video features (data parquet and tasks shared as hard links where the filesystem allows, metadata rewritten), so
a policy that sees only ``observation.state`` / ``observation.environment_state`` trains without decoding a video
frame per sample (on this CPU decoding cost more than the update of a low-dimensional ACT)."""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

from rx200_learn.data.store import is_dataset
from rx200_learn.errors import ConfigError

VIEW_NOTE = "meta/rx200_view.json"


def _link_or_copy(src: Path, dst: Path) -> None:
    dst.parent.mkdir(parents=True, exist_ok=True)
    try:
        os.link(src, dst)
    except OSError:
        shutil.copy2(src, dst)


def _fingerprint(src: Path) -> dict:
    info = src / "meta" / "info.json"
    return {"source": str(src.resolve()), "info_mtime_ns": info.stat().st_mtime_ns, "info_size": info.stat().st_size}


def lowdim_view(src: str | Path, dst: str | Path) -> Path:
    """Write (or reuse, when ``src`` has not changed since) a copy of ``src`` without video features at ``dst``."""
    import pyarrow.parquet as pq

    src, dst = Path(src), Path(dst)
    if not is_dataset(src):
        raise ConfigError(f"{src}: not a LeRobot dataset (no meta/info.json)")
    note = dst / VIEW_NOTE
    if note.is_file() and json.loads(note.read_text()) == _fingerprint(src):
        return dst
    if dst.exists():
        if not note.is_file():
            raise ConfigError(f"{dst} exists and is not a dataset view written here; remove it or pick another path")
        shutil.rmtree(dst)
    info = json.loads((src / "meta" / "info.json").read_text())
    videos = [k for k, f in info["features"].items() if f.get("dtype") == "video"]
    tmp = dst.with_name(dst.name + ".partial")
    shutil.rmtree(tmp, ignore_errors=True)
    for path in sorted(src.rglob("*")):
        rel = path.relative_to(src)
        if not path.is_file() or rel.parts[0] == "videos" or rel.as_posix() in ("meta/info.json", "meta/stats.json"):
            continue
        if rel.parts[:2] == ("meta", "episodes") and path.suffix == ".parquet":
            table = pq.read_table(path)
            keep = [c for c in table.column_names if not any(c.startswith((f"videos/{k}/", f"stats/{k}/"))
                                                             for k in videos)]
            (tmp / rel).parent.mkdir(parents=True, exist_ok=True)
            pq.write_table(table.select(keep), tmp / rel)
        else:
            _link_or_copy(path, tmp / rel)
    info["features"] = {k: f for k, f in info["features"].items() if k not in videos}
    (tmp / "meta" / "info.json").write_text(json.dumps(info, indent=4))
    stats_path = src / "meta" / "stats.json"
    if stats_path.is_file():
        stats = {k: v for k, v in json.loads(stats_path.read_text()).items() if k not in videos}
        (tmp / "meta" / "stats.json").write_text(json.dumps(stats, indent=4))
    (tmp / VIEW_NOTE).write_text(json.dumps(_fingerprint(src)))
    tmp.rename(dst)
    return dst
