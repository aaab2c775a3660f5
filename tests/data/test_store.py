"""EpisodeStore: whole-episode commits, finished files never rewritten, recovery after a cut swap."""

import hashlib
import json
import os
import shutil
from pathlib import Path

import numpy as np
import pytest
from data_helpers import load

from rx200_learn.data.features import make_frame
from rx200_learn.data.store import RECORDS_FILE, EpisodeStore, read_records, recover
from rx200_learn.schema import dataset_features

H, W = 36, 64


def _frames(n: int, value: int):
    feats = dataset_features(H, W, None)
    for t in range(n):
        obs = {"pixels": {"overhead": np.full((H, W, 3), (value + 7 * t) % 256, np.uint8)},
               "agent_pos": np.full(6, value + t, np.float32)}
        yield make_frame(obs, np.full(6, t, np.float32), 0.1, t == n - 1, t == n - 1, f"task {value}", feats)


def _store(root: Path) -> EpisodeStore:
    return EpisodeStore(root, "local/s", dataset_features(H, W, None), 30, Path(f"{root}.work"))


def _shards(tmp_path: Path, frames: int) -> list[Path]:
    """Two recorded shards: seeds 1 and 2, then seed 3, ``frames`` frames per episode."""
    parts = []
    for k, seeds in enumerate(([1, 2], [3])):
        part = tmp_path / f"part{k}"
        s = _store(part)
        for seed in seeds:
            for f in _frames(frames, seed):
                s.add_frame(f)
            s.commit({"seed": seed, "task": "t", "level": 1})
        s.close()
        parts.append(part)
    return parts


def _digests(root: Path) -> dict:
    return {str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in root.rglob("*") if p.is_file() and p.parent.name != "meta"}


def test_commits_whole_episodes_and_never_rewrites_finished_files(tmp_path):
    root = tmp_path / "ds"
    s = _store(root)
    for f in _frames(5, 10):
        s.add_frame(f)
    assert not root.exists()  # nothing visible before the first commit
    s.commit({"seed": 10})
    first = _digests(root)
    for f in _frames(3, 50):  # an episode that is discarded leaves the dataset unchanged
        s.add_frame(f)
    s.discard()
    s.note_dropped({"seed": 50, "reason": "test"})
    for f in _frames(4, 20):
        s.add_frame(f)
    s.commit({"seed": 20})
    s.close()
    after = _digests(root)
    assert all(after[k] == v for k, v in first.items())  # the files of episode 0 are untouched
    assert len(after) > len(first)  # episode 1 went to new files
    ds = load(root, "local/s")
    assert ds.num_episodes == 2 and len(ds) == 9
    assert [r["seed"] for r in read_records(root)] == [10, 20]
    assert [r["seed"] for r in read_records(root, "meta/rx200_dropped.jsonl")] == [50]
    assert float(ds[5]["observation.state"][0]) == 20.0  # second episode's first frame
    assert not list(Path(f"{root}.work").glob("staging-*"))


def test_recover_finishes_or_undoes_a_swap_cut_short(tmp_path):
    root, work = tmp_path / "ds", tmp_path / "ds.work"
    s = _store(root)
    for f in _frames(3, 1):
        s.add_frame(f)
    s.commit({"seed": 1})
    for f in _frames(3, 2):
        s.add_frame(f)
    s.commit({"seed": 2})
    s.close()
    # killed between the two renames: the old version moved away, the new one not yet in place
    new, old = work / "staging-x", work / "old-x"
    shutil.copytree(root, new)
    os.rename(root, old)
    (work / "swap.json").write_text(json.dumps({"new": str(new), "old": str(old)}))
    recover(root, work)
    assert load(root, "local/s").num_episodes == 2 and not (work / "swap.json").exists()
    # killed after the first rename, before the staging copy was complete: the old version comes back
    os.rename(root, old)
    (work / "staging-y").mkdir()
    (work / "swap.json").write_text(json.dumps({"new": str(work / "staging-y"), "old": str(old)}))
    recover(root, work)
    assert len(read_records(root)) == 2 and not list(work.glob("staging-*")) and not old.exists()


def test_commit_failure_leaves_the_dataset_as_it_was(tmp_path, monkeypatch):
    root = tmp_path / "ds"
    s = _store(root)
    for f in _frames(3, 1):
        s.add_frame(f)
    s.commit({"seed": 1})
    before = (root / RECORDS_FILE).read_text()
    for f in _frames(3, 2):
        s.add_frame(f)
    monkeypatch.setattr(s._ds, "save_episode", lambda: (_ for _ in ()).throw(OSError("disk full")))
    with pytest.raises(OSError, match="disk full"):
        s.commit({"seed": 2})
    assert (root / RECORDS_FILE).read_text() == before
    assert load(root, "local/s").num_episodes == 1


