"""rx200-eval with every policy type, suites, videos and clear errors (small cases; the grid is the CLI's job)."""

import json
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import rx200_learn  # noqa: F401
from rx200_learn.envs.registration import env_id
from rx200_learn.envs.rollout import run_policy
from rx200_learn.errors import ConfigError
from rx200_learn.eval.run import EvalConfig, load_suite, suite_cells
from rx200_learn.policies.baselines import HoldPolicy, RandomPolicy
from rx200_learn.policies.factory import PolicySpec

ROOT = Path(__file__).resolve().parents[2]


def eval_cli(*args, check=True):
    return subprocess.run([sys.executable, "-m", "rx200_learn.scripts.rx200_eval",
                           *args], capture_output=True, text=True,
                          cwd=ROOT, check=check)


def test_hold_never_moves_and_fails_at_the_time_limit():
    env = gym.make(env_id("click_to_grab"), level=1, render_pixels=False, max_episode_seconds=2.0)
    try:
        q0 = []
        r = run_policy(env, HoldPolicy, 4, on_step=lambda obs, a, info: q0.append(obs["agent_pos"]))
    finally:
        env.close()
    assert not r.success and r.reason  # the task says why it failed
    assert r.steps == 60 and r.sim_seconds == pytest.approx(2.0)
    assert np.ptp(np.array(q0)[:, :5], axis=0).max() < 0.02  # the arm stays where it started


def test_random_policy_is_seeded_and_inside_the_bounds():
    low, high = np.array([-1, -1, -1, -1, -1, 0.0]), np.array([1, 1, 1, 1, 1, 1.0])
    p = RandomPolicy(low, high, hold_steps=3)
    obs = {"agent_pos": np.zeros(6, np.float32)}
    p.reset(7)
    a = [p.select_action(obs) for _ in range(9)]
    p.reset(7)
    b = [p.select_action(obs) for _ in range(9)]
    assert np.array_equal(np.array(a), np.array(b))
    assert np.all(np.array(a) >= low - 1e-6) and np.all(np.array(a) <= high + 1e-6)
    assert np.array_equal(a[0], a[2]) and not np.array_equal(a[2], a[3])  # a new target every 3 steps
    with pytest.raises(ValueError):
        RandomPolicy(high, low)


def test_suites_expand_to_cells(tmp_path):
    cfg = EvalConfig(suite=str(ROOT / "configs" / "eval" / "quick.yaml"))
    cells = suite_cells(cfg)
    assert cells == [("click_to_grab", 1), ("click_to_grab", 2), ("pick_and_sort", 1), ("pick_and_stack", 1)]
    assert cfg.episodes == 10 and cfg.seed == 100000
    full = EvalConfig(suite=str(ROOT / "configs" / "eval" / "full.yaml"))
    assert len(suite_cells(full)) == 28  # the seven course tasks x 4 levels
    skill = EvalConfig(suite=str(ROOT / "configs" / "eval" / "skill.yaml"))
    assert len(suite_cells(skill)) == 16 and ("click_to_stack", 2) in suite_cells(skill) and skill.seed == 170000
    bad = tmp_path / "bad.yaml"
    bad.write_text("cells: [{task: click_to_grab, levels: [5]}]\nepisodes: 3\nseed: 0\n")
    with pytest.raises(ConfigError, match="level must be one of"):
        suite_cells(EvalConfig(suite=str(bad)))
    bad.write_text("episodes: 3\n")
    with pytest.raises(ConfigError, match="cells"):
        load_suite(bad)
    with pytest.raises(ConfigError, match="no such file"):
        load_suite(tmp_path / "missing.yaml")


