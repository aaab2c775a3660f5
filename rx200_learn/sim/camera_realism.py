"""A simulated RGB-D camera as imperfect as the real Intel RealSense L515: the ``realism`` profile.

MuJoCo renders an ideal pinhole camera with noiseless colour and exact depth. ``RealismProfile`` lists the
physical effects that separate that from the L515's aligned colour + depth streams, each with its cause and the
source of its magnitude; the functions here apply them to a rendered colour (H, W, 3) uint8 and true depth
(H, W) float mm frame. Every random draw comes from a ``numpy.random.Generator`` passed in, so a seed gives the same
frames bit for bit.

How a frame is made (``SimWorld`` with ``SimConfig(realism=True)``):
1. ``lens_maps`` gives the pinhole intrinsics to render with (the same principal point, focal lengths shrunk just
   enough that the pinhole view covers every ray the distorted lens sees) and the remap tables that warp that render
   through the lens model (OpenCV's k1, k2, p1, p2, k3), once per size.
2. Colour (``degrade_colour``): vignetting, exposure and white-balance gains, shot + read noise, an 8-bit JPEG
   round trip.
3. Depth: the same lens warp (depth aligned to colour lives on the colour camera's pixel grid), sampled
   nearest-neighbour a fraction of a pixel off (``depth_offset_px``), then ``degrade_depth``: a range scale error,
   time-of-flight noise growing with range and with darker surfaces, flying pixels and holes at depth edges, holes
   on dark and on saturated (specular) pixels, random dropouts, range limits.

Not modelled yet: motion blur during arm motion, and the extrinsic calibration's own error (tag print scale, a
tilted board).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import cv2
import numpy as np

from rx200_learn.vision.camera import Intrinsics, apply_distortion, undistort_normalised

__all__ = ["EpisodeDraw", "LensMaps", "RealismProfile", "apply_distortion", "degrade_colour", "degrade_depth",
           "lens_maps", "undistort_normalised"]


@dataclass(frozen=True)
class RealismProfile:
    """The L515-like camera's imperfections. Units per field; pixel figures are at the 1280x720 colour stream and
    scale with the rendered size.

    Sources: [DS] the Intel RealSense LiDAR Camera L515 datasheet (depth accuracy about 5 mm at 1 m, range
    0.25-9 m; see /work/shared/reference/rx200-facts.md); [CV] the coefficient ranges OpenCV's calibrateCamera
    reports for compact 70-deg-class RGB camera modules (|k1| <= 0.1, tangential terms around 1e-3); [ISP] typical
    small-sensor CMOS modules with an on-board ISP (auto exposure, auto white balance, lens-shading correction);
    [PAPER] the Armlab RX200 paper's real-arm measurements (reference/armlab-rx200-paper.txt)."""

    # --- colour camera lens [CV]: the colour module's lens is not a pinhole; the streamed image is the raw
    # (not rectified) sensor image, so straight lines bow and points move by a few pixels off-axis.
    k1: float = -0.08  # radial, r^2 term (barrel: points move toward the centre)
    k2: float = 0.10  # radial, r^4 term
    p1: float = 0.0008  # tangential (lens decentring), 2 p1 x y + p2 (r^2 + 2 x^2) in normalised coordinates
    p2: float = -0.0006
    k3: float = 0.0  # radial, r^6 term
    # --- colour: exposure and white balance [ISP]. The auto-exposure loop settles at a slightly different gain
    # each session and hunts by about a percent frame to frame; auto white balance settles on per-channel gains a
    # few percent apart under the same light.
    exposure_sigma: float = 0.08  # 1-sigma of the per-episode log gain (0.08 ~ +-8 % brightness)
    exposure_jitter: float = 0.01  # 1-sigma of the per-frame log gain on top
    white_balance_sigma: float = 0.04  # 1-sigma of each channel's per-episode relative gain
    # --- colour: sensor noise [ISP], the Poisson-Gaussian model of a CMOS pixel: variance = read^2 + gain * I.
    read_noise_dn: float = 1.5  # 8-bit digital numbers, 1-sigma (dark current + read-out electronics)
    shot_noise_gain: float = 0.04  # DN per DN of signal (photon shot noise; sigma 2.3 DN at mid-grey)
    # --- colour: vignetting [ISP]. cos^4 fall-off across a 78 deg diagonal is ~60 % at the corners; the ISP's
    # lens-shading correction removes most of it and leaves a residual.
    vignetting: float = 0.15  # fraction of brightness lost at the image corners (quadratic in the radius)
    # --- colour: compression [ISP]. The stream is YUYV 4:2:2 (chroma at half horizontal resolution) after the
    # ISP's denoise and sharpening; an 8-bit JPEG round trip stands for that chroma loss and block smoothing.
    jpeg_quality: int = 90  # cv2.IMWRITE_JPEG_QUALITY, 1..100
    # --- depth [DS]: a modulated-laser time-of-flight sensor. Noise grows about linearly with range (phase noise
    # is constant, the range per phase is fixed) and with lower surface reflectivity (fewer returned photons).
    depth_noise_at_1m: float = 2.5  # mm, 1-sigma per pixel at 1 m on a bright surface
    depth_dark_noise: float = 1.5  # extra sigma factor on a black surface (sigma * (1 + this * (1 - value/255)))
    depth_scale_error: float = 0.003  # relative range error (3 mm at 1 m, inside the datasheet's 5 mm accuracy)
    # --- depth at edges [DS]: the laser spot straddles a depth edge; the return mixes both surfaces ("flying
    # pixels" between them) or is rejected by the confidence filter (a hole).
    edge_jump_mm: float = 8.0  # a pixel is on a depth edge when a neighbour differs by more than this
    flying_pixel_rate: float = 0.3  # probability an edge pixel reads a mix of the near and far depth
    edge_hole_rate: float = 0.3  # probability an edge pixel reads 0
    # --- depth on dark and specular surfaces [DS]: too few photons come back from dark surfaces, and a
    # mirror-like reflection sends the laser away (seen as saturated colour pixels).
    dark_value: int = 30  # colour value (max of R, G, B) below which a surface counts as dark
    dark_hole_rate: float = 0.5  # probability a dark pixel reads 0
    specular_value: int = 252  # colour value at or above which a pixel counts as a specular highlight
    specular_hole_rate: float = 0.3  # probability a specular pixel reads 0
    random_hole_rate: float = 0.001  # probability that any pixel reads 0
    min_range_mm: float = 250.0  # [DS]
    max_range_mm: float = 9000.0  # [DS]
    # --- depth-to-colour alignment [DS]: the depth is reprojected onto the colour camera with the factory
    # depth-colour extrinsics, whose error leaves the aligned depth a fraction of a pixel off.
    depth_offset_px: tuple[float, float] = (0.35, -0.25)  # (x, y) px at 1280x720

    def __post_init__(self):
        for f in fields(self):
            v = getattr(self, f.name)
            vals = v if isinstance(v, tuple) else (v,)
            if not all(isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x) for x in vals):
                raise ValueError(f"RealismProfile.{f.name} must be finite numbers, got {v!r}")
        for name in ("exposure_sigma", "exposure_jitter", "white_balance_sigma", "read_noise_dn", "shot_noise_gain",
                     "depth_noise_at_1m", "depth_dark_noise", "edge_jump_mm", "min_range_mm"):
            if getattr(self, name) < 0:
                raise ValueError(f"RealismProfile.{name} must be >= 0, got {getattr(self, name)!r}")
        for name in ("vignetting", "flying_pixel_rate", "edge_hole_rate", "dark_hole_rate", "specular_hole_rate",
                     "random_hole_rate"):
            if not 0 <= getattr(self, name) <= 1:
                raise ValueError(f"RealismProfile.{name} must be in [0, 1], got {getattr(self, name)!r}")
        if self.flying_pixel_rate + self.edge_hole_rate > 1:
            raise ValueError("RealismProfile.flying_pixel_rate + edge_hole_rate must be <= 1")
        if not (isinstance(self.jpeg_quality, int) and 1 <= self.jpeg_quality <= 100):
            raise ValueError(f"RealismProfile.jpeg_quality must be an int in 1..100, got {self.jpeg_quality!r}")
        if self.max_range_mm <= self.min_range_mm:
            raise ValueError("RealismProfile.max_range_mm must exceed min_range_mm")
        if len(self.depth_offset_px) != 2:
            raise ValueError(f"RealismProfile.depth_offset_px must be (x, y) px, got {self.depth_offset_px!r}")
        if abs(self.depth_scale_error) >= 0.5:
            raise ValueError(f"RealismProfile.depth_scale_error must be within +-0.5, got {self.depth_scale_error}")

    @property
    def distortion(self) -> tuple[float, float, float, float, float]:
        """OpenCV's (k1, k2, p1, p2, k3)."""
        return (self.k1, self.k2, self.p1, self.p2, self.k3)

    def draw_episode(self, rng: np.random.Generator) -> EpisodeDraw:
        """The per-episode exposure and white-balance gains."""
        exposure = math.exp(float(rng.normal(0.0, self.exposure_sigma)))
        wb = 1.0 + rng.normal(0.0, self.white_balance_sigma, 3)
        return EpisodeDraw(exposure, tuple(float(g) for g in np.clip(wb, 0.5, 1.5)))


