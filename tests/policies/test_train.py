"""rx200-train (flags, presets, errors) and the train -> evaluate round trip: a checkpoint trained here gives the
same result in rx200-eval and in stock lerobot-eval on the same seeds."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from rx200_learn.errors import ConfigError
from rx200_learn.training.train import build_command, load_preset

ROOT = Path(__file__).resolve().parents[2]


def fake_dataset(tmp_path):
    root = tmp_path / "ds"
    (root / "meta").mkdir(parents=True)
    (root / "meta" / "info.json").write_text("{}")
    return root


def test_presets_defaults_and_command_line_precedence(tmp_path):
    root = fake_dataset(tmp_path)
    cmd, flags = build_command([f"--dataset.root={root}", "--policy.type=act", "--steps=7",
                                f"--output_dir={tmp_path / 'out'}", "--policy.dim_model=64"])
    assert cmd[1:3] == ["-m", "lerobot.scripts.lerobot_train"]
    assert flags["steps"] == "7" and flags["policy.dim_model"] == "64"  # the command line wins over the preset
    assert flags["policy.pretrained_backbone_weights"] == "null" and flags["policy.push_to_hub"] == "false"
    assert flags["policy.device"] in ("cpu", "cuda") and flags["dataset.repo_id"] == "local/ds"
    assert flags["batch_size"] == load_preset(f"act_{flags['policy.device'].replace('cuda', 'gpu')}")["batch_size"]
    cmd, _ = build_command([f"--dataset.root={root}", "--preset=diffusion_cpu", f"--output_dir={tmp_path / 'o'}",
                            "--num_processes=4"])
    assert "accelerate.commands.launch" in cmd and "--num_processes=4" in cmd
    assert "--policy.down_dims=[256,512,1024]" in cmd


@pytest.mark.parametrize("args, match", [
    (["--policy.type=act", "--output_dir=x"], "not a LeRobot dataset"),
    (["--output_dir=x"], "which policy"),
    (["--policy.type=act"], "--output_dir"),
    (["--preset=warp_drive"], "no such preset"),
    (["policy.type=act"], "--key=value"),
])
def test_bad_arguments_fail_before_training(tmp_path, args, match):
    root = fake_dataset(tmp_path)
    with pytest.raises(ConfigError, match=match):
        build_command([f"--dataset.root={root}" if "not a LeRobot" not in match else "--dataset.root=/nope", *args])


def test_existing_output_dir_needs_resume(tmp_path):
    root = fake_dataset(tmp_path)
    (tmp_path / "out").mkdir()
    with pytest.raises(ConfigError, match="exists"):
        build_command([f"--dataset.root={root}", "--policy.type=act", f"--output_dir={tmp_path / 'out'}"])
    r = subprocess.run([sys.executable, "-m", "rx200_learn.scripts.rx200_train",
                        f"--dataset.root={root}", "--policy.type=act",
                        f"--output_dir={tmp_path / 'new'}", "--print_command=true"], capture_output=True, text=True)
    assert r.returncode == 0 and "lerobot.scripts.lerobot_train" in r.stdout and not (tmp_path / "new").exists()


@pytest.fixture(scope="module")
def two_episodes(tmp_path_factory):
    """Two click_to_grab expert episodes at 64x36, recorded once for this module."""
    from rx200_learn.data.record import DatasetConfig, RecordConfig, record

    root = tmp_path_factory.mktemp("rt") / "ds"
    record(RecordConfig(task="click_to_grab", level=1, episodes=2, seed=0, obs_width=64, obs_height=36,
                        progress=False, dataset=DatasetConfig(repo_id="local/rt", root=str(root))))
    return root


@pytest.fixture(scope="module")
def two_episodes_truth(tmp_path_factory):
    """The same two episodes with the simulator's truth as environment_state (the ablation's layout)."""
    from rx200_learn.data.record import DatasetConfig, RecordConfig, record

    root = tmp_path_factory.mktemp("rt_truth") / "ds"
    record(RecordConfig(task="click_to_grab", level=1, episodes=2, seed=0, obs_width=64, obs_height=36,
                        progress=False, env_state="truth", dataset=DatasetConfig(repo_id="local/rt", root=str(root))))
    return root


@pytest.mark.slow
def test_train_then_evaluate_in_rx200_eval_and_stock_lerobot_eval(tmp_path, two_episodes):
    root = two_episodes
    out = tmp_path / "train"
    subprocess.run([sys.executable, "-m", "rx200_learn.scripts.rx200_train", "--dataset.repo_id=local/rt",
                    f"--dataset.root={root}", "--preset=act_cpu", "--steps=2", "--batch_size=2", "--save_freq=2",
                    "--log_freq=1", f"--output_dir={out}"], check=True, cwd=ROOT, capture_output=True)
    ckpt = out / "checkpoints" / "last" / "pretrained_model"
    assert (ckpt / "config.json").is_file()
    summary = json.loads((out / "rx200_train.json").read_text())
    assert summary["wall_s"] > 0 and summary["dataset_episodes"] == 2 and summary["flags"]["steps"] == "2"
    ours = tmp_path / "ours"
    subprocess.run([sys.executable, "-m", "rx200_learn.scripts.rx200_eval",
                    "--policy.type=lerobot", f"--policy.path={ckpt}",
                    "--task=click_to_grab", "--level=1", "--episodes=2", "--seed=500", "--max_episode_seconds=5",
                    f"--output_dir={ours}"],
                   check=True, cwd=ROOT, capture_output=True)
    stock = tmp_path / "stock"
    subprocess.run([str(Path(sys.executable).with_name("lerobot-eval")), f"--policy.path={ckpt}",
                    "--env.type=rx200", "--env.discover_packages_path=rx200_learn.envs", "--env.task=click_to_grab",
                    "--env.level=1", "--env.obs_width=64", "--env.obs_height=36", "--env.max_episode_seconds=5",
                    "--eval.n_episodes=2",
                    "--eval.batch_size=1", "--seed=500", "--policy.device=cpu", f"--output_dir={stock}"],
                   check=True, cwd=ROOT, capture_output=True)
    a = json.loads((ours / "eval_info.json").read_text())
    b = json.loads((stock / "eval_info.json").read_text())
    assert a["per_task"][0]["metrics"]["successes"] == b["per_task"][0]["metrics"]["successes"]
    assert a["per_task"][0]["metrics"]["sum_rewards"] == pytest.approx(b["per_task"][0]["metrics"]["sum_rewards"],
                                                                        abs=1e-4)
    _shorter_chunks_are_executed(ckpt)


def _shorter_chunks_are_executed(ckpt: Path) -> None:
    """--policy.n_action_steps: the adapter predicts a new chunk every k steps instead of the checkpoint's;
    --policy.temporal_ensemble_coeff: a chunk every step."""
    import gymnasium as gym
    import numpy as np

    from rx200_learn.envs.registration import env_id
    from rx200_learn.policies.factory import PolicySpec
    from rx200_learn.policies.lerobot_policy import LeRobotPolicy

    trained = json.loads((ckpt / "config.json").read_text())["n_action_steps"]
    env = gym.make(env_id("click_to_grab"), level=1, obs_width=64, obs_height=36)
    obs, _ = env.reset(seed=3)
    for k in (1, 3):
        pol = LeRobotPolicy(ckpt, n_action_steps=k)
        pol.reset(3)
        calls = []
        model = pol.policy.predict_action_chunk
        pol.policy.predict_action_chunk = lambda batch, m=model, c=calls: c.append(1) or m(batch)
        for _ in range(6):
            pol.select_action(obs)
        assert len(calls) == 6 // k and pol.policy.config.n_action_steps == k != trained
    pol = LeRobotPolicy(ckpt, temporal_ensemble_coeff=0.01)  # a chunk every step, averaged over the overlaps
    pol.reset(3)
    calls = []
    model = pol.policy.predict_action_chunk
    pol.policy.predict_action_chunk = lambda batch, m=model, c=calls: c.append(1) or m(batch)
    first = [pol.select_action(obs) for _ in range(4)]
    assert len(calls) == 4 and pol.policy.config.n_action_steps == 1
    pol.reset(3)
    np.testing.assert_allclose(pol.select_action(obs), first[0], atol=1e-6)  # reset clears the ensemble
    PolicySpec(type="lerobot", path=str(ckpt), temporal_ensemble_coeff=0.01).check()
    with pytest.raises(ConfigError, match="predicts every step"):
        PolicySpec(type="lerobot", path=str(ckpt), temporal_ensemble_coeff=0.01, n_action_steps=5).check()
    with pytest.raises(ConfigError, match="for --policy.type=lerobot"):
        PolicySpec(type="expert", temporal_ensemble_coeff=0.01).check()
    env.close()
    PolicySpec(type="lerobot", path=str(ckpt), n_action_steps=1).check()
    with pytest.raises(ConfigError, match="must be in"):
        PolicySpec(type="lerobot", path=str(ckpt), n_action_steps=10_000).check()
    with pytest.raises(ConfigError, match="for --policy.type=lerobot"):
        PolicySpec(type="hold", n_action_steps=2).check()


def _act_alike(a, env_a, b, env_b, steps: int, seed: int = 7) -> dict:
    """Roll policies ``a`` in ``env_a`` and ``b`` in ``env_b`` side by side from one seed, checking that they act
    the same every step; ``env_a``'s last observation."""
    import numpy as np

    oa, _ = env_a.reset(seed=seed)
    ob, _ = env_b.reset(seed=seed)
    a.reset(seed)
    b.reset(seed)
    for _ in range(steps):
        xa, xb = a.select_action(oa), b.select_action(ob)
        np.testing.assert_allclose(xa, xb, atol=1e-6)
        oa, *_ = env_a.step(xa)
        ob, *_ = env_b.step(xb)
    return oa


