"""Perceived object state benchmark -> JSON: how close the object state a policy sees (the camera pipeline's
tracker, rx200_learn.vision.object_state) is to the simulator's truth, and what it costs per control step.

    MUJOCO_GL=egl python benchmarks/perceived_state.py --episodes=20 --workers=2 \\
        --output=benchmarks/results/perceived_state/perceived_state.json

Expert episodes (the scripted expert through its own camera) of click_to_grab and pick_and_sort at levels 1 and 4
(``--cells``), seeds ``--seed`` + i, in the env with env_state=perceived (``--realism=true``: the L515-like
imperfect camera for the env and the expert). Every control step, the present slots of
the perceived state are matched to the truth's cubes (Hungarian on the 3-D distance, gated at GATE_MM); each slot's
cube is the one it matched first. Per frame and slot, by the slot's flags: seen (detected at the last look),
occluded (kept from an earlier look), held (following the tool): position error (mm, cube centre) and yaw error (deg,
modulo 90). Counted per cell: slot swaps (a slot matched to another cube than its own), missed cubes (a truth cube
on the board with no matched slot, per frame) and false cubes (a present slot matching no cube, per frame).
Cost: CPU seconds of the perceiving thread per control step (time.thread_time, so other processes' load does not
count), split into perception (detection + tracking) and the frames (the simulator's render of the 640x360 RGB-D
stream, which a real camera delivers); the calibration (once per env) is reported apart. One core per worker:
OpenCV and BLAS threads are pinned to 1.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import math  # noqa: E402
import multiprocessing as mp  # noqa: E402
import platform  # noqa: E402
import time  # noqa: E402
from concurrent.futures import ProcessPoolExecutor  # noqa: E402
from dataclasses import dataclass  # noqa: E402

import numpy as np  # noqa: E402
from _results import write_result  # noqa: E402

from rx200_learn.errors import fail, parse_config  # noqa: E402

CELLS = ("click_to_grab:1", "click_to_grab:4", "pick_and_sort:1", "pick_and_sort:4")
GATE_MM = 40.0  # a slot further than this from every truth cube is a false cube
FLAGS = ("seen", "occluded", "held")
PROG = "benchmarks/perceived_state.py"


@dataclass
class PerceivedStateConfig:
    """Perceived object state benchmark -> JSON: error against the simulator's truth and CPU cost per step."""

    episodes: int = 20  # expert episodes per cell
    seed: int = 0  # the first episode's seed (seed + i)
    cells: str = ",".join(CELLS)  # task:level,... (comma-separated)
    workers: int = 1  # worker processes (one core each)
    realism: bool = False  # the L515-like imperfect camera (rx200_learn.sim.camera_realism) for env and expert
    output: str = "outputs/benchmarks/perceived_state.json"  # the result's JSON file


def _match(perceived: np.ndarray, truth: np.ndarray) -> list[tuple[int, int, float]]:
    """(slot, truth cube, distance) pairs of the optimal assignment within GATE_MM."""
    from scipy.optimize import linear_sum_assignment

    if not len(perceived) or not len(truth):
        return []
    d = np.linalg.norm(perceived[:, None, :] - truth[None, :, :], axis=2)
    rows, cols = linear_sum_assignment(d)
    return [(int(r), int(c), float(d[r, c])) for r, c in zip(rows, cols, strict=True) if d[r, c] <= GATE_MM]


def _yaw_err_deg(a: float, b: float) -> float:
    return abs(math.degrees((a - b + math.pi / 4) % (math.pi / 2) - math.pi / 4))


def run_cell(task: str, level: int, seeds: list[int], realism: bool = False) -> dict:
    """Worker: one env, the expert on each seed; per-frame errors and counts."""
    import gymnasium as gym

    import rx200_learn  # noqa: F401
    from rx200_learn.envs.registration import env_id
    from rx200_learn.envs.rollout import run_policy
    from scripted_experts.runner import make_expert

    env = gym.make(env_id(task), level=level, render_pixels=False, env_state="perceived", realism=realism)
    u = env.unwrapped
    t0 = time.thread_time()
    env.reset(seed=seeds[0])  # the first reset calibrates: timed apart
    calibrate_s = time.thread_time() - t0
    u.perception.timing.update(steps=0, looks=0, perception_cpu_s=0.0, frames_cpu_s=0.0)
    errors = {f: {"mm": [], "deg": []} for f in FLAGS}
    counts = {"frames": 0, "swaps": 0, "missed_frames": 0, "false_frames": 0, "cube_frames": 0,
              "missed_at_start": 0, "cubes_at_start": 0}
    successes = 0
    for seed in seeds:
        identity: dict[int, int] = {}
        last: dict[int, int] = {}

        def frame(obs, first: bool = False, identity=identity, last=last) -> None:
            B = u.max_blocks
            s = obs["environment_state"]
            slots = s[:5 * B].reshape(B, 5)
            status = s[5 * B + u.goal_size:5 * B + u.goal_size + 3 * B].reshape(B, 3)
            cubes = [b for b in u.world.block_states() if b.block.spec.is_cube and b.position[2] > -5]
            truth = np.array([b.position for b in cubes]) if cubes else np.zeros((0, 3))
            yaws = [b.yaw for b in cubes]
            present = np.flatnonzero(slots[:, 4] > 0.5)
            pairs = _match(slots[present, :3].astype(float), truth)
            counts["frames"] += 1
            counts["cube_frames"] += len(cubes)
            counts["missed_frames"] += len(cubes) - len(pairs)
            counts["false_frames"] += len(present) - len(pairs)
            if first:
                counts["cubes_at_start"] += len(cubes)
                counts["missed_at_start"] += len(cubes) - len(pairs)
            for r, c, dist in pairs:
                i = int(present[r])
                identity.setdefault(i, c)
                if identity[i] != c and last.get(i) != c:
                    counts["swaps"] += 1
                last[i] = c
                flag = "held" if status[i, 1] > 0.5 else "seen" if status[i, 0] > 0.5 else "occluded"
                errors[flag]["mm"].append(dist)
                errors[flag]["deg"].append(_yaw_err_deg(float(slots[i, 3]), yaws[c]))

        obs, _ = env.reset(seed=seed)
        frame(obs, first=True)
        rec = run_policy(env, lambda: make_expert(env), seed, on_step=lambda o, a, i: frame(o))
        successes += rec.success
    t = u.perception.timing
    env.close()
    return {"task": task, "level": level, "seeds": seeds, "expert_successes": successes, "errors": errors,
            "counts": counts, "timing": dict(t), "calibrate_cpu_s": calibrate_s}


