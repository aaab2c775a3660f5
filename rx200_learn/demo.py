"""The work of ``rx200-demo`` (its command line: ``rx200_learn.scripts.rx200_demo``): the course's teach-and-repeat
task, planned with the kinematics and run in the simulator.

Solve the swap of two blocks via an intermediate spot with the analytic IK (pitch searched, wrist roll from the
block yaw), check every solution by FK, time the motion with the paper's rule and with the fast
limit-respecting profile, map the board's reachability, show joint-offset calibration recovering an injected
FK error, then replay the taught joint waypoints on the simulated arm (the paper's "Repeat": joint waypoints
and gripper toggles, no perception) and check from the world state that the blocks were swapped. Writes
kinematics_demo.json, teach_and_repeat.mp4 and the first and last frames to the output dir. Then the platform's
main job in small: the scripted expert solves a task through the camera (expert_<task>.mp4), records a few
pick_and_sort episodes to a LeRobot dataset (OUTPUT_DIR/dataset) and is evaluated on other seeds (OUTPUT_DIR/eval);
the learned policy shipped in models/click_to_grab_act (an ACT trained on the expert's click_to_grab data, seeing the
perceived object state) is evaluated beside the expert on a few seeds and the two are compared (OUTPUT_DIR/compare).

    rx200-demo --output_dir=outputs/demo --seed=0 [--sim=false] [--video=false] [--dataset_episodes=3]
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rx200_learn.errors import ConfigError, check_writable
from rx200_learn.kinematics import (
    default_model,
    estimate_joint_offsets,
    forward,
    inverse,
    inverse_batch,
    plan_fast,
    plan_paper,
    suggest_calibration_poses,
    tool_pitch,
    top_down_roll,
)
from rx200_learn.kinematics.pick_place import grasp_height
from rx200_learn.policies.factory import SHIPPED_CHECKPOINT
from rx200_learn.sim.params import default_block_catalog


@dataclass
class DemoConfig:
    output_dir: str = "outputs/demo"  # where kinematics_demo.json is written
    seed: int = 0  # seeds block yaws and the calibration example
    rate_hz: float = 30.0  # trajectory sampling rate (Hz)
    hover_mm: float = 80.0  # approach height above the grasp point
    sim: bool = True  # replay the waypoints on the simulated arm
    video: bool = True  # write teach_and_repeat.mp4 (sim only)
    video_width: int = 640
    video_height: int = 360
    profile: str = "fast"  # "fast" (joint limits) or "paper" (the paper's timing rule) for the sim replay
    task: str = "pick_and_sort"  # the task the scripted expert then solves through the camera ("" to skip)
    level: int = 2
    dataset_episodes: int = 3  # expert pick_and_sort level-1 episodes recorded to OUTPUT_DIR/dataset (0: skip)
    eval_episodes: int = 3  # expert pick_and_sort level-1 episodes evaluated into OUTPUT_DIR/eval (0: skip)
    learned_episodes: int = 4  # click_to_grab level-1 seeds for the shipped checkpoint vs the expert (0: skip)
    learned_path: str = ""  # the checkpoint (default: the repository's models/click_to_grab_act)


def _solve(p, yaw, q_ref):
    roll = top_down_roll(p, yaw)
    q = inverse(p, None, roll, q_ref=q_ref)[0]
    err = float(np.linalg.norm(forward(q)[:3, 3] - p))
    return q, err


def teach_and_repeat_waypoints(cfg: DemoConfig, rng: np.random.Generator) -> list[dict]:
    """Joint waypoints swapping blocks at (-100,225) and (100,225) via (250,75): A->C, B->A, C->B."""
    a, b, c = SWAP_A, SWAP_B, (250.0, 75.0)
    ya, yb = rng.uniform(-0.7, 0.7, 2)
    yaws = {a: ya, b: yb, c: 0.0}
    edge = default_block_catalog().cube_edge["large"]
    grasp_z = grasp_height(edge, edge)
    moves = [(a, c), (b, a), (c, b)]
    m = default_model()
    q_prev = m.sleep_pose
    out = [{"label": "sleep", "q": q_prev.tolist(), "gripper": 1.0, "fk_error_mm": 0.0}]
    for src, dst in moves:
        for label, xy, grip_after in (("pick", src, 0.0), ("place", dst, 1.0)):
            yaw = yaws[xy] if label == "pick" else yaws[src]
            for stage, z, grip in ((f"above {label}", grasp_z + cfg.hover_mm, None), (label, grasp_z, grip_after),
                                   (f"lift {label}", grasp_z + cfg.hover_mm, None)):
                p = np.array([xy[0], xy[1], z])
                q, err = _solve(p, yaw, q_prev)
                g = out[-1]["gripper"] if grip is None else grip
                out.append({"label": stage, "target_mm": p.tolist(), "q": q.tolist(), "gripper": g,
                            "pitch_deg": math.degrees(tool_pitch(forward(q))), "fk_error_mm": err})
                q_prev = q
        yaws[dst] = yaws[src]
    out.append({"label": "sleep", "q": m.sleep_pose.tolist(), "gripper": 1.0, "fk_error_mm": 0.0})
    return out


def reach_map(z_mm: float) -> dict:
    """Board grid (50 mm) points reachable straight down, reachable only tilted, or not at all."""
    xs, ys = np.arange(-500, 501, 50.0), np.arange(-175, 476, 50.0)
    P = np.array([(x, y, z_mm) for y in ys for x in xs])
    down = inverse_batch(P, -math.pi / 2).reachable
    any_pitch = inverse_batch(P, None)
    return {
        "z_mm": z_mm, "points": len(P), "straight_down": int(down.sum()),
        "tilted_only": int((any_pitch.reachable & ~down).sum()), "unreachable": int((~any_pitch.reachable).sum()),
    }


def calibration_example(rng: np.random.Generator) -> dict:
    truth = np.zeros(5)
    truth[:4] = np.radians(rng.uniform(-3, 3, 4))
    q = suggest_calibration_poses(30, rng)
    p = forward(q + truth)[:, :3, 3] + rng.normal(0, 0.25, (30, 3))
    fit = estimate_joint_offsets(q, p)
    return {
        "injected_deg": np.degrees(truth).round(4).tolist(), "estimated_deg": np.degrees(fit.offsets).round(4).tolist(),
        "std_deg": np.degrees(fit.std).round(4).tolist(), "fk_rms_before_mm": fit.rms_before_mm,
        "fk_rms_after_mm": fit.rms_mm, "poses": fit.n_poses, "noise_mm": 0.25,
    }


def check(cfg: DemoConfig) -> None:
    """ConfigError for a value the demo cannot use (before any work)."""
    from rx200_learn.policies.lerobot_policy import checkpoint_config

    for name in ("rate_hz", "hover_mm"):
        if not getattr(cfg, name) > 0:
            raise ConfigError(f"--{name} must be > 0, got {getattr(cfg, name)}")
    for name in ("dataset_episodes", "eval_episodes", "learned_episodes"):
        if getattr(cfg, name) < 0:
            raise ConfigError(f"--{name} must be >= 0 (0 skips that step), got {getattr(cfg, name)}")
    if cfg.video_width < 32 or cfg.video_height < 16:
        raise ConfigError(f"--video_height x --video_width must be at least 16x32 pixels, got "
                          f"{cfg.video_height}x{cfg.video_width}")
    if cfg.profile not in ("fast", "paper"):
        raise ConfigError(f"--profile must be fast or paper, got {cfg.profile!r}")
    if cfg.learned_episodes > 0:
        checkpoint_config(cfg.learned_path or SHIPPED_CHECKPOINT, "--learned_path")
    check_writable("--output_dir", cfg.output_dir)


def run(cfg: DemoConfig) -> dict:
    check(cfg)
    rng = np.random.default_rng(cfg.seed)
    wps = teach_and_repeat_waypoints(cfg, rng)
    qs = [np.array(w["q"]) for w in wps]
    paper, fast = plan_paper(qs), plan_fast(qs)
    t, _ = fast.sample(cfg.rate_hz)
    result = {
        "seed": cfg.seed,
        "teach_and_repeat": {
            "waypoints": wps,
            "max_fk_error_mm": max(w["fk_error_mm"] for w in wps),
            "paper_profile_s": paper.duration,
            "fast_profile_s": fast.duration,
            "samples_at_rate": len(t),
            "rate_hz": cfg.rate_hz,
        },
        "reach": [reach_map(19.0), reach_map(100.0)],
        "calibration": calibration_example(rng),
    }
    if cfg.sim:
        result["sim"] = run_in_sim(cfg, wps, Path(cfg.output_dir))
        if cfg.task:
            result["expert"] = run_expert(cfg, Path(cfg.output_dir))
    return result


def run_expert(cfg: DemoConfig, out_dir: Path) -> dict:
    """One seeded episode of ``cfg.task`` solved by the scripted expert through the camera (calibrate, detect,
    plan, act), judged by the task from the world state; a video of it."""
    import cv2
    import gymnasium as gym

    from rx200_learn.envs.registration import env_id
    from scripted_experts.runner import run_episode

    env = gym.make(env_id(cfg.task), level=cfg.level)
    frames = []

    steps = [0]

    def grab(obs, action, info):
        steps[0] += 1
        if cfg.video and steps[0] % 2 == 0:  # a 15 fps video
            frames.append(env.unwrapped.world.render_rgb(cfg.video_width, cfg.video_height))

    try:
        rec = run_episode(env, cfg.seed, on_step=grab)
        instruction = env.unwrapped.task.instruction(env.unwrapped.episode)
    finally:
        env.close()
    result = {"task": cfg.task, "level": cfg.level, "seed": cfg.seed, "instruction": instruction,
              "success": rec.success, "score": rec.score, "sim_seconds": rec.sim_seconds,
              "wall_seconds": rec.wall_seconds, "reason": rec.reason}
    if frames:
        from rx200_learn.eval.video import VideoWriter

        path = out_dir / f"expert_{cfg.task}.mp4"
        writer = VideoWriter(path, fps=15.0)
        for f in frames:
            writer.add(f)
        writer.close()
        cv2.imwrite(str(out_dir / f"expert_{cfg.task}_last.png"), cv2.cvtColor(frames[-1], cv2.COLOR_RGB2BGR))
        result["video"] = str(path)
    return result


def record_and_evaluate(cfg: DemoConfig, out_dir: Path) -> dict:
    """The platform's main job in small: record expert episodes to a LeRobot dataset, evaluate the expert on
    other seeds (rx200-eval's layout, with a video of the first episode)."""
    import shutil

    from rx200_learn.data.record import record_expert, summary_line
    from rx200_learn.eval.run import EvalConfig, run, table, write_results

    out: dict = {}
    if cfg.dataset_episodes > 0:
        root = out_dir / "dataset"
        shutil.rmtree(root, ignore_errors=True)  # the demo's own output: re-running it starts afresh
        s = record_expert(root, task="pick_and_sort", level=1, episodes=cfg.dataset_episodes, seed=cfg.seed,
                          repo_id="local/rx200_demo", progress=False)
        out["dataset"] = {"root": str(root), "episodes": s["episodes_in_dataset"], "summary": summary_line(s)}
    if cfg.eval_episodes > 0:
        ev = EvalConfig(task="pick_and_sort", level="1", episodes=cfg.eval_episodes, seed=1000 + cfg.seed,
                        videos=1, output_dir=str(out_dir / "eval"))
        result = run(ev)
        write_results(Path(ev.output_dir), result)
        g = result["per_group"]["pick_and_sort/level1"]
        videos = result["per_task"][0]["metrics"]["video_paths"]
        out["eval"] = {"dir": ev.output_dir, "pc_success": g["pc_success"], "n": g["n_episodes"],
                       "table": table(result), "video": videos[0] if videos else None}
    if cfg.learned_episodes > 0:
        out["learned"] = learned_vs_expert(cfg, out_dir)
    return out


def learned_vs_expert(cfg: DemoConfig, out_dir: Path) -> dict:
    """The shipped click_to_grab ACT and the expert on the same seeds (rx200-eval), then rx200-compare."""
    from rx200_learn.eval.compare import compare, markdown
    from rx200_learn.eval.run import EvalConfig, run, write_results
    from rx200_learn.policies.factory import PolicySpec

    path = Path(cfg.learned_path) if cfg.learned_path else SHIPPED_CHECKPOINT
    seed = 2000 + cfg.seed
    folders = []
    for name, spec in (("expert", PolicySpec(type="expert")),
                       ("learned", PolicySpec(type="lerobot", path=str(path), temporal_ensemble_coeff=0.01))):
        ev = EvalConfig(policy=spec, task="click_to_grab", level="1", episodes=cfg.learned_episodes, seed=seed,
                        output_dir=str(out_dir / f"eval_{name}"))
        write_results(Path(ev.output_dir), run(ev))
        folders.append(ev.output_dir)
    result = compare(folders)
    (out_dir / "compare").mkdir(parents=True, exist_ok=True)
    (out_dir / "compare" / "compare.json").write_text(json.dumps(result, indent=2))
    return {"checkpoint": str(path), "folders": folders, "table": markdown(result)}


SWAP_A, SWAP_B = (-100.0, 225.0), (100.0, 225.0)


def replay_waypoints(world, waypoints: list[dict], profile: str, on_step=None, dt: float = 1 / 30) -> None:
    """The paper's Repeat: move through joint waypoints with a motion profile; where the gripper value changes,
    stop and open/close it (0.6 s)."""
    if profile not in ("fast", "paper"):
        raise ValueError(f"profile must be 'fast' or 'paper', got {profile!r}")
    plan = plan_fast if profile == "fast" else plan_paper
    q_prev = world.joint_positions()
    grip = world.gripper_command()
    for w in waypoints:
        q = np.asarray(w["q"], float)
        _, qs = plan([q_prev, q]).sample(1.0 / dt)
        for qk in qs[1:]:
            world.set_joint_targets(qk)
            world.step(dt)
            if on_step:
                on_step()
        if w["gripper"] != grip:
            grip = w["gripper"]
            world.set_gripper(grip)
            for _ in range(int(round(0.6 / dt))):
                world.step(dt)
                if on_step:
                    on_step()
        q_prev = q


def run_in_sim(cfg: DemoConfig, waypoints: list[dict], out_dir: Path) -> dict:
    import cv2

    from rx200_learn.sim import BlockSpec, Layout, PlacedBlock, SimConfig, SimWorld

    rng = np.random.default_rng(cfg.seed)
    yaws = rng.uniform(-0.7, 0.7, 2)  # the same draws as teach_and_repeat_waypoints made
    layout = Layout.of([PlacedBlock(BlockSpec("cube", "large", "red"), *SWAP_A, yaw=yaws[0]),
                        PlacedBlock(BlockSpec("cube", "large", "blue"), *SWAP_B, yaw=yaws[1])])
    out_dir.mkdir(parents=True, exist_ok=True)
    frames = []
    with SimWorld(SimConfig()) as world:
        world.reset(layout, seed=cfg.seed, gripper=1.0)

        def grab():
            if cfg.video:
                frames.append(world.render_rgb(cfg.video_width, cfg.video_height))

        grab()
        replay_waypoints(world, waypoints, cfg.profile, on_step=grab)
        world.step(0.5)
        grab()
        states = world.block_states()
        sim_time = world.time
    red, blue = states[0].position, states[1].position
    err_red = float(np.hypot(red[0] - SWAP_B[0], red[1] - SWAP_B[1]))
    err_blue = float(np.hypot(blue[0] - SWAP_A[0], blue[1] - SWAP_A[1]))
    result = {"swapped": bool(err_red < 15 and err_blue < 15 and max(s.tilt for s in states) < 0.1),
              "red_error_mm": err_red, "blue_error_mm": err_blue, "sim_seconds": sim_time,
              "profile": cfg.profile}
    if frames:
        path = out_dir / "teach_and_repeat.mp4"
        writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), 30.0,
                                 (cfg.video_width, cfg.video_height))
        for f in frames:
            writer.write(cv2.cvtColor(f, cv2.COLOR_RGB2BGR))
        writer.release()
        cv2.imwrite(str(out_dir / "first_frame.png"), cv2.cvtColor(frames[0], cv2.COLOR_RGB2BGR))
        cv2.imwrite(str(out_dir / "last_frame.png"), cv2.cvtColor(frames[-1], cv2.COLOR_RGB2BGR))
        result["video"] = str(path)
        result["frames"] = len(frames)
    return result
