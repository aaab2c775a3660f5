"""The control panel's engine: one arm-loop thread owns the backend (sim or real arm) and runs it at the control
rate; a perception thread encodes frames, detects blocks and calibrates; HTTP handlers only read published
snapshots and queue work, so the page never waits for the arm.

Units: mm and rad inside; the page gets degrees where it shows angles. Pixels are those of the panel's camera
frames (``camera_width`` x ``camera_height``).
"""

from __future__ import annotations

import math
import queue
import threading
import time
import traceback
from collections import deque
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from rx200_learn.envs.backend import is_sim
from rx200_learn.errors import ConfigError, RX200Error, check_writable
from rx200_learn.gui.backend import BackendUnavailable, make_backend
from rx200_learn.gui.motion import (
    GRIP_SECONDS,
    SNAP_MM,
    Plan,
    PlanError,
    RunRecord,
    Stage,
    nearest_block,
    plan_drop,
    plan_grab,
    plan_repeat,
    stage_samples,
    tool_summary,
)
from rx200_learn.gui.overlays import (
    block_json,
    calibration_json,
    depth_colour,
    grid_json,
    jpeg,
    rejection_json,
    rounded,
)
from rx200_learn.gui.recording import Recorder
from rx200_learn.kinematics.model import JOINT_NAMES
from rx200_learn.tasks.real_board import CLICK_TASKS
from rx200_learn.vision.calibration import Calibration, calibrate, save_calibration
from rx200_learn.vision.detection import Block, detect_blocks
from rx200_learn.vision.object_state import ObjectTracker, tool_point_and_yaw
from rx200_learn.vision.reconstruction import pixel_to_world
from scripted_experts.perception import CameraPerception

VIEWS = ("colour", "depth", "rectified")
WATCH_SECONDS = 3.0  # frames are rendered while a page fetched one this recently
HELD_MARGIN_MM = 6.0  # a grasp holds when the measured jaw gap is within this of the cube's edge
DETECT_PERIOD_S = 0.3  # block detection at most this often (frames in between are only encoded)
MOVERS = ("expert", "skill")  # who carries out a task run's moves: the expert, or the learned skill under its plan


@dataclass
class GuiConfig:
    """rx200-gui settings (``--host=127.0.0.1 --port=8000 --backend=sim``)."""

    host: str = "127.0.0.1"
    port: int = 8000  # 0 picks a free port (printed)
    backend: str = "sim"  # sim | real (rx200_learn.hardware)
    task: str = "click_to_grab"  # the sim scene: a seeded episode of this task
    level: int = 2
    seed: int = 0
    camera_width: int = 1280  # panel camera frames (px); 640x360 halves the CPU load
    camera_height: int = 720
    fps: float = 10.0  # camera frames per second sent to the page
    control_hz: float = 30.0  # arm loop rate (Hz)
    speed: float = 1.0  # sim only: at most this many simulated seconds per wall second
    output_dir: str = "outputs/gui"  # calibration.yaml, datasets recorded from the panel
    real_port: str = ""  # serial port of the real arm (passed to RealArmBackend as port=)
    calibrate_on_start: bool = False


class GuiError(RX200Error):
    """A request the panel cannot do now; ``status`` is the HTTP status to answer with."""

    status = 400

    def __init__(self, message: str, status: int | None = None):
        super().__init__(message)
        if status is not None:
            self.status = status


class Busy(GuiError):
    status = 409


class NotReady(GuiError):
    status = 409


class Cancelled(Exception):
    """The running job was stopped from the page."""


class _LatestFrames:
    """The latest panel frames as a Camera (for CameraPerception's depth helpers)."""

    def __init__(self, controller: Controller):
        self._c = controller

    @property
    def intrinsics(self):
        return self._c.backend.intrinsics

    def colour(self) -> np.ndarray:
        return self._c._latest[0]

    def depth(self) -> np.ndarray:
        return self._c._latest[1]


