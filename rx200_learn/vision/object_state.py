"""The perceived object state: cubes tracked over an episode from the overhead RGB-D stream and the joint state.

What a learned policy sees of the blocks, on the real arm and in the simulator alike (nothing here imports the
simulator). ``ObjectStatePerception`` calibrates the camera from the board's AprilTags once, then on every
``every``-th control step detects cubes (``rx200_learn.vision.detection``) on a reduced colour + depth stream
(default 640x360) and hands them to an ``ObjectTracker``; on the steps in between only the tracker's cheap update
runs (forward kinematics of the measured joints and the gripper opening).

``ObjectTracker`` keeps one slot per cube for the whole episode:
- slots are assigned at the first look in a canonical order (left to right: by x, then bottom to top), so the
  policy's input does not depend on the detector's output order; a stack seen from above shows its top cube, and
  the cubes under it (the detector's stack ``level``) get slots of their own, flagged as not seen;
- each later look matches detections to slots by distance (greedy, nearest first, within ``match_radius_mm``);
  a detection that matches no slot takes the next free slot;
- a slot that is not detected keeps its last pose, flagged not seen (occluded), while the depth at its top face
  shows something at or above it (the arm, a finger, the cube itself partly hidden); when the depth shows the
  board or something lower for ``lost_after`` looks, or the detector rejects a non-cube region there (a cube lying
  on an edge), the cube has left: the slot is absent (zeros) until a cube is detected there again;
- a cube is held when the gripper closes on it (the measured opening falls, below ``grasp_below``, with the tool
  within ``grasp_xy_mm`` / ``grasp_z_mm`` of the cube's centre): it then follows the tool (the offset at the grasp,
  and the change of the tool's yaw), and is put down where it is released (opening above ``release_above``), on
  the board or the tracked cube under it; with the arm close, a detection that jumps or changes size is a face
  partly hidden by a link or a finger and leaves the slot as it was; a
  gripper that closes past ``empty_below`` has missed, and the cube stays where it was.

Layout of the arrays (``slots()``, ``status()``), per slot i in 0..max_blocks-1:
  slots   [x, y, z (mm, cube centre), yaw (rad, modulo 90 deg in [-pi/4, pi/4)), present (1/0)]
  status  [seen (detected at the last look), held (following the tool), large (the detector's size class)]
Absent slots are all zeros.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from rx200_learn.errors import CalibrationError
from rx200_learn.kinematics import default_model, forward
from rx200_learn.vision.board import BoardSpec
from rx200_learn.vision.calibration import Calibration, calibrate
from rx200_learn.vision.camera import CameraModel, Intrinsics
from rx200_learn.vision.detection import Block, default_detection_params, detect_blocks
from rx200_learn.vision.reconstruction import pixel_to_world

SLOT_FIELDS = ("x", "y", "z", "yaw", "present")
STATUS_FIELDS = ("seen", "held", "large")
STREAM_SIZE = (640, 360)  # colour + depth stream the cubes are detected on (half the 1280x720 colour stream)
DETECT_EVERY = 6  # control steps per look: 5 Hz at 30 Hz control


class PerceptionError(CalibrationError):
    """The camera cannot give the object state (no tags in view, no frame); the message says what to fix."""


@dataclass(frozen=True)
class TrackerParams:
    """Thresholds of the tracker (mm, gripper opening 0 closed .. 1 open)."""

    match_radius_mm: float = 35.0  # a detection this close to a slot's last pose is that cube
    grasp_below: float = 0.8  # measured opening under which the gripper is closing on something
    empty_below: float = 0.1  # measured opening under which it closed on nothing (a large cube holds ~0.59)
    release_above: float = 0.85  # measured opening over which a held cube is let go (the expert opens to ~0.9)
    grasp_xy_mm: float = 22.0  # tool point to cube centre (xy) for a grasp
    grasp_z_mm: float = 30.0  # tool point to cube centre (z) for a grasp
    occluder_mm: float = 8.0  # depth at a slot's top face this far below the face: not covered, the cube is gone
    refused_mm: float = 15.0  # a region refused as a cube this close (xy) to a slot: the cube fell over
    lost_after: int = 2  # looks with the cube gone before its slot is absent
    near_tool_mm: float = 60.0  # looks leave the slots within this distance (xy) of the tool point alone
    jump_mm: float = 4.0  # a matched detection this far from the slot or of the other size, with the tool within
    arm_near_mm: float = 150.0  # arm_near_mm (xy), is a face partly hidden by the arm: the slot keeps its pose


def _wrap_quarter(yaw: float) -> float:
    """yaw modulo 90 deg in [-pi/4, pi/4) (a cube looks the same every quarter turn)."""
    return (yaw + math.pi / 4) % (math.pi / 2) - math.pi / 4


@dataclass
class _Slot:
    pos: np.ndarray  # (3,) mm, cube centre
    yaw: float
    large: bool
    present: bool = True
    seen: bool = False
    held: bool = False
    gone: int = 0  # consecutive looks that found the cube gone
    offset: np.ndarray | None = None  # held: cube centre minus tool point (mm)
    yaw_offset: float = 0.0  # held: cube yaw minus tool yaw
    before_grasp: tuple | None = None  # (pos, yaw) at the grasp, restored when the grasp misses


class ObjectTracker:
    """Cube slots over one episode (module docstring). ``look`` after each detection, ``follow`` every step."""

    def __init__(self, max_blocks: int = 16, params: TrackerParams | None = None, cube_edges: dict | None = None):
        if not (isinstance(max_blocks, int) and max_blocks > 0):
            raise ValueError(f"max_blocks must be a positive int, got {max_blocks!r}")
        self.max_blocks = max_blocks
        self.params = params or TrackerParams()
        self.cube_edges = dict(cube_edges or default_detection_params().cube_edges)
        self.slots: list[_Slot] = []
        self.started = False
        self._last_opening = 1.0

    def reset(self) -> None:
        """Forget every slot (a new episode)."""
        self.slots, self.started, self._last_opening = [], False, 1.0

    # ------------------------------------------------------------------------------------------------ looks
    def _centre(self, b: Block) -> np.ndarray:
        x, y, top = b.position
        return np.array([x, y, top - self.cube_edges[b.size] / 2.0])

    def _start(self, blocks: Sequence[Block]) -> None:
        """First look: slots in canonical order, the cubes hidden under a stack's top included."""
        cubes = []
        for b in blocks:
            c, edge = self._centre(b), self.cube_edges[b.size]
            cubes.append((c, b.yaw, b.size == "large", True))
            for k in range(1, max(int(b.level), 1)):  # cubes under a stack's top: assume the same size
                cubes.append((c - [0.0, 0.0, k * edge], b.yaw, b.size == "large", False))
        cubes.sort(key=lambda t: (round(float(t[0][0]), 0), float(t[0][1]), float(t[0][2])))
        for c, yaw, large, seen in cubes[:self.max_blocks]:
            self.slots.append(_Slot(c, _wrap_quarter(yaw), large, seen=seen))
        self.started = True

    def look(self, blocks: Sequence[Block], surface_z: Callable[[np.ndarray], np.ndarray] | None = None,
             rejected: Sequence[np.ndarray] = (), tool: np.ndarray | None = None) -> None:
        """Update from one detection: ``blocks`` (the detector's cubes), ``surface_z(points (N, 3)) -> (N,)`` the
        height (mm) the depth image shows at each point's pixel (NaN: no depth), ``rejected`` the positions (mm)
        of regions the detector saw and refused as cubes, ``tool`` the tool point (mm). Around the tool (within
        ``near_tool_mm`` in xy) the fingers hide part of a cube: what is seen there neither moves nor adds nor
        removes a slot."""
        if not self.started:
            self._start(blocks)
            return
        p = self.params

        def near_tool(xy) -> bool:
            return tool is not None and float(np.linalg.norm(np.asarray(xy)[:2] - tool[:2])) < p.near_tool_mm

        free = [i for i, s in enumerate(self.slots) if not s.held and not near_tool(s.pos)]
        centres = [self._centre(b) for b in blocks]
        pairs = sorted((float(np.linalg.norm(c - self.slots[i].pos)), j, i)
                       for j, c in enumerate(centres) for i in free if not near_tool(c))
        used_d, used_s = set(), set()
        for d, j, i in pairs:
            if d > p.match_radius_mm or j in used_d or i in used_s:
                continue
            used_d.add(j)
            used_s.add(i)
            s, b = self.slots[i], blocks[j]
            arm_near = tool is not None and np.linalg.norm(s.pos[:2] - tool[:2]) < p.arm_near_mm
            if arm_near and (d > p.jump_mm or (b.size == "large") != s.large):
                s.seen = False  # with the arm close, a face cut by a link or a finger, not a moved cube: kept
                continue
            s.pos, s.yaw, s.large = centres[j], _wrap_quarter(b.yaw), b.size == "large"
            s.present, s.seen, s.gone = True, True, 0
        for j, b in enumerate(blocks):
            if j in used_d or near_tool(centres[j]) or any(
                    np.linalg.norm(centres[j] - s.pos) < p.match_radius_mm for s in self.slots if s.present):
                continue  # matched, under the fingers, or a second view of a tracked cube
            gone = [s for s in self.slots if not s.present and np.linalg.norm(centres[j] - s.pos) < p.match_radius_mm]
            if gone:  # back in view where it was lost: the same slot
                gone[0].pos, gone[0].yaw, gone[0].present, gone[0].seen, gone[0].gone = (
                    centres[j], _wrap_quarter(b.yaw), True, True, 0)
            elif len(self.slots) < self.max_blocks:
                self.slots.append(_Slot(centres[j], _wrap_quarter(b.yaw), b.size == "large", seen=True))
        unseen = [i for i in free if i not in used_s and self.slots[i].present]
        for i in [i for i, s in enumerate(self.slots) if s.held or (i not in free and s.present)]:
            self.slots[i].seen = False
        if not unseen:
            return
        tops = np.array([self.slots[i].pos + [0.0, 0.0, self._edge(self.slots[i]) / 2] for i in unseen])
        z = surface_z(tops) if surface_z is not None else np.full(len(unseen), np.nan)
        for k, i in enumerate(unseen):
            s = self.slots[i]
            s.seen = False
            refused = any(np.linalg.norm(np.asarray(r)[:2] - s.pos[:2]) < p.refused_mm for r in rejected)
            gone = refused or (np.isfinite(z[k]) and z[k] < tops[k, 2] - p.occluder_mm)
            s.gone = s.gone + 1 if gone else 0
            if s.gone >= p.lost_after:
                s.present = False

    def _edge(self, s: _Slot) -> float:
        return self.cube_edges["large" if s.large else "small"]

    def _support(self, cube: _Slot) -> float:
        """Height (mm) of what a released cube lands on: the highest tracked top face under its centre (within
        half its edge, below the cube) or the board."""
        tops = [s.pos[2] + self._edge(s) / 2 for s in self.slots if s is not cube and s.present
                and np.linalg.norm(s.pos[:2] - cube.pos[:2]) < self._edge(cube) / 2 and s.pos[2] < cube.pos[2]]
        return max(tops, default=0.0)

    # ------------------------------------------------------------------------------------------ the gripper
    def follow(self, tool: np.ndarray, tool_yaw: float, opening: float) -> None:
        """Every control step: the tool point (3,) mm and yaw (rad) by forward kinematics of the measured joints,
        and the measured gripper opening (0 closed .. 1 open). While the fingers close on a cube it stays where it
        is; once they have stopped, it follows the tool, centred between the fingers at the height it had."""
        p = self.params
        tool = np.asarray(tool, float)
        closing, self._last_opening = opening < self._last_opening - 1e-3, opening
        held = next((s for s in self.slots if s.held), None)
        if held is not None:
            if opening < p.empty_below:  # closed past the cube: it was never held
                held.pos, held.yaw = held.before_grasp
                held.held, held.offset = False, None
            elif held.offset is None:  # the fingers are closing: the cube has not moved yet
                if not closing:
                    held.offset = np.array([0.0, 0.0, held.pos[2] - tool[2]])
                    held.yaw_offset = held.yaw - tool_yaw
            else:
                held.pos = tool + held.offset
                held.yaw = _wrap_quarter(tool_yaw + held.yaw_offset)
            if held.held and opening > p.release_above:  # let go: the cube drops onto what is under it
                held.held, held.offset = False, None
                held.pos = held.pos.copy()
                held.pos[2] = self._support(held) + self._edge(held) / 2
            return
        if not (closing and p.empty_below <= opening < p.grasp_below):
            return
        best, best_d = None, math.inf
        for s in self.slots:
            if not s.present:
                continue
            dxy = float(np.linalg.norm(s.pos[:2] - tool[:2]))
            if dxy < p.grasp_xy_mm and abs(float(s.pos[2] - tool[2])) < p.grasp_z_mm and dxy < best_d:
                best, best_d = s, dxy
        if best is not None:
            best.held, best.seen, best.offset = True, False, None
            best.before_grasp = (best.pos.copy(), best.yaw)

    # ---------------------------------------------------------------------------------------------- output
    def slots_array(self) -> np.ndarray:
        """(max_blocks * 5,) float32: [x, y, z, yaw, present] per slot, zeros where absent."""
        out = np.zeros((self.max_blocks, len(SLOT_FIELDS)), np.float32)
        for i, s in enumerate(self.slots):
            if s.present:
                out[i] = (*s.pos, s.yaw, 1.0)
        return out.ravel()

    def status_array(self) -> np.ndarray:
        """(max_blocks * 3,) float32: [seen, held, large] per slot, zeros where absent."""
        out = np.zeros((self.max_blocks, len(STATUS_FIELDS)), np.float32)
        for i, s in enumerate(self.slots):
            if s.present:
                out[i] = (float(s.seen), float(s.held), float(s.large))
        return out.ravel()


