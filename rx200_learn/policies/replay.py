"""Open-loop replay: a fixed action sequence as a Policy, and the action column of a recorded dataset episode."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from rx200_learn.errors import ConfigError


class ReplayPolicy:
    """Plays a fixed action sequence; done after the last one (record it with settle_steps=0)."""

    def __init__(self, actions: np.ndarray):
        self.actions = np.asarray(actions, np.float32)
        self.i = 0
        self.done = len(self.actions) == 0

    def reset(self, seed=None):
        self.i, self.done = 0, len(self.actions) == 0

    def select_action(self, obs):
        a = self.actions[min(self.i, len(self.actions) - 1)]
        self.i += 1
        self.done = self.i >= len(self.actions)
        return a.copy()


def episode_actions(root: str | Path, episode: int, repo_id: str = "local/replay") -> np.ndarray:
    """The action column (T, 6) of one episode of a dataset, read from its parquet files (no video decoding)."""
    import pyarrow.dataset as pa_ds

    table = pa_ds.dataset(str(Path(root) / "data"), format="parquet").to_table(
        columns=["action", "frame_index"], filter=pa_ds.field("episode_index") == episode)
    if table.num_rows == 0:
        raise ConfigError(f"{root}: has no episode {episode}")
    order = np.argsort(table.column("frame_index").to_numpy())
    return np.stack(table.column("action").to_numpy(zero_copy_only=False))[order].astype(np.float32)
