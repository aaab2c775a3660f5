"""The pick/place planner: where the fingertips go to take or set down a cube, and the joint waypoints of the
vertical approach to that point (over it at carry height, above it, at it), by the analytic IK.

One planner for every mover: the scripted expert (which sequences the waypoints with obstacle-clear transits and
checks each grasp), the control panel's click plans and the simulator's oracle pick-and-place (physics
acceptance). Each runs the waypoints its own way; the geometry is this module's. Units: mm and rad.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from rx200_learn.errors import UnreachableError
from rx200_learn.kinematics.ik import inverse
from rx200_learn.kinematics.model import RobotModel, default_model

GRASP_FRACTION = 0.3  # fingertips this fraction of the cube's height above its bottom when grasping (pads ~70 %)
CLIMB_STEP_MM = 10.0  # solve_high lowers an unreachable waypoint by this much per try


def grasp_height(top_mm: float, edge_mm: float) -> float:
    """Fingertip height (mm) that grasps a cube of edge ``edge_mm`` whose top face is at ``top_mm``."""
    return top_mm - edge_mm + GRASP_FRACTION * edge_mm


def release_height(surface_mm: float, edge_mm: float, drop_mm: float = 0.0) -> float:
    """Fingertip height (mm) that sets a held cube of edge ``edge_mm`` down ``drop_mm`` above a surface at
    ``surface_mm`` (the grasp's fraction of the cube below the fingertips)."""
    return surface_mm + GRASP_FRACTION * edge_mm + drop_mm


def solve_down(x: float, y: float, z: float, roll: float, q_ref=None, model: RobotModel | None = None
               ) -> np.ndarray:
    """Joints (5,) rad putting the tool point at (x, y, z) mm pointing straight down if that reaches, else at the
    steepest tilt that does (high stacks far from the base); UnreachableError when nothing does."""
    try:
        return inverse([x, y, z], -math.pi / 2, roll, q_ref=q_ref, model=model)[0]
    except UnreachableError:
        return inverse([x, y, z], None, roll, q_ref=q_ref, model=model)[0]


def solve_high(x: float, y: float, z_want: float, z_min: float, roll: float, q_ref=None,
               model: RobotModel | None = None) -> np.ndarray:
    """Joints (5,) rad of a waypoint above (x, y) as high as reaches in [z_min, z_want] mm, straight down where it
    reaches, else tilted; lowered CLIMB_STEP_MM per try. UnreachableError when not even z_min reaches."""
    z = z_want
    while True:
        for pitch in (-math.pi / 2, None):
            try:
                return inverse([x, y, z], pitch, roll, q_ref=q_ref, model=model)[0]
            except UnreachableError:
                pass
        if z <= z_min:
            raise UnreachableError(f"no carry waypoint above ({x:.0f}, {y:.0f}) between {z_min:.0f} and "
                                   f"{z_want:.0f} mm")
        z = max(z_min, z - CLIMB_STEP_MM)


class Approach(NamedTuple):
    """Joint waypoints (5,) rad of a vertical approach: ``over`` the point at carry height, ``above`` it where the
    slow vertical part starts, ``at`` it (grasp or release)."""

    over: np.ndarray
    above: np.ndarray
    at: np.ndarray


def vertical_approach(x: float, y: float, z_at: float, z_above: float, roll: float, q_ref=None,
                      model: RobotModel | None = None, z_over: float | None = None, chain: bool = False
                      ) -> Approach:
    """The approach to (x, y, z_at) mm from (x, y, z_above) with the wrist roll ``roll`` rad; ``over`` as high as
    reaches in [z_above, z_over] (``z_over`` None: ``over`` is ``above``). IK solutions nearest ``q_ref`` (the
    joints the move starts from), or with ``chain`` each waypoint's nearest the one before it."""
    model = model or default_model()
    over = None if z_over is None else solve_high(x, y, z_over, z_above, roll, q_ref, model)
    above = solve_down(x, y, z_above, roll, over if chain and over is not None else q_ref, model)
    at = solve_down(x, y, z_at, roll, above if chain else q_ref, model)
    return Approach(above if over is None else over, above, at)
