"""FrameTable: LeRobot samples read from the in-memory frame table equal the Arrow ones exactly (every key,
dtype and shape, action chunks padded past an episode's end included); text columns keep LeRobot's reader."""

import pickle
from pathlib import Path

import numpy as np
import pytest
import torch

from rx200_learn.training import memory
from rx200_learn.training.views import lowdim_view

SAMPLE = Path(__file__).resolve().parents[2] / "datasets" / "rx200_sample"


def _same(x: dict, y: dict) -> None:
    assert x.keys() == y.keys()
    for k, v in x.items():
        if isinstance(v, torch.Tensor):
            assert v.dtype == y[k].dtype and v.shape == y[k].shape and torch.equal(v, y[k]), k
        else:
            assert v == y[k], k


def test_in_memory_samples_equal_lerobots_own(tmp_path):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    view = lowdim_view(SAMPLE, tmp_path / "view")
    deltas = {"action": [i / 30 for i in range(30)], "observation.state": [-2 / 30, -1 / 30, 0.0]}
    arrow = LeRobotDataset("local/view", root=view, delta_timestamps=deltas)
    with memory.installed():
        mem = LeRobotDataset("local/view", root=view, delta_timestamps=deltas)
    assert isinstance(mem.hf_dataset, memory.FrameTable) and not isinstance(arrow.hf_dataset, memory.FrameTable)
    ends = np.cumsum([mem.meta.episodes[i]["length"] for i in range(mem.meta.total_episodes)])
    rows = sorted({0, 1, len(arrow) - 1, *(ends - 1).tolist(), *ends[:-1].tolist(),
                   *np.random.default_rng(0).integers(0, len(arrow), 40).tolist()})
    padded = 0
    for i in rows:
        x, y = arrow[i], mem[i]
        _same(x, y)
        padded += int(x["action_is_pad"].any())
    assert padded > 0  # the chunk runs past an episode's end for some rows: padding is compared too
    batch = rows[:16]  # lerobot-train's DataLoader asks for a batch at once (__getitems__)
    for x, y in zip(arrow.__getitems__(batch), mem.__getitems__(batch), strict=True):
        _same(x, y)
    assert "_rx200_tensor_cache" in mem.reader.__dict__  # the samples came from the tensor path
    assert not mem.reader._column_views  # not from LeRobot's per-key Arrow reads
    one = mem.hf_dataset.select_columns("action")  # what LeRobot's own path reads a key through
    assert isinstance(one, memory.FrameTable) and list(one.columns) == ["action"]
    some = LeRobotDataset("local/view", root=view, delta_timestamps=deltas, episodes=[1])  # LeRobot's path
    with memory.installed():
        some_mem = LeRobotDataset("local/view", root=view, delta_timestamps=deltas, episodes=[1])
    for i in (0, len(some) // 2, len(some) - 1):
        _same(some[i], some_mem[i])
    assert len(mem.hf_dataset) == len(arrow)
    assert mem.hf_dataset.data.num_rows == len(arrow)  # the rest goes to the Arrow dataset
    copy = pickle.loads(pickle.dumps(mem.hf_dataset))  # DataLoader workers may get a pickled copy
    _same(copy[3], mem.hf_dataset[3])


def test_a_text_column_keeps_the_arrow_reader():
    import datasets

    ds = datasets.Dataset.from_dict({"index": [0, 1], "note": ["a", "b"]})
    with pytest.raises(TypeError, match="'note'"):
        memory.FrameTable(ds)
    with pytest.raises(TypeError, match="row selection"):
        memory.FrameTable(datasets.Dataset.from_dict({"index": [0, 1, 2]}).select([2, 0]))


def test_a_table_unpickled_in_a_fresh_interpreter_brings_its_sample_path(tmp_path):
    """A spawned DataLoader worker unpickles the dataset in a new interpreter: the reader there is patched too."""
    import subprocess
    import sys

    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    view = lowdim_view(SAMPLE, tmp_path / "view")
    with memory.installed():
        table = LeRobotDataset("local/view", root=view).hf_dataset
    (tmp_path / "table.pkl").write_bytes(pickle.dumps(table))
    probe = ("import pickle, sys; from lerobot.datasets import dataset_reader as r; "
             "before = getattr(r.DatasetReader.get_items, '_rx200_frame_table', False); "
             "t = pickle.loads(open(sys.argv[1], 'rb').read()); "
             "print(before, r.DatasetReader.get_items._rx200_frame_table, len(t))")
    out = subprocess.run([sys.executable, "-c", probe, str(tmp_path / "table.pkl")], capture_output=True, text=True,
                         timeout=300)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["False", "True", str(len(table))]
