"""The work of ``rx200-perception-eval`` (its command line: ``rx200_learn.scripts.rx200_perception_eval``): the paper's
perception protocols in the simulator, written as JSON, Markdown and images.

grid (the paper's Table II set-up): cubes of one size on the grid x = -400..400 step 100, y = -125..375 step 100,
one colour per row, random yaw; per colour and size: average / max position error of the top-face centre (mm),
detection rate, false positives, and a heatmap like the paper's Fig. 7. Grid points under the sleeping arm
(x = 0, y < 100: its base, folded upper arm and gripper) are skipped.
stacks (the paper's reconstruction test): stacks of 0, 1, 2, 4, 6 small cubes at five spots; the world point
of the stack's top (pixel + median depth of a 5x5 patch -> world, like hovering the cursor in the GUI; the depth
fitted to the board's plane first, as the detector does) against the truth, per axis.

The camera is calibrated first from the AprilTags of the empty board (``--camera=calibrated``, the default), as
a user would; ``--camera=oracle`` uses the simulator's true pose instead (for ablations).

``--realism=true`` renders the camera as imperfect as the real L515 (rx200_learn.sim.camera_realism: lens
distortion, colour noise and drift, compression, time-of-flight depth noise, holes and flying pixels). The
calibrated camera then takes its intrinsics and distortion from a checkerboard calibration (15 rendered views through
the same camera) before the AprilTags, as a user of a distorted camera would; the oracle camera carries the true
distortion.
"""

from __future__ import annotations

import json
import math
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from rx200_learn.errors import check_writable
from rx200_learn.sim import BlockSpec, Layout, PlacedBlock, Randomization, SimConfig, SimWorld
from rx200_learn.sim.params import COLOURS
from rx200_learn.vision.camera import CameraModel
from rx200_learn.vision.detection import detect_blocks
from rx200_learn.vision.frame_correction import correct_depth
from rx200_learn.vision.reconstruction import pixel_to_world

GRID_X = tuple(range(-400, 401, 100))
GRID_Y = tuple(range(-125, 376, 100))
STACK_SPOTS = ((0.0, 175.0), (-300.0, -75.0), (300.0, -75.0), (300.0, 325.0), (-300.0, 325.0))
STACK_HEIGHTS = (0, 1, 2, 4, 6)
MATCH_RADIUS = 15.0  # mm: a detection further than this from every block is a false positive


@dataclass
class PerceptionEvalConfig:
    protocol: str = "grid"  # grid | stacks
    seed: int = 0
    output_dir: str = "outputs/perception_eval"
    randomize: bool = False  # lighting randomisation
    camera: str = "calibrated"  # calibrated (from the AprilTags) | oracle (the simulator's true pose)
    repeats: int = 1  # frames per size (grid) or per height (stacks), fresh yaws and noise each
    tag_family: str | None = None
    realism: bool = False  # the L515-like imperfect camera (lens, colour and depth effects)
    checkerboard_views: int = 15  # --realism with --camera=calibrated: views for the intrinsics calibration


def grid_points() -> list[tuple[float, float]]:
    return [(x, y) for y in GRID_Y for x in GRID_X if not (x == 0 and y < 100)]


def _world(cfg: PerceptionEvalConfig) -> SimWorld:
    rnd = Randomization(lighting=0.35) if cfg.randomize else Randomization()
    return SimWorld(SimConfig(pool_large=60, pool_small=60, tag_family=cfg.tag_family, randomization=rnd,
                              realism=cfg.realism))


def _camera(world: SimWorld, cfg: PerceptionEvalConfig, seed: int) -> tuple[CameraModel, dict]:
    world.reset(Layout(), seed=seed)
    if cfg.camera == "oracle":
        return world.camera_model(), {"source": "oracle"}
    from rx200_learn.vision.calibration import calibrate

    t0 = time.perf_counter()
    intrinsics, distortion, info = world.camera.intrinsics, None, {"source": "calibrated"}
    if cfg.realism:
        from rx200_learn.sim.checkerboard import render_checkerboard_views
        from rx200_learn.vision.calibration import calibrate_intrinsics

        views = render_checkerboard_views(cfg.checkerboard_views, np.random.default_rng([seed, 7]),
                                          realism=world.realism)
        ic = calibrate_intrinsics(views)
        intrinsics, distortion = ic.intrinsics, ic.distortion
        info["checkerboard"] = {"views": ic.n_views, "rms_px": ic.rms_px, "K": intrinsics.K.tolist(),
                                "distortion": np.asarray(distortion).tolist(),
                                "true_distortion": list(world.realism.distortion)}
    cal = calibrate(world.render_rgb(), world.board, intrinsics, distortion)
    dt, dr = cal.camera_pose_error(world.camera_model())
    info.update({"seconds": time.perf_counter() - t0, "pose_error_mm": dt, "pose_error_deg": dr,
                 "reprojection_rms_px": cal.reprojection_rms_px})
    return cal.camera, info


