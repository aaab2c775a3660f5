"""Textures for the simulated board: real AprilTag bitmaps and the board's top-surface image (mm).

Tag codes come from the AprilTag 3 C library bundled with ``pupil_apriltags`` (the same tables its
detector decodes with). The bitmaps are drawn from the family tables (``codes``, ``bit_x``/``bit_y``,
border layout) as in the library's ``apriltag_to_image``, whose own output is not used: the bundled
version draws the white ring of the classic families (tag36h11) one module too far in
(AprilRobotics/apriltag#38).

Board image orientation (``board_texture``): a map view from above with +x right and +y up, i.e.
row 0 is the far (+y = ``y_range[1]``) edge, column 0 the -x (``x_range[0]``) edge; pixel (r, c) covers
x in [x0 + c / s, x0 + (c + 1) / s], y in [y1 - (r + 1) / s, y1 - r / s] with s = W / (x1 - x0) px per mm
(= ``px_per_mm`` when the extent in pixels is a whole number, as for 2 px/mm).

Showing it in MuJoCo (checked with MuJoCo 4.0.1 by tests/sim/test_textures.py, which renders it, detects
the tags and matches them to the pinhole projection of their world centres): a 2d texture in a material with
``texrepeat="1 1"`` and ``texuniform="false"`` stretches the image once over the geom, on a box's +z face as
on a plane. No flip is needed: the PNG's top row lands on the +y edge, its left column on the -x edge. (With
``texuniform="true"`` the image is scaled by spatial units instead and no longer fits the geom.)
``board_mjcf`` writes the MJCF (metres)::

    <texture name="board" type="2d" file="board.png"/>
    <material name="board" texture="board" texrepeat="1 1" texuniform="false" specular="0" .../>
    <geom name="board" type="box" material="board" pos="cx cy -hz" size="hx hy hz"/>

with (cx, cy) the board centre, (hx, hy) its half sizes and hz half its thickness (m), so that the top face is
z = 0; or, with ``geom="plane"``, a visual-only plane of size "hx hy 0.01" at z = 0.1 mm over the board box.
"""

from __future__ import annotations

import ctypes
import platform
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import cv2
import numpy as np

from rx200_learn.vision.board import TAG_FAMILIES, BoardSpec

__all__ = ["TAG_FAMILIES", "tag_geometry", "tag_bitmap", "tag_image", "board_texture", "board_mjcf",
           "save_png"]


@dataclass(frozen=True)
class _Family:
    """A tag family's tables, copied out of the C library."""

    name: str
    codes: tuple[int, ...]
    nbits: int
    bit_x: tuple[int, ...]
    bit_y: tuple[int, ...]
    width_at_border: int
    total_width: int
    reversed_border: bool


class _CFamily(ctypes.Structure):
    """apriltag_family_t (apriltag 3)."""

    _fields_ = [
        ("ncodes", ctypes.c_uint32),
        ("codes", ctypes.POINTER(ctypes.c_uint64)),
        ("width_at_border", ctypes.c_int),
        ("total_width", ctypes.c_int),
        ("reversed_border", ctypes.c_bool),
        ("nbits", ctypes.c_uint32),
        ("bit_x", ctypes.POINTER(ctypes.c_uint32)),
        ("bit_y", ctypes.POINTER(ctypes.c_uint32)),
        ("h", ctypes.c_int32),
        ("name", ctypes.c_char_p),
    ]


def _check_family(family: str) -> None:
    if family not in TAG_FAMILIES:
        raise ValueError(f"unknown AprilTag family {family!r}; expected one of {list(TAG_FAMILIES)}")


@lru_cache(maxsize=1)
def _apriltag_lib() -> ctypes.CDLL:
    """The libapriltag shipped inside the pupil_apriltags wheel."""
    import pupil_apriltags

    pattern = {"Darwin": "libapriltag*.dylib", "Windows": "*apriltag*.dll"}.get(platform.system(), "libapriltag*.so*")
    root = Path(pupil_apriltags.__file__).parent
    hits = sorted(p for d in ("lib", "lib64") for p in (root / d).glob(pattern))
    if not hits:
        raise RuntimeError(f"no AprilTag C library ({pattern}) found under {root}")
    return ctypes.CDLL(str(hits[0]))


