"""The work of ``rx200-calibrate`` (its command line: ``rx200_learn.scripts.rx200_calibrate``): the paper's Calibrate
button. Detect the board's AprilTags, solve the camera pose with solvePnP, compute the homography that rectifies the
board, print the result and save it.

Writes calibration.yaml (load it with rx200_learn.vision.calibration.load_calibration, or as a camera config
with rx200_learn.vision.camera.load_camera), tags.png (detections drawn) and rectified.png (the top-down board).
``--intrinsics=factory`` (default) uses K from rx200_learn/configs/scene/camera.yaml, as the paper did; ``checkerboard``
first calibrates K and distortion from ``--views`` rendered checkerboard poses. ``--realism=true`` (with
``checkerboard``) renders the camera as imperfect as the real L515, lens distortion included.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from rx200_learn.errors import RX200Error, check_writable


@dataclass
class CalibrateConfig:
    backend: str = "sim"  # sim | real (the L515 through LeRobot's RealSense camera, its own intrinsics)
    camera: str = "Intel RealSense L515"  # --backend=real: the RealSense serial number or name
    output_dir: str = "outputs/calibration"
    intrinsics: str = "factory"  # factory | checkerboard
    views: int = 15  # checkerboard views for --intrinsics=checkerboard
    seed: int = 0
    tag_family: str | None = None  # default: rx200_learn/configs/scene/board.yaml
    realism: bool = False  # sim: the L515-like imperfect camera (needs --intrinsics=checkerboard: a distorted lens)


def _draw_tags(rgb: np.ndarray, cal) -> np.ndarray:
    img = cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)
    for det in cal.detections:
        pts = np.round(det.corners).astype(np.int32)
        cv2.polylines(img, [pts], True, (0, 200, 0), 2)
        c = tuple(int(v) for v in np.round(det.centre))
        cv2.putText(img, str(det.tag_id), (c[0] + 8, c[1] - 8), cv2.FONT_HERSHEY_SIMPLEX, 0.7, (0, 0, 255), 2)
    tags = cal.detections[0].family if cal.detections else ""
    cv2.putText(img, f"{tags}: {len(cal.detections)} tags, reprojection rms {cal.reprojection_rms_px:.2f} px",
                (20, 30), cv2.FONT_HERSHEY_SIMPLEX, 0.8, (0, 0, 255), 2)
    return img


def run(cfg: CalibrateConfig) -> dict:
    if cfg.backend == "real" and cfg.intrinsics != "factory":
        raise RX200Error("--backend=real uses the camera's own intrinsics; --intrinsics=checkerboard needs rendered "
                         "views (sim only)")
    if cfg.backend not in ("sim", "real"):
        raise RX200Error(f"--backend must be sim or real, got {cfg.backend!r}")
    if cfg.intrinsics not in ("factory", "checkerboard"):
        raise RX200Error(f"--intrinsics must be factory or checkerboard, got {cfg.intrinsics!r}")
    from rx200_learn.vision.calibration import calibrate, save_calibration

    if cfg.realism and (cfg.backend != "sim" or cfg.intrinsics != "checkerboard"):
        raise RX200Error("--realism=true renders a distorted lens: use it with --backend=sim "
                         "--intrinsics=checkerboard (the factory K has no distortion)")
    if cfg.intrinsics == "checkerboard" and cfg.views < 3:
        raise RX200Error(f"--views={cfg.views}: checkerboard intrinsics need at least 3 views")
    out = Path(cfg.output_dir)
    check_writable("--output_dir", out)
    result: dict = {"backend": cfg.backend, "intrinsics": cfg.intrinsics}
    if cfg.backend == "real":
        from rx200_learn.cameras.l515.rx200_l515 import capture_for_calibration

        rgb, intr, board = capture_for_calibration(cfg.camera, cfg.tag_family)
        cal = calibrate(rgb, board, intr, None)
    else:
        cal = _calibrate_sim(cfg, result)
        rgb = result.pop("_rgb")
    out.mkdir(parents=True, exist_ok=True)  # only once there is a calibration to save
    path = save_calibration(cal, out / "calibration.yaml")
    cv2.imwrite(str(out / "tags.png"), _draw_tags(rgb, cal))
    cv2.imwrite(str(out / "rectified.png"), cv2.cvtColor(cal.rectify(rgb), cv2.COLOR_RGB2BGR))
    cam = cal.camera
    tilt = float(np.degrees(np.arccos(-cam.camera_to_world[2, 2])))
    result.update({
        "tags": list(cal.tag_ids), "tag_family": cal.tag_family,
        "reprojection_rms_px": cal.reprojection_rms_px, "reprojection_max_px": cal.reprojection_max_px,
        "camera_position_mm": np.round(cam.position, 2).tolist(), "camera_tilt_deg": tilt,
        "world_to_camera": np.round(cam.world_to_camera, 5).tolist(),
        "homography": np.round(cal.homography, 6).tolist(),
        "file": str(path),
    })
    (out / "calibration_summary.json").write_text(json.dumps(result, indent=2))
    return result


def _calibrate_sim(cfg: CalibrateConfig, result: dict):
    """Calibrate on a rendered frame; adds the checkerboard fit, the error against the simulator's truth and the
    frame (``_rgb``) to ``result``."""
    from rx200_learn.sim import Layout, SimConfig, SimWorld
    from rx200_learn.vision.calibration import calibrate, calibrate_intrinsics

    with SimWorld(SimConfig(tag_family=cfg.tag_family, realism=cfg.realism)) as world:
        world.reset(Layout(), seed=cfg.seed)
        rgb = world.render_rgb()
        intr, dist = world.camera.intrinsics, None
        if cfg.intrinsics == "checkerboard":
            from rx200_learn.sim.checkerboard import render_checkerboard_views

            views = render_checkerboard_views(cfg.views, np.random.default_rng(cfg.seed),
                                              realism=world.realism if cfg.realism else None)
            ic = calibrate_intrinsics(views)
            intr, dist = ic.intrinsics, ic.distortion
            result["checkerboard"] = {"views": ic.n_views, "rms_px": ic.rms_px,
                                      "K": np.round(intr.K, 3).tolist(), "distortion": np.round(dist, 5).tolist()}
        cal = calibrate(rgb, world.board, intr, dist)
        dt, dr = cal.camera_pose_error(world.camera_model())
    result["sim_truth_error"] = {"position_mm": dt, "rotation_deg": dr}
    result["_rgb"] = rgb
    return cal
