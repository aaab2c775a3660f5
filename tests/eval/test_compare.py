"""rx200-compare: the statistics (Wilson, paired, McNemar) and the report from rx200-eval folders."""

import json
import math

import pytest

from rx200_learn.eval.compare import CompareError, compare, markdown
from rx200_learn.eval.metrics import mcnemar_exact, paired
from rx200_learn.scripts.rx200_compare import main


def write_run(folder, policy, successes, task="click_to_grab", level=1, first_seed=0):
    folder.mkdir(parents=True)
    (folder / "eval_info.json").write_text(json.dumps({"policy": policy}))
    with open(folder / "episodes.jsonl", "w") as f:
        for i, ok in enumerate(successes):
            f.write(json.dumps({"task": task, "level": level, "seed": first_seed + i, "success": ok,
                                "score": 1.0 if ok else 0.25, "sim_seconds": 10.0 + i,
                                "reason": "" if ok else f"the block is {i} mm from its target"}) + "\n")
    return folder


def test_mcnemar_exact_values():
    assert mcnemar_exact(0, 0) == 1.0
    assert mcnemar_exact(5, 0) == pytest.approx(2 / 32)  # all 5 discordant pairs one way
    assert mcnemar_exact(3, 3) == 1.0
    assert mcnemar_exact(10, 2) == pytest.approx(2 * sum(math.comb(12, i) for i in range(3)) / 2 ** 12)


def test_paired_counts_only_common_seeds():
    a = {0: True, 1: True, 2: False, 3: True, 9: True}
    b = {0: True, 1: False, 2: True, 3: False}
    d = paired(a, b)
    assert d["n"] == 4 and d["both"] == 1 and d["only_a"] == [1, 3] and d["only_b"] == [2] and d["neither"] == 0
    assert d["difference_pc"] == pytest.approx(25.0)


def test_compare_report_plot_and_errors(tmp_path):
    a = write_run(tmp_path / "expert", "expert", [True] * 10)
    b = write_run(tmp_path / "act", "lerobot:act:x", [True, False] * 5)
    r = compare([a, b])
    cell = r["cells"][0]
    assert [p["successes"] for p in cell["policies"]] == [10, 5]
    assert cell["paired"][0]["only_a"] == [1, 3, 5, 7, 9] and cell["paired"][0]["mcnemar_p"] == pytest.approx(2 / 32)
    assert cell["policies"][1]["failures"][0] == ("the block is # mm from its target", 5)
    md = markdown(r)
    assert "lerobot:act:x" in md and "McNemar" in md
    assert main([f"--folders={a},{b}", f"--output_dir={tmp_path / 'cmp'}"]) == 0
    assert (tmp_path / "cmp" / "compare.png").stat().st_size > 1000
    with pytest.raises(CompareError, match="not an rx200-eval output"):
        compare([tmp_path / "nothing"])
    other = write_run(tmp_path / "sort", "expert", [True], task="pick_and_sort")
    with pytest.raises(CompareError, match="share no"):
        compare([a, other])