@lru_cache(maxsize=len(TAG_FAMILIES))
def _family(family: str) -> _Family:
    _check_family(family)
    lib = _apriltag_lib()
    create, destroy = getattr(lib, f"{family}_create"), getattr(lib, f"{family}_destroy")
    create.restype, create.argtypes = ctypes.POINTER(_CFamily), []
    destroy.restype, destroy.argtypes = None, [ctypes.POINTER(_CFamily)]
    ptr = create()
    try:
        f = ptr.contents
        n = int(f.nbits)
        signed = [ctypes.c_int32(v).value for v in (*f.bit_x[:n], *f.bit_y[:n])]  # uint32 in C, may be < 0
        return _Family(family, tuple(int(c) for c in f.codes[: f.ncodes]), n, tuple(signed[:n]), tuple(signed[n:]),
                       int(f.width_at_border), int(f.total_width), bool(f.reversed_border))
    finally:
        destroy(ptr)


def tag_geometry(family: str) -> tuple[int, int]:
    """(total_width, width_at_border) of a family in modules; the detection border is width_at_border wide."""
    f = _family(family)
    return f.total_width, f.width_at_border


@lru_cache(maxsize=64)
def _tag_bitmap(family: str, tag_id: int) -> np.ndarray:
    f = _family(family)
    if not 0 <= tag_id < len(f.codes):
        raise ValueError(f"tag id {tag_id} out of range for {family} (0..{len(f.codes) - 1})")
    tw, wb = f.total_width, f.width_at_border
    b = (tw - wb) // 2                      # first module of the detection border
    im = np.zeros((tw, tw), np.uint8)
    outer, border = (0, 255) if f.reversed_border else (255, 0)
    if b >= 1:
        im[b - 1:tw - b + 1, b - 1:tw - b + 1] = outer   # the ring just outside the detection border
    im[b:tw - b, b:tw - b] = border                     # the detection border ring (and its inside)
    code = f.codes[tag_id]
    for i in range(f.nbits):
        im[f.bit_y[i] + b, f.bit_x[i] + b] = 255 if (code >> (f.nbits - 1 - i)) & 1 else 0
    im.setflags(write=False)
    return im


def tag_bitmap(family: str, tag_id: int) -> np.ndarray:
    """The real AprilTag: (total_width, total_width) uint8, 0 black / 255 white, one pixel per module,
    row 0 = the tag's top edge (how the detector sees it upright). Read-only, cached."""
    _check_family(family)
    if not isinstance(tag_id, (int, np.integer)) or isinstance(tag_id, bool):
        raise ValueError(f"tag id must be an integer, got {tag_id!r}")
    return _tag_bitmap(family, int(tag_id))


def tag_image(family: str, tag_id: int) -> np.ndarray:
    """``tag_bitmap`` with a one-module white margin added where the family's outer ring is not all white
    (tagStandard41h12), so that it is detectable on any background."""
    im = tag_bitmap(family, tag_id)
    ring = np.concatenate([im[0], im[-1], im[:, 0], im[:, -1]])
    return im.copy() if np.all(ring == 255) else np.pad(im, 1, constant_values=255)


def _line_coverage(edges: np.ndarray, lines: np.ndarray, width: float) -> np.ndarray:
    """Fraction of each pixel interval [edges[i], edges[i+1]] (mm) covered by lines of ``width`` at ``lines``."""
    lo, hi = np.minimum(edges[:-1], edges[1:]), np.maximum(edges[:-1], edges[1:])
    a, b = lines[None, :] - width / 2, lines[None, :] + width / 2
    cov = np.clip(np.minimum(hi[:, None], b) - np.maximum(lo[:, None], a), 0.0, None).sum(axis=1)
    return np.clip(cov / (hi - lo), 0.0, 1.0)


