"""Motions the panel plans: click to grab / click to drop (the paper's event), teach-and-repeat waypoints, and the
record of a run for the plots. Planning is pure numpy (safe in any thread); running a plan happens in the arm loop.

Units: mm and rad; gripper commands normalised (0 closed .. 1 open).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from rx200_learn.errors import RX200Error, UnreachableError
from rx200_learn.kinematics import forward, plan_fast, tool_pitch, tool_roll, top_down_roll
from rx200_learn.kinematics.model import RobotModel
from rx200_learn.kinematics.pick_place import Approach, grasp_height, release_height, vertical_approach
from rx200_learn.vision.detection import Block

CUBE_EDGES = {"large": 38.0, "small": 25.0}  # mm
HOVER_MM = 60.0  # the waypoint above a grasp or place point
SNAP_MM = 30.0  # a click this close (xy) to a detected cube grabs that cube (its centre, height and yaw)
APPROACH_SCALE = 0.3  # velocity / acceleration scale of the last approach and the lift
GRIP_SECONDS = 0.6  # wait after a gripper change
RELEASE_DROP_MM = 1.5  # a dropped cube is let go this far above the surface


class PlanError(RX200Error, ValueError):
    """A click or waypoint cannot be turned into a motion (off the board, no depth there, out of reach)."""


@dataclass(frozen=True)
class Stage:
    """Move to joints ``q`` (5,) rad at ``scale`` of the limits, then set the gripper to ``gripper`` (None: keep)."""

    label: str
    q: np.ndarray
    gripper: float | None = None
    scale: float = 1.0

    @property
    def tool(self) -> np.ndarray:
        """Tool point (3,) mm at ``q`` (FK)."""
        return forward(self.q)[:3, 3]


@dataclass(frozen=True)
class Plan:
    """A planned motion: what it does (``kind``), the target point (mm), its stages and, for a grab, the cube."""

    kind: str  # grab | drop | repeat | move
    target: tuple[float, float, float]
    stages: tuple[Stage, ...]
    block: Block | None = None
    edge_mm: float | None = None  # edge of the cube being carried (grab, drop)
    note: str = ""

    def summary(self, project=None) -> dict:
        """JSON: kind, target, note and every stage's label, tool point (mm) and, with ``project`` ((N, 3) mm ->
        (N, 2) px), its pixel."""
        pts = np.array([s.tool for s in self.stages]) if self.stages else np.zeros((0, 3))
        px = project(pts) if project is not None and len(pts) else None
        stages = []
        for i, s in enumerate(self.stages):
            d = {"label": s.label, "tool_mm": np.round(pts[i], 1).tolist(), "gripper": s.gripper}
            if px is not None:
                d["pixel"] = np.round(px[i], 1).tolist()
            stages.append(d)
        return {"kind": self.kind, "target_mm": [round(float(v), 1) for v in self.target], "note": self.note,
                "stages": stages}


def approach(x: float, y: float, z_at: float, z_above: float, roll: float, q_ref, robot: RobotModel) -> Approach:
    """The planner's vertical approach to (x, y, z_at) mm from z_above (each waypoint's IK nearest the one before);
    PlanError when the arm does not reach."""
    try:
        return vertical_approach(x, y, z_at, z_above, roll, q_ref, robot, chain=True)
    except UnreachableError as exc:
        raise PlanError(f"({x:.0f}, {y:.0f}) mm between {z_at:.0f} and {z_above:.0f} mm high is out of the arm's "
                        f"reach: {exc}") from exc


def nearest_block(blocks: list[Block], xy, max_mm: float = SNAP_MM) -> Block | None:
    """The detected cube whose top-face centre is closest to ``xy`` (mm) within ``max_mm``, else None."""
    best, best_d = None, max_mm
    for b in blocks:
        d = math.hypot(b.position[0] - xy[0], b.position[1] - xy[1])
        if d <= best_d:
            best, best_d = b, d
    return best


def plan_grab(point, blocks: list[Block], q_now, robot: RobotModel, hover: float = HOVER_MM) -> Plan:
    """The paper's grab: above the point, down slowly, close, back up. A click on a detected cube grabs that cube
    (its top-face centre, height and yaw); elsewhere it grabs 10 mm below the surface point clicked."""
    x, y, z = (float(v) for v in point)
    b = nearest_block(blocks, (x, y))
    if b is not None:
        x, y, top = b.position
        edge = CUBE_EDGES.get(b.size, b.side_mm)
        z_grip = grasp_height(top, edge)
        roll = top_down_roll((x, y), b.yaw)
        note = f"{b.size} {b.colour} cube at ({x:.0f}, {y:.0f}, {top:.0f}) mm, yaw {math.degrees(b.yaw):.0f} deg"
    else:
        top, edge = z, None
        z_grip = max(z - 10.0, 5.0)
        roll = top_down_roll((x, y), 0.0)
        note = f"no cube detected within {SNAP_MM:.0f} mm: grabbing at the clicked point"
    _, q_above, q_grip = approach(x, y, z_grip, top + hover, roll, q_now, robot)
    stages = (Stage("above", q_above), Stage("grasp", q_grip, 0.0, APPROACH_SCALE),
              Stage("lift", q_above, None, APPROACH_SCALE * 1.5))
    return Plan("grab", (x, y, z_grip), stages, b, edge, note)


def plan_drop(point, surface_mm: float, edge_mm: float | None, q_now, robot: RobotModel, yaw: float = 0.0,
              hover: float = HOVER_MM) -> Plan:
    """The paper's drop: above the point, down until the carried cube (edge ``edge_mm``, 38 if unknown) rests on
    the surface (``surface_mm`` high, from depth), open, back up; then out of the camera's way (sleep pose)."""
    x, y = float(point[0]), float(point[1])
    edge = edge_mm or CUBE_EDGES["large"]
    z_tip = release_height(surface_mm, edge, RELEASE_DROP_MM)
    roll = top_down_roll((x, y), yaw)
    _, q_above, q_place = approach(x, y, z_tip, surface_mm + edge + hover, roll, q_now, robot)
    stages = (Stage("above", q_above), Stage("place", q_place, 1.0, APPROACH_SCALE),
              Stage("lift", q_above, None, APPROACH_SCALE * 1.5), Stage("clear the view", robot.sleep_pose))
    return Plan("drop", (x, y, z_tip), stages, None, edge, f"onto a surface {surface_mm:.0f} mm high, then back to "
                f"the sleep pose so the camera sees the board")


