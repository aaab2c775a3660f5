"""A fake pyrealsense2 with one L515: colour at the requested mode, depth at its own (smaller, 4:3) mode in the
L515's 0.25 mm units, and ``align`` that maps depth onto the colour image. The scene is any colour image with its
aligned depth in mm (e.g. a SimWorld render). Only what LeRobot's RealSenseCamera and RX200L515 call exists."""

from __future__ import annotations

import enum
import time
from types import SimpleNamespace

import cv2
import numpy as np

DEPTH_SCALE = 0.00025  # m per unit on the L515


class stream(enum.Enum):  # noqa: N801 - pyrealsense2's names
    color = 1
    depth = 2


class format(enum.Enum):  # noqa: N801, A001
    rgb8 = 1
    z16 = 2


class camera_info(enum.Enum):  # noqa: N801
    name = 1
    serial_number = 2


class _Frame:
    def __init__(self, data):
        self._data = data

    def get_data(self):
        return self._data


class _FrameSet:
    def __init__(self, colour, depth_raw):
        self.colour, self.depth_raw = colour, depth_raw

    def get_color_frame(self):
        return _Frame(self.colour)

    def get_depth_frame(self):
        return _Frame(self.depth_raw)


class _VideoProfile:
    def __init__(self, w, h, fps, intr):
        self._w, self._h, self._fps, self._intr = w, h, fps, intr

    def as_video_stream_profile(self):
        return self

    def width(self):
        return self._w

    def height(self):
        return self._h

    def fps(self):
        return self._fps

    def get_intrinsics(self):
        return self._intr


class FakeL515:
    """The device: a scene (colour (H, W, 3) uint8, depth (H, W) mm at the colour optics) and its intrinsics."""

    serial = "123456789"

    def __init__(self, colour: np.ndarray, depth_mm: np.ndarray, fx: float, fy: float, cx: float, cy: float):
        self.colour, self.depth_mm = colour, depth_mm
        self.fx, self.fy, self.cx, self.cy = fx, fy, cx, cy
        self.streams: dict = {}
        self.running = False

    def get_info(self, what):
        return {camera_info.name: "Intel RealSense L515", camera_info.serial_number: self.serial}[what]

    def first_depth_sensor(self):
        return SimpleNamespace(get_depth_scale=lambda: DEPTH_SCALE)


class FakeRS:
    """Stands in for the pyrealsense2 module."""

    stream, format, camera_info = stream, format, camera_info

    def __init__(self, device: FakeL515 | None):
        self.device = device
        rs = self

        class config:  # noqa: N801
            def __init__(self):
                self.streams, self.serial = {}, None

            def enable_device(self, serial):
                self.serial = serial

            def enable_stream(self, s, w=None, h=None, fmt=None, fps=None):
                self.streams[s] = (w, h, fmt, fps)

        class pipeline:  # noqa: N801
            def start(self, cfg):
                dev = rs.device
                if dev is None or cfg.serial != dev.serial:
                    raise RuntimeError("No device connected")
                (cw, ch, cf, fps), (dw, dh, df, _) = cfg.streams[stream.color], cfg.streams[stream.depth]
                if (cw, ch) != dev.colour.shape[1::-1] or cf != format.rgb8 or df != format.z16 or (dw, dh) != (1024,
                                                                                                               768):
                    raise RuntimeError(f"Couldn't resolve requests: colour {cw}x{ch}, depth {dw}x{dh}")
                self.dev, self.depth_size = dev, (dw, dh)
                intr = SimpleNamespace(width=cw, height=ch, fx=dev.fx, fy=dev.fy, ppx=dev.cx, ppy=dev.cy)
                profiles = {stream.color: _VideoProfile(cw, ch, fps, intr), stream.depth: _VideoProfile(dw, dh, fps,
                                                                                                       None)}
                return SimpleNamespace(get_stream=lambda s: profiles[s], get_device=lambda: dev)

            def try_wait_for_frames(self, timeout_ms=5000):
                time.sleep(1 / 60)
                raw = np.rint(self.dev.depth_mm / (DEPTH_SCALE * 1000)).astype(np.uint16)
                unaligned = cv2.resize(raw, self.depth_size, interpolation=cv2.INTER_NEAREST)  # not the colour's pixels
                fs = _FrameSet(self.dev.colour.copy(), unaligned)
                fs.aligned_depth = raw
                return True, fs

            def stop(self):
                pass

        class align:  # noqa: N801
            def __init__(self, to):
                assert to == stream.color

            def process(self, frames):
                return _FrameSet(frames.colour, frames.aligned_depth)

        self.config, self.pipeline, self.align = config, pipeline, align

    def context(self):
        return SimpleNamespace(query_devices=lambda: [self.device] if self.device else [])


def install(monkeypatch, device: FakeL515 | None) -> FakeRS:
    from rx200_learn.cameras.l515 import camera_realsense  # LeRobot's, imported where pyrealsense2 cannot load too

    fake = FakeRS(device)
    monkeypatch.setattr(camera_realsense, "rs", fake)
    return fake