def test_merge_appends_shards_in_order_once(tmp_path):
    from rx200_learn.data.merge import merge_into

    parts = _shards(tmp_path, 3)
    backup = tmp_path / "backup"
    shutil.copytree(parts[1], backup / "part1")
    root, work = tmp_path / "ds", tmp_path / "ds.work"
    assert merge_into(root, "local/s", parts, work) == 3
    assert [r["seed"] for r in read_records(root)] == [1, 2, 3] and not parts[0].exists()
    # a shard left behind by a merge cut short is not merged twice
    shutil.copytree(backup / "part1", parts[1])
    assert merge_into(root, "local/s", [parts[1]], work) == 0
    ds = load(root, "local/s")
    assert ds.num_episodes == 3 and float(ds[6]["observation.state"][0]) == 3.0


def test_a_one_frame_episode_merges_and_packs(tmp_path):
    """LeRobot writes a one-frame episode's next.done stats as booleans; merging and packing still work."""
    import pyarrow.parquet as pq

    from rx200_learn.data.merge import compact, merge_into

    parts = []
    for k, (seed, n) in enumerate(((1, 3), (2, 1), (3, 4))):
        part = tmp_path / f"part{k}"
        s = _store(part)
        for f in _frames(n, seed):
            s.add_frame(f)
        s.commit({"seed": seed, "task": "t", "level": 1})
        s.close()
        parts.append(part)
    one = pq.read_schema(next((parts[1] / "meta" / "episodes").glob("*/*.parquet")))
    assert "bool" in str(one.field("stats/next.done/min").type)  # what LeRobot writes (the cause)
    root, work = tmp_path / "ds", tmp_path / "ds.work"
    assert merge_into(root, "local/s", parts[:1], work) == 1
    assert merge_into(root, "local/s", parts[1:], work) == 2
    compact(root, "local/s", work)
    ds = load(root, "local/s")
    assert ds.num_episodes == 3 and len(ds) == 8 and [r["seed"] for r in read_records(root)] == [1, 2, 3]
    assert float(ds[3]["observation.state"][0]) == 2.0  # the one-frame episode, in its place


def test_a_slow_encoder_makes_the_recorder_wait_and_loses_no_frame(tmp_path, monkeypatch):
    """Every episode's parquet rows equal its decoded video frames when the encoder is slower than the frames come
    (LeRobot's default streaming encoder drops frames once its queue is full)."""
    import time

    import av
    import pandas as pd

    from rx200_learn.data import video

    real = video.video_frame

    def slow(*a):
        time.sleep(0.12)  # longer than LeRobot's 0.1 s wait before it drops a frame
        return real(*a)

    monkeypatch.setattr(video, "QUEUE_FRAMES", 2)
    monkeypatch.setattr(video, "video_frame", slow)
    root = tmp_path / "ds"
    s = _store(root)
    for n in (12, 8):
        for f in _frames(n, n):
            s.add_frame(f)  # ~0.1 ms each: 1000x faster than the encoder
        s.commit({"seed": n})
    s.close()
    rows = pd.concat(pd.read_parquet(p) for p in sorted(root.glob("data/*/*.parquet")))
    episodes = pd.concat(pd.read_parquet(p) for p in sorted(root.glob("meta/episodes/*/*.parquet")))
    key = "observation.images.overhead"
    for _, ep in episodes.iterrows():
        video_file = root / "videos" / key / f"chunk-{ep[f'videos/{key}/chunk_index']:03d}" / \
            f"file-{ep[f'videos/{key}/file_index']:03d}.mp4"
        t0, t1 = ep[f"videos/{key}/from_timestamp"], ep[f"videos/{key}/to_timestamp"]
        with av.open(str(video_file)) as c:
            stream = c.streams.video[0]
            times = [float(f.pts * f.time_base) for f in c.decode(stream)]
        decoded = sum(t0 - 1e-6 <= t < t1 - 1e-6 for t in times)
        assert decoded == int((rows["episode_index"] == ep["episode_index"]).sum()) == ep["length"]
    assert sorted(episodes["length"]) == [8, 12]


def _packets(videos: list[Path]) -> list[bytes]:
    import av

    out = []
    for v in videos:
        with av.open(str(v)) as c:
            out += [bytes(p) for p in c.demux(c.streams.video[0]) if p.size]
    return out


