"""A LeRobot dataset's frame table held in memory as torch tensors, for training policies that see no images.

LeRobot reads every sample through Hugging Face ``datasets`` (Arrow queries per key, plus, in 0.7.1, the episode's
metadata row and the task name per sample): 1.1-1.7 ms per ACT sample with a 30-step action chunk here, a large
part of a small state-based ACT's step. ``FrameTable`` holds the frames as tensors and assembles each sample by
tensor indexing: 0.24 ms (benchmarks/frame_reads.py). It answers the queries LeRobot's reader makes:

    table = FrameTable(hf_dataset)     # hf_dataset as DatasetReader loads it (transform: hf_transform_to_torch)
    table[i]                           # one row: {key: tensor}, as hf_dataset[i]
    table[key][indices]                # a column at rows: a sequence of tensors, as hf_dataset[key][indices]
    table[indices]                     # rows: {key: [tensor, ...]}, as hf_dataset[indices]

``select_columns`` keeps the tensors (LeRobot 0.7's reader reads each key through such a view); anything else
(``.data``, ``unique``, ...) goes to the wrapped Arrow dataset. Only numeric columns are held (LeRobot's frame
tables have no others once videos are excluded); values are identical to the Arrow path, which
tests/data/test_memory.py checks sample by sample through ``LeRobotDataset``.

``install()`` makes LeRobot's ``DatasetReader`` load its frames into a ``FrameTable``;
``python -m rx200_learn.training.memory ARGS`` runs ``lerobot-train ARGS`` with it installed (rx200-train does so for
policies without image inputs).
"""

from __future__ import annotations

import contextlib
import sys
from collections.abc import Sequence

import numpy as np


def _numeric(t) -> bool:
    import pyarrow as pa

    return pa.types.is_integer(t) or pa.types.is_floating(t) or pa.types.is_boolean(t)


class _Column:
    def __init__(self, values):
        self.values = values

    def __getitem__(self, idx):
        if isinstance(idx, (int, np.integer)):
            return self.values[int(idx)].clone()
        return self.values[list(idx)].unbind(0)

    def __len__(self) -> int:
        return len(self.values)


class FrameTable:
    """Drop-in for the reader's ``hf_dataset`` (row, column and row-list queries) backed by torch tensors."""

    def __init__(self, hf_dataset):
        import pyarrow as pa
        import torch

        self.arrow = hf_dataset
        table = hf_dataset.data
        self.columns: dict[str, torch.Tensor] = {}
        if getattr(hf_dataset, "_indices", None) is not None:
            raise TypeError("FrameTable: the dataset is a row selection of its table")
        for name in table.column_names:
            col = table.column(name).combine_chunks()
            if pa.types.is_fixed_size_list(col.type) and _numeric(col.type.value_type):
                values = col.flatten().to_numpy(zero_copy_only=False).reshape(len(col), col.type.list_size)
            elif _numeric(col.type):
                values = col.to_numpy(zero_copy_only=False)
            else:
                raise TypeError(f"FrameTable: column {name!r} ({col.type}) is not numeric")
            self.columns[name] = torch.from_numpy(np.array(values, copy=True))  # own, writable memory
        self.n = len(hf_dataset)

    def __setstate__(self, state: dict) -> None:
        """Unpickled in a DataLoader worker started by spawn or forkserver (a fresh interpreter, macOS's and
        Python 3.14's default): the worker's reader gets the sample path that reads this table."""
        self.__dict__.update(state)
        install()

    def __len__(self) -> int:
        return self.n

    def __getitem__(self, idx):
        if isinstance(idx, str):
            return _Column(self.columns[idx])
        if isinstance(idx, (int, np.integer)):
            i = int(idx)
            return {k: v[i].clone() for k, v in self.columns.items()}  # a caller may write into its row
        if isinstance(idx, Sequence) or isinstance(idx, np.ndarray):
            rows = list(idx)
            return {k: v[rows].unbind(0) for k, v in self.columns.items()}
        return self.arrow[idx]

    def select_columns(self, column_names: str | list[str]) -> FrameTable:
        """The same table restricted to some columns, sharing their tensors (LeRobot 0.7's reader reads each key
        through such a view; left to Arrow, it would bypass the tensors)."""
        names = [column_names] if isinstance(column_names, str) else list(column_names)
        missing = [n for n in names if n not in self.columns]
        if missing:
            raise KeyError(f"FrameTable: no column(s) {missing}")
        view = object.__new__(FrameTable)
        view.arrow = self.arrow.select_columns(names)
        view.columns = {n: self.columns[n] for n in names}
        view.n = self.n
        return view

    def __getattr__(self, name):
        if name == "arrow":  # not set yet (e.g. while unpickling in a DataLoader worker)
            raise AttributeError(name)
        return getattr(self.arrow, name)


