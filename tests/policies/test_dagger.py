"""rx200-dagger: argument checks before any work, and one tiny round end to end (record takeover episodes with
the expert, fine-tune, evaluate on the same seeds, report)."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from rx200_learn.data.sources import DaggerSourceConfig
from rx200_learn.errors import ConfigError
from rx200_learn.training.dagger import DaggerConfig, DaggerDataset, DaggerPolicy, check

ROOT = Path(__file__).resolve().parents[2]
SAMPLE = ROOT / "datasets" / "rx200_sample"


def fake_checkpoint(tmp_path):
    ckpt = tmp_path / "ckpt"
    ckpt.mkdir()
    (ckpt / "config.json").write_text('{"type": "act"}')
    (ckpt / "train_config.json").write_text("{}")
    (ckpt / "model.safetensors").write_bytes(b"")
    return ckpt


@pytest.mark.parametrize("change, match", [
    ({"task": "juggle"}, "unknown"),
    ({"level": 7}, "level"),
    ({"rounds": 0}, "rounds"),
    ({"prefix_steps": [9, 3]}, "prefix_steps"),
    ({"seed": 100010}, "overlap"),
    ({"train_cosine_lr": -1e-4}, "train_cosine_lr"),
])
def test_bad_arguments_fail_before_any_work(tmp_path, change, match):
    cfg = DaggerConfig(policy=DaggerPolicy(str(fake_checkpoint(tmp_path))), dataset=DaggerDataset(str(SAMPLE)),
                       output_dir=str(tmp_path / "out"), **change)
    with pytest.raises(ConfigError, match=match):
        check(cfg)
    assert not (tmp_path / "out").exists()


def test_missing_checkpoint_or_dataset(tmp_path):
    with pytest.raises(ConfigError, match="config.json"):
        check(DaggerConfig(policy=DaggerPolicy(str(tmp_path)), dataset=DaggerDataset(str(SAMPLE))))
    with pytest.raises(ConfigError, match="not a LeRobot dataset"):
        check(DaggerConfig(policy=DaggerPolicy(str(fake_checkpoint(tmp_path))), dataset=DaggerDataset("/nope")))
    with pytest.raises(ConfigError, match="simulator"):
        DaggerSourceConfig(path=str(tmp_path / "ckpt")).check("real")


def test_chunk_length_is_checked_and_passed_to_takeovers_and_evaluation(tmp_path):
    from rx200_learn.training.dagger import _chunk_flag

    ckpt = fake_checkpoint(tmp_path)
    cfg = DaggerConfig(policy=DaggerPolicy(str(ckpt), n_action_steps=5), dataset=DaggerDataset(str(SAMPLE)),
                       output_dir=str(tmp_path / "out"))
    with pytest.raises(ConfigError, match="no action chunks"):  # the fake checkpoint has no chunks
        check(cfg)
    (ckpt / "config.json").write_text(json.dumps({"type": "act", "chunk_size": 30, "n_action_steps": 10}))
    check(cfg)
    assert _chunk_flag("--source", cfg) == ["--source.n_action_steps=5"]
    assert _chunk_flag("--policy", DaggerConfig()) == []
    cfg.policy.temporal_ensemble_coeff = 0.01
    (ckpt / "config.json").write_text(json.dumps({"type": "act", "chunk_size": 30, "n_action_steps": 10,
                                                  "temporal_ensemble_coeff": None}))
    with pytest.raises(ConfigError, match="predicts every step"):  # ensembling with 5 actions per chunk
        check(cfg)
    cfg.policy.n_action_steps = None
    check(cfg)
    assert _chunk_flag("--source", cfg) == ["--source.temporal_ensemble_coeff=0.01"]
    assert _chunk_flag("--policy", cfg) == ["--policy.temporal_ensemble_coeff=0.01"]
    (ckpt / "config.json").write_text(json.dumps({"type": "diffusion", "n_action_steps": 8}))
    with pytest.raises(ConfigError, match="no temporal ensembling"):  # Diffusion has none
        check(cfg)


def test_fine_tuning_keeps_the_checkpoint_inputs_and_its_tool_features(tmp_path):
    from rx200_learn.training.dagger import checkpoint_inputs

    data = tmp_path / "data"
    (data / "meta").mkdir(parents=True)
    (data / "meta" / "info.json").write_text(json.dumps({"features": {
        "observation.environment_state": {"dtype": "float32", "shape": [84],
                                          "names": [f"block{i}.present" for i in range(16)] + ["g"] * 4}}}))
    ckpt = tmp_path / "ckpt"
    ckpt.mkdir()
    for size, expected in ((84, "observation.state,observation.environment_state"),
                           (139, "observation.state,observation.environment_state,tool"),
                           (255, "observation.state,observation.environment_state,tool,near"),
                           (174, "observation.state,observation.environment_state,grasp"),
                           (229, "observation.state,observation.environment_state,tool,grasp"),
                           (345, "observation.state,observation.environment_state,tool,near,grasp")):
        (ckpt / "config.json").write_text(json.dumps({"input_features": {
            "observation.state": {"type": "STATE", "shape": [6]},
            "observation.environment_state": {"type": "ENV", "shape": [size]}}}))
        assert checkpoint_inputs(ckpt, data) == expected


@pytest.mark.slow
def test_one_dagger_round_end_to_end(tmp_path):
    from rx200_learn.data.record import DatasetConfig, RecordConfig, record
    from rx200_learn.data.store import read_records

    data = tmp_path / "expert"
    record(RecordConfig(task="click_to_grab", level=1, episodes=2, seed=0, obs_width=64, obs_height=36,
                        progress=False, dataset=DatasetConfig(repo_id="local/expert", root=str(data))))
    train = tmp_path / "train"
    subprocess.run([sys.executable, "-m", "rx200_learn.scripts.rx200_train", f"--dataset.root={data}",
                    "--preset=act_state_cpu", "--steps=2", "--batch_size=2", "--save_freq=2", "--log_freq=1",
                    f"--output_dir={train}"], check=True, cwd=ROOT, capture_output=True)
    ckpt = train / "checkpoints" / "last" / "pretrained_model"
    out = tmp_path / "dagger"
    r = subprocess.run([sys.executable, "-m", "rx200_learn.scripts.rx200_dagger",
                        f"--policy.path={ckpt}", f"--dataset.root={data}",
                        "--task=click_to_grab", "--level=1", "--rounds=1", "--episodes=1", "--seed=300",
                        "--prefix_steps=[20,20]", "--train_steps=2", "--eval_episodes=1", "--eval_seed=900",
                        "--policy.n_action_steps=5", "--train_cosine_lr=1e-4", "--eval_max_episode_seconds=5",
                        f"--output_dir={out}"], cwd=ROOT,
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr[-3000:]
    assert r.stdout.count("--cosine_lr=0.0001") == 1  # the fine-tune, with warm-up and cosine decay
    tuned = json.loads((out / "round1" / "train" / "checkpoints" / "last" / "pretrained_model" /
                        "train_config.json").read_text())
    assert tuned["scheduler"]["type"] == "cosine_decay_with_warmup" and tuned["scheduler"]["peak_lr"] == 1e-4
    report = json.loads((out / "dagger.json").read_text())
    assert [x["round"] for x in report["rounds"]] == [0, 1]
    assert report["rounds"][0]["dataset_episodes"] == 2 and report["rounds"][1]["dataset_episodes"] == 3
    assert report["rounds"][1]["checkpoint"] != report["rounds"][0]["checkpoint"]
    assert Path(report["rounds"][1]["checkpoint"], "config.json").is_file()
    for row in report["rounds"]:
        assert 0.0 <= row["success_rate"] <= 1.0 and row["episodes"] == 1
    new = [x for x in read_records(out / "dataset") if x["seed"] == 300]
    assert len(new) == 1 and new[0]["source"].startswith("dagger:") and new[0]["prefix_steps"] == 20
    assert new[0]["n_action_steps"] == 5 and r.stdout.count("--policy.n_action_steps=5") == 2  # both evaluations
    assert r.stdout.count("--max_episode_seconds=5") == 2  # short evaluations of the 2-step policy
    assert new[0]["success"]  # the expert finished from where the policy left the arm
    assert len(read_records(data)) == 2  # the original dataset is untouched
    again = subprocess.run([sys.executable, "-m", "rx200_learn.scripts.rx200_dagger", f"--policy.path={ckpt}",
                            f"--dataset.root={data}", "--task=click_to_grab", "--rounds=1", "--episodes=1",
                            "--seed=300", "--train_steps=2", "--eval_episodes=1", "--eval_seed=900",
                            f"--output_dir={out}"], cwd=ROOT, capture_output=True, text=True)
    assert again.returncode == 0 and "$" not in again.stdout  # finished rounds are not run again
