"""Every CLI entry point and benchmark script, run as a user runs it, with a table of bad values: each must end with
one clear line on stderr (no traceback), exit status 2, and no file written anywhere. Each benchmark's --help lists
its flags."""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest
from cli_zygote import Zygote

ROOT = Path(__file__).resolve().parent.parent
SCRIPTS = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["scripts"]
SAMPLE = ROOT / "datasets" / "rx200_sample"
MODEL = ROOT / "models" / "click_to_grab_act"
TIMEOUT_S = 120

# {IN} is the folder of prepared inputs (read-only to the CLIs), {OUT} a fresh folder that must stay empty.
# ``{IN}/blocker`` is a regular file, so ``{IN}/blocker/x`` cannot be created (root can write anywhere else).
CASES: list[tuple[str, list[str]]] = [
    ("rx200-demo", ["--seed=abc"]),
    ("rx200-demo", ["--rate_hz=fast"]),
    ("rx200-demo", ["--rate_hz=0", "--output_dir={OUT}/demo"]),
    ("rx200-demo", ["--video_width=abc"]),
    ("rx200-demo", ["--dataset_episodes=-1", "--output_dir={OUT}/demo"]),
    ("rx200-demo", ["--learned_path={IN}/missing", "--output_dir={OUT}/demo"]),
    ("rx200-demo", ["--output_dir={IN}/blocker/demo"]),
    ("rx200-perception-eval", ["--seed=abc"]),
    ("rx200-perception-eval", ["--repeats=abc"]),
    ("rx200-perception-eval", ["--repeats=0", "--output_dir={OUT}/pe"]),
    ("rx200-perception-eval", ["--output_dir={IN}/blocker/pe"]),
    ("rx200-perception-eval", ["--realism=maybe"]),
    ("rx200-perception-eval", ["--realism=true", "--checkerboard_views=2", "--output_dir={OUT}/pe"]),
    ("rx200-calibrate", ["--views=abc"]),
    ("rx200-calibrate", ["--intrinsics=checkerboard", "--views=0", "--output_dir={OUT}/cal"]),
    ("rx200-calibrate", ["--output_dir={IN}/blocker/cal"]),
    ("rx200-calibrate", ["--realism=true", "--output_dir={OUT}/cal"]),
    ("rx200-calibrate", ["--backend=real", "--output_dir={OUT}/cal"]),
    ("rx200-eval", ["--episodes=abc"]),
    ("rx200-eval", ["--workers=abc"]),
    ("rx200-eval", ["--seed=1.5"]),
    ("rx200-eval", ["--max_episode_seconds=0", "--output_dir={OUT}/ev"]),
    ("rx200-eval", ["--max_episode_seconds=nan", "--output_dir={OUT}/ev"]),
    ("rx200-eval", ["--max_episode_seconds=soon", "--output_dir={OUT}/ev"]),
    ("rx200-eval", ["--episodes=0", "--output_dir={OUT}/ev"]),
    ("rx200-eval", ["--task=click_to_grab", "--episodes=1", "--output_dir={IN}/blocker/ev"]),
    ("rx200-eval", ["--suite={IN}/missing.yaml", "--output_dir={OUT}/ev"]),
    ("rx200-eval", ["--suite={IN}/broken.yaml", "--output_dir={OUT}/ev"]),
    ("rx200-eval", ["--policy.type=lerobot", "--policy.path={IN}/missing", "--output_dir={OUT}/ev"]),
    ("rx200-eval", ["--policy.type=lerobot", "--policy.path={IN}/ckpt_broken_config", "--output_dir={OUT}/ev"]),
    ("rx200-eval", ["--policy.type=lerobot", "--policy.path={IN}/ckpt_partial_config", "--output_dir={OUT}/ev"]),
    ("rx200-eval", ["--policy.type=lerobot", "--policy.path={IN}/ckpt_no_weights", "--task=click_to_grab",
                    "--episodes=1", "--output_dir={OUT}/ev"]),
    ("rx200-eval", ["--policy.type=replay", "--policy.path={IN}/ds_broken_info", "--output_dir={OUT}/ev"]),
    ("rx200-eval", ["--merge={IN}/missing,{IN}/missing2", "--output_dir={OUT}/ev"]),
    ("rx200-eval", ["--realism=maybe", "--output_dir={OUT}/ev"]),
    ("rx200-train", ["--num_processes=abc", "--policy.type=act", "--dataset.root={IN}/ds",
                     "--output_dir={OUT}/tr"]),
    ("rx200-train", ["--steps=abc", "--policy.type=act", "--dataset.root={IN}/ds", "--output_dir={OUT}/tr"]),
    ("rx200-train", ["--batch_size=-4", "--policy.type=act", "--dataset.root={IN}/ds", "--output_dir={OUT}/tr"]),
    ("rx200-train", ["--cosine_lr=abc", "--steps=10", "--policy.type=act", "--dataset.root={IN}/ds",
                     "--output_dir={OUT}/tr"]),
    ("rx200-train", ["--policy.type=act", "--dataset.root={IN}/missing", "--output_dir={OUT}/tr"]),
    ("rx200-train", ["--policy.type=act", "--dataset.root={IN}/ds", "--inputs=state", "--action_space=cartesian",
                     "--output_dir={OUT}/tr"]),
    ("rx200-train", ["--policy.type=act", "--dataset.root={IN}/ds", "--inputs=state", "--action_labels=waypoints",
                     "--output_dir={OUT}/tr"]),
    ("rx200-train", ["--policy.type=act", "--dataset.root={IN}/ds_broken_info", "--output_dir={OUT}/tr"]),
    ("rx200-train", ["--policy.type=act", "--dataset.root={IN}/ds", "--inputs=state",
                     "--output_dir={IN}/blocker/tr"]),
    ("rx200-train", ["--policy.path={IN}/ckpt_no_weights", "--dataset.root={IN}/ds", "--output_dir={OUT}/tr"]),
    ("rx200-train", ["--policy.path={IN}/ckpt_broken_config", "--dataset.root={IN}/ds", "--output_dir={OUT}/tr"]),
    ("rx200-dagger", ["--rounds=abc"]),
    ("rx200-dagger", ["--prefix_steps=abc"]),
    ("rx200-dagger", ["--eval_max_episode_seconds=soon"]),
    ("rx200-dagger", ["--policy.path={IN}/missing", "--dataset.root={IN}/ds", "--output_dir={OUT}/dg"]),
    ("rx200-dagger", ["--policy.path={IN}/ckpt_broken_config", "--dataset.root={IN}/ds", "--output_dir={OUT}/dg"]),
    ("rx200-dagger", ["--policy.path={IN}/ckpt_no_weights", "--dataset.root={IN}/ds", "--output_dir={OUT}/dg"]),
    ("rx200-dagger", ["--policy.path={IN}/ckpt", "--dataset.root={IN}/ds_broken_info", "--output_dir={OUT}/dg"]),
    ("rx200-dagger", ["--policy.path={IN}/ckpt", "--dataset.root={IN}/ds", "--output_dir={IN}/blocker/dg"]),
    ("rx200-compare", ["--folders={IN}/missing,{IN}/missing2", "--output_dir={OUT}/cmp"]),
    ("rx200-compare", ["--folders={IN}/eval_broken,{IN}/eval_broken", "--output_dir={OUT}/cmp"]),
    ("rx200-compare", ["--output_dir={OUT}/cmp"]),
    ("rx200-compare", ["--folders={IN}/eval_a", "--output_dir={IN}/blocker/cmp"]),
    ("rx200-compare", ["{IN}/eval_a", "--output_dir={OUT}/cmp"]),
    ("rx200-replay", ["--episode=abc"]),
    ("rx200-replay", ["--velocity_scale=abc"]),
    ("rx200-replay", ["--backend=sim", "--dataset.root={IN}/missing"]),
    ("rx200-replay", ["--backend=sim", "--dataset.root={IN}/ds_broken_info"]),
    ("rx200-replay", ["--backend=sim", "--dataset.root={IN}/ds", "--episode=99"]),
    ("rx200-replay", ["--backend=sim", "--dataset.root={IN}/ds", "--output={IN}/blocker/r.json"]),
    ("rx200-replay", ["--backend=real", "--dataset.root={IN}/ds", "--port={IN}/no_such_tty"]),
    ("rx200-teach", ["--cycles=abc"]),
    ("rx200-teach", ["--slow_factor=abc"]),
    ("rx200-teach", ["--repeat={IN}/missing.json"]),
    ("rx200-teach", ["--repeat={IN}/broken.json"]),
    ("rx200-teach", ["--port={IN}/no_such_tty", "--output={OUT}/taught.json"]),
    ("rx200-teach", ["--output={IN}/blocker/taught.json"]),
    ("rx200-record", ["--episodes=abc", "--dataset.root={OUT}/ds"]),
    ("rx200-record", ["--realism=maybe", "--dataset.root={OUT}/ds"]),
    ("rx200-record", ["--dataset.encoder_threads=0", "--dataset.root={OUT}/ds"]),
    ("rx200-record", ["--backend=real", "--realism=true", "--episodes=1", "--dataset.root={OUT}/ds"]),
    ("rx200-record", ["--source.type=keyboard", "--source.script=[w]", "--workers=2", "--dataset.root={OUT}/ds"]),
    ("rx200-record", ["--source.type=keyboard", "--source.script=[w]", "--source.display=vnc",
                      "--dataset.root={OUT}/ds"]),
    ("rx200-record", ["--level=abc", "--dataset.root={OUT}/ds"]),
    ("rx200-record", ["--dataset.fps=abc", "--dataset.root={OUT}/ds"]),
    ("rx200-record", ["--episodes=0", "--dataset.root={OUT}/ds"]),
    ("rx200-record", ["--episodes=1", "--dataset.root={IN}/blocker/ds"]),
    ("rx200-record", ["--resume=true", "--episodes=1", "--dataset.root={IN}/ds_broken_info"]),
    ("rx200-record", ["--backend=real", "--dataset.environment_state=false", "--port={IN}/no_such_tty",
                      "--episodes=1", "--dataset.root={OUT}/ds"]),
    ("rx200-dataset-info", ["--dataset.root={IN}/missing"]),
    ("rx200-dataset-info", ["--dataset.root={IN}/ds_broken_info"]),
    ("rx200-dataset-info", ["--dataset.root={IN}/ds_broken_records"]),
    ("rx200-dataset-info", []),
    ("rx200-dataset-info", ["--dataset.root={IN}/ds", "--verify=abc"]),
    ("rx200-dataset-info", ["--dataset.root={IN}/ds", "--json=2"]),
    ("rx200-dataset-info", ["{IN}/ds"]),
    ("rx200-gui", ["--port=abc"]),
    ("rx200-gui", ["--port=70000"]),
    ("rx200-gui", ["--port=-1"]),
    ("rx200-gui", ["--fps=abc"]),
    ("rx200-gui", ["--fps=0", "--port=0"]),
    ("rx200-gui", ["--camera_width=abc"]),
    ("rx200-gui", ["--port=0", "--output_dir={IN}/blocker/gui"]),
]