def _tensor_items(reader, table: FrameTable, indices: list[int]) -> list[dict]:
    """``DatasetReader.get_items`` for a whole, video-free FrameTable: the same samples (the row, each delta
    window clamped to its episode with its ``_is_pad`` mask, the task string) from tensor indexing, without
    LeRobot 0.7's per-sample episode-metadata and task-table lookups (1.39 -> 0.24 ms per ACT sample here)."""
    import torch

    cache = reader.__dict__.get("_rx200_tensor_cache")
    if cache is None or cache[0] is not reader._meta.episodes:
        eps = reader._meta.episodes
        ep_ids = torch.as_tensor(np.asarray(eps["episode_index"]), dtype=torch.long)
        size = int(ep_ids.max()) + 1
        start = torch.full((size,), -1, dtype=torch.long)  # -1: an episode the metadata does not list
        end = torch.full((size,), -1, dtype=torch.long)
        start[ep_ids] = torch.as_tensor(np.asarray(eps["dataset_from_index"]), dtype=torch.long)
        end[ep_ids] = torch.as_tensor(np.asarray(eps["dataset_to_index"]), dtype=torch.long)
        deltas = {k: torch.as_tensor(list(v), dtype=torch.long) for k, v in (reader.delta_indices or {}).items()}
        tasks = {i: str(name) for i, name in enumerate(reader._meta.tasks.index)}
        cache = (reader._meta.episodes, start, end, deltas, tasks)
        reader._rx200_tensor_cache = cache
    _, start, end, deltas, tasks = cache
    rows = torch.as_tensor(indices, dtype=torch.long)
    base = {k: v[rows] for k, v in table.columns.items()}  # fresh tensors: an item's rows share no table memory
    items = [{k: v[i] for k, v in base.items()} for i in range(len(indices))]
    ep = base["episode_index"].long()
    anchor = base["index"].long()
    if deltas and ((ep >= len(start)).any() or (start[ep.clamp(max=len(start) - 1)] < 0).any()):
        raise KeyError(f"FrameTable: episode(s) {sorted(set(ep.tolist()))} of rows {indices} not in the metadata")
    for key, delta in deltas.items():
        pos = anchor[:, None] + delta[None, :]
        lo, hi = start[ep][:, None], end[ep][:, None]
        pad = (pos < lo) | (pos >= hi)
        window = table.columns[key][torch.minimum(torch.maximum(pos, lo), hi - 1)]
        for i, item in enumerate(items):
            item[key] = window[i]
            item[f"{key}_is_pad"] = pad[i]
    for item in items:
        item["task"] = tasks[int(item["task_index"])]
    return items