def test_merging_and_packing_copy_the_encoded_video_without_re_encoding(tmp_path):
    """The merged and the packed dataset's video holds the shards' compressed packets, byte for byte, in order."""
    from rx200_learn.data.merge import compact, merge_into

    parts = _shards(tmp_path, 6)
    shards = [_packets(sorted(p.glob("videos/*/*/*.mp4"))) for p in parts]
    assert all(len(x) >= 6 for x in shards)
    root, work = tmp_path / "ds", tmp_path / "ds.work"
    merge_into(root, "local/s", parts, work)
    assert _packets(sorted(root.glob("videos/*/*/*.mp4"))) == shards[0] + shards[1]
    compact(root, "local/s", work)
    assert len(list(root.glob("videos/*/*/*.mp4"))) == 1
    assert _packets(sorted(root.glob("videos/*/*/*.mp4"))) == shards[0] + shards[1]


def test_parts_appended_to_a_dataset_are_joined_first(tmp_path, monkeypatch):
    """Appending several shards to an existing dataset: LeRobot rewrites the dataset's last files once (the parts
    are aggregated among themselves first), and the result holds every episode and packet in order."""
    from lerobot.datasets import aggregate

    from rx200_learn.data import merge
    from rx200_learn.data.merge import merge_into

    parts = _shards(tmp_path, 6)
    root, work = tmp_path / "ds", tmp_path / "ds.work"
    merge_into(root, "local/s", parts[:1], work)  # the dataset: seeds 1, 2
    more = [tmp_path / f"more{k}" for k in range(3)]
    for k, part in enumerate(more):
        s = _store(part)
        for f in _frames(6, 10 + k):
            s.add_frame(f)
        s.commit({"seed": 10 + k, "task": "t", "level": 1})
        s.close()
    expected = _packets(sorted(root.glob("videos/*/*/*.mp4"))) + sum(
        (_packets(sorted(p.glob("videos/*/*/*.mp4"))) for p in more), [])
    calls = []
    real = aggregate.aggregate_datasets
    monkeypatch.setattr(aggregate, "aggregate_datasets", lambda **kw: calls.append(kw["roots"]) or real(**kw))
    assert merge_into(root, "local/s", more, work) == 3
    assert calls[0] == more and calls[1][0] == root and len(calls[1]) == 2  # the dataset is one source of two
    assert [r["seed"] for r in read_records(root)] == [1, 2, 10, 11, 12]
    assert _packets(sorted(root.glob("videos/*/*/*.mp4"))) == expected
    ds = load(root, "local/s")
    assert ds.num_episodes == 5 and float(ds[len(ds) - 6]["observation.state"][0]) == 12.0  # seed 12, frame 0
    assert not list(work.glob("parts-*")) and merge.is_dataset(root)


def test_a_merge_that_fails_leaves_no_partial_copy(tmp_path, monkeypatch):
    """A full disk mid-merge: the dataset and the shards stay as they were, and no half-written copy is left."""
    from lerobot.datasets import aggregate

    from rx200_learn.data.merge import merge_into

    parts = _shards(tmp_path, 3)
    root, work = tmp_path / "ds", tmp_path / "ds.work"
    merge_into(root, "local/s", parts[:1], work)
    before = _digests(root)

    def full_disk(**kw):
        Path(kw["aggr_root"]).mkdir(parents=True)
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(aggregate, "aggregate_datasets", full_disk)
    with pytest.raises(OSError, match="No space"):
        merge_into(root, "local/s", parts[1:], work)
    assert _digests(root) == before and parts[1].exists()
    assert not [d.name for d in work.iterdir() if d.name.startswith(("merged-", "parts-"))]


def test_floating_the_episode_stats_replaces_each_file_whole(tmp_path, monkeypatch):
    """A write that fails midway (a full disk, a kill) leaves the committed metadata as it was, and no temp file."""
    import pyarrow.parquet as pq

    from rx200_learn.data.merge import float_episode_stats

    part = tmp_path / "part"
    s = _store(part)
    for f in _frames(1, 2):  # one frame: LeRobot writes its next.done stats as booleans
        s.add_frame(f)
    s.commit({"seed": 2, "task": "t", "level": 1})
    s.close()
    [meta] = (part / "meta" / "episodes").glob("*/*.parquet")
    before = meta.read_bytes()

    def half_write(table, where, **kw):
        Path(where).write_bytes(b"PAR1 half")
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(pq, "write_table", half_write)
    with pytest.raises(OSError):
        float_episode_stats(part)
    assert meta.read_bytes() == before and sorted(p.name for p in meta.parent.iterdir()) == [meta.name]
    monkeypatch.undo()
    assert float_episode_stats(part) == 1
    assert "double" in str(pq.read_schema(meta).field("stats/next.done/min").type)


