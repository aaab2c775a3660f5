"""Weight averaging of checkpoints of one recipe (rx200_learn.training.average): the exact mean, an ordinary LeRobot
folder that loads, and refusals (exit 2, nothing written) for checkpoints that are not of one recipe and dataset."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from safetensors.torch import load_file, save_file

from rx200_learn.errors import ConfigError
from rx200_learn.training.average import average_checkpoints

ROOT = Path(__file__).resolve().parents[2]
C2G = ROOT / "models" / "click_to_grab_act"


def _copy(tmp_path: Path, name: str, shift: float = 0.0) -> Path:
    """The shipped checkpoint's folder with every float weight moved by ``shift``."""
    out = tmp_path / name
    shutil.copytree(C2G, out)
    w = load_file(out / "model.safetensors")
    save_file({k: (v + shift if v.is_floating_point() else v) for k, v in w.items()}, out / "model.safetensors")
    return out


def test_the_average_is_the_mean_and_loads_as_a_lerobot_policy(tmp_path):
    a, b, c = _copy(tmp_path, "a", -0.03), _copy(tmp_path, "b", 0.0), _copy(tmp_path, "c", 0.06)
    out = average_checkpoints([a, b, c], tmp_path / "soup")
    mean, ref = load_file(out / "model.safetensors"), load_file(C2G / "model.safetensors")
    assert mean.keys() == ref.keys()
    for k, v in ref.items():
        expect = v + 0.01 if v.is_floating_point() else v
        assert mean[k].dtype == v.dtype and torch.allclose(mean[k], expect, atol=1e-6), k
    for f in C2G.iterdir():  # config, processors, card: the first checkpoint's
        if f.name != "model.safetensors":
            assert (out / f.name).read_bytes() == f.read_bytes(), f.name
    from lerobot.policies.act.modeling_act import ACTPolicy

    policy = ACTPolicy.from_pretrained(out)
    assert torch.allclose(dict(policy.named_parameters())["model.action_head.weight"],
                          mean["model.action_head.weight"])


def test_checkpoints_of_other_recipes_or_data_are_refused(tmp_path):
    a, b = _copy(tmp_path, "a"), _copy(tmp_path, "b")
    with pytest.raises(ConfigError, match="at least two"):
        average_checkpoints([a], tmp_path / "x")
    with pytest.raises(ConfigError, match="not a LeRobot pretrained_model"):
        average_checkpoints([a, tmp_path], tmp_path / "x")
    cfg = json.loads((b / "config.json").read_text())
    (b / "config.json").write_text(json.dumps({**cfg, "chunk_size": 20}))
    with pytest.raises(ConfigError, match="config differs"):
        average_checkpoints([a, b], tmp_path / "x")
    (b / "config.json").write_text(json.dumps(cfg))
    stats = next(b.glob("policy_preprocessor*.safetensors"))
    s = load_file(stats)
    env = {k: v + 1 if k.startswith("observation.environment_state.") else v for k, v in s.items()}
    save_file(env, stats)  # ACT never applies an ENV feature's statistics: no obstacle
    average_checkpoints([a, b], tmp_path / "env_stats_differ")
    save_file({k: v + 1 if v.is_floating_point() else v for k, v in s.items()}, stats)
    with pytest.raises(ConfigError, match="normalisation statistics differ"):
        average_checkpoints([a, b], tmp_path / "x")
    assert not (tmp_path / "x").exists()


def test_cli_bad_input_exits_2_and_writes_nothing(tmp_path):
    a = _copy(tmp_path, "a")
    (tmp_path / "taken").mkdir()
    for args, msg in ((["--checkpoints=" + str(a), f"--output_dir={tmp_path / 'o'}"], "at least two"),
                      ([f"--checkpoints={a},{a}", f"--output_dir={tmp_path / 'taken'}"], "exists")):
        r = subprocess.run([sys.executable, "-m", "rx200_learn.training.average", *args], capture_output=True,
                           text=True, cwd=ROOT)
        assert r.returncode == 2 and msg in r.stderr, r.stderr
    assert not (tmp_path / "o").exists() and not any((tmp_path / "taken").iterdir())