def install() -> None:
    """Make ``lerobot.datasets.dataset_reader.DatasetReader`` hold its frames in a FrameTable and read samples
    from it by tensor indexing where it can (idempotent; a reader on Arrow is left as LeRobot made it)."""
    from lerobot.datasets import dataset_reader

    reader = dataset_reader.DatasetReader
    if not getattr(reader.get_items, "_rx200_frame_table", False):
        arrow_items = reader.get_items

        def get_items(self, indices):
            table = self.hf_dataset
            if (isinstance(table, FrameTable) and not self._meta.video_keys and self._image_transforms is None
                    and self._absolute_to_relative_idx is None and len(indices) > 0):
                return _tensor_items(self, table, list(indices))
            return arrow_items(self, indices)

        get_items._rx200_frame_table = True
        reader.get_items = get_items
    if getattr(reader._load_hf_dataset, "_rx200_frame_table", False):
        return
    arrow_load = reader._load_hf_dataset

    def _load_hf_dataset(self):
        frames = arrow_load(self)
        try:
            return FrameTable(frames)
        except TypeError as exc:  # e.g. a column of text: keep LeRobot's own reader
            print(f"rx200: frames stay in Arrow ({exc})", file=sys.stderr)
            return frames

    _load_hf_dataset._rx200_frame_table = True
    reader._load_hf_dataset = _load_hf_dataset


@contextlib.contextmanager
def installed():
    """``install()`` for the duration of a with-block (tests; the previous loader afterwards: readers loaded inside
    keep their FrameTable and its sample path, others keep LeRobot's)."""
    from lerobot.datasets import dataset_reader

    before = dataset_reader.DatasetReader._load_hf_dataset
    install()
    try:
        yield
    finally:
        dataset_reader.DatasetReader._load_hf_dataset = before


def _dataset_root(argv: list[str]) -> str | None:
    """The ``--dataset.root`` of lerobot-train arguments (on ``--resume=true --config_path=...``: the saved run's)."""
    import json

    flags = dict(a[2:].split("=", 1) for a in argv if a.startswith("--") and "=" in a)
    if "dataset.root" in flags:
        return flags["dataset.root"]
    try:
        return json.loads(open(flags["config_path"]).read())["dataset"]["root"]
    except (KeyError, OSError, ValueError, TypeError):
        return None


def _add_tool_action_step(lerobot_train) -> None:
    """Make lerobot-train's postprocessor (saved with every checkpoint) turn tool-space actions into joint targets."""
    from rx200_learn.envs.tool_action import with_tool_action_step

    make = lerobot_train.make_pre_post_processors

    def make_with_ik(*args, **kwargs):
        pre, post = make(*args, **kwargs)
        return pre, with_tool_action_step(post)

    lerobot_train.make_pre_post_processors = make_with_ik


def _add_goal_action_steps(lerobot_train, goal_start: int, cubes) -> None:
    """Make lerobot-train's pipelines (saved with every checkpoint) put the goal's cubes first in each observation
    (``cubes``: the view's ``GoalCubesLayout``), keep its goal points and decode goal-relative actions with them
    into joint targets."""
    from rx200_learn.envs.tool_action import with_goal_action_steps

    make = lerobot_train.make_pre_post_processors

    def make_with_goal(*args, **kwargs):
        pre, post = make(*args, **kwargs)
        return with_goal_action_steps(pre, post, goal_start, cubes)

    lerobot_train.make_pre_post_processors = make_with_goal


def main(argv: list[str] | None = None) -> None:
    """``lerobot-train`` with the in-memory frame table (for datasets without videos); on a training view of
    tool-space actions (``views.lowdim_view(tool_action=True)``) its checkpoints' postprocessor also carries the IK
    step (``rx200_learn.envs.tool_action``), on one of goal-relative actions (``goal_action=True``) the pipelines
    carry the goal's steps."""
    install()
    from lerobot.scripts import lerobot_train

    from rx200_learn.training.views import view_action_space, view_goal_cubes_layout, view_goal_start

    args = sys.argv[1:] if argv is None else argv
    root = _dataset_root(args)
    space = view_action_space(root) if root is not None else "joint"
    if space == "tool":
        _add_tool_action_step(lerobot_train)
    elif space == "goal":
        _add_goal_action_steps(lerobot_train, view_goal_start(root), view_goal_cubes_layout(root))
    sys.argv = [sys.argv[0], *args]
    lerobot_train.main()


if __name__ == "__main__":
    main()
