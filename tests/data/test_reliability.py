"""Interruptions (Ctrl-C, kill -9), --resume with workers (shards merged), and stock lerobot-train on the result."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from data_helpers import SMALL, load, small_config, table

from rx200_learn.data.record import record
from rx200_learn.data.sources import PolicySourceConfig
from rx200_learn.data.store import read_records
from rx200_learn.schema import ACTION_KEY, STATE_KEY

pytestmark = pytest.mark.slow


def _env() -> dict:
    return {**os.environ, "MUJOCO_GL": "egl", "HF_HUB_OFFLINE": "1", "SVT_LOG": "1"}


def _default_sigint() -> None:
    """In the child: Ctrl-C as in a terminal, also when pytest itself runs in the background (``cmd &`` starts it
    with SIGINT ignored, which children inherit)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _record_until(root: Path, episodes: int, committed: int, sig: int, resume: bool) -> int:
    """Run rx200-record in a subprocess and send ``sig`` once ``committed`` episodes are in the dataset."""
    args = [f"--{k}={v}" for k, v in SMALL.items() if k != "progress"]
    cmd = [sys.executable, "-m", "rx200_learn.scripts.rx200_record", *args, f"--episodes={episodes}", "--seed=0",
           f"--dataset.root={root}", "--dataset.repo_id=local/test", "--progress=false", f"--resume={resume}"]
    p = subprocess.Popen(cmd, env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                         preexec_fn=_default_sigint)
    deadline = time.monotonic() + 240
    while len(read_records(root)) < committed:
        assert p.poll() is None, p.stderr.read().decode()[-2000:]
        assert time.monotonic() < deadline, "no episode committed in time"
        time.sleep(0.05)
    p.send_signal(sig)
    return p.wait(timeout=60)


@pytest.fixture(scope="module")
def resumed(tmp_path_factory):
    """Ctrl-C after episode 1, kill -9 after episode 2, then --resume with 2 workers: 3 episodes (seeds 0..2)."""
    root = tmp_path_factory.mktemp("rel") / "ds"
    rc = _record_until(root, 3, 1, signal.SIGINT, resume=False)
    n_int = load(root).num_episodes
    rc9 = _record_until(root, 3, 2, signal.SIGKILL, resume=True)
    n_kill = load(root).num_episodes
    summary = record(small_config(root, episodes=3, resume=True, workers=2))
    return root, {"rc_int": rc, "after_int": n_int, "rc_kill": rc9, "after_kill": n_kill, "summary": summary}


def test_interrupted_recordings_load_and_resume_completes_in_seed_order(resumed, recorded):
    root, r = resumed
    assert r["rc_int"] == 130 and 1 <= r["after_int"] < 3  # Ctrl-C: exit 130, every finished episode loads
    assert r["rc_kill"] == -signal.SIGKILL and r["after_int"] < r["after_kill"] <= 3
    ds = load(root)
    assert ds.num_episodes == 3 and len(ds) == int(ds.meta.total_frames)
    assert [x["seed"] for x in read_records(root)] == [0, 1, 2]
    assert [x["episode_index"] for x in read_records(root)] == [0, 1, 2]
    assert not Path(f"{root}.rx200-work").exists()
    # the same episodes as an uninterrupted recording (seeds 0 and 1)
    a, b = table(recorded[0]), table(root)
    for ep in (0, 1):
        for k in (ACTION_KEY, STATE_KEY):
            np.testing.assert_array_equal(np.stack(a[a.episode_index == ep][k]), np.stack(b[b.episode_index == ep][k]))
    assert ds[len(ds) - 1]["episode_index"] == 2


@pytest.fixture(scope="module")
def trained(resumed, tmp_path_factory):
    """Stock lerobot-train (ACT, 2 steps, offline) on the interrupted, resumed and merged dataset."""
    root, _ = resumed
    out = tmp_path_factory.mktemp("train") / "out"
    cmd = [str(Path(sys.executable).with_name("lerobot-train")), "--dataset.repo_id=local/test",
           f"--dataset.root={root}", "--policy.type=act", "--policy.device=cpu", "--policy.push_to_hub=false",
           "--policy.pretrained_backbone_weights=null", "--policy.chunk_size=10", "--policy.n_action_steps=10",
           "--steps=2", "--batch_size=2", "--num_workers=0", "--save_freq=2", f"--output_dir={out}",
           "--dataset.video_backend=pyav", "--trackio.enable=false"]
    p = subprocess.run(cmd, env={**_env(), "HF_HOME": str(out.parent / "hf")}, capture_output=True, text=True,
                       timeout=600)
    assert p.returncode == 0, p.stderr[-3000:]
    return out / "checkpoints" / "last" / "pretrained_model"


def test_lerobot_train_act_on_a_resumed_merged_dataset(trained):
    assert (trained / "config.json").is_file() and (trained / "model.safetensors").is_file()


def test_policy_source_records_a_checkpoint(trained, tmp_path):
    s = record(small_config(tmp_path / "pol", episodes=1, episode_seconds=0.5, keep_failures=True,
                            source=PolicySourceConfig(path=str(trained))))
    assert s["attempted"] == 1 and s["records"][0]["source"].startswith("policy:")
    ds = load(tmp_path / "pol-failures", "local/test-failures") if s["to_failures"] else load(tmp_path / "pol")
    assert len(ds) == 15 and ds.meta.features[ACTION_KEY]["names"][0] == "waist.pos"