class Controller:
    """Owns the arm loop and perception threads; every public method is safe to call from any thread and returns
    at once (or after a bounded wait for a perception result)."""

    def __init__(self, cfg: GuiConfig, backend_factory: Callable = make_backend):
        if not cfg.control_hz > 0 or not cfg.fps > 0 or not cfg.speed > 0:
            raise GuiError(f"control_hz, fps and speed must be positive, got {cfg.control_hz}, {cfg.fps}, "
                           f"{cfg.speed}")
        self._skill = None  # (env, the learned skill's policy factory), loaded at the first skill run
        if cfg.backend not in ("sim", "real"):
            raise GuiError(f"--backend must be 'sim' or 'real', got {cfg.backend!r}")
        if not 0 <= cfg.port <= 65535:
            raise GuiError(f"--port must be in 0..65535 (0: any free port), got {cfg.port}")
        if cfg.camera_width < 32 or cfg.camera_height < 16:
            raise GuiError(f"--camera_height x --camera_width must be at least 16x32 pixels, got "
                           f"{cfg.camera_height}x{cfg.camera_width}")
        try:
            check_writable("--output_dir", cfg.output_dir)
        except ConfigError as exc:
            raise GuiError(str(exc)) from None
        self.cfg = cfg
        self._factory = backend_factory
        self._lock = threading.RLock()
        self._commands: queue.Queue = queue.Queue()
        self._quit = threading.Event()
        self._cancel = threading.Event()
        self._ready = threading.Event()
        self._thread = threading.Thread(target=self._loop, name="rx200-arm-loop", daemon=True)
        self._pool = ThreadPoolExecutor(1, thread_name_prefix="rx200-perception")
        self._pending_frame: Future | None = None
        self.backend = None
        self.backend_error = ""
        self._dt = 1.0 / cfg.control_hz
        self._next = 0.0
        self._next_frame = 0.0
        self._watch_until = time.monotonic() + WATCH_SECONDS
        self._arm: dict = {}
        self._frames: dict[str, tuple[int, bytes]] = {}
        self._seq = 0
        self._latest: tuple[np.ndarray, np.ndarray] | None = None
        self._last_detect = 0.0
        self._cal: Calibration | None = None
        self._cal_info: dict | None = None
        self._grid: dict | None = None
        self._blocks: list[Block] = []
        self._detections: dict = {"seq": 0, "blocks": [], "rejected": []}
        # the perceived object state a learned policy sees (rx200_learn.vision.object_state), fed with the panel's
        # own detections and followed every control step; its lock is held briefly by both threads
        self._tracker = ObjectTracker()
        self._tracker_lock = threading.Lock()
        self._perception = CameraPerception(_LatestFrames(self), None)
        self._plan: Plan | None = None
        self._plan_info: dict | None = None
        self._held: tuple[float, float] | None = None  # (edge mm, yaw rad) of the cube in the gripper
        self._teach: list[dict] = []
        self._job: str | None = None
        self._pending: tuple[str, Callable] | None = None
        self._progress: dict = {}
        self._run: RunRecord | None = None
        self._last_run: RunRecord | None = None
        self._runs = 0
        self._plot_cache: dict[tuple[str, int | None], bytes] = {}
        self._scene: dict = {}
        self._log: deque = deque(maxlen=60)
        self._torque = True
        self.recorder = Recorder(Path(cfg.output_dir) / "datasets")
        from rx200_learn.tasks.registry import task_names

        self._tasks = task_names()

    # ------------------------------------------------------------------------------------------ lifecycle
    def start(self, timeout: float = 120.0) -> Controller:
        """Start the threads and wait until the backend is up (or has failed, with the reason logged)."""
        self._thread.start()
        if not self._ready.wait(timeout):
            raise GuiError(f"the {self.cfg.backend} backend did not start within {timeout:.0f} s")
        if self.backend is None:
            raise GuiError(f"no backend could be started: {self.backend_error}")
        return self

    def close(self) -> None:
        self._cancel.set()
        self._quit.set()
        if self._thread.is_alive():
            self._thread.join(timeout=15)
        self._pool.shutdown(wait=True, cancel_futures=True)
        self.recorder.stop()

    def log(self, message: str, level: str = "info") -> None:
        with self._lock:
            self._log.append({"time": time.strftime("%H:%M:%S"), "level": level, "message": message})

    # ------------------------------------------------------------------------------------------ arm loop
    def _open(self, name: str):
        c = self.cfg
        kwargs = {"width": c.camera_width, "height": c.camera_height}
        if name == "sim":
            kwargs.update(task=c.task, level=c.level, seed=c.seed)
        else:
            kwargs["fps"] = c.control_hz
            if c.real_port:
                kwargs["port"] = c.real_port
        return self._factory(name, **kwargs)

    def _loop(self) -> None:
        try:
            self.backend = self._open(self.cfg.backend)
        except (BackendUnavailable, RX200Error, ValueError) as exc:
            self.backend_error = str(exc)
            self.log(f"{self.cfg.backend} backend unavailable: {exc}", "error")
            if self.cfg.backend != "sim":
                try:
                    self.backend = self._open("sim")
                    self.log("running the sim backend instead", "warning")
                except Exception as exc2:  # noqa: BLE001  (reported, then the panel reports no backend)
                    self.backend_error += f"; the sim failed too: {exc2}"
        except Exception as exc:  # noqa: BLE001
            self.backend_error = f"{type(exc).__name__}: {exc}"
            traceback.print_exc()
        if self.backend is None:
            self._ready.set()
            return
        self._backend_changed()
        self._ready.set()
        if self.cfg.calibrate_on_start:
            self._commands.put(self._capture_and_calibrate)
        self._next = time.perf_counter()
        try:
            while not self._quit.is_set():
                with self._lock:
                    job, self._pending = self._pending, None
                if job is not None:
                    self._run_job(*job)
                else:
                    self._idle_step()
        except Cancelled:
            pass
        except Exception as exc:  # noqa: BLE001  (a bug: say so on the page instead of freezing it silently)
            traceback.print_exc()
            self.backend_error = f"the arm loop stopped: {type(exc).__name__}: {exc}; restart rx200-gui"
            self.log(self.backend_error, "error")
        finally:
            self.backend.close()

    def _idle_step(self) -> None:
        """Hold the arm for one control period; an arm error (a servo fault) is logged and retried slowly
        instead of ending the loop."""
        try:
            self.backend.advance(self._dt)
        except (RX200Error, OSError) as exc:
            self.log(f"{self.backend.name}: {exc}", "error")
            self._quit.wait(1.0)
            return
        self._tick()

    def _backend_changed(self) -> None:
        b = self.backend
        with self._lock:
            self._cal, self._cal_info, self._grid, self._plan, self._plan_info = None, None, None, None, None
            self._frames, self._latest, self._held = {}, None, None
            self._forget_blocks()
            self._perception.board, self._perception.calibration = b.board, None
            self._scene = self._scene_info()
        self._publish_arm()
        self.log(f"{b.name} backend ready: camera {b.intrinsics.width}x{b.intrinsics.height}")

    def _forget_blocks(self) -> None:
        """(with self._lock) A new scene or calibration: no detections, the tracker's slots forgotten."""
        self._blocks, self._detections = [], {"seq": 0, "blocks": [], "rejected": []}
        with self._tracker_lock:
            self._tracker.reset()

    def _scene_info(self) -> dict:
        b = self.backend
        if not is_sim(b):
            return {}
        return {"task": b.task_name, "level": b.level, "seed": b.seed, "instruction": b.instruction}

    def _publish_arm(self) -> None:
        b = self.backend
        q = b.joint_positions()
        arm = {"t": round(b.time, 3), "q_rad": rounded(q, 4), "q_deg": rounded(np.degrees(q), 2),
               "target_deg": rounded(np.degrees(b.joint_targets()), 2),
               "gripper_command": round(b.gripper_command(), 3), "gripper_measured": round(b.gripper_position(), 3),
               "gripper_gap_mm": round(b.gripper_gap(), 1), "tool": tool_summary(q)}
        with self._lock:
            self._arm = arm

    def _tick(self) -> None:
        """After every control step: record, publish, serve queued commands, send frames, keep time; raises
        Cancelled when the page pressed Stop during a job."""
        b = self.backend
        if self._run is not None:
            self._run.add(b.time, b.joint_positions(), b.gripper_position())
        tool, yaw = tool_point_and_yaw(b.joint_positions())
        with self._tracker_lock:
            self._tracker.follow(tool, yaw, b.gripper_position())
        self._publish_arm()
        while True:
            try:
                cmd = self._commands.get_nowait()
            except queue.Empty:
                break
            try:
                cmd()
            except Exception as exc:  # noqa: BLE001  (a failed command must not end the arm loop)
                self.log(f"command failed: {type(exc).__name__}: {exc}", "error")
        self._maybe_frame(tool)
        self._pace()
        if self._quit.is_set() or (self._run is not None and self._cancel.is_set()):
            raise Cancelled

    def _pace(self) -> None:
        speed = 1.0 if self.backend.realtime else self.cfg.speed
        self._next += self._dt / speed
        delay = self._next - time.perf_counter()
        if delay > 0:
            self._quit.wait(delay)
        elif delay < -0.25:  # fell behind (rendering, perception): do not try to catch up
            self._next = time.perf_counter()

    def _maybe_frame(self, tool: np.ndarray) -> None:
        """Send a frame to perception when one is due; ``tool``: this step's tool point (mm), for the tracker."""
        now = time.monotonic()
        if now < self._next_frame or (now > self._watch_until and self._frames):
            return
        if self._pending_frame is not None and not self._pending_frame.done():
            return  # perception still busy with the last one: skip a frame
        self._next_frame = now + 1.0 / self.cfg.fps
        rgb, depth = self.backend.capture()
        self._seq += 1
        self._latest = (rgb, depth)
        self._pending_frame = self._pool.submit(self._process_frame, rgb, depth, self._seq, tool)

    # ------------------------------------------------------------------------------------------ perception
    def _process_frame(self, rgb: np.ndarray, depth: np.ndarray, seq: int, tool: np.ndarray | None = None) -> None:
        try:
            cal = self._cal
            frames = {"colour": (seq, jpeg(rgb)), "depth": (seq, jpeg(depth_colour(depth)))}
            det = None
            if cal is not None:
                frames["rectified"] = (seq, jpeg(cal.rectify(rgb)))
            now = time.monotonic()
            if cal is not None and now - self._last_detect >= DETECT_PERIOD_S:
                self._last_detect = now
                found = detect_blocks(rgb, depth, cal.camera, self.backend.board)
                det = {"seq": seq, "blocks": [block_json(b, cal) for b in found.blocks],
                       "rejected": [rejection_json(r, cal) for r in found.rejected]}
            with self._lock:
                self._frames.update(frames)
                if det is not None and cal is self._cal:
                    self._blocks, self._detections = found.blocks, det
                    self._track(found, depth, cal, tool)
        except Exception as exc:  # noqa: BLE001  (a bad frame must not stop the panel; say why)
            self.log(f"frame processing failed: {type(exc).__name__}: {exc}", "error")

    def _track(self, found, depth: np.ndarray, cal: Calibration, tool: np.ndarray | None) -> None:
        """(perception thread, with self._lock) One look of the object-state tracker at a detection."""
        def surface_z(points: np.ndarray) -> np.ndarray:
            uv, _ = cal.camera.project(points)
            return pixel_to_world(uv, depth, cal.camera, window=3)[:, 2]

        with self._tracker_lock:
            self._tracker.look(found.blocks, surface_z, [np.asarray(r.position) for r in found.rejected], tool)

    def _object_state_json(self) -> list[dict]:
        """(with self._lock) The tracker's cube slots for the page: slot, position (mm), yaw (deg), seen / occluded /
        held, size, and where the cube's centre is in the image and the rectified view (px)."""
        cal = self._cal
        with self._tracker_lock:
            slots = [(i, s.pos.copy(), s.yaw, s.seen, s.held, s.large)
                     for i, s in enumerate(self._tracker.slots) if s.present]
        out = []
        for i, pos, yaw, seen, held, large in slots:
            d = {"slot": i, "position_mm": rounded(pos), "yaw_deg": round(math.degrees(yaw), 1),
                 "status": "held" if held else "seen" if seen else "occluded", "size": "large" if large else "small"}
            if cal is not None:
                d["pixel"] = rounded(cal.camera.project(pos[None])[0][0])
                d["rect_px"] = rounded(cal.world_to_rectified_px(pos[:2]))
            out.append(d)
        return out

    def _capture_and_calibrate(self, future: Future | None = None) -> None:
        """(arm loop) Take a fresh frame and calibrate on it in the perception thread."""
        b = self.backend
        try:
            rgb, _ = b.capture()
            truth = b.true_camera()
        except Exception as exc:  # noqa: BLE001  (handed to the waiting request)
            if future is not None:
                future.set_exception(exc)
            raise
        fut = self._pool.submit(self._calibrate_frame, rgb, truth)
        if future is not None:
            fut.add_done_callback(lambda f: future.set_exception(f.exception()) if f.exception()
                                  else future.set_result(f.result()))

    def _calibrate_frame(self, rgb: np.ndarray, truth) -> dict:
        b = self.backend
        try:
            cal = calibrate(rgb, b.board, b.intrinsics)
        except (RX200Error, ValueError) as exc:
            self.log(f"calibration failed: {exc}", "error")
            raise
        info = calibration_json(cal, b.board, truth)
        try:
            info["file"] = str(save_calibration(cal, Path(self.cfg.output_dir) / "calibration.yaml"))
        except OSError as exc:
            self.log(f"calibration not saved: {exc}", "warning")
        grid = grid_json(cal, b.board)
        with self._lock:
            self._cal, self._cal_info, self._grid = cal, info, grid
            self._perception.calibration = cal
            with self._tracker_lock:
                self._tracker.reset()  # slots in the new calibration's frame from its first look
        self.log(f"calibrated: {len(info['tags'])} tags {info['tag_ids']}, reprojection rms "
                 f"{info['reprojection_rms_px']:.3f} px")
        return info

    # ------------------------------------------------------------------------------------------ jobs
    def _submit(self, name: str, fn: Callable, plan: Plan | None = None) -> None:
        with self._lock:
            if self.backend is None:
                raise NotReady(f"no backend is running: {self.backend_error}")
            if self._job is not None:
                raise Busy(f"the arm is busy ({self._job}); wait for it or press Stop")
            if not self._torque and not name.startswith("switch"):
                raise NotReady("the torque is off (teaching by hand): press Torque on before moving the arm")
            self._job, self._pending, self._progress = name, (name, fn), {"stage": "starting"}
            if plan is not None:
                self._plan = plan
                self._plan_info = self._plan_json(plan)
            self._cancel.clear()

    def _plan_json(self, plan: Plan) -> dict:
        cal = self._cal
        info = plan.summary(None if cal is None else (lambda p: cal.camera.project(p)[0]))
        if cal is not None:
            for s in info["stages"]:
                s["rect_px"] = rounded(cal.world_to_rectified_px(s["tool_mm"]))
            traj = self._path_preview(plan)
            if len(traj):
                info["path_px"] = rounded(cal.camera.project(traj)[0])
                info["path_rect_px"] = rounded(cal.world_to_rectified_px(traj))
        return info

    def _path_preview(self, plan: Plan) -> np.ndarray:
        """FK tool points (N, 3) mm along the planned joint motion, from the current targets, at 10 Hz."""
        from rx200_learn.kinematics import forward_batch

        with self._lock:
            q = np.radians(self._arm.get("target_deg", np.zeros(5)))
        qs = []
        robot = self.backend.robot
        for st in plan.stages:
            if not np.allclose(q, st.q, atol=1e-6):
                qs.append(stage_samples(q, st, 10.0, robot))
            q = st.q
        return forward_batch(np.concatenate(qs))[:, :3, 3] if qs else np.zeros((0, 3))

    def _run_job(self, name: str, fn: Callable) -> None:
        self._runs += 1
        rec = RunRecord(name, self._runs)
        self._run = rec
        self.log(f"{name}: started")
        try:
            result = fn() or {}
            rec.result = {"status": "done", **result}
            self.log(f"{name}: done" + (f" ({result['message']})" if result.get("message") else ""))
        except Cancelled:
            rec.result = {"status": "stopped"}
            self.log(f"{name}: stopped", "warning")
            if not self._quit.is_set():
                self._hold()
        except (RX200Error, ValueError) as exc:
            rec.result = {"status": "failed", "error": str(exc)}
            self.log(f"{name}: failed: {exc}", "error")
            self._hold()
        except Exception as exc:  # noqa: BLE001  (the loop must survive a bug in one job; the trace is printed)
            traceback.print_exc()
            rec.result = {"status": "failed", "error": f"{type(exc).__name__}: {exc}"}
            self.log(f"{name}: failed: {type(exc).__name__}: {exc}", "error")
            self._hold()
        finally:
            with self._lock:  # under the lock: a Stop for the next job (submitted once _job is None) must stick
                self._cancel.clear()
                self._run, self._job, self._progress = None, None, {}
                self._last_run = rec

    def _hold(self) -> None:
        """Targets := the measured joints (the arm stays where it is)."""
        b = self.backend
        try:
            b.command(b.joint_positions(), b.gripper_command())
        except (RX200Error, OSError) as exc:
            self.log(f"could not hold the arm: {exc}", "error")

    def _execute(self, plan: Plan) -> dict:
        """(arm loop) Move through the plan's stages at the control rate; gripper changes wait GRIP_SECONDS."""
        b, hz = self.backend, self.cfg.control_hz
        q, grip = b.joint_targets(), b.gripper_command()
        n = len(plan.stages)
        for i, st in enumerate(plan.stages):
            with self._lock:
                self._progress = {"stage": st.label, "index": i + 1, "of": n, "fraction": i / n}
            if not np.allclose(q, st.q, atol=1e-6):
                for qk in stage_samples(q, st, hz, b.robot):
                    b.command(qk, grip)
                    b.advance(self._dt)
                    self._tick()
            q = st.q
            self._run.mark(st.label)
            if st.gripper is not None and st.gripper != grip:
                grip = st.gripper
                b.command(q, grip)
                for _ in range(round(GRIP_SECONDS * hz)):
                    b.advance(self._dt)
                    self._tick()
                self._run.mark("close" if grip < 0.5 else "open")
        return self._after(plan)

    def _after(self, plan: Plan) -> dict:
        b = self.backend
        if plan.kind == "grab":
            gap = b.gripper_gap()
            edge = plan.edge_mm
            if edge is not None and gap > edge - HELD_MARGIN_MM:
                self._held = (edge, plan.block.yaw if plan.block else 0.0)
                return {"message": f"holding the cube (jaw gap {gap:.0f} mm)", "held": True}
            if edge is None and gap > 15.0:
                self._held = (None, 0.0)
                return {"message": f"holding something (jaw gap {gap:.0f} mm)", "held": True}
            b.command(b.joint_targets(), 1.0)  # missed: open again, so the next click grabs
            self._held = None
            return {"message": f"missed: the jaws closed to {gap:.0f} mm; gripper opened again", "held": False}
        if plan.kind == "drop":
            self._held = None
        return {}

    # ------------------------------------------------------------------------------------------ page API
    def keep_frames_coming(self) -> None:
        """A page is looking: render camera frames for the next WATCH_SECONDS."""
        self._watch_until = time.monotonic() + WATCH_SECONDS

    def state(self) -> dict:
        """Everything the page shows, as JSON-ready values (no arm access)."""
        rec = self.recorder.status()
        self.keep_frames_coming()
        with self._lock:
            b = self.backend
            last = self._last_run.summary() if self._last_run is not None else None
            return {
                "backend": {"name": b.name if b else None, "error": self.backend_error,
                            "realtime": bool(b.realtime) if b else None, "torque": self._torque,
                            "camera": [b.intrinsics.width, b.intrinsics.height] if b else None},
                "arm": self._arm, "joint_names": list(JOINT_NAMES),
                "joint_limits_deg": rounded(np.degrees([b.robot.joint_lower, b.robot.joint_upper]), 1) if b else None,
                "busy": self._job, "progress": self._progress,
                "frames": {k: v[0] for k, v in self._frames.items()},
                "calibration": self._cal_info, "grid": self._grid, "detections": self._detections,
                "object_state": self._object_state_json(),
                "plan": self._plan_info, "holding": self._held is not None,
                "teach": self._teach_json(), "scene": self._scene, "tasks": self._tasks, "last_run": last,
                "record": rec, "log": list(self._log),
            }

    def _teach_json(self) -> list[dict]:
        cal = self._cal
        out = []
        for i, w in enumerate(self._teach):
            d = {"index": i + 1, "q_deg": rounded(np.degrees(w["q"]), 1), "gripper": w["gripper"], "tool": w["tool"]}
            if cal is not None:
                p = [w["tool"]["x"], w["tool"]["y"], w["tool"]["z"]]
                d["pixel"] = rounded(cal.camera.project(np.array([p]))[0][0])
            out.append(d)
        return out

    def frame(self, view: str) -> tuple[int, bytes] | None:
        """Latest JPEG of a view (colour, depth, rectified) and its sequence number; None before the first."""
        if view not in VIEWS:
            raise GuiError(f"unknown view {view!r}; expected one of {list(VIEWS)}")
        self.keep_frames_coming()
        with self._lock:
            return self._frames.get(view)

    def _calibrated(self) -> tuple[Calibration, np.ndarray]:
        with self._lock:
            cal, latest = self._cal, self._latest
        if cal is None:
            raise NotReady("not calibrated yet: press Calibrate first (it finds the AprilTags on the board)")
        if latest is None:
            raise NotReady("no camera frame yet; wait a moment")
        return cal, latest[1]

    def world_at(self, view: str, u: float, v: float) -> dict:
        """The world point (mm) under pixel (u, v) of a view (the paper's Fig. 5): the depth image backprojected
        through the calibrated camera; on the rectified view, (x, y) from the homography and z from depth."""
        cal, depth = self._calibrated()
        if not (math.isfinite(u) and math.isfinite(v)):
            raise GuiError(f"pixel must be finite numbers, got ({u}, {v})")
        if view in ("colour", "depth"):
            h, w = depth.shape
            if not (0 <= u < w and 0 <= v < h):
                raise GuiError(f"pixel ({u:.0f}, {v:.0f}) is outside the {w}x{h} image")
            p = pixel_to_world([[u, v]], depth, cal.camera, window=5)[0]
            if not np.all(np.isfinite(p)):
                raise PlanError(f"no depth reading around pixel ({u:.0f}, {v:.0f})")
        elif view == "rectified":
            x, y = cal.rectified_to_world([u, v])[:2]
            p = np.array([x, y, self._perception.surface_height(depth, float(x), float(y))])
        else:
            raise GuiError(f"unknown view {view!r}; expected one of {list(VIEWS)}")
        with self._lock:
            blocks = list(self._blocks)
        b = nearest_block(blocks, p[:2], SNAP_MM)
        board = self.backend.board
        return {"x": round(float(p[0]), 1), "y": round(float(p[1]), 1), "z": round(float(p[2]), 1),
                "on_board": bool(board.contains(p[0], p[1])),
                "block": None if b is None else f"{b.size} {b.colour} (level {b.level})"}

    def calibrate(self, wait: float = 20.0) -> dict:
        """The paper's Calibrate: detect the tags in a fresh frame, solve the camera pose, the homography and the
        grid; waits up to ``wait`` s for the result (the arm keeps running meanwhile)."""
        with self._lock:
            if self.backend is None:
                raise NotReady(f"no backend is running: {self.backend_error}")
        fut: Future = Future()
        self._commands.put(lambda: self._capture_and_calibrate(fut))
        try:
            return fut.result(timeout=wait)
        except TimeoutError:
            return {"pending": True, "message": "still calibrating; the result will appear on the page"}
        except (RX200Error, ValueError) as exc:
            raise GuiError(f"calibration failed: {exc}") from exc

    def click(self, view: str, u: float, v: float) -> dict:
        """The paper's click event: with the gripper open, grab at the clicked point (snapping to a detected cube);
        holding a cube, drop it there. Plans at once (errors come back now) and runs in the arm loop."""
        point = self.world_at(view, u, v)
        if not point["on_board"]:
            raise PlanError(f"({point['x']:.0f}, {point['y']:.0f}) mm is off the board; click on the board")
        cal, depth = self._calibrated()
        with self._lock:
            blocks, held = list(self._blocks), self._held
            q_now = np.radians(self._arm["target_deg"])
            grip_open = self._arm["gripper_command"] > 0.5
        robot = self.backend.robot
        xyz = (point["x"], point["y"], point["z"])
        if grip_open:
            plan = plan_grab(xyz, blocks, q_now, robot)
        else:
            surface = self._perception.surface_height(depth, point["x"], point["y"])
            edge, yaw = held if held is not None else (None, 0.0)
            plan = plan_drop(xyz, surface, edge, q_now, robot, yaw)
        self._submit(f"click to {plan.kind}", lambda: self._execute(plan), plan)
        return self._plan_info

    def teach(self) -> dict:
        """The paper's Teach: record the arm's measured joints and the gripper command as the next waypoint."""
        with self._lock:
            if not self._arm:
                raise NotReady("no arm state yet")
            q = np.radians(self._arm["q_deg"])
            w = {"q": q, "gripper": 0.0 if self._arm["gripper_command"] < 0.5 else 1.0, "tool": tool_summary(q)}
            self._teach.append(w)
            n = len(self._teach)
        self.log(f"taught waypoint {n}: tool at ({w['tool']['x']:.0f}, {w['tool']['y']:.0f}, "
                 f"{w['tool']['z']:.0f}) mm, gripper {'open' if w['gripper'] else 'closed'}")
        return {"waypoints": n}

    def clear_teach(self) -> dict:
        with self._lock:
            self._teach.clear()
        self.log("waypoints cleared")
        return {"waypoints": 0}

    def repeat(self) -> dict:
        """The paper's Repeat: move through the taught waypoints with the motion profile."""
        with self._lock:
            wps = list(self._teach)
        plan = plan_repeat(wps)
        self._submit("repeat", lambda: self._execute(plan), plan)
        return self._plan_info

    def move_joints(self, q_deg) -> dict:
        """Move to joint angles (5,) in degrees, inside the limits."""
        try:
            q = np.radians(np.asarray(q_deg, float))
        except (TypeError, ValueError) as exc:
            raise GuiError(f"joints must be 5 numbers in degrees, got {q_deg!r}") from exc
        if q.shape != (5,) or not np.all(np.isfinite(q)):
            raise GuiError(f"joints must be 5 finite numbers in degrees, got {q_deg!r}")
        r = self.backend.robot
        bad = [f"{n} {math.degrees(v):.1f} deg (limits {math.degrees(lo):.1f} .. {math.degrees(hi):.1f})"
               for n, v, lo, hi in zip(JOINT_NAMES, q, r.joint_lower, r.joint_upper, strict=True)
               if not lo <= v <= hi]
        if bad:
            raise GuiError("outside the joint limits: " + "; ".join(bad))
        tool = tool_summary(q)
        plan = Plan("move", (tool["x"], tool["y"], tool["z"]), (Stage("goal", q),))
        self._submit("move joints", lambda: self._execute(plan), plan)
        return self._plan_info

    def sleep_pose(self) -> dict:
        return self.move_joints(np.degrees(self.backend.robot.sleep_pose))

    def set_gripper(self, open_: bool) -> dict:
        with self._lock:
            q = np.radians(self._arm["target_deg"])
        plan = Plan("gripper", tuple(tool_summary(q)[k] for k in "xyz"), (Stage("gripper", q, 1.0 if open_ else 0.0),))
        self._submit("open gripper" if open_ else "close gripper", lambda: self._execute(plan))
        if open_:
            self._held = None
        return {"gripper": "open" if open_ else "closed"}

    def set_torque(self, on: bool) -> dict:
        """Real arm only: torque off to move the arm by hand (teach), on to hold."""
        b = self.backend
        if not hasattr(b, "set_torque"):
            raise GuiError("torque control is for the real arm; in the sim move the arm with the joint controls")
        with self._lock:
            if self._job is not None:
                raise Busy(f"the arm is busy ({self._job}); stop it first")
        done: Future = Future()

        def cmd():
            try:
                b.set_torque(on)
                self._torque = bool(on)
                done.set_result(None)
            except Exception as exc:  # noqa: BLE001  (handed to the request)
                done.set_exception(exc)

        self._commands.put(cmd)
        try:
            done.result(timeout=5)
        except TimeoutError as exc:
            raise GuiError("the arm loop did not answer within 5 s") from exc
        except (RX200Error, ValueError) as exc:
            raise GuiError(str(exc)) from exc
        self.log(f"torque {'on' if on else 'off: move the arm by hand and press Teach'}")
        return {"torque": self._torque}

    def stop(self) -> dict:
        """Stop the running job; the arm holds where it is."""
        with self._lock:
            job = self._job
        if job is not None:
            self._cancel.set()
        return {"stopping": job}

    def _check_sim(self, what: str):
        b = self.backend
        if not is_sim(b):
            raise GuiError(f"{what} needs the sim backend (on the real arm, set up the board by hand)")
        return b

    @staticmethod
    def _task_args(task: str, level, seed) -> tuple[str, int, int]:
        from rx200_learn.tasks.base import LEVELS
        from rx200_learn.tasks.registry import task_names

        if task not in task_names():
            raise GuiError(f"unknown task {task!r}; expected one of {task_names()}")
        try:
            level, seed = int(level), int(seed)
        except (TypeError, ValueError, OverflowError) as exc:  # OverflowError: int(Infinity)
            raise GuiError(f"level and seed must be integers, got {level!r}, {seed!r}") from exc
        if level not in LEVELS:
            raise GuiError(f"level must be one of {list(LEVELS)}, got {level}")
        if seed < 0:
            raise GuiError(f"seed must be 0 or more, got {seed}")
        return task, level, seed

    def reset_scene(self, task: str, level, seed) -> dict:
        """Sim: a new seeded episode of a task as the scene (the arm at its sleep pose)."""
        b = self._check_sim("a new scene")
        task, level, seed = self._task_args(task, level, seed)

        def job():
            b.reset_scene(task, level, seed)
            with self._lock:
                self._scene, self._held, self._plan, self._plan_info = self._scene_info(), None, None, None
                self._forget_blocks()
            return {"message": self._scene["instruction"]}

        self._submit(f"new scene {task} L{level} seed {seed}", job)
        return {"task": task, "level": level, "seed": seed}

    def run_task(self, task: str, level, seed, mover: str = "expert") -> dict:
        """The scripted expert solves the task through the camera: in the sim a seeded episode judged by the task,
        on the real arm the board as it is (nothing judges it there). ``mover="skill"`` (sim): the expert plans and
        the shipped click_to_grab ACT carries out each move (scripted_experts.skill)."""
        b = self.backend
        task, level, seed = self._task_args(task, level, seed)
        if mover not in MOVERS:
            raise GuiError(f"mover must be one of {list(MOVERS)}, got {mover!r}")
        if not is_sim(b):
            if mover != "expert":
                raise GuiError("the learned skill runs in the simulator only; switch the backend to sim")
            return self._run_task_real(task, level)

        def job():
            from rx200_learn.envs.rollout import run_policy
            from scripted_experts.runner import make_expert

            with self._lock:
                self._plan, self._plan_info = None, None  # the expert plans its own moves
            if (task, level) != (b.task_name, b.level):
                b.reset_scene(task, level, seed)
            limit = b.unwrapped.max_episode_seconds
            state = {"grip": None, "first": True}

            def on_step(obs, action, info):
                if state["first"]:
                    state["first"] = False
                    with self._lock:
                        self._scene = self._scene_info()
                        self._forget_blocks()  # a new episode: new cube slots
                g = float(action[5]) < 0.5
                if state["grip"] is not None and g != state["grip"]:
                    self._run.mark("close" if g else "open")
                state["grip"] = g
                t = b.unwrapped.world.time
                with self._lock:
                    self._progress = {"stage": f"sim {t:.1f} / {limit:.0f} s", "fraction": min(t / limit, 1.0),
                                      "score": round(info["score"], 3), "success": bool(info["is_success"])}
                self._tick()

            policy = lambda: make_expert(b)  # noqa: E731
            if mover == "skill":
                policy = self._skill_factory(b.env)
            rec = run_policy(b, policy, seed, on_step=on_step)
            with self._lock:
                self._held = None
            verdict = "success" if rec.success else f"failure: {rec.reason}"
            return {"message": f"{task} L{level} seed {seed}: {verdict} (score {rec.score:.2f}, "
                               f"{rec.sim_seconds:.1f} sim s)", "episode": asdict(rec)}

        self._submit(f"{mover} {task} L{level} seed {seed}", job)
        return {"task": task, "level": level, "seed": seed, "mover": mover}

    def _skill_factory(self, env):
        """The skill's policy factory for this env (the checkpoint loaded once per env)."""
        from rx200_learn.policies.factory import PolicySpec

        if self._skill is None or self._skill[0] is not env:
            self._skill = (env, PolicySpec(type="skill").factory(env))
        return self._skill[1]

    def _run_task_real(self, task: str, level: int) -> dict:
        if task in CLICK_TASKS:
            raise GuiError(f"{task} on the real arm: click the cube, then the place, on the colour view")
        b = self.backend
        from rx200_learn.tasks.registry import make_task

        limit = make_task(task, level).max_episode_seconds

        def job():
            try:
                from scripted_experts.real_arm import make_real_expert
            except ImportError as exc:
                raise GuiError(f"the real-arm expert (scripted_experts.real_arm) is not available: {exc}") from exc
            with self._lock:
                self._plan, self._plan_info = None, None
            expert = make_real_expert(task, b.arm, level)
            expert.reset()
            t0, grip = b.time, None
            while not expert.done:
                action = expert.select_action(b.observation)
                if grip is not None and (action[5] < 0.5) != grip:
                    self._run.mark("close" if action[5] < 0.5 else "open")
                grip = bool(action[5] < 0.5)
                b.step(action)
                t = b.time - t0
                with self._lock:
                    self._progress = {"stage": f"{t:.1f} / {limit:.0f} s, {expert.moves} moves",
                                      "fraction": min(t / limit, 1.0)}
                self._tick()
                if t > limit:
                    raise GuiError(f"{task}: the expert did not finish within the task's {limit:.0f} s")
            log = f"; last: {expert.log[-1]}" if expert.log else ""
            return {"message": f"{task} L{level} on the real arm: {expert.moves} moves, {expert.failures} failures "
                               f"(check the board: nothing judges it here){log}"}

        self._submit(f"expert {task} L{level} (real arm)", job)
        return {"task": task, "level": level}

    def select_backend(self, name: str) -> dict:
        """Switch between the sim and the real arm (the new one is opened before the old one is closed)."""
        if name not in ("sim", "real"):
            raise GuiError(f"backend must be 'sim' or 'real', got {name!r}")
        if self.backend is not None and self.backend.name == name:
            return {"backend": name}

        def job():
            try:
                new = self._open(name)
            except (BackendUnavailable, RX200Error, OSError) as exc:
                self.backend_error = str(exc)
                raise GuiError(f"{name} backend unavailable: {exc}") from exc
            old, self.backend = self.backend, new
            self.backend_error, self._torque = "", True
            self._run = None  # the record belongs to the old backend's clock
            old.close()
            self._backend_changed()
            return {"message": f"switched to {name}"}

        self._submit(f"switch to {name}", job)
        return {"backend": name, "pending": True}

    def last_run(self) -> RunRecord | None:
        with self._lock:
            return self._last_run

    def plot(self, kind: str) -> bytes:
        """PNG of the last run: ``joints`` (Fig. 8) or ``path`` (Fig. 9); rendered once per run."""
        from rx200_learn.gui import plots

        draw = {"joints": plots.joints_png, "path": plots.path_png}.get(kind)
        if draw is None:
            raise GuiError(f"unknown plot {kind!r}; expected 'joints' or 'path'")
        run = self.last_run()
        key = (kind, None if run is None else run.run_id)
        with self._lock:
            png = self._plot_cache.get(key)
        if png is None:
            png = draw(run)
            with self._lock:
                if len(self._plot_cache) > 8:
                    self._plot_cache.clear()
                self._plot_cache[key] = png
        return png

    def record(self, task: str, level, seed, episodes) -> dict:
        """Record expert episodes of a task to a LeRobot dataset (rx200-record in its own process)."""
        task, level, seed = self._task_args(task, level, seed)
        try:
            episodes = int(episodes)
        except (TypeError, ValueError) as exc:
            raise GuiError(f"episodes must be an integer, got {episodes!r}") from exc
        if not 1 <= episodes <= 1000:
            raise GuiError(f"episodes must be in 1..1000, got {episodes}")
        return self.recorder.start(task, level, seed, episodes)