def _train_two_steps(root, inputs: str, out: Path) -> Path:
    """A 2-step state ACT on ``root`` with ``--inputs=inputs``: its pretrained_model folder."""
    subprocess.run([sys.executable, "-m", "rx200_learn.scripts.rx200_train", f"--dataset.root={root}",
                    "--preset=act_state_cpu", f"--inputs={inputs}", "--steps=2", "--batch_size=2", "--save_freq=2",
                    "--log_freq=1", f"--output_dir={out}"], check=True, cwd=ROOT, capture_output=True)
    return out / "checkpoints" / "last" / "pretrained_model"


@pytest.mark.slow
@pytest.mark.parametrize("near", [False, True])
def test_tool_inputs_train_and_act_the_same_from_either_env(tmp_path, two_episodes_truth, near):
    """--inputs=...,tool(,near): the checkpoint reads environment_state with the tool features (and their
    near-field group); the adapter appends them to a plain env's observation exactly as an env made with
    tool_state=True (near_field=True) does."""
    import gymnasium as gym

    from rx200_learn.envs.registration import env_id
    from rx200_learn.envs.tool_state import tool_state_size
    from rx200_learn.policies.lerobot_policy import LeRobotPolicy

    ckpt = _train_two_steps(two_episodes_truth, f"state,environment_state,tool{',near' if near else ''}",
                            tmp_path / "train")
    feats = json.loads((ckpt / "config.json").read_text())["input_features"]
    plain = gym.make(env_id("click_to_grab"), level=1, render_pixels=False, env_state="truth")
    tool = gym.make(env_id("click_to_grab"), level=1, render_pixels=False, env_state="truth", tool_state=True,
                    near_field=near)
    try:
        n = plain.unwrapped.state_size
        extra = tool_state_size(plain.unwrapped.max_blocks, plain.unwrapped.goal_size, near)
        assert feats["observation.environment_state"]["shape"] == [n + extra]
        oa = _act_alike(LeRobotPolicy(ckpt), plain, LeRobotPolicy(ckpt), tool, steps=12)
        wrong = {**oa, "environment_state": oa["environment_state"][:-1]}
        with pytest.raises(ConfigError, match="expects environment_state of"):
            LeRobotPolicy(ckpt).select_action(wrong)
        perceived = gym.make(env_id("click_to_grab"), level=1, render_pixels=False)  # the default env
        op, _ = perceived.reset(seed=7)
        perceived.close()
        with pytest.raises(ConfigError, match="trained on another layout: on the simulator's truth.*--env_state=truth"):
            LeRobotPolicy(ckpt, env_state="perceived").select_action(op)
    finally:
        plain.close()
        tool.close()


