"""Camera calibration (the Armlab paper, Sections II-A and III-A): intrinsics from checkerboard views, the
world -> camera extrinsics from the board's AprilTags with solvePnP, and the one-click ``calibrate`` that also
computes the homography rectifying the board plane into a top-down view.

Units: mm in the world, OpenCV pixels (pixel centres at integer coordinates). Distortion is OpenCV's five
coefficients (k1, k2, p1, p2, k3); ``None`` means zero (an undistorted / rectified stream).
"""

from __future__ import annotations

import math
import os
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from datetime import UTC, datetime
from functools import cached_property
from pathlib import Path

import cv2
import numpy as np
import yaml

from rx200_learn.configio import ConfigReader, load_yaml_mapping
from rx200_learn.errors import CalibrationError, ConfigError
from rx200_learn.vision.board import BoardSpec, TagLayout
from rx200_learn.vision.camera import CameraModel, Intrinsics, parse_camera
from rx200_learn.vision.tags import DETECTOR_FAMILIES, TagDetection, as_grey, detect_tags

__all__ = ["Calibration", "ExtrinsicsCalibration", "IntrinsicsCalibration", "calibrate", "calibrate_extrinsics",
           "calibrate_intrinsics", "find_checkerboard", "load_calibration", "rotation_angle_deg",
           "save_calibration", "tag_correspondences"]

_SUBPIX_CRITERIA = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 100, 1e-4)


def _distortion(distortion) -> np.ndarray:
    """(5,) float distortion; None -> zeros."""
    if distortion is None:
        return np.zeros(5)
    d = np.asarray(distortion, float).ravel()
    if d.shape != (5,) or not np.all(np.isfinite(d)):
        raise ValueError(f"distortion must be 5 finite coefficients (k1, k2, p1, p2, k3), got {distortion!r}")
    return d


def _readonly(a) -> np.ndarray:
    a = np.array(a, float)
    a.setflags(write=False)
    return a