def run_grid(cfg: PerceptionEvalConfig) -> dict:
    rng = np.random.default_rng(cfg.seed)
    points = grid_points()
    per: dict[str, dict] = {f"{c}/{s}": {"errors": [], "found": 0, "n": 0, "false_positives": 0}
                            for s in ("large", "small") for c in COLOURS}
    cells: dict[str, dict] = {}
    timings = []
    with _world(cfg) as world:
        camera, cam_info = _camera(world, cfg, cfg.seed)
        frames = [(r, s) for r in range(cfg.repeats) for s in ("large", "small")]
        for _r, size in tqdm(frames, desc="grid frames", unit="frame", disable=not sys.stderr.isatty()):
            blocks = []
            for x, y in points:
                colour = COLOURS[GRID_Y.index(int(y))]
                blocks.append(PlacedBlock(BlockSpec("cube", size, colour), x, y, yaw=rng.uniform(-0.78, 0.78)))
            layout = Layout.of(blocks)
            world.reset(layout, seed=int(rng.integers(2**31)))
            world.step(0.1)
            rgb, depth = world.render_rgb(), world.render_depth()
            t0 = time.perf_counter()
            det = detect_blocks(rgb, depth, camera, world.board)
            timings.append((time.perf_counter() - t0) * 1000)
            used = set()
            for state in world.block_states():
                b = state.block
                key = f"{b.spec.colour}/{size}"
                top = state.position + [0, 0, b.spec.dimensions()[2] / 2]
                per[key]["n"] += 1
                best, best_d = None, MATCH_RADIUS
                for j, d in enumerate(det.blocks):
                    dd = math.hypot(d.position[0] - top[0], d.position[1] - top[1])
                    if j not in used and dd < best_d:
                        best, best_d = j, dd
                cell = cells.setdefault(f"{size}:{b.x:.0f},{b.y:.0f}", {"errors": [], "missed": 0})
                if best is None or det.blocks[best].colour != b.spec.colour or det.blocks[best].size != size:
                    cell["missed"] += 1
                    continue
                used.add(best)
                err = float(np.linalg.norm(np.array(det.blocks[best].position) - top))
                per[key]["errors"].append(err)
                per[key]["found"] += 1
                cell["errors"].append(err)
            for j, d in enumerate(det.blocks):
                if j not in used:
                    per[f"{d.colour}/{d.size}"]["false_positives"] += 1
    per_class = {k: _summary(v["errors"], v["found"], v["n"], v["false_positives"]) for k, v in per.items()}
    all_err = [e for v in per.values() for e in v["errors"]]
    overall = _summary(all_err, sum(v["found"] for v in per.values()), sum(v["n"] for v in per.values()),
                       sum(v["false_positives"] for v in per.values()))
    return {"protocol": "grid", "camera": cam_info, "overall": overall, "per_class": per_class,
            "cells": {k: {"avg_error_mm": float(np.mean(v["errors"])) if v["errors"] else None, "missed": v["missed"]}
                      for k, v in cells.items()},
            "detection_ms": {"mean": float(np.mean(timings)), "max": float(np.max(timings)),
                             "blocks_per_frame": len(points)}}


def _summary(errors, found, n, fp) -> dict:
    return {"avg_error_mm": float(np.mean(errors)) if errors else None,
            "max_error_mm": float(np.max(errors)) if errors else None,
            "detection_rate": found / n if n else None, "false_positives": int(fp), "n": int(n)}


def run_stacks(cfg: PerceptionEvalConfig) -> dict:
    rng = np.random.default_rng(cfg.seed)
    rows = []
    with _world(cfg) as world:
        camera, cam_info = _camera(world, cfg, cfg.seed)
        for r in range(cfg.repeats):
            for height in STACK_HEIGHTS:
                blocks = []
                for k, (x, y) in enumerate(STACK_SPOTS):
                    specs = [BlockSpec("cube", "small", COLOURS[(k + i) % 6]) for i in range(height)]
                    blocks += Layout.stack(specs, x, y, yaw=rng.uniform(-0.78, 0.78))
                world.reset(Layout.of(blocks), seed=int(rng.integers(2**31)))
                world.step(0.2)
                depth = world.render_depth()
                det = detect_blocks(world.render_rgb(), depth, camera, world.board)
                depth = correct_depth(depth, camera, world.board)  # as the detector does
                states = world.block_states()
                for x, y in STACK_SPOTS:
                    on_spot = [s for s in states if math.hypot(s.position[0] - x, s.position[1] - y) < 20]
                    top_z = max((s.position[2] + 12.5 for s in on_spot), default=0.0)
                    truth = np.array([x, y, top_z])
                    uv, _ = camera.project(truth[None])
                    world_pt = pixel_to_world(uv, depth, camera)[0]
                    row = {"repeat": r, "height": height, "spot": [x, y], "truth": truth.tolist(),
                           "reconstructed": world_pt.tolist(), "error_mm": (world_pt - truth).tolist()}
                    near = [d for d in det.blocks if math.hypot(d.position[0] - x, d.position[1] - y) < 15]
                    if height and near:
                        row["detected_error_mm"] = (np.array(near[0].position) - truth).tolist()
                        row["detected_level"] = near[0].level
                    rows.append(row)
    err = np.array([r["error_mm"] for r in rows])
    det_err = np.array([r["detected_error_mm"] for r in rows if "detected_error_mm" in r])
    levels_ok = [r.get("detected_level") == r["height"] for r in rows if r["height"]]
    return {"protocol": "stacks", "camera": cam_info, "rows": rows,
            "overall": {"max_abs_error_mm_per_axis": np.abs(err).max(0).tolist(),
                        "max_error_mm": float(np.abs(err).max()),
                        "avg_error_norm_mm": float(np.linalg.norm(err, axis=1).mean()),
                        "detected_max_abs_error_mm_per_axis": np.abs(det_err).max(0).tolist() if len(det_err) else None,
                        "stack_level_accuracy": float(np.mean(levels_ok)) if levels_ok else None}}


