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

4. Motion blur (``motion_blur``): the moving layer of the render (the arm and the blocks) smeared along the tool
   point's image motion over the colour exposure. One motion for the whole layer (the tool's, the fastest point of
   the arm), so links nearer the base are blurred a little more than they would be; the depth is left sharp.

The setup (``SetupDraw``, one draw per simulated world from ``setup_seed``): what the extrinsic calibration cannot
see. The tags are rendered at their printed size and taped-down positions (the calibration still assumes the
nominal ones), and the arm's base is tilted against the board's plane (the world frame the calibration finds).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace

import cv2
import numpy as np

from rx200_learn.vision.board import TagLayout
from rx200_learn.vision.camera import Intrinsics, apply_distortion, undistort_normalised

__all__ = ["EpisodeDraw", "LensMaps", "RealismProfile", "SetupDraw", "apply_distortion", "degrade_colour",
           "degrade_depth", "lens_maps", "motion_blur", "undistort_normalised"]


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
    # --- colour: motion blur [ISP]. The sensor integrates light over its exposure; under indoor lab light the auto
    # exposure runs at about 10 ms (a multiple of the mains flicker period), so a tool moving at 0.3 m/s smears 3 mm
    # (2-3 px at 1280x720 from 1 m).
    exposure_ms: float = 10.0  # colour exposure time; 0: no motion blur
    # --- the setup [PAPER]: the extrinsic calibration's own error. The tags come off an office printer a fraction
    # of a percent off scale (one printer, one scale for all) and are taped down by hand; the arm's base plate does
    # not sit exactly in the board's plane. One draw per simulated world: a lab's setup stays between episodes.
    tag_scale_sigma: float = 0.004  # 1-sigma relative print-scale error of the tags (0.4 %: 0.16 mm on 40 mm)
    tag_placement_mm: float = 0.5  # 1-sigma per axis of each tag centre's offset from its nominal position, mm
    base_tilt_deg: float = 0.2  # 1-sigma per horizontal axis of the arm base's tilt against the board, deg
    setup_seed: int = 0  # seeds the setup's draw (another seed: another lab)

    def __post_init__(self):
        for f in fields(self):
            v = getattr(self, f.name)
            vals = v if isinstance(v, tuple) else (v,)
            if not all(isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x) for x in vals):
                raise ValueError(f"RealismProfile.{f.name} must be finite numbers, got {v!r}")
        for name in ("exposure_sigma", "exposure_jitter", "white_balance_sigma", "read_noise_dn", "shot_noise_gain",
                     "depth_noise_at_1m", "depth_dark_noise", "edge_jump_mm", "min_range_mm", "exposure_ms",
                     "tag_scale_sigma", "tag_placement_mm", "base_tilt_deg"):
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
        if not isinstance(self.setup_seed, int) or self.setup_seed < 0:
            raise ValueError(f"RealismProfile.setup_seed must be an int >= 0, got {self.setup_seed!r}")
        if self.tag_scale_sigma >= 0.1:
            raise ValueError(f"RealismProfile.tag_scale_sigma must be below 0.1, got {self.tag_scale_sigma}")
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


    def draw_setup(self, n_tags: int) -> SetupDraw:
        """The setup's errors for ``n_tags`` tags, from ``setup_seed`` (the same for every world of a profile)."""
        rng = np.random.default_rng(self.setup_seed)
        scale = 1.0 + float(rng.normal(0.0, self.tag_scale_sigma))
        offsets = rng.normal(0.0, self.tag_placement_mm, (n_tags, 2))
        tilt = rng.normal(0.0, math.radians(self.base_tilt_deg), 2)
        return SetupDraw(scale, tuple((float(x), float(y)) for x, y in offsets),
                         (float(tilt[0]), float(tilt[1]), 0.0))


@dataclass(frozen=True)
class SetupDraw:
    """The physical setup's errors: the printed tags' scale, each tag centre's offset (x, y) mm from its nominal
    position (in the layout's tag order), and the arm base's tilt against the board as a rotation vector (rad,
    about the board's x and y axes)."""

    tag_scale: float = 1.0
    tag_offsets: tuple[tuple[float, float], ...] = ()
    base_tilt: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def printed_tags(self, tags: TagLayout) -> TagLayout:
        """The tags as they lie on the board: scaled by the print and moved by the taping."""
        if len(self.tag_offsets) != len(tags.positions):
            raise ValueError(f"SetupDraw has {len(self.tag_offsets)} tag offsets for {len(tags.positions)} tags")
        moved = tuple((x + dx, y + dy) for (x, y), (dx, dy) in zip(tags.positions, self.tag_offsets, strict=True))
        return replace(tags, size=tags.size * self.tag_scale, positions=moved)

    def base_quaternion(self) -> np.ndarray:
        """The arm base's orientation in the board's frame, MuJoCo's (w, x, y, z)."""
        v = np.asarray(self.base_tilt, float)
        angle = float(np.linalg.norm(v))
        if angle == 0.0:
            return np.array([1.0, 0.0, 0.0, 0.0])
        axis = v / angle
        return np.array([math.cos(angle / 2), *(math.sin(angle / 2) * axis)])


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

def motion_blur(rgb: np.ndarray, moving: np.ndarray, shift_px) -> np.ndarray:
    """The (H, W, 3) uint8 frame exposed while its moving layer (``moving``: (H, W) bool, the arm and the blocks)
    moved by ``shift_px`` (dx, dy) px up to now: each pixel within reach of the layer is the mean of the frame
    along the shift (where the layer was over the exposure), the others are left as they are."""
    dx, dy = (float(v) for v in shift_px)
    length = math.hypot(dx, dy)
    if length < 0.5 or not moving.any():
        return rgb
    n = math.ceil(length)
    kernel = np.zeros((2 * n + 1, 2 * n + 1), np.float32)
    for t in np.linspace(0.0, 1.0, 4 * n + 1):  # out(x) = mean over the exposure of now(x + t * shift)
        kernel[round(n + t * dy), round(n + t * dx)] += 1.0
    kernel /= kernel.sum()
    # a pixel in reach gets at least one tap's weight (>= 1 / (4n + 1)); half of it keeps out the 1e-17 noise of
    # OpenCV's DFT path (4.14 filters a 13x13 kernel through the DFT)
    reach = cv2.filter2D(moving.astype(np.float32), -1, kernel, borderType=cv2.BORDER_CONSTANT) > 0.5 / (4 * n + 1)
    blurred = cv2.filter2D(rgb, -1, kernel, borderType=cv2.BORDER_REPLICATE)
    return np.where(reach[..., None], blurred, rgb)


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