@dataclass(frozen=True)
class EpisodeDraw:
    """What stays fixed over an episode: the exposure gain and the (R, G, B) white-balance gains."""

    exposure: float = 1.0
    white_balance: tuple[float, float, float] = (1.0, 1.0, 1.0)


# ------------------------------------------------------------------------------------------------------ lens

@dataclass(frozen=True, eq=False)
class LensMaps:
    """``render``: the pinhole intrinsics to render with; ``colour_x``/``colour_y``: cv2.remap tables (float32,
    render pixels) for each output pixel; ``depth_x``/``depth_y``: the same shifted by the depth misalignment;
    ``radius2``: squared normalised radius of each output pixel over that of the farthest corner (vignetting)."""

    render: Intrinsics
    colour_x: np.ndarray
    colour_y: np.ndarray
    depth_x: np.ndarray
    depth_y: np.ndarray
    radius2: np.ndarray


_LENS_CACHE: dict[tuple, LensMaps] = {}


def lens_maps(k: Intrinsics, profile: RealismProfile) -> LensMaps:
    """The render intrinsics and remap tables of a ``k``-sized output frame through ``profile``'s lens (cached)."""
    key = (k, profile.distortion, profile.depth_offset_px)
    maps = _LENS_CACHE.get(key)
    if maps is not None:
        return maps
    if len(_LENS_CACHE) > 16:
        _LENS_CACHE.clear()
    u, v = np.meshgrid(np.arange(k.width, dtype=np.float64), np.arange(k.height, dtype=np.float64))
    xy_d = np.stack([(u - k.cx) / k.fx, (v - k.cy) / k.fy], -1)
    xy = undistort_normalised(xy_d, profile.distortion)
    # shrink the focal lengths (only) as far as needed for every undistorted ray to land inside the render
    s = 1.0
    for axis, f, c, n in ((0, k.fx, k.cx, k.width), (1, k.fy, k.cy, k.height)):
        lo, hi = xy[..., axis].min() * f, xy[..., axis].max() * f
        if lo < -c:
            s = min(s, c / -lo)
        if hi > n - 1 - c:
            s = min(s, (n - 1 - c) / hi)
    render = Intrinsics(k.width, k.height, float(k.fx * s), float(k.fy * s), k.cx, k.cy)
    mx = (xy[..., 0] * render.fx + render.cx).astype(np.float32)
    my = (xy[..., 1] * render.fy + render.cy).astype(np.float32)
    # the aligned depth's misalignment, in output pixels at 1280x720 scaled to this size
    ox = profile.depth_offset_px[0] * k.width / 1280.0
    oy = profile.depth_offset_px[1] * k.height / 720.0
    xy_off = undistort_normalised(np.stack([(u + ox - k.cx) / k.fx, (v + oy - k.cy) / k.fy], -1),
                                  profile.distortion)
    dx = (xy_off[..., 0] * render.fx + render.cx).astype(np.float32)
    dy = (xy_off[..., 1] * render.fy + render.cy).astype(np.float32)
    r2 = xy_d[..., 0] ** 2 + xy_d[..., 1] ** 2
    maps = LensMaps(render, mx, my, dx, dy, (r2 / r2.max()).astype(np.float32))
    for a in (maps.colour_x, maps.colour_y, maps.depth_x, maps.depth_y, maps.radius2):
        a.setflags(write=False)
    _LENS_CACHE[key] = maps
    return maps


