"""Block detection from an aligned RGB-D frame: the paper's HSV pipeline, measured in world millimetres.

The frame is first fitted to the board (rx200_learn.vision.frame_correction: depth to its plane, colour to its
white balance). Per colour (Table I thresholds, rx200_learn/configs/vision/detection.yaml): HSV threshold -> median
filter -> contours.
Each region is lifted into the world with the depth image; the top face is the part within a few mm of the
region's highest points (the tilted camera also sees side faces of the same colour), its outline is intersected
with the plane of the face, and minAreaRect, area and shape filters run there, in mm, not in pixels. Cubes get a
size class from the face's edge, a yaw modulo 90 deg, the height of the face and a stack level; other shapes
(arches, semicircles, cylinders, slivers of occluded faces) are returned as rejections, never as cubes.

Nothing here knows about the simulator: the same call runs on RealSense frames.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import cv2
import numpy as np

from rx200_learn.configio import ConfigReader, config_path, load_yaml_mapping
from rx200_learn.vision.board import BoardSpec
from rx200_learn.vision.camera import CameraModel
from rx200_learn.vision.frame_correction import correct_colour, correct_depth

COLOURS = ("red", "orange", "yellow", "green", "blue", "violet")
TOP_FACE_TOL = 5.0  # mm below the region's top that still counts as the top face
TOP_FACE_NOISE_RANGE = 2.563  # the 10-90 % range of Gaussian noise in sigmas: the band for noisier depth
NOISE_MAX_D2_MM = 15.0  # second differences of depth larger than this are edges, not noise
HEIGHT_TOL = 3.5  # mm: a cube's top face lies this close to a sum of cube edges
FOOTPRINT_TOL = 6.0  # mm the region's footprint may exceed its top face (depth noise at the edges)
FOOTPRINT_QUANTILE = 0.01  # the footprint's extent is measured between this quantile and 1 - it (robust to the
# few mixed near/far depth returns at the region's silhouette, "flying pixels")
FOOTPRINT_BAND = 15.0  # mm below the top over which the footprint is measured (less than one cube edge)


@dataclass(frozen=True)
class DetectionParams:
    """Thresholds of the detector (see rx200_learn/configs/vision/detection.yaml for what each one means)."""

    hsv_min: dict
    hsv_max: dict
    min_saturation: int
    median_filter: int
    cube_edges: dict
    min_rectangularity: float
    max_aspect: float
    edge_tolerance: float
    min_area_mm2: float
    workspace_margin: float


@dataclass(frozen=True)
class Block:
    """A detected cube. position: top-face centre (x, y, z) mm in the world; yaw in [-pi/4, pi/4) rad (a cube
    looks the same every 90 deg); height = z of the top face (mm); level = blocks in its stack (1 = on the
    board); side_mm: measured edge; pixel: image position of the face centre; confidence in [0, 1]."""

    colour: str
    size: str
    position: tuple[float, float, float]
    yaw: float
    height: float
    level: int
    side_mm: float
    pixel: tuple[float, float]
    confidence: float


@dataclass(frozen=True)
class Rejection:
    """A coloured region that is not a cube, with the reason (shape, size, off-board ...)."""

    colour: str
    position: tuple[float, float, float]
    reason: str
    shape: str  # best guess: "elongated" (arch / semicircle from above), "round" (cylinder), "irregular"


@dataclass(frozen=True)
class Detections:
    blocks: list[Block]
    rejected: list[Rejection]


def parse_detection_params(data: dict, path: str | Path = "<memory>") -> DetectionParams:
    r = ConfigReader(path, data)
    r.keys_exactly(("hsv_thresholds", "min_saturation", "median_filter", "cube_edges", "min_rectangularity",
                    "max_aspect", "edge_tolerance", "min_area_mm2", "workspace_margin"))
    th = r.section("hsv_thresholds")
    th.keys_exactly(COLOURS)
    lo, hi = {}, {}
    for c in COLOURS:
        sec = th.section(c)
        sec.keys_exactly(("min", "max"))
        a, b = sec.array("min", (3,)), sec.array("max", (3,))
        if np.any(a > b):
            raise sec.error("min", f"min <= max element-wise (max is {b.tolist()})", a.tolist())
        lo[c], hi[c] = a.astype(int), b.astype(int)
    mf = int(r.number("median_filter"))
    if mf < 1 or mf % 2 == 0:
        raise r.error("median_filter", "an odd positive kernel size", mf)
    edges = r.section("cube_edges")
    edges.keys_exactly(("small", "large"))
    return DetectionParams(
        lo, hi, int(r.number("min_saturation")), mf,
        {k: edges.number(k, positive=True) for k in ("small", "large")},
        r.number("min_rectangularity", positive=True), r.number("max_aspect", positive=True),
        r.number("edge_tolerance", positive=True), r.number("min_area_mm2", positive=True),
        r.number("workspace_margin"),
    )


@lru_cache(maxsize=1)
def default_detection_params() -> DetectionParams:
    path = config_path("vision/detection.yaml")
    return parse_detection_params(load_yaml_mapping(path), path)


class _RayMaps:
    """Per-pixel ray directions of a camera in the world frame, scaled so that world = origin + depth * D
    (depth along the optical axis, mm; pixels undistorted through the camera's lens model). Computed once per
    camera and resolution."""

    def __init__(self, camera: CameraModel):
        k = camera.intrinsics
        T = camera.camera_to_world
        u, v = np.meshgrid(np.arange(k.width, dtype=np.float64), np.arange(k.height, dtype=np.float64))
        if camera.has_distortion:  # each pixel's ray through the lens model (undistorted once per camera)
            xy = camera.normalised(np.stack([u, v], -1))
            xc, yc = xy[..., 0], xy[..., 1]
        else:
            xc, yc = (u - k.cx) / k.fx, (v - k.cy) / k.fy
        R = T[:3, :3]
        self.D = [R[i, 0] * xc + R[i, 1] * yc + R[i, 2] for i in range(3)]  # each (H, W)
        self.origin = T[:3, 3].copy()
        self.workspace: np.ndarray | None = None  # cached workspace_mask for self.board
        self.board: BoardSpec | None = None


_RAY_CACHE: dict[tuple, _RayMaps] = {}


def _ray_maps(camera: CameraModel) -> _RayMaps:
    key = (camera.intrinsics, camera.world_to_camera.tobytes(), camera.distortion)
    maps = _RAY_CACHE.get(key)
    if maps is None:
        if len(_RAY_CACHE) > 8:
            _RAY_CACHE.clear()
        maps = _RAY_CACHE[key] = _RayMaps(camera)
    return maps


def workspace_mask(camera: CameraModel, board: BoardSpec, shape: tuple[int, int], max_height: float = 200.0
                   ) -> np.ndarray:
    """Pixels that can show something standing on the board up to max_height mm (uint8 0/255)."""
    (x0, x1), (y0, y1) = board.x_range, board.y_range
    mask = np.zeros(shape, np.uint8)
    for z in (0.0, max_height):
        corners = np.array([[x0, y0, z], [x1, y0, z], [x1, y1, z], [x0, y1, z]])
        uv, depth = camera.project(corners)
        if np.all(depth > 0):
            cv2.fillConvexPoly(mask, np.round(uv).astype(np.int32), 255)
    return mask


def _shape_guess(aspect: float, rectangularity: float) -> str:
    if aspect > 1.5:
        return "elongated"
    if rectangularity < 0.82:
        return "round"
    return "irregular"


def detect_blocks(rgb: np.ndarray, depth: np.ndarray, camera: CameraModel, board: BoardSpec,
                  params: DetectionParams | None = None) -> Detections:
    """Cubes in an RGB frame (H, W, 3) uint8 with aligned depth (H, W) uint16 mm (0 = no return), seen by a
    calibrated camera at that resolution. Returns blocks sorted by confidence, and rejected regions."""
    p = params or default_detection_params()
    rgb = np.asarray(rgb)
    depth = np.asarray(depth)
    if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
        raise ValueError(f"rgb must be an (H, W, 3) uint8 image, got {rgb.shape} {rgb.dtype}")
    if depth.shape != rgb.shape[:2]:
        raise ValueError(f"depth {depth.shape} must be aligned with rgb {rgb.shape[:2]}")
    k = camera.intrinsics
    if (k.width, k.height) != (rgb.shape[1], rgb.shape[0]):
        raise ValueError(f"camera is {k.width}x{k.height} but the image is {rgb.shape[1]}x{rgb.shape[0]}; use "
                         f"camera.at_resolution(...)")
    depth = correct_depth(depth, camera, board)  # the empty board fitted to z = 0 (the frame itself if on it)
    rgb = correct_colour(rgb, depth, camera, board)  # white-balanced on the board (the frame itself if it is)
    maps = _ray_maps(camera)
    if maps.workspace is None or maps.board is not board:
        maps.workspace, maps.board = workspace_mask(camera, board, rgb.shape[:2]), board
    ws = maps.workspace
    x0, y0, w0, h0 = cv2.boundingRect(ws)
    if w0 == 0 or h0 == 0:
        return Detections([], [])
    crop = np.s_[y0:y0 + h0, x0:x0 + w0]
    hsv = cv2.cvtColor(rgb[crop], cv2.COLOR_RGB2HSV)
    ws_c = ws[crop]
    # regions are found at half resolution (fast), measured at full resolution
    hsv_half = np.ascontiguousarray(hsv[::2, ::2])
    ws_half = np.ascontiguousarray(ws_c[::2, ::2])
    kernel_half = max(1, (p.median_filter // 2) | 1)
    blocks, rejected = [], []
    for colour in COLOURS:
        lo = p.hsv_min[colour].copy()
        lo[1] = max(lo[1], p.min_saturation)
        lo, hi = lo.astype(np.uint8), np.minimum(p.hsv_max[colour], [180, 255, 255]).astype(np.uint8)
        half = cv2.inRange(hsv_half, lo, hi) & ws_half
        if kernel_half > 1:
            half = cv2.medianBlur(half, kernel_half)
        contours, _ = cv2.findContours(half, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
        for cnt in contours:
            bx, by, bw, bh = cv2.boundingRect(cnt)
            if bw * bh < 12:
                continue
            # full-resolution box with a margin, in crop coordinates; the region is the component, dilated
            fx0, fy0 = max(2 * bx - 3, 0), max(2 * by - 3, 0)
            fx1, fy1 = min(2 * (bx + bw) + 3, w0), min(2 * (by + bh) + 3, h0)
            region = np.zeros((fy1 - fy0, fx1 - fx0), np.uint8)
            cv2.drawContours(region, [cnt * 2 - [fx0, fy0]], 0, 255, thickness=cv2.FILLED)
            region = cv2.dilate(region, np.ones((5, 5), np.uint8))
            raw = cv2.inRange(hsv[fy0:fy1, fx0:fx1], lo, hi)
            if p.median_filter > 1:
                raw = cv2.medianBlur(raw, 3)
            _measure_region((raw > 0) & (region > 0), x0 + fx0, y0 + fy0, depth, maps, colour, camera, board, p,
                            blocks, rejected)
    # a block with another one on it shows only a ring of its top face: not graspable, not reported as a block
    covered = [b for b in blocks if any(o is not b and o.height > b.height + 10.0 and
                                        math.hypot(o.position[0] - b.position[0], o.position[1] - b.position[1])
                                        < b.side_mm / 2 for o in blocks)]
    for b in covered:
        rejected.append(Rejection(b.colour, b.position, "covered by another block", "irregular"))
    blocks = [b for b in blocks if b not in covered]
    blocks.sort(key=lambda b: -b.confidence)
    return Detections(blocks, rejected)


def stack_heights(edges, max_height: float = 300.0) -> np.ndarray:
    """Every top-face height (mm) a stack of cubes with these edges can have, up to max_height."""
    out = {0.0}
    frontier = {0.0}
    while frontier:
        nxt = {h + e for h in frontier for e in edges if h + e <= max_height}
        frontier = nxt - out
        out |= nxt
    return np.array(sorted(out - {0.0}))


def _extent(values: np.ndarray) -> float:
    """Extent (mm) of values between their FOOTPRINT_QUANTILE and 1 - FOOTPRINT_QUANTILE quantiles (order
    statistics, no interpolation)."""
    n = len(values)
    k = int(FOOTPRINT_QUANTILE * (n - 1))
    part = np.partition(values, (k, n - 1 - k))
    return float(part[n - 1 - k] - part[k])


def _outline_yaw(xy: np.ndarray) -> float:
    """Yaw (rad, in [-pi/4, pi/4)) of a square outline: length-weighted circular mean of 4x its edge angles."""
    hull = cv2.convexHull(xy.astype(np.float32)).reshape(-1, 2).astype(float)
    seg = np.roll(hull, -1, axis=0) - hull
    length = np.hypot(seg[:, 0], seg[:, 1])
    ang = np.arctan2(seg[:, 1], seg[:, 0])
    c, s = np.sum(length * np.cos(4 * ang)), np.sum(length * np.sin(4 * ang))
    yaw = math.atan2(s, c) / 4
    return (yaw + math.pi / 4) % (math.pi / 2) - math.pi / 4


def _depth_noise(d: np.ndarray, valid: np.ndarray) -> float:
    """1-sigma depth noise (mm) of a region from the second differences along rows of its valid pixels (a plane's
    slope cancels; differences over NOISE_MAX_D2_MM, depth edges, are left out); 0 with too few pixels. The fixed
    cut also trims the tails of strong noise: at 3.5 mm it reads about 15 % low, and the band is that much
    narrower than the 10-90 % range (a wider band takes in more of the side faces the camera sees at a slant)."""
    d2 = d[:, 2:] - 2.0 * d[:, 1:-1] + d[:, :-2]
    d2 = np.abs(d2[valid[:, 2:] & valid[:, 1:-1] & valid[:, :-2]])
    d2 = d2[d2 < NOISE_MAX_D2_MM]
    if len(d2) < 20:
        return 0.0
    # for Gaussian noise of sigma s the second difference has sigma sqrt(6) s and mean |.| sqrt(6) s sqrt(2 / pi)
    return float(np.mean(d2)) / math.sqrt(6.0) * math.sqrt(math.pi / 2.0)


def _measure_region(mask, x0, y0, depth, maps, colour, camera, board, p, blocks, rejected) -> None:
    """Lift one coloured region (mask over the image box at x0, y0) into the world and classify it."""
    h, w = mask.shape
    box = np.s_[y0:y0 + h, x0:x0 + w]
    d = depth[box].astype(np.float64)
    valid = mask & (d > 0)
    n_valid = int(valid.sum())
    if n_valid < 10:
        return
    dv = d[valid]
    z = maps.origin[2] + dv * maps.D[2][box][valid]
    z_top = float(np.partition(z, int(0.9 * (n_valid - 1)))[int(0.9 * (n_valid - 1))])
    # the band below the top must hold the face's own depth noise: where its 10-90 % range is wider than
    # TOP_FACE_TOL, a fixed band would keep only the face's upper half and read it high
    noise_z = _depth_noise(d, valid) * abs(float(np.mean(maps.D[2][box][valid])))
    noisy = TOP_FACE_NOISE_RANGE * noise_z > TOP_FACE_TOL
    keep = z >= z_top - (TOP_FACE_NOISE_RANGE * noise_z if noisy else TOP_FACE_TOL)
    zk = z[keep]
    z_face = float(np.partition(zk, len(zk) // 2)[len(zk) // 2])
    # the top face's outline from its points' own world positions (side-face pixels near the top edge land
    # on the edge, not beyond it as their rays would on the face's plane)
    px = maps.origin[0] + dv * maps.D[0][box][valid]
    py = maps.origin[1] + dv * maps.D[1][box][valid]
    if noisy:
        # nothing of a cube lies above its top face: a point read above it is noise that also moved it along its
        # ray, toward the camera; it goes back along the ray to the face's plane (points below keep their own)
        t = (z_face - maps.origin[2]) / maps.D[2][box][valid]
        up = keep & (z > z_face)
        px = np.where(up, maps.origin[0] + t * maps.D[0][box][valid], px)
        py = np.where(up, maps.origin[1] + t * maps.D[1][box][valid], py)
    xy = np.stack([px[keep], py[keep]], 1).astype(np.float32)
    if len(xy) < 5:
        return
    hull = cv2.convexHull(xy)
    (cx, cy), (rw, rh), ang = cv2.minAreaRect(hull)
    # the points are pixel centres: grow the outline by one pixel's footprint
    px_mm = z_face_distance(camera, cx, cy, z_face) / camera.intrinsics.fx
    area = float(cv2.contourArea(hull)) + px_mm * (rw + rh + px_mm)
    rw, rh = rw + px_mm, rh + px_mm
    pos = (float(cx), float(cy), z_face)
    if area < p.min_area_mm2:
        return
    if not board.contains(np.array(cx), np.array(cy), p.workspace_margin):
        rejected.append(Rejection(colour, pos, "outside the workspace", "irregular"))
        return
    side_long, side_short = max(rw, rh), min(rw, rh)
    aspect = side_long / max(side_short, 1e-6)
    rect = area / max(rw * rh, 1e-6)
    shape = _shape_guess(aspect, rect)
    height_err = float(np.min(np.abs(_heights(p) - z_face)))
    if height_err > HEIGHT_TOL:
        rejected.append(Rejection(colour, pos, f"top face at {z_face:.1f} mm is no stack height of cubes", shape))
        return
    # the region's footprint down to FOOTPRINT_BAND below the top (side faces included) must match the top face:
    # curved tops do not; a same-coloured block underneath (its face 25 or 38 mm lower) is left out; the extent
    # leaves out the outermost FOOTPRINT_QUANTILE of the points on each side (flying pixels)
    c, s_ = math.cos(math.radians(ang)), math.sin(math.radians(ang))
    band = z >= z_top - FOOTPRINT_BAND
    fx, fy = px[band] - cx, py[band] - cy
    along, across = fx * c + fy * s_, -fx * s_ + fy * c
    foot = np.array([_extent(along), _extent(across)]) + px_mm
    if np.max(foot - [rw, rh]) > FOOTPRINT_TOL:
        rejected.append(Rejection(colour, pos, "footprint larger than the top face (curved or sloped top)",
                                  "elongated" if max(foot) / max(min(foot), 1e-6) > 1.5 else "round"))
        return
    edges = p.cube_edges
    size, edge = min(edges.items(), key=lambda kv: abs(kv[1] - side_short))
    # two same-coloured cubes side by side: a 2:1 region whose short side is a cube edge
    if 1.7 < aspect < 2.3 and rect >= p.min_rectangularity and abs(side_short - edge) / edge < p.edge_tolerance:
        axis = np.array([c, s_]) if rw >= rh else np.array([-s_, c])
        for sgn in (-1, 1):
            c2 = np.array([cx, cy]) + sgn * axis * side_long / 4
            blocks.append(_block(colour, size, edge, (float(c2[0]), float(c2[1]), z_face), math.radians(ang),
                                 side_short, camera, 0.6))
        return
    if rect < p.min_rectangularity or aspect > p.max_aspect:
        rejected.append(Rejection(colour, pos, f"not a cube face (rectangularity {rect:.2f}, aspect {aspect:.2f})",
                                  shape))
        return
    side = math.sqrt(area)
    size, edge = min(edges.items(), key=lambda kv: abs(kv[1] - side))
    err = abs(side - edge) / edge
    if err > p.edge_tolerance:
        rejected.append(Rejection(colour, pos, f"face {side:.1f} mm matches no cube size", "irregular"))
        return
    conf = float(np.clip(1.0 - 2 * err - 2 * max(0.0, 0.9 - rect) - 0.5 * (aspect - 1) - 0.1 * height_err,
                         0.0, 1.0))
    blocks.append(_block(colour, size, edge, pos, _outline_yaw(hull.reshape(-1, 2)), side, camera, conf))


_EDGES_FOR_LEVEL = {"large": 38.0, "small": 25.0}


def stack_level(height: float, top_size: str, top_edge: float, camera_edges=None) -> int:
    """Blocks in a stack whose top face is at ``height`` mm with a ``top_size`` cube on top: a stack of that size
    alone if its height fits within HEIGHT_TOL, else the fewest cubes of both sizes that add up to it (heights
    alone cannot always tell, e.g. 6 x 25 = 150 mm against 2 x 38 + 3 x 25 = 151 mm)."""
    edges = dict(camera_edges or _EDGES_FOR_LEVEL)
    edges[top_size] = top_edge
    k = max(1, int(round(height / top_edge)))
    if abs(k * top_edge - height) <= HEIGHT_TOL:
        return k
    other = "small" if top_size == "large" else "large"
    best = None
    rest_max = int(height // min(edges.values())) + 1
    for n_top in range(1, rest_max + 1):
        for n_other in range(0, rest_max + 1):
            h = n_top * edges[top_size] + n_other * edges[other]
            if abs(h - height) <= HEIGHT_TOL and (best is None or n_top + n_other < best):
                best = n_top + n_other
    return best if best is not None else max(1, int(round(height / top_edge)))


@lru_cache(maxsize=8)
def _heights_cached(edges: tuple) -> np.ndarray:
    return stack_heights(edges)


def _heights(p: DetectionParams) -> np.ndarray:
    return _heights_cached(tuple(sorted(p.cube_edges.values())))


def z_face_distance(camera: CameraModel, x: float, y: float, z: float) -> float:
    """Distance (mm) along the optical axis from the camera to a world point."""
    H = camera.world_to_camera
    return float(H[2, 0] * x + H[2, 1] * y + H[2, 2] * z + H[2, 3])


def _block(colour, size, edge, pos, yaw, side, camera, conf) -> Block:
    yaw = (yaw + math.pi / 4) % (math.pi / 2) - math.pi / 4
    uv, _ = camera.project(np.array([pos]))
    level = stack_level(pos[2], size, edge, camera_edges=_EDGES_FOR_LEVEL)
    return Block(colour, size, pos, yaw, pos[2], level, float(side), (float(uv[0, 0]), float(uv[0, 1])), conf)
