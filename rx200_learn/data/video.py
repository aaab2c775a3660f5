"""The recorder's video writer: LeRobot's streaming encoder (one thread per camera, frames encoded as they arrive)
with three changes, measured in ``benchmarks/record.py``:

- it never drops a frame: a full queue makes the recorder wait. LeRobot's default drops the frame to keep a live
  control loop on time; a simulator has no deadline, and a dropped frame leaves a video shorter than its rows;
- RGB frames go to the encoder as arrays (LeRobot's thread makes a PIL image of each first);
- the per-channel image statistics (meta/episodes' stats, used to normalise images) are taken from every
  ``STATS_STRIDE``-th frame, as LeRobot's own non-streaming path samples frames for them, and from every k-th
  pixel of each row and column (about ``STATS_PIXELS`` pixels): updating the quantile histograms with every
  320x240 frame at LeRobot's 160x120 cost ~4 ms of CPU per frame, more than the AV1 encoding, and every 5th frame
  at 160x120 still ~1.3 ms; per-channel means, spreads and quantiles of a camera image do not need every pixel.

Depth videos keep LeRobot's thread (its depth quantisation is the format's definition).
"""

from __future__ import annotations

import contextlib
import logging
import queue
import tempfile
import threading
from fractions import Fraction
from pathlib import Path

import av
import numpy as np
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from lerobot.datasets.video_utils import StreamingVideoEncoder, _CameraEncoderThread

STATS_STRIDE = 5  # image statistics from every 5th frame (300 of a 50 s episode)
STATS_PIXELS = 4096  # about this many pixels of each such frame (64x48 of a 320x240 or a 128x96 image)
QUEUE_FRAMES = 30  # frames buffered per camera before the recorder waits

logger = logging.getLogger(__name__)


def video_frame(frame: np.ndarray, index: int, fps: int) -> av.VideoFrame:
    """Frame ``index`` (H, W, 3) uint8 of a ``fps`` video as PyAV's frame with its timestamp."""
    out = av.VideoFrame.from_ndarray(np.ascontiguousarray(frame), format="rgb24")
    out.pts, out.time_base = index, Fraction(1, fps)
    return out


def stats_pixels(frame: np.ndarray) -> np.ndarray:
    """The pixels of an (H, W, 3) frame that its statistics are taken from, (N, 3): every k-th row and column,
    k the least stride that leaves at most ``STATS_PIXELS`` (k = 1 for small frames)."""
    h, w = frame.shape[:2]
    k = max(1, int(np.ceil(np.sqrt(h * w / STATS_PIXELS))))
    return frame[::k, ::k].reshape(-1, frame.shape[2])


class _RGBEncoderThread(_CameraEncoderThread):
    """LeRobot's per-camera encoder thread for RGB frames (H, W, 3) uint8, without the PIL round trip and with
    strided statistics; it reports ("ok", stats) or ("error", message) on ``result_queue`` as LeRobot's does."""

    def run(self) -> None:
        from lerobot.datasets.compute_stats import RunningQuantileStats

        container = stream = None
        stats = RunningQuantileStats()
        count = 0
        try:
            logging.getLogger("libav").setLevel(av.logging.WARNING)
            while True:
                try:
                    frame = self.frame_queue.get(timeout=1)
                except queue.Empty:
                    if self.stop_event.is_set():
                        break
                    continue
                if frame is None:  # the sentinel: flush and close
                    break
                if frame.ndim == 3 and frame.shape[0] == 3 and frame.shape[-1] != 3:
                    frame = frame.transpose(1, 2, 0)  # CHW -> HWC
                if frame.dtype != np.uint8:
                    frame = (frame * 255).astype(np.uint8)
                if container is None:
                    Path(self.video_path).parent.mkdir(parents=True, exist_ok=True)
                    container = av.open(str(self.video_path), "w", options={"movflags": "faststart"})
                    stream = container.add_stream(
                        self.video_encoder.vcodec, self.fps,
                        options=self.video_encoder.get_codec_options(self.encoder_threads, as_strings=True))
                    stream.pix_fmt = self.video_encoder.pix_fmt
                    stream.height, stream.width = frame.shape[:2]
                    stream.time_base = Fraction(1, self.fps)
                for packet in stream.encode(video_frame(frame, count, self.fps)):
                    container.mux(packet)
                if count % STATS_STRIDE == 0 or count == 1:  # >= 2 samples from any video of 2+ frames
                    stats.update(stats_pixels(frame))
                count += 1
            if container is not None:
                for packet in stream.encode():
                    container.mux(packet)
                container.close()
            self.result_queue.put(("ok", stats.get_statistics() if count >= 2 else None))
        except Exception as e:  # noqa: BLE001  (reported to the recorder, which raises it)
            logger.error(f"encoder thread for {self.video_path.name}: {e}")
            if container is not None:
                with contextlib.suppress(Exception):
                    container.close()
            self.result_queue.put(("error", str(e)))


class BlockingVideoEncoder(StreamingVideoEncoder):
    """LeRobot's StreamingVideoEncoder that waits instead of dropping frames and encodes RGB with
    ``_RGBEncoderThread``."""

    def __init__(self, *args, **kwargs):
        kwargs["drop_on_full"] = False
        super().__init__(*args, **kwargs)

    def start_episode(self, video_keys: list[str], temp_dir: Path, depth_video_keys: list[str] | None = None) -> None:
        depth = set(depth_video_keys or [])
        super().start_episode([k for k in video_keys if k in depth], temp_dir, list(depth))
        for key in video_keys:
            if key in depth:
                continue
            frames, results, stop = queue.Queue(maxsize=self.queue_maxsize), queue.Queue(maxsize=1), threading.Event()
            path = Path(tempfile.mkdtemp(dir=temp_dir)) / f"{key.replace('/', '_')}_streaming.mp4"
            thread = _RGBEncoderThread(video_path=path, fps=self.fps, video_encoder=self._rgb_encoder,
                                       frame_queue=frames, result_queue=results, stop_event=stop,
                                       encoder_threads=self._encoder_threads)
            thread.start()
            self._frame_queues[key], self._result_queues[key], self._threads[key] = frames, results, thread
            self._stop_events[key], self._video_paths[key] = stop, path
        self._episode_active = True


class RecordingDataset(LeRobotDataset):
    """LeRobotDataset whose ``create`` / ``resume`` with ``streaming_encoding=True`` write videos with
    ``BlockingVideoEncoder`` (the dataset on disk is LeRobot's format, read back by LeRobotDataset)."""

    @staticmethod
    def _build_streaming_encoder(fps, rgb_encoder, depth_encoder, _queue_maxsize, encoder_threads,
                                 _drop_on_full: bool = False) -> StreamingVideoEncoder:
        return BlockingVideoEncoder(fps=fps, rgb_encoder=rgb_encoder, depth_encoder=depth_encoder,
                                    queue_maxsize=QUEUE_FRAMES,
                                    encoder_threads=encoder_threads)
