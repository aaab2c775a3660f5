"""The committed sample dataset (datasets/rx200_sample) loads with LeRobot and matches its card."""

from pathlib import Path

from data_helpers import load

from rx200_learn.data.info import dataset_info

ROOT = Path(__file__).resolve().parents[2] / "datasets" / "rx200_sample"


def test_sample_dataset_loads_and_matches_its_card():
    ds = load(ROOT, "local/rx200_sample")
    assert (ds.num_episodes, len(ds), ds.meta.robot_type) == (5, 3471, "rx200")
    info = dataset_info(ROOT)
    assert [(r["task"], r["seed"], r["success"]) for r in info["episodes"]] == [
        ("click_to_grab", 0, True), ("click_to_grab", 1, True), ("click_to_grab", 2, True),
        ("pick_and_sort", 0, True), ("pick_and_sort", 1, True)]
    size = sum(f.stat().st_size for f in ROOT.rglob("*") if f.is_file())
    assert size < 6 * 2**20  # a few MB
    assert "rx200-record --source.type=expert --task=pick_and_sort" in (ROOT / "README.md").read_text()
    assert ds[len(ds) - 1]["task"].startswith("sort the blocks")