# Cases of CASES also run in a fresh interpreter (test_bad_value_in_a_fresh_interpreter): a parse error, checkpoints
# without weights (read after the heavy imports), a refusal of a combination of flags, a server's port, a benchmark
FRESH_CASES: list[tuple[str, list[str]]] = [
    ("rx200-demo", ["--seed=abc"]),
    ("rx200-train", ["--policy.path={IN}/ckpt_no_weights", "--dataset.root={IN}/ds", "--output_dir={OUT}/tr"]),
    ("rx200-eval", ["--policy.type=lerobot", "--policy.path={IN}/ckpt_no_weights", "--task=click_to_grab",
                    "--episodes=1", "--output_dir={OUT}/ev"]),
    ("rx200-record", ["--source.type=keyboard", "--source.script=[w]", "--workers=2", "--dataset.root={OUT}/ds"]),
    ("rx200-gui", ["--port=70000"]),
    ("benchmarks/record.py", ["--level=9"]),
]


# The benchmark scripts (``python benchmarks/NAME.py``): the flags each one's --help must list (the commands on the
# results pages use them), and bad values as in CASES
BENCHMARK_FLAGS: dict[str, list[str]] = {
    "benchmarks/dataset_offpath.py": ["--dataset_root", "--frames", "--output"],
    "benchmarks/expert_grid.py": ["--camera", "--oracle", "--realism", "--output"],
    "benchmarks/first_grasp.py": ["--policy.type", "--policy.path", "--policy.n_action_steps",
                                  "--policy.temporal_ensemble_coeff", "--episodes", "--seed", "--output"],
    "benchmarks/frame_reads.py": ["--dataset", "--samples", "--chunk", "--output"],
    "benchmarks/grasp.py": ["--output", "--trials", "--seed"],
    "benchmarks/kinematics.py": ["--output", "--n", "--n_single", "--n_numerical", "--seed"],
    "benchmarks/merge.py": ["--output", "--cache", "--base", "--base_episodes", "--shards", "--shard_episodes",
                            "--repeats"],
    "benchmarks/panel_load.py": ["--output", "--clients", "--rounds", "--timeout_s", "--width", "--height",
                                 "--start_timeout_s"],
    "benchmarks/perceived_state.py": ["--episodes", "--seed", "--cells", "--workers", "--realism", "--output"],
    "benchmarks/perception.py": ["--output", "--repeats"],
    "benchmarks/record.py": ["--output", "--task", "--level", "--episodes", "--seed", "--height", "--width",
                             "--vcodec", "--preset", "--encoder_threads", "--breakdown"],
    "benchmarks/sim.py": ["--output", "--seconds", "--frames", "--trials", "--repeats"],
    "benchmarks/training_fit.py": ["--policy_path", "--dataset_root", "--every", "--output"],
}
BENCHMARK_CASES: list[tuple[str, list[str]]] = [
    ("benchmarks/dataset_offpath.py", ["--dataset_root={IN}/missing"]),
    ("benchmarks/dataset_offpath.py", ["--frames=0"]),
    ("benchmarks/dataset_offpath.py", ["--dataset_root={IN}/ds_broken_records"]),
    ("benchmarks/expert_grid.py", ["--camera={IN}/eval_broken"]),
    ("benchmarks/expert_grid.py", ["--oracle={IN}/eval_a"]),
    ("benchmarks/expert_grid.py", ["--camera={IN}/eval_a", "--realism={IN}/eval_a"]),  # an ideal-camera run
    ("benchmarks/first_grasp.py", ["--episodes=abc"]),
    ("benchmarks/first_grasp.py", ["--policy.type=lerobot", "--policy.path={IN}/ckpt_broken_config"]),
    ("benchmarks/frame_reads.py", ["--dataset={IN}/missing"]),
    ("benchmarks/grasp.py", ["--trials=0"]),
    ("benchmarks/kinematics.py", ["--n=abc"]),
    ("benchmarks/merge.py", ["--shards=0"]),
    ("benchmarks/merge.py", ["--base={IN}/missing"]),
    ("benchmarks/panel_load.py", ["--clients=0"]),
    ("benchmarks/perceived_state.py", ["--cells=click_to_grab:9"]),
    ("benchmarks/perception.py", ["--repeats=abc"]),
    ("benchmarks/record.py", ["--breakdown"]),  # every flag takes its value: --breakdown=true
    ("benchmarks/record.py", ["--level=9"]),
    ("benchmarks/record.py", ["--encoder_threads=0"]),
    ("benchmarks/sim.py", ["--seconds=abc"]),
    ("benchmarks/training_fit.py", ["--dataset_root={IN}/missing"]),
    ("benchmarks/training_fit.py", ["--every=0"]),
    ("benchmarks/training_fit.py", ["--policy_path={IN}/ckpt_broken_config", "--dataset_root={IN}/ds"]),
]