def write_grid_report(result: dict, out: Path) -> None:
    lines = ["| colour/size | avg error (mm) | max error (mm) | detection rate | false positives |",
             "|---|---|---|---|---|"]
    for k, v in list(result["per_class"].items()) + [("overall", result["overall"])]:
        avg = "-" if v["avg_error_mm"] is None else f"{v['avg_error_mm']:.2f}"
        mx = "-" if v["max_error_mm"] is None else f"{v['max_error_mm']:.2f}"
        lines.append(f"| {k} | {avg} | {mx} | {v['detection_rate']:.3f} | {v['false_positives']} |")
    (out / "perception_eval.md").write_text("\n".join(lines) + "\n")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(12, 4.5))
    for ax, size in zip(axes, ("large", "small"), strict=True):
        grid = np.full((len(GRID_Y), len(GRID_X)), np.nan)
        for i, y in enumerate(GRID_Y):
            for j, x in enumerate(GRID_X):
                c = result["cells"].get(f"{size}:{x},{y}")
                if c and c["avg_error_mm"] is not None:
                    grid[i, j] = c["avg_error_mm"]
        im = ax.imshow(grid, origin="lower", cmap="viridis", vmin=0, vmax=max(3.0, np.nanmax(grid)),
                       extent=(-450, 450, -175, 425))
        for i, y in enumerate(GRID_Y):
            for j, x in enumerate(GRID_X):
                txt = "-" if np.isnan(grid[i, j]) else f"{grid[i, j]:.1f}"
                ax.text(x, y, txt, ha="center", va="center", color="w", fontsize=7)
        ax.set_yticks(list(GRID_Y), [f"{y}\n{COLOURS[i]}" for i, y in enumerate(GRID_Y)], fontsize=7)
        ax.set_xticks(list(GRID_X))
        ax.set_title(f"{size} cubes: position error (mm)")
        fig.colorbar(im, ax=ax, shrink=0.8)
    fig.tight_layout()
    fig.savefig(out / "heatmap.png", dpi=110)
    plt.close(fig)


def write_stacks_report(result: dict, out: Path) -> None:
    lines = ["| stack height | spot | error x | error y | error z (mm) |", "|---|---|---|---|---|"]
    for r in result["rows"]:
        ex, ey, ez = r["error_mm"]
        lines.append(f"| {r['height']} | ({r['spot'][0]:.0f}, {r['spot'][1]:.0f}) | {ex:.2f} | {ey:.2f} | {ez:.2f} |")
    (out / "perception_eval.md").write_text("\n".join(lines) + "\n")


def run(cfg: PerceptionEvalConfig) -> dict:
    if cfg.protocol not in ("grid", "stacks"):
        raise ValueError(f"--protocol must be grid or stacks, got {cfg.protocol!r}")
    if cfg.camera not in ("calibrated", "oracle"):
        raise ValueError(f"--camera must be calibrated or oracle, got {cfg.camera!r}")
    if cfg.repeats < 1:
        raise ValueError(f"--repeats must be >= 1, got {cfg.repeats}")
    if cfg.realism and cfg.camera == "calibrated" and cfg.checkerboard_views < 3:
        raise ValueError(f"--checkerboard_views must be >= 3 (the intrinsics calibration under --realism), got "
                         f"{cfg.checkerboard_views}")
    check_writable("--output_dir", cfg.output_dir)
    t0 = time.perf_counter()
    result = run_grid(cfg) if cfg.protocol == "grid" else run_stacks(cfg)
    result["config"] = asdict(cfg)
    result["seconds"] = time.perf_counter() - t0
    out = Path(cfg.output_dir)
    out.mkdir(parents=True, exist_ok=True)
    (out / "perception_eval.json").write_text(json.dumps(result, indent=2))
    (write_grid_report if cfg.protocol == "grid" else write_stacks_report)(result, out)
    return result
