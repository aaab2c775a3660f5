"""EpisodeStore: a LeRobotDataset v3 on disk that changes only by whole, committed episodes.

Each episode is written with LeRobot's own writer (videos by ``rx200_learn.data.video``: no frame dropped, ever)
into a staging copy of the dataset (hard links to the finished
data, video and episode-metadata files; real copies of the small ``meta/*`` files that the writer rewrites),
finalized there, and the staging copy then replaces the dataset by two renames recorded in a marker file. So at
every moment ``root`` is a finalized dataset holding every committed episode: Ctrl-C, kill -9, an encoder or a
disk error while an episode is written leave it as it was (``recover`` completes or undoes a swap cut short).
When resuming, LeRobot's writer starts new data / video / episode files, so finished files are never rewritten.

Per-episode records (seed, task, level, success, score, source, package version, ...) are kept beside LeRobot's
metadata in ``meta/rx200_episodes.jsonl`` (one JSON line per dataset episode, ``episode_index`` first).
"""

from __future__ import annotations

import shutil
import uuid
from pathlib import Path

from rx200_learn.data.files import (  # noqa: F401  (the folder bookkeeping; re-exported for the recorder)
    DROPPED_FILE,
    RECORDS_FILE,
    append_lines,
    is_dataset,
    link_tree,
    quiet_writers,
    read_records,
    recover,
    share_files,
    swap_in,
)


def skip_empty_image_embedding() -> None:
    """LeRobot's writer (0.6.1, still in 0.7.1) embeds image bytes with a per-row ``datasets.map`` on every saved
    episode, even when no feature holds images (ours are videos): 2.7 ms per frame here (0.6.1). Skip that map when
    no feature needs decoding (it would leave the table unchanged); datasets with image features go through
    LeRobot's own."""
    import lerobot.datasets.dataset_writer as writer
    from datasets.features.features import require_decoding

    original = writer.embed_images
    if getattr(original, "rx200_skips_empty", False):
        return

    def embed_images(dataset):
        if not any(require_decoding(f) for f in dataset.features.values()):
            return dataset
        return original(dataset)

    embed_images.rx200_skips_empty = True
    writer.embed_images = embed_images