def tool_point_and_yaw(joints: np.ndarray) -> tuple[np.ndarray, float]:
    """Tool point (3,) mm and its yaw about world z (rad) by forward kinematics of 5 joint angles (nominal model)."""
    T = forward(np.asarray(joints, float)[:5], default_model())
    return T[:3, 3], float(math.atan2(T[1, 0], T[0, 0]))


Frames = Callable[[], tuple[np.ndarray, np.ndarray]]


class ObjectStatePerception:
    """Calibration + detection + tracking: the perceived object state of an RGB-D camera over the board.

    ``intrinsics``: the colour stream the tags are found on (e.g. 1280x720); the cubes are detected on
    ``stream_size`` (the same optics scaled). Per episode: ``start_episode(colour)`` (calibrates on the first call,
    or again with ``recalibrate=True``), then ``observe(step, joints, gripper, frames)`` every control step, where
    ``frames()`` returns (colour, depth) at ``stream_size`` and is called only on the steps that look.
    ``distortion``: the colour lens's coefficients (from a checkerboard calibration; None: a rectified stream)."""

    def __init__(self, board: BoardSpec, intrinsics: Intrinsics, max_blocks: int = 16,
                 stream_size: tuple[int, int] = STREAM_SIZE, every: int = DETECT_EVERY,
                 params: TrackerParams | None = None, distortion=None):
        if not (isinstance(every, int) and every >= 1):
            raise ValueError(f"every must be a positive number of control steps, got {every!r}")
        self.board, self.intrinsics = board, intrinsics
        self.distortion = None if distortion is None else np.asarray(distortion, float)  # the lens's (k1 k2 p1 p2 k3)
        self.stream_size, self.every = (int(stream_size[0]), int(stream_size[1])), every
        intrinsics.scaled(*self.stream_size)  # fail early on a size of another aspect
        self.tracker = ObjectTracker(max_blocks, params)
        self.calibration: Calibration | None = None
        self.camera: CameraModel | None = None  # the calibrated camera at stream_size
        self.depth: np.ndarray | None = None  # the last depth frame looked at
        # CPU seconds of this thread: perception (detection + tracking) and getting the frames (the sim's render);
        # steps and looks since construction (benchmarks/perceived_state.py reads them)
        self.timing = {"steps": 0, "looks": 0, "perception_cpu_s": 0.0, "frames_cpu_s": 0.0}

    def start_episode(self, colour: np.ndarray | None = None, recalibrate: bool = False) -> None:
        """Forget the slots; calibrate from ``colour`` (at ``intrinsics``' size) if not yet or if asked to."""
        if self.calibration is None or recalibrate:
            if colour is None:
                raise PerceptionError("the perceived object state needs a colour frame of the board to calibrate on")
            try:
                self.calibration = calibrate(colour, self.board, self.intrinsics, self.distortion)
            except (CalibrationError, ValueError) as exc:
                raise PerceptionError(f"cannot calibrate the camera for the perceived object state: {exc}. Make "
                                      f"sure the board's AprilTags are in view and unobstructed at the start of an "
                                      f"episode (or record with --env_state=truth in the simulator)") from exc
            self.camera = self.calibration.camera.at_resolution(*self.stream_size)
        self.tracker.reset()
        self.depth = None

    def _surface_z(self, points: np.ndarray) -> np.ndarray:
        uv, _ = self.camera.project(points)
        return pixel_to_world(uv, self.depth, self.camera, window=3)[:, 2]

    def observe(self, step: int, joints: np.ndarray, gripper: float, frames: Frames) -> None:
        """One control step: look (detect) when ``step % every == 0``, then follow the gripper."""
        if self.camera is None:
            raise PerceptionError("call start_episode() before observe()")
        t0, frames_s = time.thread_time(), 0.0
        tool, yaw = tool_point_and_yaw(joints)
        if step % self.every == 0:
            tf = time.thread_time()
            colour, depth = frames()
            frames_s = time.thread_time() - tf
            self.timing["looks"] += 1
            if colour.shape[1::-1] != self.stream_size or depth.shape[::-1] != self.stream_size:
                raise PerceptionError(f"frames are {colour.shape[1]}x{colour.shape[0]} / {depth.shape[1]}x"
                                      f"{depth.shape[0]}, expected {self.stream_size[0]}x{self.stream_size[1]}")
            self.depth = depth
            det = detect_blocks(colour, depth, self.camera, self.board)
            self.tracker.look(det.blocks, self._surface_z, [np.asarray(r.position) for r in det.rejected], tool)
        self.tracker.follow(tool, yaw, float(gripper))
        t = self.timing
        t["steps"] += 1
        t["frames_cpu_s"] += frames_s
        t["perception_cpu_s"] += time.thread_time() - t0 - frames_s

    def locate(self, uv_full: Sequence[float]) -> np.ndarray:
        """World point (3,) mm under a pixel of the ``intrinsics`` colour stream (e.g. a click), from the last depth
        frame (NaN where it has no depth)."""
        if self.depth is None:
            raise PerceptionError("no depth frame yet: locate() after the first observe()")
        sx = self.stream_size[0] / self.intrinsics.width
        sy = self.stream_size[1] / self.intrinsics.height
        uv = np.array([[uv_full[0] * sx, uv_full[1] * sy]])
        return pixel_to_world(uv, self.depth, self.camera, window=5)[0]