def warp_colour(rgb: np.ndarray, maps: LensMaps) -> np.ndarray:
    """The pinhole render seen through the lens (bilinear)."""
    return cv2.remap(rgb, maps.colour_x, maps.colour_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)


def warp_depth(z_mm: np.ndarray, maps: LensMaps, edge_jump_mm: float = 8.0) -> np.ndarray:
    """The pinhole depth seen through the lens, misaligned by the depth offset: bilinear on smooth surfaces,
    nearest where the neighbours differ by more than ``edge_jump_mm`` (no depth is invented between surfaces here;
    edge mixing is ``degrade_depth``'s)."""
    z = np.asarray(z_mm, np.float32)
    near = cv2.remap(z, maps.depth_x, maps.depth_y, cv2.INTER_NEAREST, borderMode=cv2.BORDER_REPLICATE)
    smooth = cv2.remap(z, maps.depth_x, maps.depth_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    return np.where(np.abs(smooth - near) > edge_jump_mm, near, smooth)


# ---------------------------------------------------------------------------------------------------- colour

def degrade_colour(rgb: np.ndarray, profile: RealismProfile, episode: EpisodeDraw, rng: np.random.Generator,
                   radius2: np.ndarray | None = None) -> np.ndarray:
    """Vignetting (``radius2``: the squared radius map of ``LensMaps``; None: none), exposure x white-balance gains
    (the episode's times a per-frame jitter), shot + read noise and a JPEG round trip of an (H, W, 3) uint8 frame."""
    img = np.asarray(rgb, np.float32)
    gain = np.asarray(episode.white_balance, np.float32) * np.float32(
        episode.exposure * math.exp(float(rng.normal(0.0, profile.exposure_jitter))))
    img = img * gain
    if radius2 is not None and profile.vignetting > 0:
        img *= (1.0 - profile.vignetting * radius2)[..., None]
    np.clip(img, 0.0, 255.0, out=img)
    sigma = np.sqrt(np.float32(profile.read_noise_dn ** 2) + np.float32(profile.shot_noise_gain) * img)
    img += sigma * rng.standard_normal(img.shape, dtype=np.float32)
    out = np.clip(np.rint(img), 0, 255).astype(np.uint8)
    if profile.jpeg_quality < 100:
        ok, buf = cv2.imencode(".jpg", out[..., ::-1], [cv2.IMWRITE_JPEG_QUALITY, profile.jpeg_quality])
        if not ok:
            raise RuntimeError("cv2.imencode failed on a rendered frame")
        out = np.ascontiguousarray(cv2.imdecode(buf, cv2.IMREAD_COLOR)[..., ::-1])
    return out


# ----------------------------------------------------------------------------------------------------- depth

def degrade_depth(z_mm: np.ndarray, profile: RealismProfile, rng: np.random.Generator,
                  value: np.ndarray | None = None) -> np.ndarray:
    """The L515-like depth of true aligned depth (H, W) mm: uint16 mm, 0 = no return. ``value``: the surface's
    colour value (max of R, G, B, uint8) per pixel, for the reflectivity-dependent noise and holes (None: bright)."""
    z0 = np.asarray(z_mm, np.float64)
    valid = (z0 >= profile.min_range_mm) & (z0 <= profile.max_range_mm)
    z = z0 * (1.0 + profile.depth_scale_error)
    dark = np.zeros(z.shape) if value is None else 1.0 - np.asarray(value, np.float64) / 255.0
    sigma = profile.depth_noise_at_1m * (z0 / 1000.0) * (1.0 + profile.depth_dark_noise * dark)
    z += sigma * rng.standard_normal(z.shape)
    # depth edges: the nearest and farthest true depth around each pixel
    z32 = z0.astype(np.float32)
    kernel = np.ones((3, 3), np.uint8)
    near, far = cv2.erode(z32, kernel), cv2.dilate(z32, kernel)
    edge = (far - near) > profile.edge_jump_mm
    pick = rng.random(z.shape)
    flying = edge & (pick < profile.flying_pixel_rate)
    alpha = rng.random(z.shape)
    mixed = (alpha * near + (1 - alpha) * far) * (1.0 + profile.depth_scale_error)
    z = np.where(flying, mixed, z)
    holes = edge & (pick >= profile.flying_pixel_rate) & (pick < profile.flying_pixel_rate + profile.edge_hole_rate)
    pick2 = rng.random(z.shape)
    if value is not None:
        v = np.asarray(value)
        holes |= (v < profile.dark_value) & (pick2 < profile.dark_hole_rate)
        holes |= (v >= profile.specular_value) & (pick2 < profile.specular_hole_rate)
    holes |= rng.random(z.shape) < profile.random_hole_rate
    valid &= ~holes
    z = np.rint(z)
    z[~valid] = 0.0
    return np.clip(z, 0.0, 65535.0).astype(np.uint16)
