"""Simulator benchmark -> JSON: physics steps/s of the full scene (SimWorld.step) against raw mujoco.mj_step on
the same model, render fps at 1280x720 and at the dataset resolution against a raw mujoco.Renderer on the same
scene, and the real-time factor of an oracle pick-and-place observed by a 30 fps camera.

    MUJOCO_GL=egl python benchmarks/sim.py --output=outputs/benchmarks/sim.json
"""

from __future__ import annotations

import os
import platform
import time
from dataclasses import dataclass

import mujoco
import numpy as np
from _results import write_result

from rx200_learn.errors import fail, parse_config
from rx200_learn.sim import BlockSpec, Layout, PlacedBlock, SimConfig, SimWorld
from rx200_learn.sim.params import COLOURS
from rx200_learn.sim.pick_place import pick_and_place

PROG = "benchmarks/sim.py"


@dataclass
class SimBenchConfig:
    """Simulator benchmark -> JSON: physics steps/s, render fps, real-time factor of an observed pick-and-place."""

    output: str = "outputs/benchmarks/sim.json"  # the result's JSON file
    seconds: float = 4.0  # simulated seconds for the physics measurement (s)
    frames: int = 60  # frames per render measurement
    trials: int = 5  # pick-and-place trials for the real-time factor
    repeats: int = 3  # repeats of each measurement (the best counts)


def full_layout() -> Layout:
    """12 cubes (both sizes, all colours), a 3-stack and two distractors: a busy level-4-like board."""
    blocks = []
    for i, c in enumerate(COLOURS):
        blocks.append(PlacedBlock(BlockSpec("cube", "large", c), -300 + 120 * i, 320, yaw=0.2 * i))
        blocks.append(PlacedBlock(BlockSpec("cube", "small", c), -300 + 120 * i, 100, yaw=-0.15 * i))
    blocks += Layout.stack([BlockSpec("cube", "large", "red"), BlockSpec("cube", "small", "blue"),
                            BlockSpec("cube", "small", "green")], 250, 220)
    blocks += [PlacedBlock(BlockSpec("arch", colour="yellow"), -250, 220),
               PlacedBlock(BlockSpec("cylinder", colour="violet"), -80, 220)]
    return Layout.of(blocks)


def _best(fn, repeats: int) -> float:
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def physics(world: SimWorld, seconds: float, repeats: int) -> dict:
    layout = full_layout()
    q_goal = np.array([0.6, 0.3, 0.2, 1.0, 0.5])

    def ours():
        world.reset(layout, seed=0)
        world.set_joint_targets(q_goal)
        for _ in range(int(round(seconds * 30))):
            world.step(1 / 30)

    # the raw loop replays exactly the controls SimWorld.step applied, so both step the same motion
    recorded = []
    real_step = mujoco.mj_step

    def recording_step(m, d, *args):
        recorded.append(d.ctrl.copy())
        real_step(m, d, *args)

    mujoco.mj_step = recording_step
    try:
        ours()
    finally:
        mujoco.mj_step = real_step
    n_steps = len(recorded)

    def raw():
        world.reset(layout, seed=0)
        m, d = world.model, world.data
        for c in recorded:
            d.ctrl[:] = c
            mujoco.mj_step(m, d)

    t_ours, t_raw = _best(ours, repeats), _best(raw, repeats)
    return {"sim_seconds": seconds, "steps": n_steps, "world_steps_per_s": n_steps / t_ours,
            "raw_mj_step_per_s": n_steps / t_raw, "overhead": t_ours / t_raw, "contacts_at_end": int(world.data.ncon)}


def rendering(world: SimWorld, width: int, height: int, frames: int, repeats: int) -> dict:
    world.reset(full_layout(), seed=0)
    world.render_rgb(width, height)  # warm the context

    def ours():
        for _ in range(frames):
            world.render_rgb(width, height)

    raw_r = mujoco.Renderer(world.model, height=height, width=width)

    def raw():
        for _ in range(frames):
            raw_r.update_scene(world.data, camera="overhead")
            raw_r.render()

    raw()
    t_ours, t_raw = _best(ours, repeats), _best(raw, repeats)
    raw_r.close()
    return {"width": width, "height": height, "world_fps": frames / t_ours, "raw_fps": frames / t_raw,
            "ratio": t_raw / t_ours}


class Observed:
    """Proxy for a SimWorld that renders the observation camera every 1/fps of simulated time."""

    def __init__(self, world: SimWorld, fps: float):
        self._w, self._dt, self._next, self.frames = world, 1.0 / fps, 0.0, 0

    def step(self, dt: float) -> None:
        self._w.step(dt)
        while self._w.time + 1e-9 >= self._next:
            self._w.render_observation()
            self.frames += 1
            self._next += self._dt

    def __getattr__(self, name):
        return getattr(self._w, name)


def pick_place_rtf(world: SimWorld, trials: int, fps: float) -> dict:
    rng = np.random.default_rng(0)
    sim_t = wall_t = 0.0
    frames = 0
    for k in range(trials):
        x, y = rng.uniform(-200, 200), rng.uniform(150, 300)
        world.reset(Layout.of([PlacedBlock(BlockSpec("cube", "large", "red"), x, y, yaw=rng.uniform(-0.7, 0.7))]),
                    seed=k)
        obs = Observed(world, fps)
        t0 = time.perf_counter()
        pick_and_place(obs, 0, (-x, y))
        wall_t += time.perf_counter() - t0
        sim_t += world.time
        frames += obs.frames
    return {"trials": trials, "fps": fps, "sim_seconds": sim_t, "wall_seconds": wall_t,
            "real_time_factor": sim_t / wall_t, "frames": frames}


def main(argv=None) -> int:
    args = parse_config(PROG, SimBenchConfig, argv)
    if args.seconds <= 0 or min(args.frames, args.trials, args.repeats) < 1:
        return fail(PROG, "--seconds must be > 0 and --frames, --trials and --repeats >= 1")
    os.environ.setdefault("MUJOCO_GL", "egl")
    world = SimWorld(SimConfig())
    c = world.config
    result = {
        "physics": physics(world, args.seconds, args.repeats),
        "render_colour": rendering(world, 1280, 720, args.frames, args.repeats),
        "render_observation": rendering(world, c.obs_width, c.obs_height, args.frames * 4, args.repeats),
        "pick_place": pick_place_rtf(world, args.trials, 30.0),
        "machine": {"python": platform.python_version(), "mujoco": mujoco.__version__,
                    "gl": os.environ.get("MUJOCO_GL"), "cpu": platform.machine()},
    }
    result["goals"] = {
        "physics_overhead_le_1.2x": result["physics"]["overhead"] <= 1.2,
        "render_colour_ge_0.8x_raw": result["render_colour"]["ratio"] >= 0.8,
        "render_observation_ge_0.8x_raw": result["render_observation"]["ratio"] >= 0.8,
    }
    world.close()
    write_result(result, args.output)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
