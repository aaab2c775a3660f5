"""AprilTag detection (pupil-apriltags) in OpenCV pixel coordinates.

Pixel convention: OpenCV's, the centre of pixel (row r, column c) is (u, v) = (c, r). The AprilTag C library
puts pixel centres at (c + 0.5, r + 0.5) (AprilRobotics/apriltag#121); ``detect_tags`` subtracts that half
pixel so its corners can go straight into ``cv2.solvePnP`` and ``CameraModel.project``. Corners are in the
library's order, in the tag's own frame: bottom-left, bottom-right, top-right, top-left of the upright tag
(``TagLayout.corners`` gives the world points in the same order).
"""

from __future__ import annotations

import atexit
import gc
import threading
from dataclasses import dataclass
from functools import lru_cache

import cv2
import numpy as np

#: Families the bundled AprilTag 3 library can decode.
DETECTOR_FAMILIES = ("tag16h5", "tag25h9", "tag36h11", "tagCircle21h7", "tagCircle49h12", "tagCustom48h12",
                     "tagStandard41h12", "tagStandard52h13")
#: pupil-apriltags reports pixel centres at +0.5 px; this is subtracted to get OpenCV coordinates.
APRILTAG_PIXEL_OFFSET = 0.5


@dataclass(frozen=True, eq=False)
class TagDetection:
    """One detected tag: id, family, centre (2,) and corners (4, 2) in OpenCV pixels (read-only arrays),
    decision margin (higher = more confident) and the number of corrected bits."""

    tag_id: int
    family: str
    centre: np.ndarray
    corners: np.ndarray
    decision_margin: float
    hamming: int = 0


def as_grey(image) -> np.ndarray:
    """An RGB (H, W, 3) or grey (H, W) uint8 image as a C-contiguous grey (H, W) uint8 array."""
    a = np.asarray(image)
    if a.dtype != np.uint8:
        raise ValueError(f"expected a uint8 image (RGB (H, W, 3) or grey (H, W)), got dtype {a.dtype}; "
                         f"convert with (img * 255).clip(0, 255).astype(np.uint8) for float images in [0, 1]")
    if not (a.ndim == 2 or (a.ndim == 3 and a.shape[2] == 3)):
        raise ValueError(f"expected an RGB (H, W, 3) or grey (H, W) uint8 image, got shape {a.shape}"
                         + ("; drop the alpha channel first (img[..., :3])" if a.ndim == 3 and a.shape[2] == 4
                            else ""))
    if a.shape[0] < 8 or a.shape[1] < 8:
        raise ValueError(f"image of shape {a.shape} is empty or too small to hold a tag")
    return cv2.cvtColor(np.ascontiguousarray(a), cv2.COLOR_RGB2GRAY) if a.ndim == 3 else np.ascontiguousarray(a)


class _Detector:
    """A pupil_apriltags.Detector with a lock (the C detector is not re-entrant)."""

    def __init__(self, family: str, nthreads: int, quad_decimate: float, quad_sigma: float, refine_edges: bool,
                 decode_sharpening: float):
        import pupil_apriltags

        self.detector = pupil_apriltags.Detector(
            families=family, nthreads=nthreads, quad_decimate=quad_decimate, quad_sigma=quad_sigma,
            refine_edges=int(refine_edges), decode_sharpening=decode_sharpening)
        self.lock = threading.Lock()


@lru_cache(maxsize=16)
def _detector(family: str, nthreads: int, quad_decimate: float, quad_sigma: float, refine_edges: bool,
              decode_sharpening: float) -> _Detector:
    return _Detector(family, nthreads, quad_decimate, quad_sigma, refine_edges, decode_sharpening)


def _destroy_detector_safely(self) -> None:
    """pupil_apriltags' Detector.__del__ frees the tag families before the detector, whose destructor then reads
    them (quick_decode_uninit on freed memory): heap corruption or a segfault, typically at exit. This frees the
    detector first, then the families."""
    ptr = getattr(self, "tag_detector_ptr", None)
    if ptr is None:
        return
    self.tag_detector_ptr = None
    self.libc.apriltag_detector_destroy.restype = None
    self.libc.apriltag_detector_destroy(ptr)
    for family, tf in self.tag_families.items():
        destroy = getattr(self.libc, f"{family}_destroy")
        destroy.restype = None
        destroy(tf)
    self.tag_families = {}


def _patch_pupil_apriltags() -> None:
    import pupil_apriltags

    pupil_apriltags.Detector.__del__ = _destroy_detector_safely


_patch_pupil_apriltags()


@atexit.register
def _free_detectors() -> None:
    """Free the cached C detectors while the interpreter is still whole."""
    _detector.cache_clear()
    gc.collect()


def detect_tags(image, family: str, *, quad_decimate: float = 1.0, quad_sigma: float = 0.0,
                refine_edges: bool = True, decode_sharpening: float = 0.25, nthreads: int = 1,
                max_hamming: int = 2, min_decision_margin: float = 0.0) -> list[TagDetection]:
    """Detect ``family`` AprilTags in an RGB (H, W, 3) or grey (H, W) uint8 image; sorted by tag id.

    quad_decimate 1.0 (full resolution, the default, for accuracy): per 1280x720 frame on one CPU core about
    20-27 ms for tagStandard41h12 and 9-10 ms for tag36h11; about 4 ms at 2.0. Detections with more than
    ``max_hamming`` corrected bits or a decision margin below ``min_decision_margin`` are dropped. The
    detector is built once per (family, parameters) and reused."""
    if family not in DETECTOR_FAMILIES:
        raise ValueError(f"unknown AprilTag family {family!r}; expected one of {list(DETECTOR_FAMILIES)}")
    if not quad_decimate >= 1.0:
        raise ValueError(f"quad_decimate must be >= 1.0, got {quad_decimate}")
    if int(nthreads) < 1:
        raise ValueError(f"nthreads must be >= 1, got {nthreads}")
    grey = as_grey(image)
    det = _detector(family, int(nthreads), float(quad_decimate), float(quad_sigma), bool(refine_edges),
                    float(decode_sharpening))
    with det.lock:
        raw = det.detector.detect(grey)
    out = []
    for d in raw:
        if d.hamming > max_hamming or d.decision_margin < min_decision_margin:
            continue
        centre = np.asarray(d.center, float) - APRILTAG_PIXEL_OFFSET
        corners = np.asarray(d.corners, float).reshape(4, 2) - APRILTAG_PIXEL_OFFSET
        centre.setflags(write=False)
        corners.setflags(write=False)
        out.append(TagDetection(int(d.tag_id), family, centre, corners, float(d.decision_margin), int(d.hamming)))
    out.sort(key=lambda t: (t.tag_id, -t.decision_margin))
    return out