def test_policy_spec_errors_before_any_work(tmp_path):
    with pytest.raises(ConfigError, match="policy.type"):
        PolicySpec(type="telepathy").check()
    with pytest.raises(ConfigError, match="config.json"):
        PolicySpec(type="lerobot", path=str(tmp_path)).check()
    with pytest.raises(ConfigError, match="recorded dataset"):
        PolicySpec(type="replay", path=str(tmp_path)).check()
    ckpt = tmp_path / "ckpt"
    ckpt.mkdir()
    (ckpt / "config.json").write_text(json.dumps({"type": "act", "input_features": {
        "observation.images.overhead": {"type": "VISUAL", "shape": [3, 240, 320]},
        "observation.state": {"type": "STATE", "shape": [6]}}}))
    with pytest.raises(ConfigError, match="no model.safetensors"):  # config without weights: a partial copy
        PolicySpec(type="lerobot", path=str(ckpt)).check()
    (ckpt / "model.safetensors").write_bytes(b"")
    spec = PolicySpec(type="lerobot", path=str(ckpt))
    spec.check()
    assert spec.env_kwargs() == {"obs_width": 320, "obs_height": 240, "obs_crop": True, "env_state": "perceived"}
    assert spec.env_kwargs("truth")["env_state"] == "truth"
    assert spec.label == "lerobot:act:ckpt"  # the checkpoint's folder
    nested = tmp_path / "run" / "checkpoints" / "012000" / "pretrained_model"
    nested.mkdir(parents=True)
    (nested / "config.json").write_text((ckpt / "config.json").read_text())
    (nested / "model.safetensors").write_bytes(b"")
    assert PolicySpec(type="lerobot", path=str(nested)).label == "lerobot:act:012000"  # its step
    assert PolicySpec(type="lerobot", path=str(ckpt), n_action_steps=5).label == f"{spec.label}:k5"
    dp = tmp_path / "dp"
    dp.mkdir()
    (dp / "config.json").write_text(json.dumps({"type": "diffusion", "horizon": 16, "n_obs_steps": 2,
                                                "n_action_steps": 8, "input_features": {}}))
    (dp / "model.safetensors").write_bytes(b"")
    PolicySpec(type="lerobot", path=str(dp), n_action_steps=15).check()
    with pytest.raises(ConfigError, match=r"must be in \[1, 15\]"):  # horizon - n_obs_steps + 1
        PolicySpec(type="lerobot", path=str(dp), n_action_steps=16).check()
    with pytest.raises(ConfigError, match="no temporal ensembling"):
        PolicySpec(type="lerobot", path=str(dp), temporal_ensemble_coeff=0.01).check()
    assert PolicySpec(type="lerobot", path=str(ckpt), temporal_ensemble_coeff=0.01).label == f"{spec.label}:te0.01"
    assert PolicySpec().env_kwargs() == {"render_pixels": False, "env_state": "truth"}  # it reads no env state


def test_eval_cli_baselines_suite_and_videos(tmp_path):
    out = eval_cli("--policy.type=random", "--task=click_to_grab", "--level=1", "--episodes=1", "--seed=3",
                   "--videos=1", f"--output_dir={tmp_path / 'random'}")
    assert "policy: random" in out.stdout
    info = json.loads((tmp_path / "random" / "eval_info.json").read_text())
    assert info["policy"] == "random" and info["overall"]["n_episodes"] == 1
    video = Path(info["per_task"][0]["metrics"]["video_paths"][0])
    assert video.is_file() and video.stat().st_size > 1000
    assert not (tmp_path / "random" / "episodes.partial.jsonl").exists()  # the journal is gone once complete
    bad = eval_cli("--policy.type=lerobot", f"--policy.path={tmp_path}", check=False)
    assert bad.returncode == 2 and "config.json" in bad.stderr
    bad = eval_cli(f"--suite={tmp_path / 'nope.yaml'}", check=False)
    assert bad.returncode == 2 and "no such file" in bad.stderr


def test_merge_combines_disjoint_runs_and_refuses_overlaps(tmp_path):
    """Short runs (--max_episode_seconds=2): merged when the policy and the limit agree, refused otherwise (and
    rx200-compare refuses runs of different limits too)."""
    for name, seed, limit in (("a", 3, 2), ("b", 4, 2), ("c", 5, 3)):
        eval_cli("--policy.type=hold", "--task=click_to_grab", "--episodes=1", f"--seed={seed}",
                 f"--max_episode_seconds={limit}", f"--output_dir={tmp_path / name}")
    episode = json.loads((tmp_path / "a" / "episodes.jsonl").read_text())
    assert episode["steps"] == 60 and episode["sim_seconds"] == pytest.approx(2.0)  # 2 s at 30 Hz, not the task's 60
    out = eval_cli(f"--merge={tmp_path / 'a'},{tmp_path / 'b'}", f"--output_dir={tmp_path / 'ab'}")
    assert "merged from 2 runs" in out.stdout and "/ 2 |" in out.stdout  # the table's limit column
    info = json.loads((tmp_path / "ab" / "eval_info.json").read_text())
    assert info["policy"] == "hold" and info["overall"]["n_episodes"] == 2
    assert info["per_group"]["click_to_grab/level1"]["limit_seconds"] == 2.0
    bad = eval_cli(f"--merge={tmp_path / 'a'},{tmp_path / 'a'}", f"--output_dir={tmp_path / 'aa'}", check=False)
    assert bad.returncode == 2 and "more than one folder" in bad.stderr
    mixed = eval_cli(f"--merge={tmp_path / 'a'},{tmp_path / 'c'}", f"--output_dir={tmp_path / 'ac'}", check=False)
    assert mixed.returncode == 2 and "--max_episode_seconds" in mixed.stderr and not (tmp_path / "ac").exists()
    compared = subprocess.run([sys.executable, "-m", "rx200_learn.scripts.rx200_compare",
                               f"--folders={tmp_path / 'a'},{tmp_path / 'c'}", f"--output_dir={tmp_path / 'cmp'}"],
                              capture_output=True, text=True, cwd=ROOT)
    assert compared.returncode == 2 and "--max_episode_seconds" in compared.stderr, compared.stderr