def test_the_encoder_thread_count_reaches_the_codec(tmp_path, monkeypatch):
    """EpisodeStore(encoder_threads=1): each episode's encoder opens its stream with libsvtav1's lp=1 (one thread
    per encoder), for new and for resumed datasets; left out, no thread count (the codec decides)."""
    from rx200_learn.data import video

    opened = []
    init = video._RGBEncoderThread.__init__

    def spy(self, *args, **kw):
        init(self, *args, **kw)
        opened.append(self.video_encoder.get_codec_options(self.encoder_threads, as_strings=True))  # as run() does

    monkeypatch.setattr(video._RGBEncoderThread, "__init__", spy)
    root = tmp_path / "ds"
    for seed, threads in ((1, 1), (2, 1), (3, None)):  # create, resume, resume with the default
        s = EpisodeStore(root, "local/s", dataset_features(H, W, None), 30, Path(f"{root}.work"),
                         encoder_threads=threads)
        for f in _frames(3, seed):
            s.add_frame(f)
        s.commit({"seed": seed, "task": "t", "level": 1})
        s.close()
    assert ["lp=1" in o.get("svtav1-params", "") for o in opened] == [True, True, False], opened
    assert load(root, "local/s").num_episodes == 3


def test_image_statistics_from_sampled_frames_and_pixels_match_the_exact_ones(tmp_path):
    """The episode's per-channel image statistics, taken from about STATS_PIXELS pixels of every STATS_STRIDE-th
    frame (and frame 1), agree with the exact ones over every pixel of those frames: mean and std within 0.01, the
    quantiles within 0.02 (values in [0, 1], as LeRobot stores them)."""
    from rx200_learn.data.video import STATS_PIXELS, STATS_STRIDE, stats_pixels

    h, w, n = 240, 320, 50
    assert len(stats_pixels(np.zeros((h, w, 3), np.uint8))) <= STATS_PIXELS
    feats = dataset_features(h, w, None)
    yy, xx = np.mgrid[0:h, 0:w]
    frames = []
    for t in range(n):  # a scene-like image: smooth ramps, a moving bright block, per-channel differences
        img = np.stack([(xx * 200 // w + t) % 256, yy * 180 // h + 20, (xx + yy + 3 * t) * 120 // (w + h)], axis=-1)
        img[60 + t:100 + t, 100 + 2 * t:150 + 2 * t] = (250, 240, 30)
        frames.append(img.astype(np.uint8))
    root = tmp_path / "ds"
    s = EpisodeStore(root, "local/s", feats, 30, tmp_path / "work")
    for t, img in enumerate(frames):
        obs = {"pixels": {"overhead": img}, "agent_pos": np.zeros(6, np.float32)}
        s.add_frame(make_frame(obs, np.zeros(6, np.float32), 0.0, t == n - 1, False, "t", feats))
    s.commit({"seed": 0})
    s.close()
    stats = load(root, "local/s").meta.stats["observation.images.overhead"]
    sampled = [f for t, f in enumerate(frames) if t % STATS_STRIDE == 0 or t == 1]
    every = np.stack(sampled).reshape(-1, 3) / 255.0
    np.testing.assert_allclose(np.ravel(stats["mean"]), every.mean(0), atol=0.01)
    np.testing.assert_allclose(np.ravel(stats["std"]), every.std(0), atol=0.01)
    for q in ("q10", "q50", "q90"):
        np.testing.assert_allclose(np.ravel(stats[q]), np.quantile(every, float(q[1:]) / 100, axis=0), atol=0.02)


def test_each_frame_keeps_its_episodes_task_index(tmp_path):
    """Episodes with different tasks, and a task seen again, get the task indices of meta/tasks."""
    import pandas as pd

    root = tmp_path / "ds"
    s = _store(root)
    for value in (3, 5, 3):
        for f in _frames(4, value):
            s.add_frame(f)
        s.commit({"seed": value})
    s.close()
    rows = pd.concat(pd.read_parquet(p) for p in sorted(root.glob("data/*/*.parquet"))).sort_values("index")
    tasks = load(root, "local/s").meta.tasks
    expected = [int(tasks.loc[f"task {v}"].task_index) for v in (3, 5, 3) for _ in range(4)]
    assert rows["task_index"].tolist() == expected and len(set(expected)) == 2
