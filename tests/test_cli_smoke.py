"""End to end: the demo and the kinematics benchmark run as a user runs them and write sensible JSON."""

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def test_demo_cli_writes_json(tmp_path):
    out = subprocess.run(
        [sys.executable, "-m", "rx200_learn.scripts.rx200_demo",
         f"--output_dir={tmp_path}", "--seed=3", "--dataset_episodes=1",
         "--eval_episodes=1", "--learned_episodes=1"],
        capture_output=True, text=True, check=True, cwd=ROOT,
    )
    assert "teach-and-repeat" in out.stdout
    console = out.stdout + out.stderr  # the platform's own lines only: no FFmpeg notes, no LeRobot progress bars
    assert "moov atom" not in console and "it/s]" not in console, console[-2000:]
    result = json.loads((tmp_path / "kinematics_demo.json").read_text())
    tr = result["teach_and_repeat"]
    assert tr["max_fk_error_mm"] < 1e-6
    assert tr["fast_profile_s"] < tr["paper_profile_s"]
    assert len(tr["waypoints"]) == 20
    assert result["calibration"]["fk_rms_after_mm"] < 1.0
    sim = result["sim"]
    assert sim["swapped"], sim  # judged from the simulator's block poses
    assert (tmp_path / "teach_and_repeat.mp4").stat().st_size > 10_000
    assert (tmp_path / "last_frame.png").exists()
    expert = result["expert"]
    assert expert["success"], expert  # the scripted expert solved the task through the camera
    assert (tmp_path / "expert_pick_and_sort.mp4").stat().st_size > 10_000
    assert result["dataset"]["episodes"] == 1 and (tmp_path / "dataset" / "meta" / "info.json").is_file()
    assert result["eval"]["pc_success"] == 100.0 and Path(result["eval"]["video"]).is_file()
    assert "rx200-dataset-info" in out.stdout and "eval_info.json" in out.stdout
    learned = result["learned"]  # the shipped checkpoint beside the expert on the same seed, compared
    assert Path(learned["checkpoint"]).name == "click_to_grab_act" and len(learned["folders"]) == 2
    compared = json.loads((tmp_path / "compare" / "compare.json").read_text())
    assert compared["policies"][0] == "expert" and compared["policies"][1].startswith("lerobot:act:")
    assert compared["cells"][0]["task"] == "click_to_grab" and "rx200-compare" in out.stdout


def test_demo_rejects_unknown_flag(tmp_path):
    out = subprocess.run([sys.executable, "-m", "rx200_learn.scripts.rx200_demo", "--no_such_flag=1"],
                         capture_output=True, text=True, cwd=ROOT)
    assert out.returncode != 0
    assert "no_such_flag" in out.stderr


def test_kinematics_benchmark_small_run(tmp_path):
    path = tmp_path / "kin.json"
    subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / "kinematics.py"), f"--output={path}", "--n=2000",
         "--n_single=100", "--n_numerical=10"],
        capture_output=True, text=True, check=True, cwd=ROOT,
    )
    r = json.loads(path.read_text())
    for key in ("fk_batch_per_s", "ik_single_per_s", "ik_batch_per_s", "speedup_batch_vs_numerical"):
        assert r[key] > 0
    assert r["ik_analytic_max_error_mm"] < 1e-6
    assert 0 < r["numerical"]["converged_fraction"] <= 1


def test_sim_benchmark_small_run(tmp_path):
    path = tmp_path / "sim.json"
    subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / "sim.py"), f"--output={path}", "--seconds=0.2", "--frames=2",
         "--trials=1", "--repeats=1"],
        capture_output=True, text=True, check=True, cwd=ROOT,
    )
    r = json.loads(path.read_text())
    assert r["physics"]["world_steps_per_s"] > 0 and r["physics"]["overhead"] > 0
    assert r["render_colour"]["world_fps"] > 0 and r["render_observation"]["width"] == 320
    assert r["pick_place"]["real_time_factor"] > 0 and r["pick_place"]["frames"] > 0


def test_perception_benchmark_small_run(tmp_path):
    path = tmp_path / "perception.json"
    subprocess.run([sys.executable, str(ROOT / "benchmarks" / "perception.py"), f"--output={path}", "--repeats=2"],
                   capture_output=True, text=True, check=True, cwd=ROOT)
    r = json.loads(path.read_text())
    assert r["typical_frame"]["detected"] == r["typical_frame"]["blocks_in_frame"] == 12
    assert r["grid_frame"]["ms_median"] > 0