def rotation_angle_deg(R: np.ndarray) -> float:
    """Angle of a rotation matrix (deg)."""
    R = np.asarray(R, float)
    sin = 0.5 * np.linalg.norm([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    return math.degrees(math.atan2(sin, (np.trace(R) - 1) / 2))  # accurate near 0 (unlike acos)


# ------------------------------------------------------------------------------------------------- intrinsics

@dataclass(frozen=True, eq=False)
class IntrinsicsCalibration:
    """Result of ``calibrate_intrinsics``: K, distortion (5,), overall RMS reprojection error (px), the number
    of views used, their indices in the input and each view's RMS error (px)."""

    intrinsics: Intrinsics
    distortion: np.ndarray
    rms_px: float
    n_views: int
    views_used: tuple[int, ...] = ()
    per_view_rms_px: np.ndarray = field(default_factory=lambda: np.zeros(0))


def find_checkerboard(image, pattern: tuple[int, int] = (9, 6)) -> np.ndarray | None:
    """Sub-pixel inner corners (N, 2) of a checkerboard with ``pattern`` = (columns, rows) inner corners in an
    RGB or grey uint8 image, row by row as OpenCV orders them; None when the whole pattern is not found."""
    grey = as_grey(image)
    flags = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE | cv2.CALIB_CB_FAST_CHECK
    ok, corners = cv2.findChessboardCorners(grey, tuple(pattern), flags=flags)
    if not ok:
        return None
    c = corners.reshape(-1, 2)
    # the sub-pixel window must stay inside one square: up to 40 % of the smallest corner spacing
    nx, ny = pattern
    grid = c.reshape(ny, nx, 2)
    spacing = min(np.linalg.norm(np.diff(grid, axis=1), axis=2).min(), np.linalg.norm(np.diff(grid, axis=0),
                                                                                      axis=2).min())
    half = int(np.clip(0.4 * spacing, 2, 11))
    refined = cv2.cornerSubPix(grey, corners.astype(np.float32), (half, half), (-1, -1), _SUBPIX_CRITERIA)
    return refined.reshape(-1, 2).astype(float)


def calibrate_intrinsics(images: Sequence[np.ndarray], pattern: tuple[int, int] = (9, 6), square_mm: float = 25.0,
                         *, flags: int = 0) -> IntrinsicsCalibration:
    """Intrinsics and distortion from views of a planar checkerboard (``pattern`` inner corners, squares of
    ``square_mm``): findChessboardCorners + cornerSubPix + calibrateCamera (``flags`` passed on). Views where
    the whole pattern is not found are skipped; fewer than 3 usable views raise CalibrationError."""
    images = list(images)
    if not images:
        raise CalibrationError("calibrate_intrinsics: no images given; pass at least 3 views of the checkerboard")
    if len(pattern) != 2 or min(pattern) < 2:
        raise ValueError(f"pattern must be (columns, rows) of inner corners, each >= 2, got {pattern}")
    if not square_mm > 0:
        raise ValueError(f"square_mm must be positive, got {square_mm}")
    size = None
    image_points, used = [], []
    for i, img in enumerate(images):
        grey = as_grey(img)
        if size is None:
            size = grey.shape
        elif grey.shape != size:
            raise ValueError(f"image {i} is {grey.shape[1]}x{grey.shape[0]}, the first is {size[1]}x{size[0]}; "
                             f"all views must come from one camera mode")
        corners = find_checkerboard(grey, pattern)
        if corners is not None:
            image_points.append(corners.astype(np.float32))
            used.append(i)
    if len(used) < 3:
        missing = [i for i in range(len(images)) if i not in used]
        raise CalibrationError(
            f"calibrate_intrinsics: the {pattern[0]}x{pattern[1]} inner-corner checkerboard was found in "
            f"{len(used)} of {len(images)} views (found in {used}, not in {missing}); at least 3 are needed. "
            f"Check `pattern` (inner corners, not squares), keep the whole board and its white border in view, "
            f"and vary its tilt and distance.")
    nx, ny = pattern
    obj = np.zeros((nx * ny, 3), np.float32)
    obj[:, :2] = np.mgrid[0:nx, 0:ny].T.reshape(-1, 2) * square_mm
    h, w = size
    rms, K, dist, _, _, _, _, per_view = cv2.calibrateCameraExtended(
        [obj] * len(used), image_points, (w, h), None, None, flags=flags,
        criteria=(cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 100, 1e-12))
    intr = Intrinsics(w, h, float(K[0, 0]), float(K[1, 1]), float(K[0, 2]), float(K[1, 2]))
    return IntrinsicsCalibration(intr, _readonly(np.ravel(dist)[:5]), float(rms), len(used), tuple(used),
                                 _readonly(np.ravel(per_view)))


# ------------------------------------------------------------------------------------------------- extrinsics

@dataclass(frozen=True, eq=False)
class ExtrinsicsCalibration:
    """Result of ``calibrate_extrinsics``: world -> camera (4, 4) mm, reprojection RMS and max over all points
    (px), the tag ids used and each point's reprojection error (px; 5 per tag: 4 corners then the centre)."""

    world_to_camera: np.ndarray
    reprojection_rms_px: float
    reprojection_max_px: float
    tag_ids: tuple[int, ...]
    residuals_px: np.ndarray = field(default_factory=lambda: np.zeros(0))


def tag_correspondences(detections: Sequence[TagDetection], tags: TagLayout
                        ) -> tuple[np.ndarray, np.ndarray, tuple[int, ...]]:
    """World points (N, 3) mm, image points (N, 2) px and ids of the known tags among the detections: the 4
    corners and the centre of each tag of ``tags.family`` whose id is in ``tags.ids`` (the most confident
    detection where an id is seen twice), ordered by id."""
    known = [d for d in detections if d.family == tags.family]
    best = _best_per_id(known, sorted({d.tag_id for d in known if d.tag_id in tags.ids}))
    ids = tuple(d.tag_id for d in best)
    world, image = [], []
    for d in best:
        world.append(np.vstack([tags.corners(d.tag_id), [tags.centre(d.tag_id)]]))
        image.append(np.vstack([d.corners, d.centre[None]]))
    if not ids:
        return np.zeros((0, 3)), np.zeros((0, 2)), ids
    return np.vstack(world), np.vstack(image), ids


def _best_per_id(detections: Sequence[TagDetection], ids: Sequence[int]) -> tuple[TagDetection, ...]:
    """The most confident detection of each id in ``ids``, in the order of ``ids``."""
    best: dict[int, TagDetection] = {}
    for d in detections:
        if d.tag_id in ids and (d.tag_id not in best or d.decision_margin > best[d.tag_id].decision_margin):
            best[d.tag_id] = d
    return tuple(best[i] for i in ids if i in best)


def _rms_max(res: np.ndarray) -> tuple[float, float]:
    return float(np.sqrt(np.mean(res**2))), float(np.max(res))


def calibrate_extrinsics(detections: Sequence[TagDetection], tags: TagLayout, intrinsics: Intrinsics,
                         distortion=None, *, min_tags: int = 2, max_rms_px: float = 3.0) -> ExtrinsicsCalibration:
    """World -> camera transform from detected board tags: solvePnP over the 4 corners and the centre of every
    known tag (world points from ``tags``), the better of SQPnP and IPPE as the start, then Levenberg-Marquardt
    (solvePnPRefineLM). Raises CalibrationError with fewer than ``min_tags`` (>= 2) known tags, or when the
    fit's RMS reprojection error exceeds ``max_rms_px`` (wrong board layout, family or intrinsics)."""
    min_tags = max(2, int(min_tags))
    world, image, ids = tag_correspondences(detections, tags)
    if len(ids) < min_tags:
        seen = sorted({(d.family, d.tag_id) for d in detections})
        ignored = [f"{f}:{i}" for f, i in seen if f != tags.family or i not in tags.ids]
        raise CalibrationError(
            f"calibrate_extrinsics: found {len(ids)} of the board's {tags.family} tags (ids {list(ids)}); "
            f"expected at least {min_tags} of ids {list(tags.ids)}"
            + (f" (ignored detections not on the board: {ignored})" if ignored else "")
            + ". Make sure the board tags are in view, unoccluded and well lit, and that the tag family and "
              "ids match rx200_learn/configs/scene/board.yaml.")
    K = intrinsics.K
    dist = _distortion(distortion)
    obj, img = world.astype(np.float64), image.astype(np.float64)
    best = None
    for method in (cv2.SOLVEPNP_SQPNP, cv2.SOLVEPNP_IPPE):
        try:
            ok, rvec, tvec = cv2.solvePnP(obj, img, K, dist, flags=method)
        except cv2.error:
            continue
        if not ok:
            continue
        proj, _ = cv2.projectPoints(obj, rvec, tvec, K, dist)
        err = float(np.sqrt(np.mean(np.sum((proj.reshape(-1, 2) - img) ** 2, axis=1))))
        if best is None or err < best[0]:
            best = (err, rvec, tvec)
    if best is None:
        raise CalibrationError(f"calibrate_extrinsics: solvePnP found no pose from tags {list(ids)}")
    _, rvec, tvec = best
    rvec, tvec = cv2.solvePnPRefineLM(obj, img, K, dist, rvec, tvec,
                                      (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 100, 1e-12))
    R, _ = cv2.Rodrigues(rvec)
    H = np.eye(4)
    H[:3, :3], H[:3, 3] = R, tvec.ravel()
    depth = obj @ R.T + tvec.ravel()
    if np.any(depth[:, 2] <= 0):
        raise CalibrationError("calibrate_extrinsics: the solution puts tags behind the camera; check the "
                               "tag layout and the intrinsics")
    proj, _ = cv2.projectPoints(obj, rvec, tvec, K, dist)
    res = np.linalg.norm(proj.reshape(-1, 2) - img, axis=1)
    rms, mx = _rms_max(res)
    if rms > max_rms_px:
        raise CalibrationError(
            f"calibrate_extrinsics: the best pose from tags {list(ids)} reprojects with an RMS error of "
            f"{rms:.2f} px (max {mx:.2f} px; limit {max_rms_px} px). The tag positions in the board file, the "
            f"tag size, the intrinsics or the distortion do not match this image.")
    H.setflags(write=False)
    return ExtrinsicsCalibration(H, rms, mx, ids, _readonly(res))


# ------------------------------------------------------------------------------------------ one-click calibrate

def _world_to_rectified(x_range: tuple[float, float], y_range: tuple[float, float], px_per_mm: float
                        ) -> tuple[np.ndarray, tuple[int, int]]:
    """(3, 3) board plane (x, y, 1) mm -> rectified pixels, and the rectified (width, height): +x right, +y up,
    the extent filling the image; pixel (r, c) covers x in [x0 + c / sx, x0 + (c + 1) / sx], y in
    [y1 - (r + 1) / sy, y1 - r / sy] (like ``board_texture``), so its centre is u = (x - x0) sx - 0.5."""
    (x0, x1), (y0, y1) = x_range, y_range
    w, h = round((x1 - x0) * px_per_mm), round((y1 - y0) * px_per_mm)
    if w < 2 or h < 2:
        raise ValueError(f"px_per_mm {px_per_mm} gives a rectified image of {w}x{h} px; use a larger value")
    sx, sy = w / (x1 - x0), h / (y1 - y0)
    A = np.array([[sx, 0.0, -x0 * sx - 0.5], [0.0, -sy, y1 * sy - 0.5], [0.0, 0.0, 1.0]])
    return A, (w, h)


def _apply_h(H: np.ndarray, pts) -> np.ndarray:
    p = np.asarray(pts, float)
    q = p @ H[:, :2].T + H[:, 2]
    return q[..., :2] / q[..., 2:3]


@dataclass(frozen=True, eq=False)
class Calibration:
    """The result of the one-click Calibrate: the camera (K, world -> camera in mm and the distortion), the
    distortion (5,) again as an array, the tags' reprojection errors (px), and the rectified top-down view of the
    board plane z = 0:
    ``homography`` (3, 3) maps undistorted image pixels to rectified pixels of a ``rectified_size``
    (width, height) image at ``px_per_mm``; ``world_to_rectified`` (3, 3) maps board (x, y, 1) mm to them."""

    camera: CameraModel
    distortion: np.ndarray
    reprojection_rms_px: float
    reprojection_max_px: float
    tag_family: str
    tag_ids: tuple[int, ...]
    homography: np.ndarray
    rectified_size: tuple[int, int]
    world_to_rectified: np.ndarray
    px_per_mm: float
    detections: tuple[TagDetection, ...] = ()
    timestamp: str = ""

    @property
    def has_distortion(self) -> bool:
        return bool(np.any(self.distortion != 0))

    def undistort_points(self, uv) -> np.ndarray:
        """Raw image pixels (..., 2) -> undistorted pixels (same K)."""
        uv = np.asarray(uv, float)
        if not self.has_distortion:
            return uv.copy()
        K = self.camera.intrinsics.K
        out = cv2.undistortPoints(uv.reshape(-1, 1, 2), K, self.distortion, P=K)
        return out.reshape(uv.shape)

    def image_to_rectified(self, uv) -> np.ndarray:
        """Raw image pixels (..., 2) -> rectified pixels (..., 2) (points on the board plane)."""
        return _apply_h(self.homography, self.undistort_points(uv))

    def world_to_rectified_px(self, xy) -> np.ndarray:
        """Board-plane points (..., 2) mm (or (..., 3) with z ignored) -> rectified pixels (..., 2)."""
        return _apply_h(self.world_to_rectified, np.asarray(xy, float)[..., :2])

    def rectified_to_world(self, uv) -> np.ndarray:
        """Rectified pixels (..., 2) -> board-plane points (..., 3) mm, z = 0."""
        xy = _apply_h(np.linalg.inv(self.world_to_rectified), uv)
        return np.concatenate([xy, np.zeros(xy.shape[:-1] + (1,))], -1)

    @cached_property
    def _rectify_maps(self) -> tuple[np.ndarray, np.ndarray]:
        w, h = self.rectified_size
        v, u = np.mgrid[0:h, 0:w].astype(float)
        world = self.rectified_to_world(np.stack([u, v], -1).reshape(-1, 2))
        H = self.camera.world_to_camera
        rvec, _ = cv2.Rodrigues(H[:3, :3])
        proj, _ = cv2.projectPoints(world, rvec, H[:3, 3], self.camera.intrinsics.K, self.distortion)
        m = proj.reshape(h, w, 2).astype(np.float32)
        return m[..., 0], m[..., 1]

    def rectify(self, image: np.ndarray) -> np.ndarray:
        """The top-down view (rectified_size) of the board plane in a raw camera image (RGB or grey)."""
        img = np.asarray(image)
        if img.shape[:2] != (self.camera.intrinsics.height, self.camera.intrinsics.width):
            raise ValueError(f"image is {img.shape[1]}x{img.shape[0]}, the calibration is for "
                             f"{self.camera.intrinsics.width}x{self.camera.intrinsics.height}")
        if self.has_distortion:
            mx, my = self._rectify_maps
            return cv2.remap(img, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)
        return cv2.warpPerspective(img, self.homography, self.rectified_size, flags=cv2.INTER_LINEAR)

    def camera_pose_error(self, true_camera: CameraModel) -> tuple[float, float]:
        """(optical-centre distance in mm, rotation angle in deg) between this camera and ``true_camera``."""
        dt = float(np.linalg.norm(self.camera.position - true_camera.position))
        dR = self.camera.world_to_camera[:3, :3] @ true_camera.world_to_camera[:3, :3].T
        return dt, rotation_angle_deg(dR)


def _homography(camera: CameraModel, world_to_rect: np.ndarray) -> np.ndarray:
    """Undistorted image pixels -> rectified pixels for the plane z = 0: A (K [r1 r2 t])^-1."""
    H = camera.world_to_camera
    plane_to_image = camera.intrinsics.K @ np.column_stack([H[:3, 0], H[:3, 1], H[:3, 3]])
    G = world_to_rect @ np.linalg.inv(plane_to_image)
    return G / G[2, 2]


def calibrate(image: np.ndarray, board: BoardSpec, intrinsics: Intrinsics, distortion=None,
              px_per_mm: float = 0.6, *, margin_mm: float = 0.0, quad_decimate: float = 1.0,
              min_tags: int = 2, max_rms_px: float = 3.0) -> Calibration:
    """The paper's one-click Calibrate: detect the board's tags in one RGB or grey frame, solve the extrinsics
    (``calibrate_extrinsics``) and compute the homography rectifying the board plane z = 0 into a top-down
    image in which the board (grown by ``margin_mm`` on every side) fills ``px_per_mm`` pixels per mm, +y up.
    The image must have the intrinsics' resolution. Raises CalibrationError when too few tags are found."""
    grey = as_grey(image)
    if grey.shape != (intrinsics.height, intrinsics.width):
        raise ValueError(f"image is {grey.shape[1]}x{grey.shape[0]} but the intrinsics are for "
                         f"{intrinsics.width}x{intrinsics.height}; use intrinsics.scaled({grey.shape[1]}, "
                         f"{grey.shape[0]}) or the matching stream")
    if not px_per_mm > 0:
        raise ValueError(f"px_per_mm must be positive, got {px_per_mm}")
    if not margin_mm >= 0:
        raise ValueError(f"margin_mm must be >= 0, got {margin_mm}")
    dist = _distortion(distortion)
    dets = detect_tags(grey, board.tags.family, quad_decimate=quad_decimate)
    ext = calibrate_extrinsics(dets, board.tags, intrinsics, dist, min_tags=min_tags, max_rms_px=max_rms_px)
    camera = CameraModel(intrinsics, ext.world_to_camera, tuple(dist))
    (x0, x1), (y0, y1) = board.x_range, board.y_range
    A, size = _world_to_rectified((x0 - margin_mm, x1 + margin_mm), (y0 - margin_mm, y1 + margin_mm), px_per_mm)
    return Calibration(camera, _readonly(dist), ext.reprojection_rms_px, ext.reprojection_max_px,
                       board.tags.family, ext.tag_ids, _readonly(_homography(camera, A)), size, _readonly(A),
                       float(px_per_mm), _best_per_id(dets, ext.tag_ids),
                       datetime.now(UTC).isoformat(timespec="seconds"))


# ------------------------------------------------------------------------------------------------- files

_TOP_KEYS = ("timestamp", "tag_family", "tag_ids", "colour", "distortion", "world_to_camera", "reprojection",
             "rectified", "homography")


def _floats(a) -> list:
    return np.asarray(a, float).tolist()


def save_calibration(cal: Calibration, path: str | Path) -> Path:
    """Write a calibration as YAML in the configs' style (its ``colour`` and ``world_to_camera`` keys are those
    of rx200_learn/configs/scene/camera.yaml, so ``load_camera(path)`` reads it too). Written atomically; returns the
    path."""
    k = cal.camera.intrinsics
    data = {
        "timestamp": cal.timestamp or datetime.now(UTC).isoformat(timespec="seconds"),
        "tag_family": cal.tag_family,
        "tag_ids": [int(i) for i in cal.tag_ids],
        "colour": {"width": int(k.width), "height": int(k.height), "fx": float(k.fx), "fy": float(k.fy),
                   "cx": float(k.cx), "cy": float(k.cy)},
        "distortion": _floats(cal.distortion),
        "world_to_camera": _floats(cal.camera.world_to_camera),
        "reprojection": {"rms_px": float(cal.reprojection_rms_px), "max_px": float(cal.reprojection_max_px)},
        "rectified": {"width": int(cal.rectified_size[0]), "height": int(cal.rectified_size[1]),
                      "px_per_mm": float(cal.px_per_mm), "world_to_rectified": _floats(cal.world_to_rectified)},
        "homography": _floats(cal.homography),
    }
    header = ("# Camera calibration written by rx200_learn.vision.calibration (mm, OpenCV pixels).\n"
              "# colour: K of the colour stream; distortion: k1 k2 p1 p2 k3; world_to_camera: solvePnP on the board\n"
              "# AprilTags; homography: undistorted image px -> rectified top-down board view px (+y up).\n")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    text = header + yaml.safe_dump(data, sort_keys=False, default_flow_style=None, width=200)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    try:
        with os.fdopen(fd, "w") as f:
            f.write(text)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def load_calibration(path: str | Path) -> Calibration:
    """Read a file written by ``save_calibration``; a malformed one raises ConfigError naming the file and key.
    The homography is checked against K, world_to_camera and the rectified mapping (to 0.01 px)."""
    try:
        data = load_yaml_mapping(path)
    except UnicodeDecodeError as exc:  # binary garbage: not caught by load_yaml_mapping
        raise ConfigError(f"{path}: not a text (UTF-8) YAML file ({exc.reason} at byte {exc.start}).") from exc
    r = ConfigReader(path, data)
    r.keys_exactly(_TOP_KEYS)
    ts = r.raw("timestamp")
    if isinstance(ts, datetime):
        ts = ts.isoformat()
    if not isinstance(ts, str):
        raise r.error("timestamp", "an ISO 8601 time string", ts)
    family = r.string("tag_family")
    if family not in DETECTOR_FAMILIES:
        raise r.error("tag_family", f"one of {list(DETECTOR_FAMILIES)}", family)
    ids = r.raw("tag_ids")
    if not isinstance(ids, list) or not all(isinstance(i, int) and not isinstance(i, bool) and i >= 0 for i in ids):
        raise r.error("tag_ids", "a list of non-negative integers", ids)
    dist = r.array("distortion", (5,))
    camera = replace(parse_camera(data, path), distortion=tuple(dist))
    rep = r.section("reprojection")
    rep.keys_exactly(("rms_px", "max_px"))
    rms, mx = rep.number("rms_px"), rep.number("max_px")
    for key, v in (("rms_px", rms), ("max_px", mx)):
        if v < 0:
            raise rep.error(key, "a non-negative number of pixels", v)
    rect = r.section("rectified")
    rect.keys_exactly(("width", "height", "px_per_mm", "world_to_rectified"))
    w, h = rect.number("width", positive=True), rect.number("height", positive=True)
    if w != int(w) or h != int(h):
        raise rect.error("width", "whole numbers of pixels for width and height", [w, h])
    px_per_mm = rect.number("px_per_mm", positive=True)
    A = rect.array("world_to_rectified", (3, 3))
    if abs(np.linalg.det(A)) < 1e-12:
        raise rect.error("world_to_rectified", "an invertible 3x3 matrix")
    G = r.array("homography", (3, 3))
    expected = _homography(camera, A)
    corners = np.array([[0, 0], [w - 1, 0], [w - 1, h - 1], [0, h - 1]], float)
    try:
        with np.errstate(all="ignore"):
            gap = np.abs(_apply_h(np.linalg.inv(G), corners) - _apply_h(np.linalg.inv(expected), corners))
    except np.linalg.LinAlgError:
        gap = np.full(1, np.inf)
    if not np.all(np.isfinite(gap)) or gap.max() > 0.01:
        raise r.error("homography", "the homography implied by colour, world_to_camera and "
                                    "rectified.world_to_rectified (the file was edited or is corrupt)")
    return Calibration(camera, _readonly(dist), rms, mx, family, tuple(ids), _readonly(G / G[2, 2]),
                       (int(w), int(h)), _readonly(A), px_per_mm, (), ts)
