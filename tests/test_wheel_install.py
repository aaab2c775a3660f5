"""A wheel built from the repository carries everything the package reads at run time (rx200_learn/configs, the
sim's assets): installed into a fresh folder, it runs the expert from outside the checkout."""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_a_wheel_runs_the_expert_outside_the_checkout(tmp_path):
    source, wheels, target = tmp_path / "source", tmp_path / "wheels", tmp_path / "site"
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    for name in ("rx200_learn", "scripted_experts"):  # the build's own copy: setuptools writes build/ beside it
        shutil.copytree(REPO / name, source / name, ignore=shutil.ignore_patterns("__pycache__"))
    for name in ("pyproject.toml", "README.md"):
        shutil.copy2(REPO / name, source / name)
    pip = [sys.executable, "-m", "pip", "--disable-pip-version-check", "-q"]
    subprocess.run([*pip, "wheel", "--no-deps", "--no-build-isolation", "-w", str(wheels), str(source)], check=True,
                   capture_output=True, cwd=tmp_path, timeout=600)
    (wheel,) = wheels.glob("rx200_learn-*.whl")
    subprocess.run([*pip, "install", "--no-deps", "--target", str(target), str(wheel)], check=True,
                   capture_output=True, cwd=tmp_path, timeout=600)
    env = {**os.environ, "PYTHONPATH": str(target)}  # before the checkout's editable install on sys.path
    where = subprocess.run([sys.executable, "-c", "import rx200_learn.configio as c; print(c.CONFIG_DIR)"],
                           capture_output=True, text=True, env=env, cwd=elsewhere, check=True).stdout.strip()
    assert Path(where).is_relative_to(target), where  # the wheel's copy, not the checkout's
    out = subprocess.run([str(target / "bin" / "rx200-eval"), "--policy.type=expert", "--task=click_to_grab",
                          "--level=1", "--episodes=1", "--seed=5", f"--output_dir={elsewhere / 'eval'}"],
                         capture_output=True, text=True, env=env, cwd=elsewhere, timeout=600)
    assert out.returncode == 0, out.stderr[-3000:]
    info = json.loads((elsewhere / "eval" / "eval_info.json").read_text())
    assert info["overall"]["n_episodes"] == 1