def test_perception_eval_cli_grid_and_stacks(tmp_path):
    for protocol in ("grid", "stacks"):
        out = tmp_path / protocol
        subprocess.run([sys.executable, "-m", "rx200_learn.scripts.rx200_perception_eval",
                        f"--protocol={protocol}", "--seed=3",
                        f"--output_dir={out}"], capture_output=True, text=True, check=True, cwd=ROOT)
        r = json.loads((out / "perception_eval.json").read_text())
        assert (out / "perception_eval.md").exists()
        if protocol == "grid":
            assert set(r["overall"]) >= {"avg_error_mm", "max_error_mm", "detection_rate", "false_positives"}
            assert "red/large" in r["per_class"] and "violet/small" in r["per_class"]
            assert (out / "heatmap.png").stat().st_size > 5000
            assert r["overall"]["detection_rate"] >= 0.99 and r["overall"]["false_positives"] == 0
            assert r["overall"]["avg_error_mm"] <= 2.0 and r["overall"]["max_error_mm"] <= 6.0
            assert r["camera"]["source"] == "calibrated"
        else:
            assert r["overall"]["max_error_mm"] <= 2.0
    bad = subprocess.run([sys.executable, "-m", "rx200_learn.scripts.rx200_perception_eval", "--protocol=spiral"],
                         capture_output=True, text=True, cwd=ROOT)
    assert bad.returncode == 2 and "grid or stacks" in bad.stderr


def test_calibrate_cli(tmp_path):
    out = subprocess.run([sys.executable, "-m", "rx200_learn.scripts.rx200_calibrate", f"--output_dir={tmp_path}"],
                         capture_output=True, text=True, check=True, cwd=ROOT)
    assert "reprojection rms" in out.stdout
    summary = json.loads((tmp_path / "calibration_summary.json").read_text())
    assert summary["tags"] == [1, 2, 3, 4]
    assert summary["sim_truth_error"]["position_mm"] < 2.0 and summary["sim_truth_error"]["rotation_deg"] < 0.2
    from rx200_learn.vision.calibration import load_calibration
    cal = load_calibration(tmp_path / "calibration.yaml")
    assert cal.tag_ids == (1, 2, 3, 4)
    assert (tmp_path / "rectified.png").exists() and (tmp_path / "tags.png").exists()
    real = subprocess.run([sys.executable, "-m", "rx200_learn.scripts.rx200_calibrate", "--backend=real",
                           f"--output_dir={tmp_path / 'real'}"], capture_output=True, text=True, cwd=ROOT)
    assert real.returncode == 2 and "RealSense" in real.stderr  # no camera on this machine: a clear error


def test_eval_cli_writes_lerobot_style_results(tmp_path):
    out = subprocess.run([sys.executable, "-m", "rx200_learn.scripts.rx200_eval",
                          "--policy.type=expert", "--task=click_to_grab",
                          "--level=1", "--episodes=2", "--seed=5", f"--output_dir={tmp_path}"],
                         capture_output=True, text=True, check=True, cwd=ROOT)
    assert "click_to_grab/level1" in out.stdout
    info = json.loads((tmp_path / "eval_info.json").read_text())
    assert info["overall"]["n_episodes"] == 2 and info["overall"]["pc_success"] == 100.0
    assert info["per_task"][0]["metrics"]["successes"] == [True, True]
    assert "wilson95" in info["per_group"]["click_to_grab/level1"]
    eps = [json.loads(line) for line in (tmp_path / "episodes.jsonl").read_text().splitlines()]
    assert [e["seed"] for e in eps] == [5, 6]
    assert all({"success", "score", "steps", "sim_seconds", "wall_seconds", "reason"} <= set(e) for e in eps)
    bad = subprocess.run([sys.executable, "-m", "rx200_learn.scripts.rx200_eval", "--task=juggle"], capture_output=True,
                         text=True, cwd=ROOT)
    assert bad.returncode == 2 and "unknown task" in bad.stderr


