"""What the page draws, as JSON: detected cubes and distractors, the calibration's tags and errors, the projected
board grid (the paper's Fig. 6), and the camera frames as JPEG. Pure functions of a frame and a Calibration.

Units: mm in the world, pixels of the panel's frames (``*_px``) and of the rectified view (``rect_*``).
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from rx200_learn.vision.board import BoardSpec
from rx200_learn.vision.calibration import Calibration
from rx200_learn.vision.camera import CameraModel
from rx200_learn.vision.detection import Block, Rejection


def rounded(a, nd: int = 1) -> list:
    """An array as nested lists of floats rounded to ``nd`` decimals (for JSON)."""
    return np.round(np.asarray(a, float), nd).tolist()


def jpeg(rgb: np.ndarray, quality: int = 80) -> bytes:
    """An RGB (H, W, 3) uint8 image as JPEG bytes."""
    _, buf = cv2.imencode(".jpg", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, quality])
    return buf.tobytes()


def depth_colour(depth: np.ndarray) -> np.ndarray:
    """Depth (H, W) uint16 mm as an RGB image: near bright (turbo colour map, 1-99 % range), no return black."""
    valid = depth > 0
    out = np.zeros((*depth.shape, 3), np.uint8)
    if not valid.any():
        return out
    lo, hi = np.percentile(depth[valid], [1, 99])
    norm = np.clip((hi - depth.astype(np.float32)) / max(hi - lo, 1.0) * 255, 0, 255).astype(np.uint8)
    out = cv2.cvtColor(cv2.applyColorMap(norm, cv2.COLORMAP_TURBO), cv2.COLOR_BGR2RGB)
    out[~valid] = 0
    return out


def block_json(b: Block, cal: Calibration) -> dict:
    """A detected cube: colour, size, yaw (deg), level, position (mm), its top-face outline in the image and the
    rectified view (px)."""
    x, y, z = b.position
    h = b.side_mm / 2
    c, s = math.cos(b.yaw), math.sin(b.yaw)
    corners = np.array([[x + c * dx - s * dy, y + s * dx + c * dy, z]
                        for dx, dy in ((-h, -h), (h, -h), (h, h), (-h, h))])
    px, _ = cal.camera.project(corners)
    return {"colour": b.colour, "size": b.size, "position_mm": rounded(b.position), "yaw_deg": round(
        math.degrees(b.yaw), 1), "level": b.level, "side_mm": round(b.side_mm, 1), "pixel": rounded(b.pixel),
        "corners_px": rounded(px), "rect_px": rounded(cal.world_to_rectified_px([x, y])),
        "rect_corners_px": rounded(cal.world_to_rectified_px(corners)), "confidence": round(b.confidence, 2)}


def rejection_json(r: Rejection, cal: Calibration) -> dict:
    """A coloured region that is not a cube (a distractor), with why, where (mm) and its pixels."""
    return {"colour": r.colour, "reason": r.reason, "shape": r.shape, "position_mm": rounded(r.position),
            "pixel": rounded(cal.camera.project(np.array([r.position]))[0][0]),
            "rect_px": rounded(cal.world_to_rectified_px(r.position))}


def calibration_json(cal: Calibration, board: BoardSpec, truth: CameraModel | None = None) -> dict:
    """The Calibrate result for the page: tags found (corners, re-projected corners, error px), reprojection
    rms / max (px), camera position (mm) and tilt (deg); with the true camera (sim), the pose error."""
    tags = []
    for d in cal.detections:
        reproj, _ = cal.camera.project(board.tags.corners(d.tag_id))
        err = np.linalg.norm(reproj - d.corners, axis=1)
        tags.append({"id": int(d.tag_id), "corners_px": rounded(d.corners), "centre_px": rounded(d.centre),
                     "reprojected_px": rounded(reproj), "error_px": round(float(err.mean()), 3),
                     "decision_margin": round(float(d.decision_margin), 1)})
    cam = cal.camera
    info = {"timestamp": cal.timestamp, "tag_family": cal.tag_family, "tag_ids": [int(i) for i in cal.tag_ids],
            "reprojection_rms_px": round(cal.reprojection_rms_px, 3),
            "reprojection_max_px": round(cal.reprojection_max_px, 3), "tags": tags,
            "camera_position_mm": rounded(cam.position), "camera_tilt_deg": round(
                float(np.degrees(np.arccos(np.clip(-cam.camera_to_world[2, 2], -1, 1)))), 2),
            "rectified_size": list(cal.rectified_size)}
    if truth is not None:
        dt, dr = cal.camera_pose_error(truth)
        info["sim_truth_error"] = {"position_mm": round(dt, 2), "rotation_deg": round(dr, 3)}
    return info


def grid_json(cal: Calibration, board: BoardSpec) -> dict:
    """Fig. 6: the board's grid intersections (z = 0) projected into the image and the rectified view."""
    (x0, x1), (y0, y1) = board.x_range, board.y_range
    s = board.grid_spacing
    xs = np.arange(math.ceil(x0 / s) * s, x1 + 1e-9, s)
    ys = np.arange(math.ceil(y0 / s) * s, y1 + 1e-9, s)
    pts = np.array([(x, y, 0.0) for y in ys for x in xs])
    px, _ = cal.camera.project(pts)
    return {"spacing_mm": s, "world_mm": rounded(pts[:, :2], 0), "image_px": rounded(px),
            "rect_px": rounded(cal.world_to_rectified_px(pts))}