def _inputs(path: Path) -> Path:
    """The prepared bad inputs (and three good ones: ds, ckpt, eval_a)."""
    path.mkdir()
    (path / "blocker").write_text("a file, not a folder\n")
    (path / "broken.yaml").write_text("cells: [{task: click_to_grab\n")
    (path / "broken.json").write_text('{"waypoints": [[0, 0')
    shutil.copytree(SAMPLE, path / "ds")
    shutil.copytree(SAMPLE, path / "ds_broken_info")
    info = path / "ds_broken_info" / "meta" / "info.json"
    info.write_text(info.read_text()[:200])
    shutil.copytree(SAMPLE, path / "ds_broken_records")
    recs = path / "ds_broken_records" / "meta" / "rx200_episodes.jsonl"
    recs.write_text(recs.read_text()[:50])
    shutil.copytree(MODEL, path / "ckpt")
    shutil.copytree(MODEL, path / "ckpt_broken_config")
    cfg = path / "ckpt_broken_config" / "config.json"
    cfg.write_text(cfg.read_text()[:100])
    shutil.copytree(MODEL, path / "ckpt_partial_config")
    (path / "ckpt_partial_config" / "config.json").write_text(json.dumps({"n_obs_steps": 1}))
    shutil.copytree(MODEL, path / "ckpt_no_weights")
    (path / "ckpt_no_weights" / "model.safetensors").unlink()
    (path / "eval_broken").mkdir()
    (path / "eval_broken" / "eval_info.json").write_text('{"overall": ')
    (path / "eval_a").mkdir()
    (path / "eval_a" / "eval_info.json").write_text(json.dumps({"policy": "expert"}))
    (path / "eval_a" / "episodes.jsonl").write_text(json.dumps(
        {"task": "click_to_grab", "level": 1, "seed": 0, "success": True, "reason": "", "score": 1.0,
         "sim_seconds": 5.0}) + "\n")
    return path


