"""The CPU shared by the platform's parallel worker processes (rx200-eval and rx200-record ``--workers``)."""

from __future__ import annotations

import contextlib
import os
import sys


def share_cpu(workers: int) -> int:
    """Give this worker process, one of ``workers`` running at once, its share of the cores for torch's intra-op
    threads: max(1, cores // workers), returned. Torch's default, every core in every worker, oversubscribes the CPU:
    OpenMP's threads spin waiting on one another, and a state ACT's step took 340 ms instead of 6 ms in each of two
    evaluation workers on 2 cores beside another job. An ``OMP_NUM_THREADS`` the user set is kept."""
    if "OMP_NUM_THREADS" in os.environ:
        return int(os.environ["OMP_NUM_THREADS"])
    threads = max(1, (os.cpu_count() or 1) // max(1, int(workers)))
    os.environ["OMP_NUM_THREADS"] = str(threads)  # torch imported later in this process reads it
    if "torch" in sys.modules:  # already imported (a forked worker): set it directly
        sys.modules["torch"].set_num_threads(threads)
    return threads


def stop_workers(pool) -> None:
    """End a ``concurrent.futures.ProcessPoolExecutor`` now: kill its worker processes (a stop signal reaches the
    parent only when sent by a service manager, and waiting for the chunks in flight can take minutes), drop the
    queued jobs, and reap the workers. What was committed stays: the recorder's shards are crash-safe (every
    committed episode), the evaluator's journal holds the chunks that had finished (the episodes of a chunk in flight
    are lost with its worker)."""
    for proc in list((getattr(pool, "_processes", None) or {}).values()):
        with contextlib.suppress(Exception):
            proc.kill()
    pool.shutdown(wait=True, cancel_futures=True)