def board_texture(board: BoardSpec, px_per_mm: float = 2.0) -> np.ndarray:
    """(H, W, 3) uint8 RGB image of the board's top surface at ``px_per_mm`` (H = y extent, W = x extent, mm
    times px_per_mm): board colour, grid lines every grid_spacing mm from the board edges (area-weighted), and
    each tag upright (bitmap row 0 toward +y) with its detection border ``tags.size`` mm wide, drawn crisp
    (nearest module). Row 0 = +y edge, column 0 = -x edge (see the module docstring)."""
    if not px_per_mm > 0:
        raise ValueError(f"px_per_mm must be positive, got {px_per_mm}")
    (x0, x1), (y0, y1) = board.x_range, board.y_range
    w, h = round((x1 - x0) * px_per_mm), round((y1 - y0) * px_per_mm)
    xe = np.linspace(x0, x1, w + 1)           # pixel column edges, mm
    ye = np.linspace(y1, y0, h + 1)           # pixel row edges, mm (row 0 at +y)
    s, lw = board.grid_spacing, board.grid_line_width
    cx = _line_coverage(xe, x0 + s * np.arange(np.floor((x1 - x0) / s + 1e-9) + 1), lw)
    cy = _line_coverage(ye, y0 + s * np.arange(np.floor((y1 - y0) / s + 1e-9) + 1), lw)
    cov = 1.0 - (1.0 - cy[:, None]) * (1.0 - cx[None, :])
    base, grid = np.asarray(board.colour), np.asarray(board.grid_colour)
    img = np.rint(255 * (base * (1 - cov[..., None]) + grid * cov[..., None])).astype(np.uint8)

    xc, yc = (xe[:-1] + xe[1:]) / 2, (ye[:-1] + ye[1:]) / 2  # pixel centres, mm
    tw, wb = tag_geometry(board.tags.family)
    module = board.tags.size / wb
    for tid in board.tags.ids:
        tag = tag_image(board.tags.family, tid)
        n = tag.shape[0]
        tx, ty, _ = board.tags.centre(tid)
        half = n * module / 2
        col = np.floor((xc - (tx - half)) / module).astype(int)   # module column of each pixel column
        row = np.floor(((ty + half) - yc) / module).astype(int)   # module row of each pixel row (row 0 at +y)
        ci, ri = np.nonzero((col >= 0) & (col < n))[0], np.nonzero((row >= 0) & (row < n))[0]
        img[np.ix_(ri, ci)] = tag[np.ix_(row[ri], col[ci])][..., None]
    return img


def board_mjcf(board: BoardSpec, texture_file: str = "board.png", name: str = "board",
               geom: str = "box") -> tuple[str, str]:
    """(asset, geom) MJCF fragments (metres) showing ``board_texture`` over the board's exact extent, image row 0
    at +y and column 0 at -x (no flip needed). ``geom="box"``: the board box itself (top face z = 0, thickness
    from ``board``) carries the material; ``geom="plane"``: a visual-only plane 0.1 mm above z = 0."""
    cx, cy = (v / 1000 for v in board.centre)
    hx, hy = (v / 2000 for v in board.size)
    asset = (f'<texture name="{name}" type="2d" file="{texture_file}"/>\n'
             f'<material name="{name}" texture="{name}" texrepeat="1 1" texuniform="false" specular="0" '
             f'shininess="0" reflectance="0"/>')
    if geom == "box":
        hz = board.thickness / 2000
        el = (f'<geom name="{name}" type="box" material="{name}" pos="{cx:.6g} {cy:.6g} {-hz:.6g}" '
              f'size="{hx:.6g} {hy:.6g} {hz:.6g}"/>')
    elif geom == "plane":
        el = (f'<geom name="{name}_top" type="plane" material="{name}" pos="{cx:.6g} {cy:.6g} 0.0001" '
              f'size="{hx:.6g} {hy:.6g} 0.01" contype="0" conaffinity="0"/>')
    else:
        raise ValueError(f'geom must be "box" or "plane", got {geom!r}')
    return asset, el


def save_png(image: np.ndarray, path: str | Path) -> Path:
    """Write an RGB (H, W, 3) or grey (H, W) uint8 image as PNG; returns the path."""
    image = np.asarray(image)
    if image.dtype != np.uint8 or image.ndim not in (2, 3) or (image.ndim == 3 and image.shape[2] != 3):
        raise ValueError(f"expected an (H, W) or (H, W, 3) uint8 image, got {image.shape} {image.dtype}")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    out = cv2.cvtColor(image, cv2.COLOR_RGB2BGR) if image.ndim == 3 else image
    if not cv2.imwrite(str(path), out):
        raise OSError(f"could not write {path}")
    return path