def test_realism_is_recorded_and_runs_of_both_cameras_are_not_merged_or_compared(tmp_path):
    """--realism=true builds the env with the L515-like camera and says so in eval_info's config; merge and
    rx200-compare refuse a run of the ideal camera beside it."""
    for name, seed, realism in (("ideal", 3, "false"), ("real", 4, "true")):
        eval_cli("--policy.type=hold", "--task=click_to_grab", "--episodes=1", f"--seed={seed}",
                 "--max_episode_seconds=2", f"--realism={realism}", f"--output_dir={tmp_path / name}")
    configs = [json.loads((tmp_path / n / "eval_info.json").read_text())["config"] for n in ("ideal", "real")]
    assert [c["realism"] for c in configs] == [False, True]
    mixed = eval_cli(f"--merge={tmp_path / 'ideal'},{tmp_path / 'real'}", f"--output_dir={tmp_path / 'm'}",
                     check=False)
    assert mixed.returncode == 2 and "--realism=true" in mixed.stderr and not (tmp_path / "m").exists()
    compared = subprocess.run([sys.executable, "-m", "rx200_learn.scripts.rx200_compare",
                               f"--folders={tmp_path / 'ideal'},{tmp_path / 'real'}",
                               f"--output_dir={tmp_path / 'cmp'}"], capture_output=True, text=True, cwd=ROOT)
    assert compared.returncode == 2 and "--realism=true" in compared.stderr, compared.stderr
    assert not (tmp_path / "cmp").exists()


def test_realism_reaches_the_env(monkeypatch):
    from rx200_learn.eval.run import _run_chunk

    made, make = [], gym.make
    monkeypatch.setattr(gym, "make", lambda *a, **kw: made.append(make(*a, **kw)) or made[-1])
    for realism in (False, True):
        got = _run_chunk("click_to_grab", 1, [0], PolicySpec(type="hold"), None, (), "truth", 0.1, realism)
        assert len(got) == 1 and got[0]["steps"] == 3
    assert [e.unwrapped.world.config.realism for e in made] == [False, True]


@pytest.mark.parametrize("sig", ["SIGTERM", "SIGHUP"])
def test_a_stop_signal_ends_rx200_eval_as_ctrl_c_does(tmp_path, sig):
    """A service manager's SIGTERM or a closed terminal's SIGHUP: exit 130, no eval_info.json (no partial result
    presented as one), the finished episodes kept in the journal."""
    import signal
    import time

    out = tmp_path / "eval"
    proc = subprocess.Popen([sys.executable, "-m", "rx200_learn.scripts.rx200_eval", "--policy.type=expert",
                             "--task=click_to_grab", "--level=1", "--episodes=40", "--seed=0", f"--output_dir={out}"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    journal = out / "episodes.partial.jsonl"
    deadline = time.monotonic() + 240
    while not (journal.is_file() and journal.read_text().count("\n") >= 1):
        assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()
        time.sleep(0.2)
    proc.send_signal(getattr(signal, sig))
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "interrupted" in err and "Traceback" not in err
    assert not (out / "eval_info.json").exists()
    episodes = [json.loads(line) for line in journal.read_text().splitlines()]
    assert 1 <= len(episodes) < 40


def test_a_stop_signal_to_rx200_eval_ends_its_workers_mid_chunk(tmp_path):
    """SIGTERM to the parent only (as a service manager sends it) while two workers are each in a chunk of ten
    episodes that run to the 60 s limit (the hold policy), two more chunks queued: the workers are killed and the
    queue dropped, not waited for (minutes); exit 130, no eval_info.json."""
    import contextlib
    import os
    import signal
    import time

    out = tmp_path / "eval"
    proc = subprocess.Popen([sys.executable, "-m", "rx200_learn.scripts.rx200_eval", "--policy.type=hold",
                             "--task=click_to_grab", "--level=1", "--episodes=40", "--workers=2", "--seed=0",
                             f"--output_dir={out}"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    try:
        time.sleep(20)  # the workers started and are in their first chunks
        assert proc.poll() is None, proc.communicate()
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=60)  # the four chunks take ~5 min of two cores
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)  # the workers too, should the test fail
    assert proc.returncode == 130 and "Traceback" not in err, err
    assert not (out / "eval_info.json").exists()