def test_grasp_benchmark_small_run(tmp_path):
    path = tmp_path / "grasp.json"
    subprocess.run([sys.executable, str(ROOT / "benchmarks" / "grasp.py"), f"--output={path}", "--trials=2"],
                   capture_output=True, text=True, check=True, cwd=ROOT)
    r = json.loads(path.read_text())
    for size in ("small", "large"):
        assert r[size]["grasped"] == 2 and r[size]["slip_mm"]["under_1mm"] == 2


def test_first_grasp_benchmark_measures_the_experts_reach_and_release(tmp_path):
    path = tmp_path / "first_grasp.json"
    subprocess.run([sys.executable, str(ROOT / "benchmarks" / "first_grasp.py"), "--policy.type=expert",
                    "--episodes=2", "--seed=90000", f"--output={path}"], capture_output=True, text=True, check=True,
                   cwd=ROOT)
    r = json.loads(path.read_text())
    assert r["closed"] == 2 and r["median_mm"] < 5.0 and r["within_10mm"] == 2  # the expert grasps at the centre
    assert [row["seed"] for row in r["per_seed"]] == [90000, 90001]
    assert all(-180 <= row["cube_waist_deg"] <= 180 for row in r["per_seed"])
    assert all(row["closest_xy_mm"] <= row["xy_error_mm"] + 0.05 for row in r["per_seed"])
    regions = (r["beside_or_behind_base"], r["in_front"])
    assert sum(g["episodes"] for g in regions) == 2 and all(g["closed_over_10mm_above"] == 0 for g in regions)
    # the expert lets go over the place point with the cube centred in its fingers
    assert r["released"] == 2 and r["release_median_tool_to_place_mm"] < 3.0
    assert all(row["release"]["cube_to_place_mm"] < 5.0 for row in r["per_seed"])


def test_training_fit_benchmark_on_a_recorded_episode(tmp_path):
    """The shipped checkpoint on one freshly recorded expert episode: its first actions near the grasp land within
    a few centimetres of the expert's targets (the benchmark's own measurement, offline)."""
    from rx200_learn.data.record import DatasetConfig, RecordConfig, record

    root = tmp_path / "ds"
    record(RecordConfig(task="click_to_grab", level=1, episodes=1, seed=90000, obs_width=64, obs_height=36,
                        progress=False, dataset=DatasetConfig(repo_id="local/fit", root=str(root))))
    path = tmp_path / "fit.json"
    subprocess.run([sys.executable, str(ROOT / "benchmarks" / "training_fit.py"),
                    f"--policy_path={ROOT / 'models' / 'click_to_grab_act'}", f"--dataset_root={root}", "--every=1",
                    f"--output={path}"], capture_output=True, text=True, check=True, cwd=ROOT)
    r = json.loads(path.read_text())
    groups = (r["beside_or_behind_base"], r["in_front"])
    assert sum(g["episodes"] for g in groups) == 1 and sum(g["frames"] for g in groups) == 3
    measured = next(g for g in groups if g["frames"])
    assert 0 <= measured["median_mm"] <= measured["max_mm"] < 50


def test_dataset_offpath_benchmark_on_the_sample_dataset(tmp_path):
    """The sample dataset's expert episodes as it acts (no noise): its arm within a millimetre of the expert's
    targets just before each grasp."""
    path = tmp_path / "offpath.json"
    subprocess.run([sys.executable, str(ROOT / "benchmarks" / "dataset_offpath.py"),
                    f"--dataset_root={ROOT / 'datasets' / 'rx200_sample'}", f"--output={path}"],
                   capture_output=True, text=True, check=True, cwd=ROOT)
    r = json.loads(path.read_text())
    assert list(r["by_noise_setting"]) == ["none"]
    clean = r["by_noise_setting"]["none"]
    assert clean["episodes"] >= 3 and 0 <= clean["median_mm"] <= clean["max_mm"] < 1.0


def test_frame_reads_benchmark_small_run(tmp_path):
    path = tmp_path / "frame_reads.json"
    subprocess.run([sys.executable, str(ROOT / "benchmarks" / "frame_reads.py"), "--samples=20",
                    f"--output={path}"], capture_output=True, text=True, check=True, cwd=ROOT)
    r = json.loads(path.read_text())
    assert r["samples"] == 20 and r["arrow_ms_per_sample"] > 0 and r["frame_table_ms_per_sample"] > 0
    assert len(r["load_average_before"]) == 3 and r["lerobot"]
