"""Shared recordings for the dataset tests."""

import pytest
from data_helpers import small_config

from rx200_learn.data.record import record


@pytest.fixture(scope="session")
def recorded(tmp_path_factory):
    """Two expert episodes (seeds 0, 1) recorded once for the session: (root, summary)."""
    root = tmp_path_factory.mktemp("rec") / "ds"
    return root, record(small_config(root))


@pytest.fixture(scope="session")
def recorded_truth(tmp_path_factory):
    """The same two episodes with the simulator's truth as environment_state (the ablation's layout)."""
    root = tmp_path_factory.mktemp("rec_truth") / "ds"
    return root, record(small_config(root, env_state="truth"))
