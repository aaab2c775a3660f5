"""Perception benchmark -> JSON: block detection ms per 1280x720 RGB-D frame (a typical task frame with 12
cubes and 2 distractors, and the dense 51-cube grid frame of the evaluation protocol), and calibration time.

    MUJOCO_GL=egl python benchmarks/perception.py --output=outputs/benchmarks/perception.json

One core: OpenCV and BLAS threads are pinned to 1.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import platform  # noqa: E402
import time  # noqa: E402
from dataclasses import dataclass  # noqa: E402

import cv2  # noqa: E402
import numpy as np  # noqa: E402
from _results import write_result  # noqa: E402

from rx200_learn.errors import fail, parse_config  # noqa: E402
from rx200_learn.eval.perception import GRID_Y, grid_points  # noqa: E402
from rx200_learn.sim import BlockSpec, Layout, PlacedBlock, SimConfig, SimWorld  # noqa: E402
from rx200_learn.sim.params import COLOURS  # noqa: E402
from rx200_learn.vision.detection import detect_blocks  # noqa: E402

PROG = "benchmarks/perception.py"


@dataclass
class PerceptionBenchConfig:
    """Perception benchmark -> JSON: block detection ms per 1280x720 RGB-D frame, and calibration time."""

    output: str = "outputs/benchmarks/perception.json"  # the result's JSON file
    repeats: int = 30  # detections timed per frame (calibrations: a tenth, at least 1)


def typical_layout(rng) -> Layout:
    blocks = []
    for i, c in enumerate(COLOURS):
        blocks.append(PlacedBlock(BlockSpec("cube", "large", c), -300 + 120 * i, 320, yaw=rng.uniform(-0.7, 0.7)))
        blocks.append(PlacedBlock(BlockSpec("cube", "small", c), -300 + 120 * i, 100, yaw=rng.uniform(-0.7, 0.7)))
    blocks += [PlacedBlock(BlockSpec("arch", colour="yellow"), -250, 210),
               PlacedBlock(BlockSpec("cylinder", colour="violet"), 150, 210)]
    return Layout.of(blocks)


def grid_layout(rng) -> Layout:
    return Layout.of([PlacedBlock(BlockSpec("cube", "large", COLOURS[GRID_Y.index(int(y))]), x, y,
                                  yaw=rng.uniform(-0.7, 0.7)) for x, y in grid_points()])


def time_detection(world, layout, repeats: int) -> dict:
    world.reset(layout, seed=0)
    world.step(0.1)
    rgb, depth, cam = world.render_rgb(), world.render_depth(), world.camera_model()
    detect_blocks(rgb, depth, cam, world.board)  # warm caches (ray maps, workspace mask)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        det = detect_blocks(rgb, depth, cam, world.board)
        times.append((time.perf_counter() - t0) * 1000)
    return {"blocks_in_frame": sum(b.spec.is_cube for b in layout.blocks), "detected": len(det.blocks),
            "ms_median": float(np.median(times)), "ms_min": float(np.min(times)), "ms_max": float(np.max(times))}


def time_calibration(world, repeats: int) -> dict | None:
    try:
        from rx200_learn.vision.calibration import calibrate
    except ImportError:
        return None
    world.reset(Layout(), seed=0)
    img = world.render_rgb()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        cal = calibrate(img, world.board, world.camera.intrinsics)
        times.append(time.perf_counter() - t0)
    dt, dr = cal.camera_pose_error(world.camera_model())
    return {"seconds_median": float(np.median(times)), "pose_error_mm": dt, "pose_error_deg": dr}


def main(argv=None) -> int:
    args = parse_config(PROG, PerceptionBenchConfig, argv)
    if args.repeats < 1:
        return fail(PROG, f"--repeats={args.repeats}: must be >= 1")
    cv2.setNumThreads(1)
    rng = np.random.default_rng(0)
    with SimWorld(SimConfig(pool_large=60)) as world:
        result = {
            "typical_frame": time_detection(world, typical_layout(rng), args.repeats),
            "grid_frame": time_detection(world, grid_layout(rng), args.repeats),
            "calibration": time_calibration(world, max(1, args.repeats // 10)),
            "machine": {"python": platform.python_version(), "opencv": cv2.__version__, "threads": 1,
                        "cpu": platform.machine()},
        }
    result["goals"] = {"typical_frame_le_10ms": result["typical_frame"]["ms_median"] <= 10.0}
    write_result(result, args.output)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
