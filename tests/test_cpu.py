"""Parallel workers share the cores: torch's intra-op threads per worker."""

import os
import subprocess
import sys


def _threads_after_share(workers: int, env: dict) -> str:
    code = ("import torch; from rx200_learn.cpu import share_cpu; "
            f"n = share_cpu({workers}); print(n, torch.get_num_threads())")
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                          env=env).stdout.split()


def test_each_worker_gets_its_share_of_the_cores_and_a_users_setting_is_kept():
    env = {k: v for k, v in os.environ.items() if k != "OMP_NUM_THREADS"}
    share = str(max(1, (os.cpu_count() or 1) // 2))
    assert _threads_after_share(2, env) == [share, share]  # torch was imported first: set directly
    assert _threads_after_share(64, env) == ["1", "1"]
    assert _threads_after_share(1, {**env, "OMP_NUM_THREADS": "1"}) == ["1", "1"]  # not raised to the cores
