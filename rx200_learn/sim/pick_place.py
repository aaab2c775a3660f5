"""An oracle pick-and-place for physics acceptance tests and benchmarks: it reads the block's TRUE pose from
the simulator (so it tests the gripper, not perception). The task experts live in ``scripted_experts`` and
never do this.

The motion: fast move above the block, slow descent, close (effort-limited), lift, carry to the place spot
with the fastest profile the joint limits allow, descend, open, lift. Slip is the largest change of the block
pose in the tool frame between the settled grasp and the end of the carry.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from rx200_learn.kinematics import plan_fast, top_down_roll
from rx200_learn.kinematics.pick_place import grasp_height, vertical_approach
from rx200_learn.sim.world import SimWorld

HOVER_MM = 70.0
CARRY_MM = 120.0  # carry height above the grasp point: joint-space moves between two poses can sag toward the board
CONTROL_DT = 0.01  # s between joint-target updates


@dataclass(frozen=True)
class PickPlaceResult:
    grasped: bool  # the block left the board with the gripper
    slip_mm: float  # max block displacement in the tool frame while carried
    slip_deg: float  # max block rotation in the tool frame while carried
    place_error_mm: float  # horizontal distance of the placed block from the place spot
    upright: bool  # placed block's tilt < 5 deg
    sim_time: float  # s
    wall_time: float  # s
    carry_time: float  # s of the fast carry move


def _follow(world: SimWorld, waypoints, velocity_scale=1.0, record=None) -> float:
    traj = plan_fast(waypoints, world.robot, velocity_scale=velocity_scale, acceleration_scale=velocity_scale)
    t, q = traj.sample(1.0 / CONTROL_DT)
    for qk in q[1:]:
        world.set_joint_targets(qk)
        world.step(CONTROL_DT)
        if record is not None:
            record()
    return traj.duration


def _settle(world: SimWorld, seconds: float) -> None:
    world.step(seconds)


def _block_in_tool(world: SimWorld, index: int) -> np.ndarray:
    s = world.block_states()[index]
    T_tool = world.tool_pose()
    R = np.zeros((3, 3))
    w, x, y, z = s.quaternion
    R[:] = [[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]]
    T_b = np.eye(4)
    T_b[:3, :3], T_b[:3, 3] = R, s.position
    return np.linalg.inv(T_tool) @ T_b


def pick_and_place(world: SimWorld, index: int, place_xy, place_yaw: float = 0.0) -> PickPlaceResult:
    """Pick layout block ``index`` (a cube resting on the board) and place it at ``place_xy`` (mm)."""
    t_wall = time.perf_counter()
    state = world.block_states()[index]
    spec = state.block.spec
    edge = world.catalog.cube_edge[spec.size]
    zg = grasp_height(edge, edge)  # a cube resting on the board
    x, y = float(state.position[0]), float(state.position[1])
    px, py = float(place_xy[0]), float(place_xy[1])
    q_now = world.joint_positions()
    roll_pick = top_down_roll((x, y), state.yaw)
    q_carry, q_above, q_grasp = vertical_approach(x, y, zg, zg + HOVER_MM, roll_pick, q_now, world.robot,
                                                  z_over=zg + CARRY_MM, chain=True)
    # keep the block's yaw: the jaw's world angle is waist - roll, so shift the roll with the waist
    roll_place = top_down_roll((px, py), state.yaw)
    q_carry_place, q_above_place, q_place = vertical_approach(px, py, zg + 1.0, zg + HOVER_MM + 5, roll_place,
                                                              q_carry, world.robot, z_over=zg + CARRY_MM,
                                                              chain=True)

    world.set_gripper(1.0)
    _follow(world, [q_now, q_above])
    _follow(world, [q_above, q_grasp], velocity_scale=0.25)
    _settle(world, 0.2)
    world.set_gripper(0.0)
    _settle(world, 0.6)
    _follow(world, [q_grasp, q_above, q_carry], velocity_scale=0.4)
    _settle(world, 0.1)
    ref = _block_in_tool(world, index)
    lifted = world.block_states()[index].position[2] > edge / 2 + 20
    worst = [0.0, 0.0]

    def record():
        T = _block_in_tool(world, index)
        d = np.linalg.inv(ref) @ T
        worst[0] = max(worst[0], float(np.linalg.norm(d[:3, 3])))
        worst[1] = max(worst[1], math.degrees(math.acos(np.clip((np.trace(d[:3, :3]) - 1) / 2, -1, 1))))

    carry = _follow(world, [q_carry, q_carry_place], record=record)
    _follow(world, [q_carry_place, q_above_place, q_place], velocity_scale=0.25)
    _settle(world, 0.1)
    world.set_gripper(1.0)
    _settle(world, 0.5)
    _follow(world, [q_place, q_above_place], velocity_scale=0.4)
    _settle(world, 0.3)
    final = world.block_states()[index]
    err = float(np.hypot(final.position[0] - px, final.position[1] - py))
    return PickPlaceResult(
        grasped=bool(lifted), slip_mm=worst[0], slip_deg=worst[1], place_error_mm=err,
        upright=final.tilt < math.radians(5), sim_time=world.time, wall_time=time.perf_counter() - t_wall,
        carry_time=carry,
    )


def random_spot(rng: np.random.Generator) -> tuple[float, float]:
    """A random board spot (mm) that a straight-down grasp reaches at carry height: 150..330 mm from the base."""
    while True:
        x, y = rng.uniform(-300, 300), rng.uniform(80, 340)
        if 150 < math.hypot(x, y) < 330:
            return float(x), float(y)


def random_trials(world: SimWorld, size: str, n: int, seed: int) -> list[PickPlaceResult]:
    """n oracle pick-carry-place trials of one cube size: random start spot and yaw (+-45 deg), random place
    spot at least 80 mm away. Deterministic for a seed."""
    from rx200_learn.sim.layout import BlockSpec, Layout, PlacedBlock

    rng = np.random.default_rng(seed)
    out = []
    for k in range(n):
        (x, y), yaw = random_spot(rng), rng.uniform(-math.pi / 4, math.pi / 4)
        while True:
            px, py = random_spot(rng)
            if math.hypot(px - x, py - y) > 80:
                break
        world.reset(Layout.of([PlacedBlock(BlockSpec("cube", size, "red"), x, y, yaw=yaw)]), seed=k)
        out.append(pick_and_place(world, 0, (px, py)))
    return out
