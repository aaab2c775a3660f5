"""The same sharding on Ray: a local Ray instance started by the test (``ray start --head``)."""

import os
import secrets
import shutil
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from data_helpers import load, small_config, table

from rx200_learn.data.record import record
from rx200_learn.data.store import read_records
from rx200_learn.schema import ACTION_KEY, STATE_KEY

pytestmark = pytest.mark.slow
ray = pytest.importorskip("ray")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def ray_head(tmp_path_factory):
    exe = str(Path(sys.executable).with_name("ray"))
    port = _free_port()
    tmp = tmp_path_factory.mktemp("ray")
    # Ray >= 2.5x authenticates with a token: a fresh one for this instance, given to the head and to this process
    token = {"RAY_AUTH_TOKEN": secrets.token_hex(32)}
    saved = {k: os.environ.get(k) for k in token}
    os.environ.update(token)
    env = {**os.environ, "MUJOCO_GL": "egl", "HF_HUB_OFFLINE": "1", "RAY_USAGE_STATS_ENABLED": "0"}
    p = subprocess.run([exe, "start", "--head", f"--port={port}", "--num-cpus=2", "--include-dashboard=false",
                        "--disable-usage-stats", f"--temp-dir={tmp}"], env=env, capture_output=True, text=True,
                       timeout=180)
    assert p.returncode == 0, p.stderr[-2000:]
    try:
        yield f"127.0.0.1:{port}"
    finally:
        subprocess.run([exe, "stop", "--force"], env=env, capture_output=True, timeout=120)
        shutil.rmtree(tmp, ignore_errors=True)
        for k, v in saved.items():
            os.environ.pop(k) if v is None else os.environ.__setitem__(k, v)


def test_ray_shards_merge_in_seed_order_and_match_a_local_recording(ray_head, recorded, tmp_path):
    root = tmp_path / "ray"
    s = record(small_config(root, episodes=2, ray_address=ray_head))
    assert s["kept"] == 2 and [r["seed"] for r in read_records(root)] == [0, 1]
    assert load(root).num_episodes == 2
    a, b = table(recorded[0]), table(root)
    for k in (ACTION_KEY, STATE_KEY):
        np.testing.assert_array_equal(np.stack(a[k]), np.stack(b[k]))
