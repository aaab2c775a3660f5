"""Where a policy closes the gripper for its first grasp -> JSON: on click_to_grab (one cube) the horizontal
distance (mm) from the tool point (forward kinematics of the measured joints) to the cube's centre at the moment
the gripper command first drops below half open, per seed, for any policy rx200-eval takes; also the tool point's
height above the cube's centre then (mm) and how far the commanded tool point (forward kinematics of the action's
joint targets) is ahead of the measured one (mm: the arm still moving when it closes). A diagnostic of
reach precision for learned policies next to the expert; it reads the simulator's true cube pose for the
measurement only (the policies see what they always see). Each seed also gives the cube's waist angle, and the
summary splits the high closes by it: beside and behind the base (|waist| > REAR_WAIST_DEG) or in front; and
``closest_xy_mm``, the least horizontal tool-to-cube distance while the tool is within NEAR_ABOVE_MM above the cube
before the close (a policy that was over the cube and drifted off shows a small closest and a large close error).
After the close the rollout goes on to the first open command once the cube has been lifted more than LIFTED_MM
(the release of a carried cube, within MAX_STEPS of the start; opens for a new grasp are passed over):
``release`` gives the horizontal distances (mm) from the place point to the tool point, to the commanded one and
to the cube then, the cube's offset from the tool in the fingers and its height (a policy that carries the cube
well and lets go beside the point shows a small cube-to-tool and a large tool-to-place distance).

    MUJOCO_GL=egl python benchmarks/first_grasp.py --policy.type=expert --episodes=20 --seed=90000 \\
        --output=outputs/benchmarks/first_grasp_expert.json
    MUJOCO_GL=egl python benchmarks/first_grasp.py --policy.type=lerobot --policy.path=CKPT ... --output=...
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from _results import write_result

from rx200_learn.errors import RX200Error, fail, parse_config
from rx200_learn.policies.factory import PolicySpec

PROG = "benchmarks/first_grasp.py"

CLOSED_BELOW = 0.5  # gripper command (0 closed .. 1 open) that counts as closing
MAX_STEPS = 900  # 30 s at 30 Hz
REAR_WAIST_DEG = 100.0  # |waist| beyond this: the cube beside or behind the base
NEAR_ABOVE_MM = 100.0  # closest_xy_mm counts the steps with the tool at most this high above the cube's centre
LIFTED_MM = 10.0  # an open command counts as the release once the cube has been this far above its start


@dataclass
class FirstGraspConfig:
    """Where a policy closes the gripper for its first grasp on click_to_grab level 1 -> JSON (mm from the cube)."""

    policy: PolicySpec = field(default_factory=PolicySpec)  # the policy, as rx200-eval takes it (--policy.type=...)
    episodes: int = 20  # seeds measured: seed, seed + 1, ...
    seed: int = 90000  # the first episode's seed
    output: str = "outputs/benchmarks/first_grasp.json"  # the result's JSON file


def first_close(env, make_policy, seed: int) -> dict:
    """Roll out until the first close command, then on to the first open one: the tool-to-cube distance at the
    close (None if it never closes) and where the cube is let go (``release``, None if it never opens)."""
    from rx200_learn.kinematics import forward

    obs, _ = env.reset(seed=seed)
    policy = make_policy()
    policy.reset(seed)
    world = env.unwrapped.world
    place = np.asarray(env.unwrapped.episode.goal["place_xy"], float)  # the truth, for the measurement only
    x, y = world.block_states()[0].position[:2]
    waist_deg = round(math.degrees(math.atan2(-x, y)), 1)
    closest = math.inf
    for step in range(MAX_STEPS):
        action = np.asarray(policy.select_action(obs), np.float32).reshape(6)
        tip = forward(np.asarray(obs["agent_pos"][:5], float), world.robot)[:3, 3]
        cube = world.block_states()[0].position
        if tip[2] - cube[2] <= NEAR_ABOVE_MM:
            closest = min(closest, math.hypot(*(tip[:2] - cube[:2])))
        if action[5] < CLOSED_BELOW:
            commanded = forward(np.asarray(action[:5], float), world.robot)[:3, 3]
            return {"seed": seed, "cube_waist_deg": waist_deg, "step": step,
                    "xy_error_mm": round(math.hypot(*(tip[:2] - cube[:2])), 1),
                    "closest_xy_mm": round(closest, 1) if math.isfinite(closest) else None,
                    "height_above_cube_mm": round(float(tip[2] - cube[2]), 1),
                    "command_ahead_mm": round(float(np.linalg.norm(commanded - tip)), 1),
                    "tip_mm": [round(float(v), 1) for v in tip], "cube_mm": [round(float(v), 1) for v in cube],
                    "release": _first_release(env, policy, obs, action, place, step)}
        obs, _r, terminated, truncated, _info = env.step(action)
        if terminated or truncated:
            break
    return {"seed": seed, "cube_waist_deg": waist_deg, "step": None, "xy_error_mm": None, "closest_xy_mm": None,
            "height_above_cube_mm": None, "command_ahead_mm": None, "release": None}


def _first_release(env, policy, obs, action, place: np.ndarray, close_step: int) -> dict | None:
    """From the close command ``action`` at ``close_step`` on to the first open command after the cube was lifted:
    where the tool, the command and the cube are then, relative to the place point ``place`` (xy mm); None if a
    lifted cube is never let go."""
    from rx200_learn.kinematics import forward

    world = env.unwrapped.world
    start_z, lifted = float(world.block_states()[0].position[2]), False
    for step in range(close_step, MAX_STEPS):
        cube = world.block_states()[0].position
        lifted = lifted or cube[2] > start_z + LIFTED_MM
        if action[5] >= CLOSED_BELOW and lifted:
            tip = forward(np.asarray(obs["agent_pos"][:5], float), world.robot)[:3, 3]
            commanded = forward(np.asarray(action[:5], float), world.robot)[:3, 3]
            return {"step": step, "tool_to_place_mm": round(math.hypot(*(tip[:2] - place)), 1),
                    "command_to_place_mm": round(math.hypot(*(commanded[:2] - place)), 1),
                    "cube_to_place_mm": round(math.hypot(*(cube[:2] - place)), 1),
                    "cube_to_tool_mm": round(math.hypot(*(cube[:2] - tip[:2])), 1),
                    "cube_height_mm": round(float(cube[2]), 1)}
        obs, _r, terminated, truncated, _info = env.step(action)
        if terminated or truncated:
            return None
        action = np.asarray(policy.select_action(obs), np.float32).reshape(6)
    return None


def main(argv=None) -> int:
    args = parse_config(PROG, FirstGraspConfig, argv)
    if args.episodes < 1:
        return fail(PROG, f"--episodes={args.episodes}: must be >= 1")
    spec = args.policy
    try:
        spec.check()
    except RX200Error as exc:
        return fail(PROG, exc)
    import gymnasium as gym

    from rx200_learn.envs.registration import env_id

    env = gym.make(env_id("click_to_grab"), level=1, **spec.env_kwargs())
    make_policy = spec.factory(env)
    rows = [first_close(env, make_policy, args.seed + i) for i in range(args.episodes)]
    env.close()
    closed = [r for r in rows if r["xy_error_mm"] is not None]
    errs = np.array([r["xy_error_mm"] for r in closed], float)
    above = np.array([r["height_above_cube_mm"] for r in closed], float)
    ahead = np.array([r["command_ahead_mm"] for r in closed], float)

    def median(x):
        return round(float(np.median(x)), 1) if len(x) else None

    summary = {"closed": int(len(errs)), "median_mm": median(errs),
               "p90_mm": round(float(np.percentile(errs, 90)), 1) if len(errs) else None,
               "within_10mm": int((errs <= 10).sum()),
               "median_height_above_cube_mm": median(above), "closed_over_10mm_above": int((above > 10).sum()),
               "median_command_ahead_mm": median(ahead), "command_over_10mm_ahead": int((ahead > 10).sum())}
    released = [r["release"] for r in closed if r["release"] is not None]
    summary["released"] = len(released)
    for key in ("tool_to_place_mm", "cube_to_place_mm", "cube_to_tool_mm"):
        summary[f"release_median_{key}"] = median(np.array([r[key] for r in released], float))
    for region, rear in (("beside_or_behind_base", True), ("in_front", False)):
        rows_in = [r for r in rows if (abs(r["cube_waist_deg"]) > REAR_WAIST_DEG) == rear]
        summary[region] = {"episodes": len(rows_in), "closed_over_10mm_above": sum(
            1 for r in rows_in if r["height_above_cube_mm"] is not None and r["height_above_cube_mm"] > 10)}
    write_result({"benchmark": "first_grasp", "task": "click_to_grab", "level": 1, "policy": spec.label,
                  "episodes": args.episodes, "seed": args.seed, **summary, "per_seed": rows}, args.output)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
