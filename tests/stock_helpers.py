"""Helpers for the tests that run LeRobot's stock commands in subprocesses (tests/ is on sys.path through its
conftest)."""

import os
from pathlib import Path

TESTTASKS = Path(__file__).parent / "envs"  # rx200_testtasks (the ReachTask the stock commands run)


def stock_tasks_env() -> dict:
    """The environment for a subprocess that must import rx200_testtasks."""
    return {**os.environ, "PYTHONPATH": os.pathsep.join([str(TESTTASKS), os.environ.get("PYTHONPATH", "")])}


def dataset_frames(root: Path):
    """Every frame of a LeRobot v3 dataset's parquet files, as one pandas DataFrame in file order."""
    import pandas as pd

    return pd.concat(pd.read_parquet(p) for p in sorted((Path(root) / "data").rglob("*.parquet")))