@pytest.mark.slow
@pytest.mark.parametrize("group", ["grasp", "near"])
def test_appended_groups_on_a_perceived_recording_act_the_same_from_either_env(tmp_path, two_episodes, group):
    """--inputs=...,grasp and --inputs=...,tool,near on a perceived recording (which holds the tool features; the
    view recomputes them with their near-field group after them): the adapter appends the grasp poses, or only the
    near-field group, to the default env's observation exactly as an env made with grasp_state=True or
    near_field=True gives them (the envs stock lerobot-eval makes with --env.grasp_state=true /
    --env.near_field=true), and refuses a layout that fits neither."""
    import gymnasium as gym

    from rx200_learn.envs.grasp_state import grasp_state_size
    from rx200_learn.envs.registration import env_id
    from rx200_learn.envs.tool_state import tool_state_size
    from rx200_learn.policies.lerobot_policy import LeRobotPolicy

    inputs, option = {"grasp": ("grasp", "grasp_state"), "near": ("tool,near", "near_field")}[group]
    ckpt = _train_two_steps(two_episodes, f"state,environment_state,{inputs}", tmp_path / "train")
    feats = json.loads((ckpt / "config.json").read_text())["input_features"]
    plain = gym.make(env_id("click_to_grab"), level=1, render_pixels=False)
    wide = gym.make(env_id("click_to_grab"), level=1, render_pixels=False, **{option: True})
    try:
        u = plain.unwrapped
        extra = (grasp_state_size(u.max_blocks, u.goal_size) if group == "grasp" else
                 tool_state_size(u.max_blocks, u.goal_size, True) - tool_state_size(u.max_blocks, u.goal_size))
        assert feats["observation.environment_state"]["shape"] == [u.state_size + extra]
        assert wide.unwrapped.state_size == u.state_size + extra
        oa = _act_alike(LeRobotPolicy(ckpt, env_state="perceived", goal_size=u.goal_size), plain,
                        LeRobotPolicy(ckpt, env_state="perceived", goal_size=u.goal_size), wide, steps=8)
        short = {**oa, "environment_state": oa["environment_state"][:-1]}
        with pytest.raises(ConfigError, match="trained on another layout"):
            LeRobotPolicy(ckpt, env_state="perceived", goal_size=u.goal_size).select_action(short)
        with pytest.raises(ConfigError, match="or the grasp-pose features"):
            LeRobotPolicy(ckpt, goal_size=u.goal_size).select_action(short)
    finally:
        plain.close()
        wide.close()