def _tree(path: Path) -> dict[str, int]:
    return {str(p.relative_to(path)): (p.stat().st_size if p.is_file() else -1) for p in path.rglob("*")}


@pytest.fixture(scope="module")
def inputs(tmp_path_factory):
    return _inputs(tmp_path_factory.mktemp("bad_values") / "in")


def _env(inputs: Path, home: Path) -> dict[str, str]:
    return {**os.environ, "HOME": str(home), "HF_HUB_OFFLINE": "1", "MUJOCO_GL": "egl",
            "HF_LEROBOT_HOME": str(home / "lerobot"), "RX200_PORT": str(inputs / "no_such_tty")}


def _entry(name: str) -> str:
    """The zygote's entry of an entry point (pyproject's MODULE:FUNC) or a benchmark script (PATH.py:main)."""
    return SCRIPTS[name] if name in SCRIPTS else f"{ROOT / name}:main"


def _command(name: str) -> list[str]:
    """How a user runs it: the entry point's function in a fresh interpreter, or ``python benchmarks/NAME.py``."""
    if name not in SCRIPTS:
        return [sys.executable, str(ROOT / name)]
    module, func = SCRIPTS[name].split(":")
    return [sys.executable, "-c", f"import sys; from {module} import {func}; sys.exit({func}())"]


