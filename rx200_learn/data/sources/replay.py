"""The ``replay`` source: the actions of a dataset's episodes, from the same seed when the dataset has rx200 episode
records."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from rx200_learn.data.sources.base import Source, SourceConfig
from rx200_learn.errors import ConfigError
from rx200_learn.policies.replay import ReplayPolicy, episode_actions


@SourceConfig.register_subclass("replay")
@dataclass
class ReplaySourceConfig(SourceConfig):
    root: str = ""  # the dataset whose actions are replayed
    repo_id: str = "local/replay"
    episode: int = 0  # first episode replayed; recording episode i replays episode + i

    def check(self, backend_type: str) -> None:
        from rx200_learn.data.store import is_dataset

        if not self.root or not is_dataset(self.root):
            raise ConfigError(f"--source.root={self.root!r} is not a LeRobot dataset (no meta/info.json)")

    def build(self):
        return ReplaySource(self.root, self.repo_id, self.episode)


class ReplaySource(Source):
    name = "replay"
    settle_steps = 0  # the replayed episode already holds its settling steps

    def __init__(self, root: str, repo_id: str, first: int):
        from rx200_learn.data.store import read_records

        self.root, self.repo_id, self.first = root, repo_id, first
        self.records = {r["episode_index"]: r for r in read_records(root)}
        self.name = f"replay:{Path(root).resolve()}"

    def seed_for(self, index, seed):
        r = self.records.get(self.first + index)
        return int(r["seed"]) if r is not None else seed

    def policy(self, backend, seed, index):
        return ReplayPolicy(episode_actions(self.root, self.first + index, self.repo_id))