def test_cosine_lr_replaces_the_constant_preset_and_decays_to_one_percent(tmp_path):
    import torch
    from lerobot.optim.schedulers import CosineDecayWithWarmupSchedulerConfig

    root = ROOT / "datasets" / "rx200_sample"
    out = f"--output_dir={tmp_path / 'out'}"
    _cmd, flags = build_command([f"--dataset.root={root}", "--policy.type=act", out, "--print_command=true",
                                 "--steps=5000", "--cosine_lr=2e-4"])
    assert flags["use_policy_training_preset"] == "false" and flags["optimizer.type"] == "adamw"
    assert "cosine_lr" not in flags and flags["scheduler.num_decay_steps"] == "5000"
    sched = CosineDecayWithWarmupSchedulerConfig(
        num_warmup_steps=int(flags["scheduler.num_warmup_steps"]), num_decay_steps=5000,
        peak_lr=float(flags["scheduler.peak_lr"]), decay_lr=float(flags["scheduler.decay_lr"]))
    opt = torch.optim.AdamW([torch.zeros(1, requires_grad=True)], lr=float(flags["optimizer.lr"]))
    lr = sched.build(opt, 5000)
    rates = []
    for _ in range(5000):
        rates.append(opt.param_groups[0]["lr"])
        opt.step()
        lr.step()
    assert rates[0] < 2e-5 and max(rates) == pytest.approx(2e-4, rel=1e-2) and rates[-1] < 3e-6
    assert all(a >= b for a, b in zip(rates[300:], rates[301:], strict=False))  # decays after the warm-up
    for bad in ("--cosine_lr=0", "--cosine_lr=fast"):
        with pytest.raises(ConfigError, match="cosine_lr"):
            build_command([f"--dataset.root={root}", "--policy.type=act", out, "--steps=10", bad])


def test_tool_inputs_widen_environment_state_and_are_checked(tmp_path):
    from rx200_learn.envs.tool_state import tool_state_size

    root = tmp_path / "ds"
    (root / "meta").mkdir(parents=True)
    names = [f"block{i}.{f}" for i in range(16) for f in ("x", "y", "z", "yaw", "present")] + ["goal0", "goal1"]
    info = {"features": {"observation.state": {"dtype": "float32", "shape": [6], "names": None},
                         "observation.environment_state": {"dtype": "float32", "shape": [82], "names": names},
                         "observation.images.overhead": {"dtype": "video", "shape": [36, 64, 3],
                                                         "names": ["height", "width", "channels"]},
                         "action": {"dtype": "float32", "shape": [6], "names": None}}}
    (root / "meta" / "info.json").write_text(json.dumps(info))
    out = f"--output_dir={tmp_path / 'out'}"
    _cmd, flags = build_command([f"--dataset.root={root}", "--policy.type=act", out, "--print_command=true",
                                 "--inputs=state,environment_state,tool"])
    feats = json.loads(flags["policy.input_features"])
    assert feats["observation.environment_state"]["shape"] == [82 + tool_state_size(16, 2)]
    assert feats["observation.state"]["shape"] == [6] and len(feats) == 2
    _cmd, flags = build_command([f"--dataset.root={root}", "--policy.type=act", out, "--print_command=true",
                                 "--inputs=state,environment_state,tool,near"])
    feats = json.loads(flags["policy.input_features"])
    assert feats["observation.environment_state"]["shape"] == [82 + tool_state_size(16, 2, near_field=True)]
    with pytest.raises(ConfigError, match="add 'tool'"):
        build_command([f"--dataset.root={root}", "--policy.type=act", out, "--inputs=state,environment_state,near"])
    from rx200_learn.envs.grasp_state import grasp_state_size

    for inputs, size in (("grasp", 82 + grasp_state_size(16, 2)),
                         ("tool,grasp", 82 + tool_state_size(16, 2) + grasp_state_size(16, 2))):
        _cmd, flags = build_command([f"--dataset.root={root}", "--policy.type=act", out, "--print_command=true",
                                     f"--inputs=state,environment_state,{inputs}"])
        assert json.loads(flags["policy.input_features"])["observation.environment_state"]["shape"] == [size]
    with pytest.raises(ConfigError, match="'grasp' is appended to environment_state"):
        build_command([f"--dataset.root={root}", "--policy.type=act", out, "--inputs=state,grasp"])
    with pytest.raises(ConfigError, match="'grasp' is available for policies without images"):
        build_command([f"--dataset.root={root}", "--policy.type=act", out, "--inputs=environment_state,images,grasp"])
    with pytest.raises(ConfigError, match="add environment_state"):
        build_command([f"--dataset.root={root}", "--policy.type=act", out, "--inputs=state,tool"])
    with pytest.raises(ConfigError, match="without images"):
        build_command([f"--dataset.root={root}", "--policy.type=act", out, "--inputs=images,environment_state,tool"])


