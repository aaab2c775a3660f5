"""MP4 writing for evaluation videos (OpenCV's mp4v; frames RGB uint8 (H, W, 3))."""

from __future__ import annotations

from pathlib import Path

import numpy as np


class VideoWriter:
    """Append RGB frames to an .mp4 at ``fps``; the file is written on close (parents created)."""

    def __init__(self, path: str | Path, fps: float = 15.0):
        self.path, self.fps = Path(path), float(fps)
        self._writer = None

    def add(self, frame: np.ndarray) -> None:
        import cv2

        frame = np.asarray(frame, np.uint8)
        if self._writer is None:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            h, w = frame.shape[:2]
            self._writer = cv2.VideoWriter(str(self.path), cv2.VideoWriter_fourcc(*"mp4v"), self.fps, (w, h))
            if not self._writer.isOpened():
                raise OSError(f"cannot open {self.path} for writing an mp4 video")
        self._writer.write(np.ascontiguousarray(frame[..., ::-1]))

    def close(self) -> None:
        if self._writer is not None:
            self._writer.release()
            self._writer = None
