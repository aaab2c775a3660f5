"""A dataset folder on disk: the platform's per-episode record files, atomic swaps of a whole folder, hard-link
copies, file modes, and the errors that name a damaged file. The one home of these for the store, the merges and
the integrity check (rx200_learn.data.store, .merge, .integrity build on it).
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import uuid
from collections.abc import Callable
from pathlib import Path
from typing import Any

from rx200_learn.errors import RX200Error

RECOVER = ("a file was cut short or removed after it was written (a full disk, an interrupted copy, a deleted "
           "file): restore the dataset from where it was copied from, or record into a new --dataset.root")


class DatasetError(RX200Error, ValueError):
    """A dataset's files are missing or damaged (message names the file and how to recover)."""


RECORDS_FILE = "meta/rx200_episodes.jsonl"
DROPPED_FILE = "meta/rx200_dropped.jsonl"  # failed episodes that were not kept (seed, reason, ...)
SWAP_MARKER = "swap.json"


def read_records(root: str | Path, name: str = RECORDS_FILE) -> list[dict]:
    """The per-episode records of a dataset (empty when it has none)."""
    path = Path(root) / name
    if not path.is_file():
        return []
    out = []
    for n, line in enumerate(path.read_text(errors="replace").splitlines(), 1):
        if line.strip():
            try:
                out.append(json.loads(line))
            except json.JSONDecodeError as exc:
                raise DatasetError(f"{path}: line {n} is not JSON ({exc}); {RECOVER}") from None
    return out


def is_dataset(root: str | Path) -> bool:
    return (Path(root) / "meta" / "info.json").is_file()


@contextlib.contextmanager
def quiet_writers():
    """Keep LeRobot's writers off the console inside the block: FFmpeg's own messages below warnings (LeRobot
    restores FFmpeg's default log callback, which prints the mp4 muxer's "moving the moov atom" notes) and the
    progress bars of ``aggregate_datasets`` (made with ``tqdm.tqdm`` of its module). rx200-record reports progress
    itself."""
    import functools
    import types

    import av.logging
    import lerobot.datasets.aggregate as aggregate
    import tqdm

    av.logging.set_libav_level(av.logging.WARNING)
    saved = aggregate.tqdm
    aggregate.tqdm = types.SimpleNamespace(tqdm=functools.partial(tqdm.tqdm, disable=True))
    try:
        yield
    finally:
        aggregate.tqdm = saved


def link_tree(src: Path, dst: Path) -> None:
    """Copy a dataset folder as hard links, except the files directly in ``meta/`` (rewritten in place by LeRobot's
    writer), which are copied."""
    for dirpath, _dirs, files in os.walk(src):
        d = Path(dirpath)
        rel = d.relative_to(src)
        (dst / rel).mkdir(parents=True, exist_ok=True)
        for f in files:
            s, t = d / f, dst / rel / f
            if rel == Path("meta") or rel == Path("."):
                shutil.copy2(s, t)
            else:
                os.link(s, t)


def replace_whole(path: Path, write: Callable[[Path], Any]) -> None:
    """Write ``path`` through ``write(tmp)`` into a temp file beside it and swap it in by a rename: a stop or a
    full disk mid-write leaves the old file, and no temp file."""
    tmp = path.with_name(path.name + ".tmp")
    try:
        write(tmp)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def _write_json_atomic(path: Path, data: Any) -> None:
    replace_whole(path, lambda tmp: tmp.write_text(json.dumps(data)))


def _file_mode() -> int:
    """The mode a new file gets here (0o666 less the umask), as LeRobot's own files get it."""
    try:  # Linux: read the umask without setting it (os.umask would change it for every thread for a moment)
        umask = int(next(ln for ln in Path("/proc/self/status").read_text().splitlines()
                         if ln.startswith("Umask:")).split()[1], 8)
    except (OSError, StopIteration):
        umask = os.umask(0)
        os.umask(umask)
    return 0o666 & ~umask


def share_files(root: Path) -> None:
    """Give the video files of ``root`` the mode a newly created file gets (LeRobot's video packing writes them
    through tempfile, whose files are 0600 whatever the umask; its other files already follow the umask). Only
    ``videos/`` is walked: this runs at every episode commit."""
    mode = _file_mode()
    for dirpath, _dirs, files in os.walk(root / "videos"):
        for f in files:
            path = os.path.join(dirpath, f)
            if os.stat(path).st_mode & 0o777 != mode:
                os.chmod(path, mode)


def swap_in(root: Path, work: Path, new: Path) -> None:
    """Replace the dataset at ``root`` by the finalized dataset at ``new`` (same file system): two renames, recorded
    in a marker so that ``recover`` can complete them after a kill."""
    share_files(new)
    old = work / f"old-{uuid.uuid4().hex[:8]}"
    marker = work / SWAP_MARKER
    _write_json_atomic(marker, {"new": str(new), "old": str(old)})
    if root.exists():
        os.rename(root, old)
    os.rename(new, root)
    marker.unlink()
    shutil.rmtree(old, ignore_errors=True)


def append_lines(path: Path, records: list[dict]) -> None:
    with open(path, "a") as f:
        for r in records:
            f.write(json.dumps(r) + "\n")


def recover(root: str | Path, work: str | Path) -> None:
    """Finish or undo a swap cut short (kill -9 between its two renames) and drop stale staging copies."""
    root, work = Path(root), Path(work)
    marker = work / SWAP_MARKER
    if marker.is_file():
        m = json.loads(marker.read_text())
        new, old = Path(m["new"]), Path(m["old"])
        if not root.exists():
            if is_dataset(new):
                os.rename(new, root)
            elif old.exists():
                os.rename(old, root)
        marker.unlink()
    if work.is_dir():
        for p in work.glob("staging-*"):
            shutil.rmtree(p, ignore_errors=True)
        for p in work.glob("old-*"):
            shutil.rmtree(p, ignore_errors=True)
