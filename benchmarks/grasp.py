"""Grasp acceptance figures -> JSON: oracle pick, carry through the fastest move, place; slip statistics per cube
size over randomised trials (the acceptance test's protocol: start spot and yaw +-45 deg random).

    MUJOCO_GL=egl python benchmarks/grasp.py --trials=100 --seed=2024 --output=outputs/benchmarks/grasp.json
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from _results import write_result

from rx200_learn.errors import fail, parse_config
from rx200_learn.sim import SimWorld
from rx200_learn.sim.pick_place import random_trials

PROG = "benchmarks/grasp.py"


@dataclass
class GraspBenchConfig:
    """Grasp acceptance figures -> JSON: oracle pick, carry, place; slip statistics per cube size."""

    output: str = "outputs/benchmarks/grasp.json"  # the result's JSON file
    trials: int = 100  # randomised pick-carry-place trials per cube size
    seed: int = 2024  # seed of the first trial's start spot and yaw


def main(argv=None) -> int:
    args = parse_config(PROG, GraspBenchConfig, argv)
    if args.trials < 1:
        return fail(PROG, f"--trials={args.trials}: must be >= 1")
    result = {"trials_per_size": args.trials, "seed": args.seed}
    with SimWorld() as world:
        for size in ("small", "large"):
            t0 = time.perf_counter()
            rs = random_trials(world, size, args.trials, args.seed)
            slip = np.array([r.slip_mm for r in rs])
            result[size] = {
                "grasped": int(sum(r.grasped for r in rs)), "upright": int(sum(r.upright for r in rs)),
                "slip_mm": {"mean": float(slip.mean()), "p99": float(np.percentile(slip, 99)),
                            "max": float(slip.max()), "under_1mm": int((slip < 1.0).sum())},
                "slip_deg_max": float(max(r.slip_deg for r in rs)),
                "place_error_mm_median": float(np.median([r.place_error_mm for r in rs])),
                "carry_time_s_median": float(np.median([r.carry_time for r in rs])),
                "wall_s": time.perf_counter() - t0,
            }
    write_result(result, args.output)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
