"""lowdim_view: the dataset without its videos loads in LeRobot with the same frames; reused while the source is
unchanged; never overwrites a folder it did not write."""

import json
from pathlib import Path

import numpy as np
import pytest

from rx200_learn.errors import ConfigError
from rx200_learn.training.views import lowdim_view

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


def test_tool_view_appends_the_tool_features_with_their_stats(recorded_truth, tmp_path):
    import json

    from lerobot.datasets.compute_stats import get_feature_stats
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from rx200_learn.envs.tool_state import tool_state, tool_state_names, tool_state_size

    src, _summary = recorded_truth
    plain = LeRobotDataset("local/src", root=lowdim_view(src, tmp_path / "plain"))
    view = lowdim_view(src, tmp_path / "tool", tool_state=True)
    wide = LeRobotDataset("local/tool", root=view)
    n = plain.meta.features["observation.environment_state"]["shape"][0]
    extra = tool_state_size(16, n - 80)
    feature = wide.meta.features["observation.environment_state"]
    assert tuple(feature["shape"]) == (n + extra,) and feature["names"][n:] == tool_state_names(16, n - 80)
    assert len(wide) == len(plain)
    frames = []
    for i in range(len(wide)):
        x, y = plain[i], wide[i]
        env, state = y["observation.environment_state"].numpy(), y["observation.state"].numpy()
        assert np.array_equal(env[:n], x["observation.environment_state"].numpy())
        assert np.array_equal(env[n:], tool_state(state, env[:n], 16))
        frames.append(env)
    expected = get_feature_stats(np.stack(frames), axis=0, keepdims=False)
    stats = wide.meta.stats["observation.environment_state"]
    np.testing.assert_allclose(stats["mean"], expected["mean"], rtol=1e-5, atol=1e-4)
    np.testing.assert_allclose(stats["q99"], expected["q99"], rtol=1e-5, atol=1e-3)
    import pyarrow.parquet as pq

    episodes = pq.read_table(sorted((view / "meta" / "episodes").rglob("*.parquet"))[0]).to_pylist()
    first = episodes[0]
    rows = [f for f, e in zip(frames, [wide[i]["episode_index"].item() for i in range(len(wide))], strict=True)
            if e == first["episode_index"]]
    np.testing.assert_allclose(first["stats/observation.environment_state/mean"], np.mean(rows, axis=0), atol=1e-3)
    assert first["stats/observation.environment_state/count"] == [len(rows)]
    note = json.loads((view / "meta" / "rx200_view.json").read_text())
    assert note["tool_state"] is True
    assert lowdim_view(src, view, tool_state=False) == view  # the option changed: rebuilt as a plain view
    assert LeRobotDataset("local/again", root=view).meta.features["observation.environment_state"]["shape"][0] == n


def test_near_field_view_appends_both_groups(recorded_truth, tmp_path):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from rx200_learn.envs.tool_state import tool_state, tool_state_names

    src, _summary = recorded_truth
    with pytest.raises(ConfigError, match="tool_state=True"):
        lowdim_view(src, tmp_path / "bad", near_field=True)
    tool = LeRobotDataset("local/tool", root=lowdim_view(src, tmp_path / "tool", tool_state=True))
    view = lowdim_view(src, tmp_path / "near", tool_state=True, near_field=True)
    near = LeRobotDataset("local/near", root=view)
    plain_n = tool.meta.features["observation.environment_state"]["shape"][0] - len(tool_state_names(16, 4))
    names = near.meta.features["observation.environment_state"]["names"]
    assert names[plain_n:] == tool_state_names(16, 4, near_field=True)
    for i in (0, len(near) - 1):
        x, y = tool[i]["observation.environment_state"].numpy(), near[i]["observation.environment_state"].numpy()
        assert np.array_equal(y[:len(x)], x)
        state = near[i]["observation.state"].numpy()
        assert np.array_equal(y[plain_n:], tool_state(state, y[:plain_n], 16, near_field=True))
    assert json.loads((view / "meta" / "rx200_view.json").read_text())["near_field"] is True


