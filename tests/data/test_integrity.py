"""Damaged datasets are named by file (rx200-dataset-info --verify=true, rx200-record --resume=true,
EpisodeStore), and dataset files get the mode the umask gives, packed videos included."""

import os
import shutil
from pathlib import Path

import pytest
from data_helpers import small_config
from test_store import _frames, _store

from rx200_learn.data.integrity import DatasetError, check_dataset, verify
from rx200_learn.data.merge import compact
from rx200_learn.data.record import record
from rx200_learn.scripts.rx200_dataset_info import main as info_main

SAMPLE = Path(__file__).resolve().parents[2] / "datasets" / "rx200_sample"
DATA = "data/chunk-000/file-000.parquet"
VIDEO = "videos/observation.images.overhead/chunk-000/file-000.mp4"


def _cut(path: Path, fraction: float = 0.5) -> None:
    data = path.read_bytes()
    path.write_bytes(data[:int(len(data) * fraction)])


DAMAGE = {  # name: (what is done to a copy of the sample, the file the report must name)
    "truncated data parquet": (lambda r: _cut(r / DATA), DATA),
    "truncated episodes parquet": (lambda r: _cut(r / "meta/episodes/chunk-000/file-000.parquet"),
                                   "meta/episodes/chunk-000/file-000.parquet"),
    "truncated video": (lambda r: _cut(r / VIDEO), VIDEO),
    "deleted video": (lambda r: (r / VIDEO).unlink(), VIDEO),
    "truncated info.json": (lambda r: _cut(r / "meta/info.json"), "meta/info.json"),
    "truncated episode records": (lambda r: _cut(r / "meta/rx200_episodes.jsonl", 0.7), "meta/rx200_episodes.jsonl"),
    "truncated tasks parquet": (lambda r: _cut(r / "meta/tasks.parquet"), "meta/tasks.parquet"),
}


@pytest.fixture
def sample(tmp_path):
    root = tmp_path / "ds"
    shutil.copytree(SAMPLE, root)
    return root


def test_the_committed_sample_is_whole(sample, capsys):
    assert verify(sample) == []
    assert info_main([f"--dataset.root={sample}", "--verify=true"]) == 0
    assert "every file whole" in capsys.readouterr().out


@pytest.mark.parametrize("case", sorted(DAMAGE))
def test_verify_names_the_damaged_file_and_how_to_recover(case, sample, capsys):
    damage, name = DAMAGE[case]
    damage(sample)
    problems = verify(sample)
    assert problems and str(sample / name) in problems[0], problems
    with pytest.raises(DatasetError, match="restore the dataset"):
        check_dataset(sample)
    assert info_main([f"--dataset.root={sample}", "--verify=true"]) == 2
    err = capsys.readouterr().err
    assert str(sample / name) in err and "Traceback" not in err
    assert err.strip().splitlines()[-1].startswith("rx200-dataset-info: ")


def test_resume_refuses_a_damaged_dataset_before_recording(sample):
    _cut(sample / VIDEO)
    before = sorted(p.relative_to(sample.parent) for p in sample.parent.rglob("*"))
    with pytest.raises(DatasetError, match=VIDEO):
        record(small_config(sample, episodes=1, resume=True))
    assert sorted(p.relative_to(sample.parent) for p in sample.parent.rglob("*")) == before  # nothing written


def test_the_store_turns_lerobots_error_on_a_damaged_dataset_into_one_naming_the_file(tmp_path):
    root = tmp_path / "ds"
    s = _store(root)
    for f in _frames(3, 10):
        s.add_frame(f)
    s.commit({"seed": 10})
    s.close()
    episodes = next((root / "meta" / "episodes").glob("*/*.parquet"))
    _cut(episodes)
    s = _store(root)
    with pytest.raises(DatasetError, match=str(episodes)):
        for f in _frames(3, 20):
            s.add_frame(f)


def test_packed_and_committed_files_get_the_umasks_mode(tmp_path):
    old = os.umask(0o027)
    try:
        root = tmp_path / "ds"
        s = _store(root)
        for seed in (10, 20):
            for f in _frames(3, seed):
                s.add_frame(f)
            s.commit({"seed": seed})
        s.close()
        compact(root, "local/s", Path(f"{root}.work"))  # LeRobot's aggregate writes the videos through tempfile
    finally:
        os.umask(old)
    modes = {str(p.relative_to(root)): oct(p.stat().st_mode & 0o777) for p in root.rglob("*") if p.is_file()}
    assert any(k.endswith(".mp4") for k in modes)
    assert set(modes.values()) == {oct(0o640)}, modes


def test_the_summary_counts_what_was_committed_before_ctrl_c(tmp_path, monkeypatch):
    import json

    import rx200_learn.data.record as rec

    put = rec._Callback.put

    def put_then_interrupt(self, r):  # Ctrl-C right after the first episode is committed
        put(self, r)
        raise KeyboardInterrupt

    monkeypatch.setattr(rec._Callback, "put", put_then_interrupt)
    root = tmp_path / "ds"
    s = record(small_config(root, episodes=3))
    assert s["interrupted"] and s["episodes_in_dataset"] == 1
    assert s["kept"] == 1 and s["attempted"] == 1
    runs = json.loads((root / "meta" / "rx200_recording.json").read_text())["runs"]
    assert runs[-1]["added"] == 1 and runs[-1]["interrupted"]
