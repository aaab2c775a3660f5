"""Evaluation metrics: success rates with Wilson score intervals."""

from __future__ import annotations

import math


def wilson_interval(successes: int, n: int, z: float = 1.959964) -> tuple[float, float]:
    """Wilson score interval (95 % by default) of a success rate; (0, 1) for n = 0."""
    if n <= 0:
        return 0.0, 1.0
    p = successes / n
    denom = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return max(0.0, centre - half), min(1.0, centre + half)


def mcnemar_exact(only_a: int, only_b: int) -> float:
    """Two-sided exact McNemar p-value for paired successes: ``only_a`` seeds solved by A alone, ``only_b`` by
    B alone (a binomial test of the discordant pairs at 1/2); 1.0 when there are none."""
    n = only_a + only_b
    if n == 0:
        return 1.0
    k = min(only_a, only_b)
    tail = sum(math.comb(n, i) for i in range(k + 1)) / 2.0 ** n
    return min(1.0, 2.0 * tail)


def paired(a: dict[int, bool], b: dict[int, bool]) -> dict:
    """Success of two policies on the seeds both ran: counts, the seeds only one solves, McNemar's p."""
    seeds = sorted(set(a) & set(b))
    only_a = [s for s in seeds if a[s] and not b[s]]
    only_b = [s for s in seeds if b[s] and not a[s]]
    both = sum(a[s] and b[s] for s in seeds)
    return {"n": len(seeds), "both": both, "neither": len(seeds) - both - len(only_a) - len(only_b),
            "only_a": only_a, "only_b": only_b,
            "difference_pc": 100.0 * (len(only_a) - len(only_b)) / len(seeds) if seeds else 0.0,
            "mcnemar_p": mcnemar_exact(len(only_a), len(only_b))}