class EpisodeStore:
    """Write episodes to the LeRobot dataset at ``root`` (created on the first commit), one commit per episode.

    ``work`` is a folder on the same file system for staging copies (created as needed). ``features`` and ``fps``
    as for ``LeRobotDataset.create``; ``vcodec`` the RGB video codec (``libsvtav1`` LeRobot's default, ``h264``) and
    its ``preset`` (None: LeRobot's default; e.g. 12 for libsvtav1, "ultrafast" for h264), ``encoder_threads`` the
    threads of each video encoder (None: the codec decides; libsvtav1 then uses every core). ``pack_every``: pack
    the per-episode files into one once there are this many (None: never; rx200-record passes 40).
    """

    def __init__(self, root: str | Path, repo_id: str, features: dict, fps: int, work: str | Path,
                 robot_type: str = "rx200", vcodec: str = "libsvtav1", streaming: bool = True,
                 preset: int | str | None = None, encoder_threads: int | None = None,
                 pack_every: int | None = None):
        self.root, self.work = Path(root), Path(work)
        self.repo_id, self.features, self.fps, self.robot_type = repo_id, features, int(fps), robot_type
        self.vcodec, self.streaming, self.preset, self.encoder_threads = vcodec, streaming, preset, encoder_threads
        self.pack_every = pack_every
        self._ds = None
        self._staging: Path | None = None
        self._frames = 0
        recover(self.root, self.work)
        self._records = read_records(self.root)
        self._dropped = read_records(self.root, DROPPED_FILE)
        self._pending_dropped: list[dict] = []

    # ------------------------------------------------------------------------------------------------ api
    @property
    def records(self) -> list[dict]:
        """Records of the committed episodes, in dataset order."""
        return list(self._records)

    @property
    def dropped(self) -> list[dict]:
        """Records of failed episodes that were not kept (committed with the next episode or ``flush``)."""
        return self._dropped + self._pending_dropped

    @property
    def num_episodes(self) -> int:
        return len(self._records)

    def note_dropped(self, record: dict) -> None:
        """Remember a dropped episode (written to ``meta/rx200_dropped.jsonl`` with the next commit)."""
        self._pending_dropped.append(record)

    def add_frame(self, frame: dict) -> None:
        """Append a frame (``features.make_frame``) to the episode in progress (opened on the first frame)."""
        if self._ds is None:
            self._open()
        self._ds.add_frame(frame)
        self._frames += 1

    def commit(self, record: dict) -> dict:
        """Save the episode in progress and make it part of ``root``; returns its record (with episode_index)."""
        if self._ds is None or self._frames == 0:
            raise RuntimeError("commit() without frames: add_frame() first")
        ds, staging = self._ds, self._staging
        self._ds, self._staging, self._frames = None, None, 0
        try:
            with quiet_writers():
                ds.save_episode()
                ds.finalize()
        except BaseException:
            shutil.rmtree(staging, ignore_errors=True)
            raise
        record = {"episode_index": len(self._records), **record}
        append_lines(staging / RECORDS_FILE, [record])
        self._commit_dropped(staging)
        swap_in(self.root, self.work, staging)
        self._records.append(record)
        self._pack_if_due()
        return record

    def _pack_if_due(self) -> None:
        """Every commit re-reads each of the dataset's per-episode files (a 460-episode resume had slowed to ~90 s
        per episode), so with ``pack_every`` the files are packed into one (rx200_learn.data.merge.compact, swapped
        in like a commit) once there are that many."""
        if not self.pack_every:
            return
        from rx200_learn.data.merge import compact, file_count  # merge builds on this module

        if file_count(self.root) >= self.pack_every:
            compact(self.root, self.repo_id, self.work)

    def flush(self) -> None:
        """Commit pending dropped-episode records on their own (when the dataset exists)."""
        if not self._pending_dropped or not is_dataset(self.root):
            return
        self.work.mkdir(parents=True, exist_ok=True)
        staging = self.work / f"staging-{uuid.uuid4().hex[:8]}"
        link_tree(self.root, staging)
        self._commit_dropped(staging)
        swap_in(self.root, self.work, staging)

    def _commit_dropped(self, staging: Path) -> None:
        if self._pending_dropped:
            append_lines(staging / DROPPED_FILE, self._pending_dropped)
            self._dropped += self._pending_dropped
            self._pending_dropped = []

    def discard(self) -> None:
        """Drop the episode in progress (the staging copy is kept for the next episode)."""
        if self._ds is not None and self._frames:
            self._ds.clear_episode_buffer()
        self._frames = 0

    def close(self) -> None:
        """Drop any episode in progress and its staging copy; commit pending dropped-episode records."""
        if self._ds is not None:
            self.discard()
            self._ds.finalize()
            shutil.rmtree(self._staging, ignore_errors=True)
            self._ds = self._staging = None
        self.flush()

    # ------------------------------------------------------------------------------------------- helpers
    def _encoder(self):
        from lerobot.configs import RGBEncoderConfig

        if self.preset is None:
            return RGBEncoderConfig(vcodec=self.vcodec)
        return RGBEncoderConfig(vcodec=self.vcodec, preset=self.preset)

    def _open(self) -> None:
        from rx200_learn.data.video import RecordingDataset

        skip_empty_image_embedding()
        self.work.mkdir(parents=True, exist_ok=True)
        staging = self.work / f"staging-{uuid.uuid4().hex[:8]}"
        if is_dataset(self.root):
            link_tree(self.root, staging)
            try:
                ds = RecordingDataset.resume(self.repo_id, root=staging, rgb_encoder=self._encoder(),
                                           encoder_threads=self.encoder_threads, streaming_encoding=self.streaming,
                                           video_backend="pyav")
            except Exception:  # LeRobot's error on a damaged dataset becomes one naming the file (DatasetError)
                from rx200_learn.data.integrity import check_dataset

                shutil.rmtree(staging, ignore_errors=True)
                check_dataset(self.root)
                raise
        else:
            ds = RecordingDataset.create(self.repo_id, self.fps, self.features, root=staging,
                                       robot_type=self.robot_type, use_videos=True, rgb_encoder=self._encoder(),
                                       encoder_threads=self.encoder_threads, streaming_encoding=self.streaming,
                                       video_backend="pyav")
        _cache_task_indices(ds.meta)
        self._ds, self._staging = ds, staging


def _cache_task_indices(meta) -> None:
    """LeRobot's ``save_episode`` looks up each frame's task in the tasks table (a pandas ``.loc``, ~0.4 ms a
    frame); an index once given never changes, so ``meta.get_task_index`` answers found tasks from a dict."""
    lookup, found = meta.get_task_index, {}

    def get_task_index(task: str) -> int | None:
        if task not in found:
            index = lookup(task)
            if index is None:
                return None  # not in the table yet: asked again after save_episode_tasks adds it
            found[task] = index
        return found[task]

    meta.get_task_index = get_task_index
