"""rx200-train and rx200-dagger told to stop by a service manager (SIGTERM) mid-run, end to end on a tiny case: exit
130 as after Ctrl-C, the checkpoints saved so far stay, and no summary or report claims a finished run."""

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def _wait(done, proc: subprocess.Popen, log: Path, timeout: float = 600) -> None:
    end = time.monotonic() + timeout
    while not done():
        assert proc.poll() is None, log.read_text()[-3000:]  # ended before the moment to stop it
        assert time.monotonic() < end, "timed out"
        time.sleep(0.1)


def _start(args: list[str], log: Path) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", *args], cwd=ROOT, stdout=open(log, "w"),
                            stderr=subprocess.STDOUT, text=True)


@pytest.fixture(scope="module")
def stopped_training(tmp_path_factory):
    """Two click_to_grab expert episodes; rx200-train on them for 100000 steps, sent SIGTERM once a checkpoint is
    saved. Returns (exit code, output_dir, log text)."""
    from rx200_learn.data.record import DatasetConfig, RecordConfig, record

    tmp = tmp_path_factory.mktemp("stops")
    data = tmp / "expert"
    record(RecordConfig(task="click_to_grab", level=1, episodes=2, seed=0, obs_width=64, obs_height=36,
                        progress=False, dataset=DatasetConfig(repo_id="local/expert", root=str(data))))
    out, log = tmp / "train", tmp / "train.log"
    proc = _start(["rx200_learn.scripts.rx200_train", f"--dataset.root={data}", "--dataset.repo_id=local/expert",
                   "--preset=act_state_cpu", "--steps=100000", "--batch_size=2", "--save_freq=2", "--log_freq=1",
                   f"--output_dir={out}"], log)
    # LeRobot points checkpoints/last at a checkpoint once all of it is written (train_config.json comes before the
    # processor files: a stop between them left a checkpoint that rx200-dagger could not load)
    saved = out / "checkpoints" / "last" / "pretrained_model" / "policy_postprocessor.json"
    _wait(saved.is_file, proc, log)
    proc.send_signal(signal.SIGTERM)
    rc = proc.wait(timeout=120)
    return rc, out, data, log.read_text()


@pytest.mark.slow
def test_sigterm_ends_rx200_train_as_ctrl_c_with_no_summary(stopped_training):
    rc, out, _, text = stopped_training
    assert rc == 130, text[-3000:]
    assert "rx200-train: interrupted; checkpoints saved so far" in text
    assert not (out / "rx200_train.json").exists()  # the summary of a finished run
    assert "rx200-train: checkpoint" not in text  # nothing presented as the trained checkpoint
    assert (out / "checkpoints" / "000002" / "pretrained_model" / "config.json").is_file()  # saved ones stay


@pytest.mark.slow
def test_sigterm_ends_rx200_dagger_as_ctrl_c_keeping_only_the_finished_rounds(stopped_training, tmp_path):
    """Stopped in round 1 (after round 0's evaluation): dagger.json holds round 0 only, round 1 has no results."""
    _, train, data, _ = stopped_training
    ckpt = train / "checkpoints" / "000002" / "pretrained_model"
    out, log = tmp_path / "dagger", tmp_path / "dagger.log"
    proc = _start(["rx200_learn.scripts.rx200_dagger", f"--policy.path={ckpt}", f"--dataset.root={data}",
                   "--task=click_to_grab", "--level=1", "--rounds=1", "--episodes=1", "--seed=300",
                   "--prefix_steps=[20,20]", "--train_steps=100000", "--eval_episodes=1", "--eval_seed=900",
                   "--eval_max_episode_seconds=5", f"--output_dir={out}"], log)
    _wait(lambda: "rx200-dagger: round 0:" in log.read_text(), proc, log)
    trainer = f"rx200-train: {sys.executable} -m"  # round 1's takeovers are recorded, its fine-tune runs
    _wait(lambda: trainer in log.read_text().split("rx200-dagger: round 0:")[1], proc, log)
    proc.send_signal(signal.SIGTERM)
    rc = proc.wait(timeout=120)
    text = log.read_text()
    assert rc == 130, text[-3000:]
    assert "rx200-dagger: interrupted; finished rounds are kept" in text
    report = json.loads((out / "dagger.json").read_text())
    assert [r["round"] for r in report["rounds"]] == [0]
    assert not (out / "round1" / "eval" / "eval_info.json").exists()
    assert not (out / "round1" / "train" / "rx200_train.json").exists()
    assert "rx200-train: interrupted" in text  # the fine-tune was stopped as by Ctrl-C, and said so
    assert "| round | dataset episodes |" not in text  # no final table of the rounds