def test_inputs_choose_what_the_policy_sees(tmp_path):
    from rx200_learn.training.views import lowdim_view

    sample = lowdim_view(ROOT / "datasets" / "rx200_sample", tmp_path / "sample")  # a copy to add a feature to
    info = json.loads((sample / "meta" / "info.json").read_text())
    info["features"]["observation.environment_state"] = {"dtype": "float32", "shape": [84], "names": None}
    info["features"]["observation.images.overhead"] = {"dtype": "video", "shape": [36, 64, 3],
                                                       "names": ["height", "width", "channels"]}
    (sample / "meta" / "info.json").write_text(json.dumps(info))
    out = tmp_path / "out"
    _cmd, flags = build_command([f"--dataset.root={sample}", "--preset=act_state_cpu", f"--output_dir={out}",
                                 "--print_command=true"])
    feats = json.loads(flags["policy.input_features"])
    assert sorted(feats) == ["observation.environment_state", "observation.state"]
    assert feats["observation.state"] == {"type": "STATE", "shape": [6]}
    cmd, flags = build_command([f"--dataset.root={sample}", "--policy.type=act", "--inputs=images,state",
                                f"--output_dir={out}"])
    feats = json.loads(flags["policy.input_features"])
    assert feats["observation.images.overhead"]["type"] == "VISUAL" and len(feats) == 2
    assert flags["dataset.root"] == str(sample)  # a policy with images reads the dataset itself
    assert cmd[1:3] == ["-m", "lerobot.scripts.lerobot_train"]
    cmd, _ = build_command([f"--dataset.root={sample}", "--policy.type=act", "--inputs=state",
                            f"--output_dir={out}", "--print_command=true"])
    assert cmd[1:3] == ["-m", "rx200_learn.training.memory"]  # the printed command is the one that would run
    cmd, flags = build_command([f"--dataset.root={sample}", "--policy.type=act", "--inputs=state",
                                f"--output_dir={out}"])
    assert cmd[1:3] == ["-m", "rx200_learn.training.memory"]  # no images: lerobot-train with the frames in memory
    view = Path(flags["dataset.root"])
    assert view == Path(f"{out}.lowdim_dataset") and (view / "meta" / "info.json").is_file()
    assert "observation.images.overhead" not in json.loads((view / "meta" / "info.json").read_text())["features"]
    # frames in memory: no loader workers unless asked for (no preset here, so lerobot-train's default would be 4)
    _, flags = build_command([f"--dataset.root={sample}", "--policy.type=vqbet", "--inputs=state",
                              f"--output_dir={out}_w"])
    assert flags["num_workers"] == "0"
    _, flags = build_command([f"--dataset.root={sample}", "--policy.type=vqbet", "--inputs=state", "--num_workers=2",
                              f"--output_dir={out}_w2"])
    assert flags["num_workers"] == "2"
    _, flags = build_command([f"--dataset.root={sample}", "--policy.type=vqbet", "--inputs=images,state",
                              f"--output_dir={out}_wi"])
    assert "num_workers" not in flags  # video decoding: lerobot-train's own default
    with pytest.raises(ConfigError, match="matches no observation"):
        build_command([f"--dataset.root={sample}", "--policy.type=act", "--inputs=state,lidar",
                       f"--output_dir={out}"])


def test_env_state_truth_trains_on_the_truth_a_perceived_recording_keeps(tmp_path):
    """--env_state=truth: the input shapes of the truth layout; refused without the truth or with images; a
    truth-state recording trains as it is."""
    from rx200_learn.envs.state_layout import environment_state_names
    from rx200_learn.schema import TRUTH_KEY
    from rx200_learn.training.views import lowdim_view

    perceived = lowdim_view(ROOT / "datasets" / "rx200_sample", tmp_path / "p")  # a copy to add features to
    info = json.loads((perceived / "meta" / "info.json").read_text())
    p_names = environment_state_names(16, 4, "perceived", tool_state=True)
    t_names = environment_state_names(16, 4, "truth")
    info["features"]["observation.environment_state"] = {"dtype": "float32", "shape": [len(p_names)],
                                                         "names": p_names}
    info["features"][TRUTH_KEY] = {"dtype": "float32", "shape": [len(t_names)], "names": t_names}
    (perceived / "meta" / "info.json").write_text(json.dumps(info))
    out = str(tmp_path / "out")
    common = [f"--dataset.root={perceived}", "--preset=act_state_cpu", f"--output_dir={out}", "--print_command=true"]
    _, flags = build_command([*common, "--inputs=state,environment_state"])
    assert json.loads(flags["policy.input_features"])["observation.environment_state"]["shape"] == [187]
    _, flags = build_command([*common, "--inputs=state,environment_state,tool", "--env_state=truth"])
    assert json.loads(flags["policy.input_features"])["observation.environment_state"]["shape"] == [84 + 55]
    with pytest.raises(ConfigError, match="--env_state must be perceived"):
        build_command([*common, "--inputs=state,environment_state", "--env_state=oracle"])
    with pytest.raises(ConfigError, match="name the inputs"):
        build_command([f"--dataset.root={perceived}", "--policy.type=act", f"--output_dir={out}", "--env_state=truth"])
    truth_only = lowdim_view(ROOT / "datasets" / "rx200_sample", tmp_path / "t")
    info = json.loads((truth_only / "meta" / "info.json").read_text())
    info["features"]["observation.environment_state"] = {"dtype": "float32", "shape": [84], "names": t_names}
    (truth_only / "meta" / "info.json").write_text(json.dumps(info))
    _, flags = build_command([f"--dataset.root={truth_only}", "--preset=act_state_cpu", f"--output_dir={out}",
                              "--print_command=true", "--inputs=state,environment_state", "--env_state=truth"])
    assert json.loads(flags["policy.input_features"])["observation.environment_state"]["shape"] == [84]
    with pytest.raises(ConfigError, match="needs truth.environment_state"):
        build_command([f"--dataset.root={ROOT / 'datasets' / 'rx200_sample'}", "--preset=act_state_cpu",
                       f"--output_dir={out}", "--print_command=true", "--inputs=state", "--env_state=truth"])