@pytest.fixture(scope="module")
def zygotes(inputs, tmp_path_factory):
    """zygotes(name) -> (Zygote, its $HOME): one per entry point, started on first use (see cli_zygote)."""
    started: dict[str, tuple[Zygote, Path]] = {}

    def get(name: str) -> tuple[Zygote, Path]:
        if name not in started:
            base = tmp_path_factory.mktemp(f"zygote-{Path(name).name}")
            home = base / "home"
            home.mkdir()
            started[name] = Zygote(_entry(name), _env(inputs, home), base / "zygote.log"), home
        return started[name]

    yield get
    for z, _ in started.values():
        z.close()


def _wrote(home: Path) -> set[Path]:
    # LeRobot reads parquet through the datasets library, which keeps a cache in ~/.cache/huggingface: not output
    return {p for p in home.rglob("*") if p.is_file() and ".cache" not in p.relative_to(home).parts}


def _check(name: str, argv: list[str], returncode: int | None, stderr: str, out: Path) -> None:
    """One clear line on stderr (no traceback), exit status 2, nothing left in ``out``."""
    if returncode is None:
        pytest.fail(f"{name} {' '.join(argv)} still ran after {TIMEOUT_S} s: the bad value was not refused up front")
    err = stderr.strip()
    assert "Traceback" not in stderr, f"{name} {' '.join(argv)}:\n{stderr[-3000:]}"
    assert returncode == 2, f"{name} {' '.join(argv)}: exit {returncode}\n{stderr[-2000:]}"
    assert err, f"{name} {' '.join(argv)}: exit 2 with nothing on stderr"
    last = err.splitlines()[-1]
    assert last.startswith(f"{name}:") or "error:" in last, f"{name}: the reason is not named: {last!r}"
    left = _tree(out)
    assert not left, f"{name} {' '.join(argv)} left {sorted(left)} behind"


def _argv(args: list[str], inputs: Path, out: Path) -> list[str]:
    return [a.replace("{IN}", str(inputs)).replace("{OUT}", str(out)) for a in args]


