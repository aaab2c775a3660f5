"""Kinematics benchmark: FK/s, analytic IK solves/s (single and batch), against a numerical IK, as JSON.

    python benchmarks/kinematics.py --output=outputs/benchmarks/kinematics.json [--n=100000]

Runs on one core (BLAS/OpenMP threads pinned to 1 unless already set). Targets are the tool poses of random
joint vectors inside the limits, so every target is reachable; accuracy is the FK position error of the
returned solutions. The numerical IK is damped least squares on the space Jacobian from the home pose
(rx200_learn.kinematics.inverse_numerical) toward the same full pose.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import platform  # noqa: E402
import time  # noqa: E402
from dataclasses import dataclass  # noqa: E402

import numpy as np  # noqa: E402
from _results import write_result  # noqa: E402

from rx200_learn.errors import UnreachableError, fail, parse_config  # noqa: E402
from rx200_learn.kinematics import (  # noqa: E402
    default_model,
    forward,
    forward_batch,
    inverse,
    inverse_batch,
    inverse_numerical,
    target_pose,
    tool_pitch,
    tool_roll,
)

PROG = "benchmarks/kinematics.py"


@dataclass
class KinematicsBenchConfig:
    """Kinematics benchmark -> JSON: FK/s, analytic IK solves/s (single and batch), against a numerical IK."""

    output: str = "outputs/benchmarks/kinematics.json"  # the result's JSON file
    n: int = 100_000  # targets for the batch measurements
    n_single: int = 2000  # targets for the one-at-a-time measurements (at most n)
    n_numerical: int = 300  # targets for the numerical IK (at most n)
    seed: int = 0  # seed of the random joint vectors


def _rate(fn, n_items: int, min_time: float = 0.5) -> float:
    """Items per second of fn (which processes n_items), repeated for at least min_time s; best of runs."""
    best, spent = float("inf"), 0.0
    while spent < min_time:
        t0 = time.perf_counter()
        fn()
        dt = time.perf_counter() - t0
        best, spent = min(best, dt), spent + dt
    return n_items / best


def run(n: int, n_single: int, n_numerical: int, seed: int) -> dict:
    m = default_model()
    rng = np.random.default_rng(seed)
    q = rng.uniform(m.joint_lower, m.joint_upper, (n, 5))
    T = forward_batch(q)
    keep = np.hypot(T[:, 0, 3], T[:, 1, 3]) > 1e-3
    q, T = q[keep], T[keep]
    P, pitch, roll = T[:, :3, 3], tool_pitch(T), tool_roll(T)
    n = len(q)

    out: dict = {"n_targets": n, "seed": seed}
    out["fk_single_per_s"] = _rate(lambda: [forward(qi) for qi in q[:n_single]], n_single)
    out["fk_batch_per_s"] = _rate(lambda: forward_batch(q), n)

    out["ik_single_per_s"] = _rate(
        lambda: [inverse(P[i], pitch[i], roll[i]) for i in range(n_single)], n_single)
    out["ik_batch_per_s"] = _rate(lambda: inverse_batch(P, pitch, roll), n)
    b = inverse_batch(P, pitch, roll)
    sols, owner = b.q[b.valid], np.nonzero(b.valid)[0]
    err = np.linalg.norm(forward_batch(sols)[:, :3, 3] - P[owner], axis=1)
    out["ik_analytic_reachable_fraction"] = float(b.reachable.mean())
    out["ik_analytic_max_error_mm"] = float(err.max())
    out["ik_analytic_solutions_per_target"] = float(b.valid.sum(1).mean())

    # pitch search on board-level targets (the expert's case), 50..450 mm from the base, z 0..100 mm
    m_search = min(n, 5000)
    rad, az = rng.uniform(50, 450, m_search), rng.uniform(-np.pi / 2, np.pi / 2, m_search)
    Pb = np.stack([-rad * np.sin(az), rad * np.cos(az), rng.uniform(0, 100, m_search)], 1)

    def single_search():
        for p in Pb[:200]:
            try:
                inverse(p)
            except UnreachableError:
                pass

    out["ik_pitch_search_single_per_s"] = _rate(single_search, 200)
    out["ik_pitch_search_batch_per_s"] = _rate(lambda: inverse_batch(Pb), m_search)
    out["ik_pitch_search_reachable_fraction"] = float(inverse_batch(Pb).reachable.mean())

    idx = np.arange(n_numerical)
    res, times = [], []
    for i in idx:
        t0 = time.perf_counter()
        res.append(inverse_numerical(target_pose(P[i], pitch[i], roll[i])))
        times.append(time.perf_counter() - t0)
    t_num = float(np.mean(times))
    conv = np.array([r[1] for r in res])
    err_num = np.array([np.linalg.norm(forward(r[0])[:3, 3] - P[i]) for r, i in zip(res, idx, strict=True)])
    out["numerical"] = {
        "method": "damped least squares on the space Jacobian, start at home, tol 1e-6 mm / 1e-9 rad",
        "n_targets": int(n_numerical),
        "solves_per_s": 1.0 / t_num,
        "median_seconds_per_solve": float(np.median(times)),
        "converged_fraction": float(conv.mean()),
        "median_iterations": float(np.median([r[2] for r in res])),
        "max_error_mm_converged": float(err_num[conv].max()) if conv.any() else None,
        "median_error_mm_all": float(np.median(err_num)),
    }
    out["speedup_batch_vs_numerical"] = out["ik_batch_per_s"] * t_num
    out["speedup_single_vs_numerical"] = out["ik_single_per_s"] * t_num
    out["goals"] = {
        "batch_ik_ge_1e5_per_s": out["ik_batch_per_s"] >= 1e5,
        "batch_ge_100x_numerical": out["speedup_batch_vs_numerical"] >= 100,
        "accuracy_equal_or_better": out["ik_analytic_max_error_mm"]
        <= max(1e-6, out["numerical"]["max_error_mm_converged"] or 0.0),
    }
    out["machine"] = {"python": platform.python_version(), "numpy": np.__version__, "cpu": platform.processor()
                      or platform.machine(), "threads": os.environ.get("OMP_NUM_THREADS")}
    return out


def main(argv=None) -> int:
    args = parse_config(PROG, KinematicsBenchConfig, argv)
    if min(args.n, args.n_single, args.n_numerical) < 1:
        return fail(PROG, f"--n={args.n} --n_single={args.n_single} --n_numerical={args.n_numerical}: each must "
                          "be >= 1")
    result = run(args.n, min(args.n_single, args.n), min(args.n_numerical, args.n), args.seed)
    write_result(result, args.output)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