def test_near_field_view_of_a_perceived_recording_recomputes_its_tool_features_with_the_group(recorded, tmp_path):
    """A perceived recording ends with the tool features: tool_state=True, near_field=True keeps every recorded
    value and puts the near-field group after them, in the layout the env makes with near_field=True."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from rx200_learn.envs.state_layout import environment_state_names
    from rx200_learn.envs.tool_state import tool_state, tool_state_size

    src, _summary = recorded
    plain = LeRobotDataset("local/p", root=lowdim_view(src, tmp_path / "plain"))
    near = LeRobotDataset("local/n", root=lowdim_view(src, tmp_path / "near", tool_state=True, near_field=True))
    assert near.meta.features["observation.environment_state"]["names"] == environment_state_names(
        16, 4, "perceived", tool_state=True, near_field=True)
    tool_n = tool_state_size(16, 4)
    for i in (0, len(near) // 2, len(near) - 1):
        x, y = plain[i]["observation.environment_state"].numpy(), near[i]["observation.environment_state"].numpy()
        assert np.array_equal(y[:len(x)], x)  # the recorded tool features, recomputed, are the same values
        wide = tool_state(near[i]["observation.state"].numpy(), y[:16 * 5 + 4], 16, near_field=True)
        assert np.array_equal(y[len(x):], wide[tool_n:])


def test_grasp_view_appends_the_grasp_poses_last(recorded, recorded_truth, tmp_path):
    """--inputs=...,grasp on a perceived recording (after its tool features) and on a truth one with the tool
    features (after them): each frame's grasp poses from its block slots and goal, the stats recomputed."""
    import pyarrow.parquet as pq
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from rx200_learn.envs.grasp_state import grasp_state, grasp_state_names

    for (src, _summary), tool, name in ((recorded, False, "perc"), (recorded_truth, True, "truth")):
        plain = LeRobotDataset(f"local/{name}", root=lowdim_view(src, tmp_path / f"{name}_plain", tool_state=tool))
        view = lowdim_view(src, tmp_path / f"{name}_grasp", tool_state=tool, grasp_state=True)
        wide = LeRobotDataset(f"local/{name}_g", root=view)
        n = plain.meta.features["observation.environment_state"]["shape"][0]
        names = wide.meta.features["observation.environment_state"]["names"]
        assert names[n:] == grasp_state_names(16, 4) and len(names) == n + 90
        rows = []
        for i in (0, len(wide) // 2, len(wide) - 1):
            x = plain[i]["observation.environment_state"].numpy()
            y = wide[i]["observation.environment_state"].numpy()
            assert np.array_equal(y[:n], x)
            assert np.array_equal(y[n:], grasp_state(x[:84], 16))
            rows.append(y)
        assert np.any(np.stack(rows)[:, n:n + 5] != 0)  # the cube's grasp pose is there
        first = pq.read_table(sorted((view / "meta" / "episodes").rglob("*.parquet"))[0]).to_pylist()[0]
        assert len(first["stats/observation.environment_state/mean"]) == n + 90
        assert json.loads((view / "meta" / "rx200_view.json").read_text())["grasp_state"] is True
    with pytest.raises(ConfigError, match="lacks"):
        lowdim_view(SAMPLE, tmp_path / "sample_grasp", grasp_state=True)


def test_tool_view_needs_block_poses(tmp_path):
    with pytest.raises(ConfigError, match="lacks"):
        lowdim_view(SAMPLE, tmp_path / "v", tool_state=True)


def test_truth_view_trains_on_the_truth_a_perceived_recording_keeps(recorded, recorded_truth, tmp_path):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from rx200_learn.schema import TRUTH_KEY

    src, _ = recorded
    view = LeRobotDataset("local/t", root=lowdim_view(src, tmp_path / "truth", tool_state=True, truth=True))
    ref = LeRobotDataset("local/r", root=lowdim_view(recorded_truth[0], tmp_path / "ref", tool_state=True))
    assert TRUTH_KEY not in view.meta.features
    assert view.meta.features["observation.environment_state"] == ref.meta.features["observation.environment_state"]
    from rx200_learn.envs.tool_state import tool_state

    source = LeRobotDataset("local/s", root=lowdim_view(src, tmp_path / "plain"))
    for i in (0, len(view) // 2, len(view) - 1):
        truth = source[i][TRUTH_KEY].numpy()
        expected = np.concatenate([truth, tool_state(source[i]["observation.state"].numpy(), truth, 16)])
        np.testing.assert_allclose(view[i]["observation.environment_state"].numpy(), expected, atol=1e-4)
    every = np.stack([view[i]["observation.environment_state"].numpy() for i in range(len(view))])
    np.testing.assert_allclose(view.meta.stats["observation.environment_state"]["mean"], every.mean(0), atol=1e-2)
    with pytest.raises(ConfigError, match="needs truth.environment_state"):
        lowdim_view(recorded_truth[0], tmp_path / "none", truth=True)


def test_tool_action_view_converts_actions_and_their_episode_stats(tmp_path):
    """tool_action=True: every frame's action is the FK of its joint targets, in LeRobot's loader too; the episodes'
    action stats are recomputed; the fingerprint tells it from a plain view; a dataset whose action is not the
    joint targets is refused."""
    import shutil

    import pyarrow.parquet as pq
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from rx200_learn.envs.tool_action import tool_from_joint_actions
    from rx200_learn.training.views import view_action_space

    plain = lowdim_view(SAMPLE, tmp_path / "plain")
    view = lowdim_view(SAMPLE, tmp_path / "tool", tool_action=True)
    assert view_action_space(view) == "tool" and view_action_space(plain) == "joint"
    with pytest.raises(ConfigError, match="two action spaces"):
        lowdim_view(SAMPLE, tmp_path / "both", tool_action=True, goal_action=True)
    with pytest.raises(ConfigError, match="goal points of observation.environment_state"):
        lowdim_view(SAMPLE, tmp_path / "goal", goal_action=True)  # this sample has no object state
    a, b = LeRobotDataset("local/p", root=plain), LeRobotDataset("local/t", root=view)
    for i in (0, len(a) // 2, len(a) - 1):
        want = tool_from_joint_actions(np.asarray(a[i]["action"], np.float64)[None])[0]
        np.testing.assert_allclose(np.asarray(b[i]["action"]), want, rtol=1e-5, atol=1e-3)
        assert np.array_equal(np.asarray(a[i]["observation.state"]), np.asarray(b[i]["observation.state"]))
    episodes = pq.read_table(next((view / "meta" / "episodes").rglob("*.parquet"))).to_pandas()
    frames = pq.read_table(next((view / "data").rglob("*.parquet"))).to_pandas()
    first = np.stack(frames[frames.episode_index == 0]["action"].to_numpy())
    np.testing.assert_allclose(episodes["stats/action/mean"][0], first.mean(0), rtol=1e-5)
    assert lowdim_view(SAMPLE, view, tool_action=True) == view  # reused
    other = tmp_path / "renamed"
    shutil.copytree(SAMPLE, other)
    info = json.loads((other / "meta" / "info.json").read_text())
    info["features"]["action"]["names"] = ["a", "b", "c", "d", "e", "f"]
    (other / "meta" / "info.json").write_text(json.dumps(info))
    with pytest.raises(ConfigError, match="computed from joint-target actions"):
        lowdim_view(other, tmp_path / "bad", tool_action=True)


def test_goal_view_puts_the_goals_cubes_first(tmp_path):
    """goal_action=True on a click_to_stack recording: environment_state with the pick cube in slot 0 and the top of
    the stack under the place point in slot 1, no other cube (rx200_learn.envs.goal_cubes), its stats recomputed;
    the view's layout for the checkpoint's GoalCubesFirst step."""
    import pyarrow.parquet as pq

    from rx200_learn.data.record import DatasetConfig, RecordConfig, record
    from rx200_learn.envs.goal_cubes import GoalCubesLayout, goal_cubes_first
    from rx200_learn.training.views import view_action_space, view_goal_cubes_layout

    src = tmp_path / "stack"
    record(RecordConfig(task="click_to_stack", level=1, episodes=1, seed=1, obs_width=64, obs_height=36,
                        progress=False, dataset=DatasetConfig(repo_id="local/s", root=str(src))))
    view = lowdim_view(src, tmp_path / "goal", goal_action=True)
    layout = view_goal_cubes_layout(view)
    assert view_action_space(view) == "goal" and layout == GoalCubesLayout(16, 4)
    assert view_goal_cubes_layout(lowdim_view(src, tmp_path / "plain")) is None

    def env_state(root):
        return np.concatenate([np.asarray(pq.read_table(f).column("observation.environment_state").to_pylist())
                               for f in sorted((root / "data").rglob("*.parquet"))]).astype(np.float32)

    before, after = env_state(src), env_state(view)
    np.testing.assert_array_equal(after, goal_cubes_first(before, layout))
    present = after[:, 4:80:5]  # the slots' present flags
    assert present[:, :2].all() and not present[:, 2:].any()  # the cube and its support in every frame
    assert (before[:, 4:80:5].sum(1) > 2).all()  # the source holds the stack's lower cubes as well
    assert (after[:, 7] > after[0, 2] + 30).all()  # slot 1: the stack's top, above the pick cube's centre at start
    stats = json.loads((view / "meta" / "stats.json").read_text())["observation.environment_state"]
    np.testing.assert_allclose(stats["mean"], after.mean(0), rtol=1e-4, atol=1e-3)
