"""Helpers for the dataset tests: tiny images (64x36), click_to_grab level 1 (~7 sim s an episode)."""

import os
from pathlib import Path

os.environ.setdefault("SVT_LOG", "1")

from rx200_learn.data.record import DatasetConfig, RecordConfig  # noqa: E402

SMALL = {"task": "click_to_grab", "level": 1, "obs_height": 36, "obs_width": 64, "progress": False}


def small_config(root: Path, episodes: int = 2, seed: int = 0, **kw) -> RecordConfig:
    """A tiny click_to_grab recording into ``root``; keyword arguments override RecordConfig fields."""
    dataset = kw.pop("dataset", {})
    return RecordConfig(**{**SMALL, "episodes": episodes, "seed": seed, **kw},
                        dataset=DatasetConfig(repo_id="local/test", root=str(root), **dataset))


def load(root: Path, repo_id: str = "local/test"):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    return LeRobotDataset(repo_id, root=root, video_backend="pyav")


def table(root: Path):
    """The dataset's frames as a pandas DataFrame (parquet only, in index order)."""
    import pandas as pd

    files = sorted((Path(root) / "data").glob("*/*.parquet"))
    return pd.concat([pd.read_parquet(f) for f in files]).sort_values("index").reset_index(drop=True)
