"""lowdim_view: the dataset without its videos loads in LeRobot with the same frames; reused while the source is
unchanged; never overwrites a folder it did not write."""

from pathlib import Path

import numpy as np
import pytest

from rx200_learn.data.views import lowdim_view
from rx200_learn.errors import ConfigError

SAMPLE = Path(__file__).resolve().parents[2] / "datasets" / "rx200_sample"


def test_lowdim_view_keeps_every_frame_and_drops_the_videos(tmp_path):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    view = lowdim_view(SAMPLE, tmp_path / "view")
    a = LeRobotDataset("local/sample", root=SAMPLE, video_backend="pyav")
    b = LeRobotDataset("local/view", root=view)
    assert b.meta.video_keys == [] and not (view / "videos").exists()
    assert len(b) == len(a) and b.meta.total_episodes == a.meta.total_episodes
    for i in (0, len(a) // 2, len(a) - 1):
        x, y = a[i], b[i]
        for k in ("observation.state", "action", "next.reward", "episode_index"):
            assert np.array_equal(np.asarray(x[k]), np.asarray(y[k])), k
        assert "observation.images.overhead" in x and "observation.images.overhead" not in y
    note = (view / "meta" / "rx200_view.json").stat().st_mtime_ns
    assert lowdim_view(SAMPLE, view) == view and (view / "meta" / "rx200_view.json").stat().st_mtime_ns == note


def test_lowdim_view_refuses_a_folder_it_did_not_write(tmp_path):
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "notes.txt").write_text("keep me")
    with pytest.raises(ConfigError, match="not a dataset view"):
        lowdim_view(SAMPLE, tmp_path / "mine")
    assert (tmp_path / "mine" / "notes.txt").read_text() == "keep me"
    with pytest.raises(ConfigError, match="not a LeRobot dataset"):
        lowdim_view(tmp_path / "nothing", tmp_path / "v")
