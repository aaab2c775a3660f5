"""rx200-demo: the course's teach-and-repeat task, planned with the kinematics and run in the simulator.

The work is done in ``rx200_learn.demo``.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from rx200_learn.demo import DemoConfig, record_and_evaluate, run
from rx200_learn.errors import RX200Error, fail, parse_config


def main(argv: list[str] | None = None) -> int:
    cfg = parse_config("rx200-demo", DemoConfig, argv)
    try:
        result = run(cfg)
    except RX200Error as exc:
        return fail("rx200-demo", exc)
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
    if "sim" in result:
        sim = result["sim"]
        verdict = "swapped" if sim["swapped"] else "NOT swapped"
        print(f"  simulated replay ({sim['profile']} profile, {sim['sim_seconds']:.1f} s): blocks {verdict} "
              f"(red {sim['red_error_mm']:.1f} mm, blue {sim['blue_error_mm']:.1f} mm from their new spots)")
        if "video" in sim:
            print(f"  video: {sim['video']}")
    if "expert" in result:
        e = result["expert"]
        verdict = "solved" if e["success"] else f"NOT solved ({e['reason']})"
        print(f"  scripted expert, {e['task']} level {e['level']} seed {e['seed']} (\"{e['instruction']}\"): "
              f"{verdict} in {e['sim_seconds']:.1f} simulated s ({e['wall_seconds']:.1f} s wall)")
        if "video" in e:
            print(f"  video: {e['video']}")
    main_job = record_and_evaluate(cfg, out)
    result.update(main_job)
    path.write_text(json.dumps(result, indent=2))
    if "dataset" in main_job:
        d = main_job["dataset"]
        print(f"  dataset: {d['summary']}\n  inspect it: rx200-dataset-info --dataset.root={d['root']}")
    if "eval" in main_job:
        e = main_job["eval"]
        print(f"  evaluation of the expert on {e['n']} other seeds ({e['dir']}/eval_info.json):")
        print("    " + e["table"].replace("\n", "\n    "))
        if e["video"]:
            print(f"  video of one evaluated episode: {e['video']}")
    if "learned" in main_job:
        e = main_job["learned"]
        print(f"  the learned policy {e['checkpoint']} (perceived object state) beside the expert on the same seeds "
              f"(rx200-compare --folders={','.join(e['folders'])}):")
        print("    " + e["table"].replace("\n", "\n    "))
    print(f"wrote {path}")
    ok = result.get("sim", {}).get("swapped", True) and result.get("expert", {}).get("success", True)
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