def test_the_zygote_ends_a_run_as_the_interpreter_does(tmp_path):
    z = Zygote("cli_zygote:probe", dict(os.environ), tmp_path / "zygote.log")
    try:
        r = z.run(["raise"], tmp_path, 30)
        assert r["returncode"] == 1 and "Traceback" in r["stderr"] and "ValueError: probe raised" in r["stderr"]
        r = z.run(["exit", "bad value"], tmp_path, 30)
        assert r["returncode"] == 1 and r["stderr"] == "bad value\n"
        r = z.run(["fd2", "from C"], tmp_path, 30)
        assert (r["returncode"], r["stderr"], r["stdout"]) == (2, "from C", "atexit ran\n")
        assert z.run(["stdin"], tmp_path, 30)["stdout"] == "''\natexit ran\n"  # /dev/null, not the zygote's pipe
        assert z.run(["cwd"], tmp_path, 30)["stdout"].splitlines()[0] == str(tmp_path)
        assert z.run(["sleep"], tmp_path, 1)["returncode"] is None
    finally:
        z.close()


def test_the_table_covers_every_entry_point_and_benchmark():
    assert {name for name, _ in CASES} == set(SCRIPTS)
    benchmarks = {str(p.relative_to(ROOT)) for p in (ROOT / "benchmarks").glob("*.py") if not p.name.startswith("_")}
    assert set(BENCHMARK_FLAGS) == {name for name, _ in BENCHMARK_CASES} == benchmarks
    assert all(case in CASES + BENCHMARK_CASES for case in FRESH_CASES)


@pytest.mark.parametrize("name", sorted(BENCHMARK_FLAGS))
def test_benchmark_help_lists_its_flags(name, zygotes, tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    zygote, home = zygotes(name)
    home_before = _wrote(home)
    r = zygote.run(["--help"], out, TIMEOUT_S)
    assert r["returncode"] == 0 and "Traceback" not in r["stderr"], \
        f"{name} --help: exit {r['returncode']}\n{r['stderr'][-2000:]}"
    listed = set(re.findall(r"^\s+(--[\w.]+) ", r["stdout"], re.MULTILINE))
    missing = set(BENCHMARK_FLAGS[name]) - listed
    assert not missing, f"{name} --help does not list {sorted(missing)}:\n{r['stdout']}"
    assert not _tree(out) and _wrote(home) == home_before, f"{name} --help wrote files"


@pytest.mark.parametrize("name,args", CASES + BENCHMARK_CASES,
                         ids=[f"{n} {' '.join(a)}" for n, a in CASES + BENCHMARK_CASES])
def test_bad_value_is_one_clear_line_and_exit_2(name, args, inputs, zygotes, tmp_path):
    """Each case in a process of its own, forked from an interpreter that has imported the entry point once."""
    out = tmp_path / "out"
    out.mkdir()
    zygote, home = zygotes(name)
    before, home_before = _tree(inputs), _wrote(home)
    argv = _argv(args, inputs, out)
    r = zygote.run(argv, out, TIMEOUT_S)
    _check(name, argv, r["returncode"], r["stderr"], out)
    assert _tree(inputs) == before, f"{name} {' '.join(argv)} changed its inputs"
    wrote = _wrote(home) - home_before
    assert not wrote, f"{name} {' '.join(argv)} wrote under $HOME: {sorted(wrote)}"


@pytest.mark.parametrize("name,args", FRESH_CASES, ids=[f"{n} {' '.join(a)}" for n, a in FRESH_CASES])
def test_bad_value_in_a_fresh_interpreter(name, args, inputs, zygotes, tmp_path):
    """A few cases exactly as a user runs them (a new interpreter, imports and all), and the zygote's run of the
    same case ends the same way: the same exit status and the same last line on stderr."""
    out, home = tmp_path / "out", tmp_path / "home"
    out.mkdir()
    home.mkdir()
    before = _tree(inputs)
    argv = _argv(args, inputs, out)
    try:
        r = subprocess.run([*_command(name), *argv], capture_output=True, text=True, cwd=out,
                           env=_env(inputs, home), timeout=TIMEOUT_S)
    except subprocess.TimeoutExpired:
        r = subprocess.CompletedProcess(argv, None, "", "")
    _check(name, argv, r.returncode, r.stderr, out)
    assert _tree(inputs) == before, f"{name} {' '.join(argv)} changed its inputs"
    wrote = _wrote(home)
    assert not wrote, f"{name} {' '.join(argv)} wrote under $HOME: {sorted(wrote)}"
    zygote, zygote_home = zygotes(name)
    forked = zygote.run(argv, out, TIMEOUT_S)
    last = forked["stderr"].strip().splitlines()[-1].replace(str(zygote_home), "$HOME")
    assert (forked["returncode"], last) == (r.returncode, r.stderr.strip().splitlines()[-1].replace(str(home), "$HOME"))