def _stats(values: list[float]) -> dict:
    if not values:
        return {"n": 0}
    v = np.asarray(values)
    return {"n": int(len(v)), "median": round(float(np.median(v)), 3), "p95": round(float(np.percentile(v, 95)), 3),
            "max": round(float(v.max()), 3)}


def summarise(parts: list[dict]) -> dict:
    """Join a cell's worker results into figures."""
    errors = {f: {"mm": [], "deg": []} for f in FLAGS}
    counts: dict[str, int] = {}
    timing = {"steps": 0, "looks": 0, "perception_cpu_s": 0.0, "frames_cpu_s": 0.0}
    for p in parts:
        for f in FLAGS:
            for k in ("mm", "deg"):
                errors[f][k] += p["errors"][f][k]
        for k, v in p["counts"].items():
            counts[k] = counts.get(k, 0) + v
        for k in timing:
            timing[k] += p["timing"][k]
    steps = max(timing["steps"], 1)
    return {
        "episodes": sum(len(p["seeds"]) for p in parts),
        "expert_successes": sum(p["expert_successes"] for p in parts),
        "position_error_mm": {f: _stats(errors[f]["mm"]) for f in FLAGS},
        "yaw_error_deg": {f: _stats(errors[f]["deg"]) for f in FLAGS},
        "slot_swaps": counts["swaps"],
        "missed_cube_frame_fraction": round(counts["missed_frames"] / max(counts["cube_frames"], 1), 5),
        "missed_cubes_at_start": counts["missed_at_start"], "cubes_at_start": counts["cubes_at_start"],
        "false_cube_frames_per_frame": round(counts["false_frames"] / max(counts["frames"], 1), 5),
        "frames": counts["frames"],
        "cost_per_step_ms": {
            "perception": round(1000 * timing["perception_cpu_s"] / steps, 3),
            "frames_render_sim_only": round(1000 * timing["frames_cpu_s"] / steps, 3),
            "looks_per_step": round(timing["looks"] / steps, 4)},
        "calibrate_cpu_s": round(max(p["calibrate_cpu_s"] for p in parts), 3),
    }


def main(argv=None) -> int:
    a = parse_config(PROG, PerceivedStateConfig, argv)
    if a.episodes < 1 or a.workers < 1:
        return fail(PROG, "--episodes and --workers must be >= 1")
    from rx200_learn.tasks.base import LEVELS
    from rx200_learn.tasks.registry import task_names

    cells = []
    for c in a.cells.split(","):
        task, _, level = c.partition(":")
        if task not in task_names() or not level.isdigit() or int(level) not in LEVELS:
            return fail(PROG, f"--cells: {c!r} is not task:level (tasks {', '.join(task_names())}; levels "
                              f"{', '.join(map(str, LEVELS))})")
        cells.append((task, int(level)))
    seeds = list(range(a.seed, a.seed + a.episodes))
    per = math.ceil(len(seeds) / a.workers)
    jobs = [(t, lv, seeds[i:i + per], a.realism) for t, lv in cells for i in range(0, len(seeds), per)]
    t0 = time.time()
    load_before = os.getloadavg()
    if a.workers == 1:
        results = [run_cell(*j) for j in jobs]
    else:
        with ProcessPoolExecutor(a.workers, mp_context=mp.get_context("spawn")) as pool:
            results = list(pool.map(run_cell, *zip(*jobs, strict=True)))
    out = {"benchmark": "perceived_state", "machine": platform.machine(), "cpu_count": os.cpu_count(),
           "workers": a.workers, "realism": a.realism, "load_average_before": [round(x, 2) for x in load_before],
           "load_average_after": [round(x, 2) for x in os.getloadavg()], "wall_s": round(time.time() - t0, 1),
           "gate_mm": GATE_MM, "cells": {}}
    for t, lv in cells:
        out["cells"][f"{t}:{lv}"] = summarise([r for r in results if (r["task"], r["level"]) == (t, lv)])
    steps = [(c["cost_per_step_ms"]["perception"], c["frames"]) for c in out["cells"].values()]
    out["perception_ms_per_step_all"] = round(sum(ms * n for ms, n in steps) / max(sum(n for _, n in steps), 1), 3)
    write_result(out, a.output)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
