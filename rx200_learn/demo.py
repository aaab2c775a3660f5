"""rx200-demo: the kinematics pipeline on the course's teach-and-repeat task, end to end, as JSON.

Until the simulator lands this is the main demo: solve the swap of two blocks via an intermediate spot with
the analytic IK (pitch searched, wrist roll from the block yaw), check every solution by FK, time the motion
with the paper's rule and with the fast limit-respecting profile, map the board's reachability, and show
joint-offset calibration recovering an injected FK error.

    rx200-demo --output_dir=outputs/demo --seed=0
"""

from __future__ import annotations

import json
import math
import sys
from dataclasses import dataclass
from pathlib import Path

import draccus
import numpy as np

from rx200_learn.errors import UnreachableError
from rx200_learn.robot import (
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


@dataclass
class DemoConfig:
    output_dir: str = "outputs/demo"  # where kinematics_demo.json is written
    seed: int = 0  # seeds block yaws and the calibration example
    rate_hz: float = 30.0  # trajectory sampling rate (Hz)
    block_size_mm: float = 38.0  # large blocks
    hover_mm: float = 80.0  # approach height above the grasp point


def _solve(p, yaw, q_ref):
    roll = top_down_roll(p, yaw)
    q = inverse(p, None, roll, q_ref=q_ref)[0]
    err = float(np.linalg.norm(forward(q)[:3, 3] - p))
    return q, err


def teach_and_repeat_waypoints(cfg: DemoConfig, rng: np.random.Generator) -> list[dict]:
    """Joint waypoints swapping blocks at (-100,225) and (100,225) via (250,75): A->C, B->A, C->B."""
    a, b, c = (-100.0, 225.0), (100.0, 225.0), (250.0, 75.0)
    yaws = {a: rng.uniform(-0.7, 0.7), b: rng.uniform(-0.7, 0.7), c: 0.0}
    grasp_z = cfg.block_size_mm / 2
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


def run(cfg: DemoConfig) -> dict:
    rng = np.random.default_rng(cfg.seed)
    wps = teach_and_repeat_waypoints(cfg, rng)
    qs = [np.array(w["q"]) for w in wps]
    paper, fast = plan_paper(qs), plan_fast(qs)
    t, q_samples = fast.sample(cfg.rate_hz)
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
    del q_samples
    return result


def main(argv: list[str] | None = None) -> int:
    cfg = draccus.parse(DemoConfig, args=argv)
    try:
        result = run(cfg)
    except UnreachableError as exc:
        print(f"rx200-demo: {exc}", file=sys.stderr)
        return 2
    out = Path(cfg.output_dir)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "kinematics_demo.json"
    path.write_text(json.dumps(result, indent=2))
    tr = result["teach_and_repeat"]
    print("RX200 teach-and-repeat (swap (-100,225) <-> (100,225) via (250,75)), analytic IK:")
    print(f"  {'waypoint':<14} {'target (mm)':<24} {'pitch':>7}  joints (deg)")
    for w in tr["waypoints"]:
        tgt = "" if "target_mm" not in w else "(" + ", ".join(f"{v:.0f}" for v in w["target_mm"]) + ")"
        pitch = "" if "pitch_deg" not in w else f"{w['pitch_deg']:.1f}"
        print(f"  {w['label']:<14} {tgt:<24} {pitch:>7}  {np.degrees(w['q']).round(1).tolist()}")
    print(f"  max FK error of the IK solutions: {tr['max_fk_error_mm']:.2e} mm")
    print(f"  motion time: paper rule {tr['paper_profile_s']:.1f} s, fast profile {tr['fast_profile_s']:.1f} s")
    for r in result["reach"]:
        print(f"  board grid at z={r['z_mm']:.0f} mm: {r['straight_down']} of {r['points']} points straight down, "
              f"{r['tilted_only']} only tilted, {r['unreachable']} out of reach")
    c = result["calibration"]
    print(f"  joint-offset calibration: FK error {c['fk_rms_before_mm']:.1f} mm -> {c['fk_rms_after_mm']:.2f} mm RMS "
          f"(injected {c['injected_deg']} deg, estimated {c['estimated_deg']} deg)")
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