def plan_repeat(waypoints: list[dict]) -> Plan:
    """The paper's Repeat: the taught joint waypoints in order, the gripper set as taught at each."""
    if not waypoints:
        raise PlanError("no waypoints taught yet: move the arm, press Teach at each waypoint, then Repeat")
    stages = tuple(Stage(f"waypoint {i + 1}", np.asarray(w["q"], float), float(w["gripper"]))
                   for i, w in enumerate(waypoints))
    t = stages[-1].tool
    return Plan("repeat", (float(t[0]), float(t[1]), float(t[2])), stages, note=f"{len(stages)} waypoints")


def tool_summary(q) -> dict:
    """FK tool pose of joints q: x, y, z (mm), pitch and roll (deg)."""
    T = forward(np.asarray(q, float))
    return {"x": round(float(T[0, 3]), 1), "y": round(float(T[1, 3]), 1), "z": round(float(T[2, 3]), 1),
            "pitch_deg": round(math.degrees(float(tool_pitch(T))), 1),
            "roll_deg": round(math.degrees(float(tool_roll(T))), 1)}


def stage_samples(q_from, stage: Stage, rate_hz: float, robot: RobotModel) -> np.ndarray:
    """Joint set-points (K, 5) rad from ``q_from`` to the stage's joints at ``rate_hz`` (the first one excluded)."""
    traj = plan_fast([np.asarray(q_from, float), stage.q], robot, velocity_scale=stage.scale,
                     acceleration_scale=stage.scale)
    return traj.sample(rate_hz)[1][1:]


@dataclass
class RunRecord:
    """What the arm did during one run: times (s), measured joints (rad), gripper opening, FK tool points (mm),
    and the marks (waypoints reached, gripper events) for the plots."""

    name: str
    run_id: int
    t: list = field(default_factory=list)
    q: list = field(default_factory=list)
    gripper: list = field(default_factory=list)
    tool: list = field(default_factory=list)
    marks: list = field(default_factory=list)  # (label, t, tool (3,))
    result: dict = field(default_factory=dict)

    def add(self, t: float, q, gripper: float) -> None:
        self.t.append(float(t))
        self.q.append(np.asarray(q, float).copy())
        self.gripper.append(float(gripper))
        self.tool.append(forward(np.asarray(q, float))[:3, 3])

    def mark(self, label: str) -> None:
        """Mark the latest sample (a waypoint reached, a grasp)."""
        if self.t:
            self.marks.append((label, self.t[-1], self.tool[-1].copy()))

    def summary(self) -> dict:
        return {"id": self.run_id, "name": self.name, "samples": len(self.t),
                "duration_s": round(self.t[-1] - self.t[0], 2) if self.t else 0.0,
                "marks": [{"label": m[0], "t": round(m[1], 2), "tool_mm": np.round(m[2], 1).tolist()}
                          for m in self.marks], "result": self.result}
