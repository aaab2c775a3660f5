"""Where a policy closes the gripper for its first grasp -> JSON: on click_to_grab (one cube) the horizontal
distance (mm) from the tool point (forward kinematics of the measured joints) to the cube's centre at the moment
the gripper command first drops below half open, per seed, for any policy rx200-eval takes. A diagnostic of
reach precision for learned policies next to the expert; it reads the simulator's true cube pose for the
measurement only (the policies see what they always see).

    MUJOCO_GL=egl python benchmarks/first_grasp.py --policy.type=expert --episodes=20 --seed=90000 \\
        --output=outputs/benchmarks/first_grasp_expert.json
    MUJOCO_GL=egl python benchmarks/first_grasp.py --policy.type=lerobot --policy.path=CKPT ... --output=...
"""

from __future__ import annotations

import argparse
import math

import numpy as np
from _results import write_result

from rx200_learn.policies.factory import PolicySpec

CLOSED_BELOW = 0.5  # gripper command (0 closed .. 1 open) that counts as closing
MAX_STEPS = 900  # 30 s at 30 Hz


def first_close(env, make_policy, seed: int) -> dict:
    """Roll out until the first close command; the tool-to-cube distance then (None if it never closes)."""
    from rx200_learn.robot import forward

    obs, _ = env.reset(seed=seed)
    policy = make_policy()
    policy.reset(seed)
    world = env.unwrapped.world
    for step in range(MAX_STEPS):
        action = np.asarray(policy.select_action(obs), np.float32).reshape(6)
        if action[5] < CLOSED_BELOW:
            tip = forward(np.asarray(obs["agent_pos"][:5], float), world.robot)[:3, 3]
            cube = world.block_states()[0].position
            return {"seed": seed, "step": step, "xy_error_mm": round(math.hypot(*(tip[:2] - cube[:2])), 1),
                    "tip_mm": [round(float(v), 1) for v in tip], "cube_mm": [round(float(v), 1) for v in cube]}
        obs, _r, terminated, truncated, _info = env.step(action)
        if terminated or truncated:
            break
    return {"seed": seed, "step": None, "xy_error_mm": None}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--policy.type", dest="type", default="expert")
    ap.add_argument("--policy.path", dest="path", default="")
    ap.add_argument("--policy.n_action_steps", dest="n_action_steps", type=int, default=None)
    ap.add_argument("--policy.temporal_ensemble_coeff", dest="temporal_ensemble_coeff", type=float, default=None)
    ap.add_argument("--episodes", type=int, default=20)
    ap.add_argument("--seed", type=int, default=90000)
    ap.add_argument("--output", default="outputs/benchmarks/first_grasp.json")
    args = ap.parse_args(argv)
    import gymnasium as gym

    from rx200_learn.envs.registration import env_id

    spec = PolicySpec(type=args.type, path=args.path, n_action_steps=args.n_action_steps,
                      temporal_ensemble_coeff=args.temporal_ensemble_coeff)
    spec.check()
    env = gym.make(env_id("click_to_grab"), level=1, **spec.env_kwargs())
    make_policy = spec.factory(env)
    rows = [first_close(env, make_policy, args.seed + i) for i in range(args.episodes)]
    env.close()
    errs = np.array([r["xy_error_mm"] for r in rows if r["xy_error_mm"] is not None], float)
    summary = {"closed": int(len(errs)), "median_mm": round(float(np.median(errs)), 1) if len(errs) else None,
               "p90_mm": round(float(np.percentile(errs, 90)), 1) if len(errs) else None,
               "within_10mm": int((errs <= 10).sum())}
    write_result({"benchmark": "first_grasp", "task": "click_to_grab", "level": 1, "policy": spec.label,
                  "episodes": args.episodes, "seed": args.seed, **summary, "per_seed": rows}, args.output)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