def test_resume_goes_on_with_the_saved_runs_own_settings(tmp_path):
    """`--resume=true --config_path=...` (what an interrupted run prints) needs no other flag: the dataset, the
    training view and the output folder come from the run's train_config.json."""
    import json

    root = fake_dataset(tmp_path)
    view = tmp_path / "out.lowdim_dataset"
    view.mkdir()
    (view / "meta").mkdir()
    (view / "meta" / "info.json").write_text((root / "meta" / "info.json").read_text())
    out = tmp_path / "out"
    (out / "checkpoints" / "000002" / "pretrained_model").mkdir(parents=True)
    (out / "checkpoints" / "last").symlink_to("000002")
    config = out / "checkpoints" / "last" / "pretrained_model" / "train_config.json"
    config.write_text(json.dumps({"dataset": {"root": str(view)}, "output_dir": str(out)}))
    cmd, flags = build_command(["--resume=true", f"--config_path={config}"])
    assert cmd[1:] == ["-m", "rx200_learn.training.memory", f"--config_path={config}", "--resume=true"]
    assert flags["output_dir"] == str(out) and flags["dataset.root"] == str(view)
    with pytest.raises(ConfigError, match="drop --steps"):
        build_command(["--resume=true", f"--config_path={config}", "--steps=5"])
    with pytest.raises(ConfigError, match="not a lerobot-train checkpoint"):
        build_command(["--resume=true", f"--config_path={tmp_path / 'nope.json'}"])
    config.write_text(json.dumps({"dataset": {"root": str(tmp_path / "gone")}, "output_dir": str(out)}))
    with pytest.raises(ConfigError, match="dataset .* is gone"):
        build_command(["--resume=true", f"--config_path={config}"])


@pytest.mark.slow
def test_env_state_norm_trains_a_policy_that_normalises_the_object_state(tmp_path, two_episodes):
    """--env_state_norm=mean_std: the policy's mapping gains ENV mean/std; the view's std is floored (an empty slot
    is constant: it passes through unscaled instead of being divided by ~0), and the trained checkpoint carries
    both; refused for a checkpoint and for bad values. Without the flag LeRobot's default (ENV unnormalised)."""
    import numpy as np
    from safetensors.numpy import load_file

    from rx200_learn.training.views import ENV_STD_FLOOR

    raw = np.asarray(json.loads((two_episodes / "meta" / "stats.json").read_text())
                     ["observation.environment_state"]["std"])
    assert raw.min() < ENV_STD_FLOOR < raw.max()  # empty slots and moving cubes: the floor matters
    out = tmp_path / "out"
    common = [f"--dataset.root={two_episodes}", "--preset=act_state_cpu", "--inputs=state,environment_state"]
    _, flags = build_command([*common, f"--output_dir={out}", "--print_command=true"])
    assert "policy.normalization_mapping" not in flags
    for bad, match in (("--env_state_norm=zscore", "--env_state_norm must be one of"),
                       (f"--policy.path={ROOT / 'models' / 'click_to_grab_act'}", "keeps the normalisation"),
                       ("--inputs=state,environment_state,images", "for policies without images")):
        with pytest.raises(ConfigError, match=match):
            build_command([*common, f"--output_dir={out}", "--env_state_norm=mean_std", bad])
    subprocess.run([sys.executable, "-m", "rx200_learn.scripts.rx200_train", *common, "--env_state_norm=mean_std",
                    "--steps=2", "--batch_size=2", "--save_freq=2", "--log_freq=1", f"--output_dir={out}"],
                   check=True, cwd=ROOT, capture_output=True)
    ckpt = out / "checkpoints" / "last" / "pretrained_model"
    assert json.loads((ckpt / "config.json").read_text())["normalization_mapping"]["ENV"] == "MEAN_STD"
    stats = load_file(next(ckpt.glob("policy_preprocessor_step_*_normalizer_processor.safetensors")))
    np.testing.assert_allclose(stats["observation.environment_state.std"], np.maximum(raw, ENV_STD_FLOOR),
                               rtol=1e-5)


