"""benchmarks/expert_grid.py: the expert's grid table from rx200-eval outputs, the realism camera's columns beside
the ideal camera's, and runs of the wrong camera refused."""

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def _cell(successes: int, n: int = 10) -> dict:
    pc = 100.0 * successes / n
    return {"pc_success": pc, "wilson95": [max(pc - 20, 0.0), min(pc + 5, 100.0)], "n_episodes": n,
            "avg_sim_seconds": 6.4, "max_sim_seconds": 8.1, "limit_seconds": 60.0}


def _run(tmp_path: Path, name: str, successes: int, realism: bool) -> Path:
    out = tmp_path / name
    out.mkdir()
    cell = _cell(successes)
    (out / "eval_info.json").write_text(json.dumps({
        "policy": "expert", "config": {"realism": realism}, "overall": cell,
        "per_group": {"click_to_grab/level1": cell}}))
    return out


def _grid(*args: str):
    return subprocess.run([sys.executable, "benchmarks/expert_grid.py", *args], cwd=ROOT, capture_output=True,
                          text=True)


def test_the_realism_columns_stand_beside_the_ideal_camera(tmp_path):
    clean, real = _run(tmp_path, "clean", 10, False), _run(tmp_path, "real", 9, True)
    out = tmp_path / "grid.json"
    r = _grid(f"--camera={clean}", f"--realism={real}", f"--output={out}")
    assert r.returncode == 0, r.stderr
    row = next(line for line in r.stdout.splitlines() if line.startswith("| click_to_grab | 1 |"))
    assert "| 100.0 (80.0-100.0) | 10 | 90 (70-95) | 10 | - | - | 6 / 8 | 60 |" in row
    g = json.loads(out.read_text())
    assert g["cells"][0]["realism"]["pc_success"] == 90.0 and g["overall_realism"]["n_episodes"] == 10
    alone = _grid(f"--realism={real}", f"--output={tmp_path / 'alone.json'}")  # no ideal-camera run
    assert alone.returncode == 0 and "| - | - | 90 (70-95) | 10 |" in alone.stdout
    for args in ([f"--camera={real}"], [f"--camera={clean}", f"--realism={clean}"], []):
        bad = _grid(*args, f"--output={tmp_path / 'bad.json'}")
        assert bad.returncode == 2 and bad.stderr.count("\n") == 1, bad.stderr
    assert not (tmp_path / "bad.json").exists()