def _view_actions_expected(space: str, source: Path):
    """The actions a tool-space or goal-relative training view should hold, computed from the source dataset."""
    import numpy as np
    import pyarrow.parquet as pq

    from rx200_learn.envs.tool_action import goal_from_joint_actions, pick_phase, tool_from_joint_actions
    from rx200_learn.training.views import view_goal_start

    tables = [pq.read_table(f) for f in sorted((source / "data").rglob("*.parquet"))]
    joints = np.concatenate([np.asarray(t.column("action").to_pylist()) for t in tables])
    if space == "tool":
        return tool_from_joint_actions(joints)
    start = view_goal_start(source)
    goal = np.concatenate([np.asarray(t.column("observation.environment_state").to_pylist()) for t in tables])
    goal = goal[:, start:start + 4]
    episodes = np.concatenate([np.asarray(t.column("episode_index").to_pylist()) for t in tables])
    phase = np.concatenate([pick_phase(joints[episodes == e], goal[episodes == e]) for e in np.unique(episodes)])
    assert phase.min() == 0.0 and phase.max() == 1.0  # each expert episode has a reach and a carry
    return goal_from_joint_actions(joints, goal, phase)


@pytest.mark.slow
@pytest.mark.parametrize("space", ["tool", "goal"])
def test_tool_and_goal_action_spaces_train_on_converted_actions_and_run_as_a_joint_policy(tmp_path, two_episodes,
                                                                                          space):
    """--action_space=tool / goal: the view's actions are the tool poses the recorded joint targets command (goal:
    relative to the goal's pick and place points, with the pick phase; names, stats); the checkpoint's pipelines
    turn predictions back into joint targets by IK, so rx200-eval and stock lerobot-eval (no extra flag) run it
    alike; a fine-tune keeps it, and the wrong space or images are refused."""
    import numpy as np
    import pyarrow.parquet as pq

    from rx200_learn.envs.tool_action import GOAL_ACTION_NAMES, TOOL_ACTION_NAMES, checkpoint_action_space

    out = tmp_path / "train"
    common = [f"--dataset.root={two_episodes}", "--preset=act_state_cpu", "--inputs=state,environment_state"]
    for bad, match in (("--action_space=cartesian", "--action_space must be one of"),
                       ("--inputs=state,images", "for policies without images"),
                       (f"--policy.path={ROOT / 'models' / 'click_to_grab_act'}", "predicts goal-space actions")):
        asked = "tool" if "policy.path" in bad else space  # the shipped checkpoint predicts goal-relative actions
        with pytest.raises(ConfigError, match=match):
            build_command([*common, f"--output_dir={out}", f"--action_space={asked}", bad])
    subprocess.run([sys.executable, "-m", "rx200_learn.scripts.rx200_train", *common, f"--action_space={space}",
                    "--steps=2", "--batch_size=2", "--save_freq=2", "--log_freq=1", f"--output_dir={out}"],
                   check=True, cwd=ROOT, capture_output=True)
    view = Path(f"{out}.lowdim_dataset")
    info = json.loads((view / "meta" / "info.json").read_text())
    names = list(TOOL_ACTION_NAMES if space == "tool" else GOAL_ACTION_NAMES)
    assert info["features"]["action"]["names"] == names and info["features"]["action"]["shape"] == [len(names)]
    converted = np.concatenate([np.asarray(pq.read_table(f).column("action").to_pylist())
                                for f in sorted((view / "data").rglob("*.parquet"))])
    np.testing.assert_allclose(converted, _view_actions_expected(space, two_episodes), atol=1e-3)  # float32 mm
    stats = json.loads((view / "meta" / "stats.json").read_text())["action"]
    np.testing.assert_allclose(stats["mean"], converted.mean(0), rtol=1e-4, atol=1e-4)
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    np.testing.assert_allclose(LeRobotDataset("local/v", root=view)[3]["action"].numpy(), converted[3], rtol=1e-6)
    ckpt = out / "checkpoints" / "last" / "pretrained_model"
    assert checkpoint_action_space(ckpt) == space
    _, flags = build_command([f"--dataset.root={two_episodes}", f"--policy.path={ckpt}",
                              "--inputs=state,environment_state", f"--output_dir={tmp_path / 'ft'}",
                              "--print_command=true"])
    with pytest.raises(ConfigError, match=f"predicts {space}-space actions; a fine-tune keeps them"):
        build_command([f"--dataset.root={two_episodes}", f"--policy.path={ckpt}", "--action_space=joint",
                       "--inputs=state,environment_state", f"--output_dir={tmp_path / 'ft'}"])
    ours, stock = tmp_path / "ours", tmp_path / "stock"
    subprocess.run([sys.executable, "-m", "rx200_learn.scripts.rx200_eval", "--policy.type=lerobot",
                    f"--policy.path={ckpt}", "--task=click_to_grab", "--level=1", "--episodes=1", "--seed=500",
                    "--max_episode_seconds=3", f"--output_dir={ours}"],
                   check=True, cwd=ROOT, capture_output=True)
    subprocess.run([str(Path(sys.executable).with_name("lerobot-eval")), f"--policy.path={ckpt}",
                    "--env.type=rx200", "--env.task=click_to_grab", "--env.level=1", "--env.obs_width=64",
                    "--env.obs_height=36", "--env.max_episode_seconds=3", "--eval.n_episodes=1",
                    "--eval.batch_size=1", "--seed=500", "--policy.device=cpu", f"--output_dir={stock}"],
                   check=True, cwd=ROOT, capture_output=True)
    a = json.loads((ours / "eval_info.json").read_text())["per_task"][0]["metrics"]
    b = json.loads((stock / "eval_info.json").read_text())["per_task"][0]["metrics"]
    assert a["sum_rewards"] == pytest.approx(b["sum_rewards"], abs=1e-4)
    _acts_through_the_ik(ckpt, space)


def _acts_through_the_ik(ckpt: Path, space: str) -> None:
    """The adapter's action is the IK of the policy's raw (unnormalised) tool-space prediction (goal: decoded about
    the observation's pick and place points)."""
    import gymnasium as gym
    import numpy as np

    from rx200_learn.envs.registration import env_id
    from rx200_learn.envs.tool_action import ToolToJointAction, joint_from_tool_actions, tool_from_goal_actions
    from rx200_learn.policies.lerobot_policy import LeRobotPolicy
    from rx200_learn.training.views import view_goal_start

    pol = LeRobotPolicy(ckpt, n_action_steps=1)
    env = gym.make(env_id("click_to_grab"), level=1, render_pixels=False)
    try:
        obs, _ = env.reset(seed=3)
        pol.reset(3)
        raw = []
        (ik,) = [s for s in pol.post.steps if isinstance(s, ToolToJointAction)]
        solve = ik.action

        def spy(prediction):
            raw.append(prediction.numpy().copy())
            return solve(prediction)

        ik.action = spy
        action = pol.select_action(obs)
        tool = raw[0].astype(float)
        if space == "goal":
            start = view_goal_start(Path(f"{ckpt.parents[2]}.lowdim_dataset"))
            tool = tool_from_goal_actions(tool, obs["environment_state"][None, start:start + 4].astype(float))
        expected, missing = joint_from_tool_actions(tool)
        assert not missing.any()
        np.testing.assert_allclose(action, expected[0], atol=1e-4)
    finally:
        env.close()


def test_an_act_without_the_joint_state_runs_in_the_adapter(tmp_path, tiny_act):
    """--inputs=environment_state (no observation.state): LeRobot 0.7.1's ACT still reads the joint state's device;
    the adapter passes it along, and the action comes back."""
    import gymnasium as gym

    from rx200_learn.envs.registration import env_id
    from rx200_learn.policies.lerobot_policy import LeRobotPolicy

    env = gym.make(env_id("click_to_grab"), level=1, render_pixels=False)
    try:
        obs, _ = env.reset(seed=1)
        n = env.unwrapped.state_size
        policy = LeRobotPolicy(tiny_act(tmp_path / "nostate", image=False, state=False, env_state=n))
        assert "observation.state" not in policy.input_keys
        policy.reset(1)
        assert policy.select_action(obs).shape == (6,)
    finally:
        env.close()


def test_move_end_labels_rewrite_the_views_actions_and_are_checked(tmp_path, two_episodes):
    """--action_labels=move_end: the training view's actions are each episode's move ends (the gripper as
    recorded), its action stats recomputed from them; bad values, no inputs and images are refused."""
    import numpy as np
    import pyarrow.parquet as pq

    from rx200_learn.training.labels import move_end_actions

    out = tmp_path / "train"
    common = [f"--dataset.root={two_episodes}", "--preset=act_state_cpu", f"--output_dir={out}"]
    for bad, match in ((["--action_labels=waypoints", "--inputs=state"], "--action_labels must be one of"),
                       (["--action_labels=move_end", "--inputs=state,images"], "for policies without images")):
        with pytest.raises(ConfigError, match=match):
            build_command([*common, *bad])
    with pytest.raises(ConfigError, match="name the inputs"):
        build_command([f"--dataset.root={two_episodes}", "--policy.type=act", f"--output_dir={out}",
                       "--action_labels=move_end"])
    build_command([*common, "--inputs=state,environment_state", "--action_labels=move_end"])
    view = Path(f"{out}.lowdim_dataset")

    def frames(root):
        t = pq.read_table(sorted((root / "data").rglob("*.parquet"))[0])
        return np.asarray(t.column("action").to_pylist()), np.asarray(t.column("episode_index").to_pylist())

    recorded, episodes = frames(two_episodes)
    labels, _ = frames(view)
    for e in np.unique(episodes):
        np.testing.assert_allclose(labels[episodes == e], move_end_actions(recorded[episodes == e]), atol=1e-6)
    assert np.abs(labels - recorded).max() > 0.05  # relabelled, not copied
    stats = json.loads((view / "meta" / "stats.json").read_text())["action"]
    np.testing.assert_allclose(stats["mean"], labels.mean(0), rtol=1e-4, atol=1e-5)
    assert json.loads((view / "meta" / "rx200_view.json").read_text())["move_end"] is True
