"""Keyboard teleop (keys fed programmatically) and click targets, recorded like the expert's episodes."""

import io

import gymnasium as gym
import numpy as np
import pytest
from data_helpers import load, small_config, table

import rx200_learn  # noqa: F401
from rx200_learn.data.episode import run_episode
from rx200_learn.data.record import record
from rx200_learn.data.sources import ClickSourceConfig, KeyboardSourceConfig
from rx200_learn.data.sources.click import ClickSource, to_colour_pixel
from rx200_learn.data.sources.teleop import KeyboardTeleop
from rx200_learn.envs.registration import env_id
from rx200_learn.errors import ConfigError
from rx200_learn.kinematics import forward
from rx200_learn.schema import ACTION_KEY, ACTION_NAMES, STATE_KEY, dataset_features
from rx200_learn.tasks.registry import make_task
from rx200_learn.teleoperators.rx200_keyboard.keyboard import HOME, ScriptedKeys


def test_keyboard_teleop_jogs_the_tool_through_the_ik(tmp_path):
    script = [""] * 45 + ["d"] * 10 + ["rr"] * 2 + ["c"] + [""] * 45 + ["\n"]
    s = record(small_config(tmp_path / "kb", episodes=1, keep_failures=True,
                            source=KeyboardSourceConfig(script=script)))
    assert s["attempted"] == 1 and s["records"][0]["source"] == "keyboard"
    root = tmp_path / ("kb" if s["kept"] else "kb-failures")
    t = table(root)
    assert len(t) == len(script) + 15  # Enter ends the episode after the blocks settle
    q_end = np.stack(t[STATE_KEY])[-1]
    tool = forward(q_end[:5])[:3, 3]
    np.testing.assert_allclose(tool, [HOME[0] + 50.0, HOME[1], HOME[2] + 20.0], atol=3.0)  # 10 x 5 mm right, 4 up
    actions = np.stack(t[ACTION_KEY])
    assert actions[0, 5] == 1.0 and actions[-1, 5] == 0.0  # 'c' closed the gripper
    assert load(root, "local/test" + ("" if s["kept"] else "-failures")).meta.features[ACTION_KEY]["names"][5] \
        == "gripper.pos"


def test_keyboard_live_view_streams_each_step_to_lerobots_viewer(tmp_path, monkeypatch):
    import socket

    import lerobot.utils.visualization_utils as viz

    shown = []
    real_log = viz.log_visualization_data
    monkeypatch.setattr(viz, "log_visualization_data", lambda mode, **kw: (shown.append((mode, kw)),
                                                                            real_log(mode, **kw)))
    with socket.socket() as s:  # a free port for the Foxglove WebSocket
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    script = [""] * 5 + ["\n"]
    s = record(small_config(tmp_path / "kb", episodes=1, keep_failures=True, source=KeyboardSourceConfig(
        script=script, display="foxglove", display_port=port)))
    assert s["attempted"] == 1
    frames = len(table(tmp_path / ("kb" if s["kept"] else "kb-failures")))
    assert len(shown) == frames == len(script) + 15 and {m for m, _ in shown} == {"foxglove"}  # one per step
    observation, action = shown[0][1]["observation"], shown[0][1]["action"]
    assert observation["overhead"].shape == (36, 64, 3) and list(action) == list(ACTION_NAMES)
    bad = KeyboardSourceConfig(script=script, display="vnc")
    with pytest.raises(ConfigError, match="rerun or foxglove"):
        bad.check("sim")


def test_keyboard_readout_names_the_nearest_cube_and_the_goal():
    state = np.zeros(5 * 2 + 4, np.float32)
    state[0:5] = [100, 250, 15, 0, 1]  # block 0 present
    state[5:10] = [0, 260, 15, 0, 0]  # block 1 absent: not named although nearer
    state[10:14] = [100, 250, -80, 200]  # goal points: pick (100, 250), place (-80, 200)
    out = io.StringIO()
    p = KeyboardTeleop(ScriptedKeys([""]), realtime=False, out=out, layout=(2, 4))
    p.select_action({"agent_pos": np.zeros(6, np.float32), "environment_state": state})
    line = out.getvalue()
    assert "cube (100, 250, 15) 168 mm" in line  # from HOME (0, 250, 150): hypot(100, 135)
    assert "goal (100, 250) 100 mm" in line and "goal (-80, 200) 94 mm" in line


def test_keyboard_readout_and_unreachable_targets():
    out = io.StringIO()
    p = KeyboardTeleop(ScriptedKeys(["w" * 200]), fps=30, realtime=False, out=out)
    a = p.select_action({"agent_pos": np.zeros(6, np.float32)})
    assert a.shape == (6,) and a.dtype == np.float32
    assert "unreachable" in out.getvalue()  # 1 m forward is out of reach: the target stops at the last good one
    assert 250.0 < p.target[1] < 250.0 + 5 * 200


def _obs_pixel(uv, image, colour):
    """A colour-stream pixel -> the dataset image's pixel (the inverse of to_colour_pixel)."""
    return [(uv[0] - colour.cx) * image.fx / colour.fx + image.cx,
            (uv[1] - colour.cy) * image.fy / colour.fy + image.cy]


def test_click_source_moves_the_clicked_block_to_the_clicked_point(tmp_path):
    # the task's own click pixels (1280x720 stream), turned into pixels of the 64x36 dataset image
    goal = make_task("click_to_grab", 1).sample_episode(np.random.default_rng(0)).goal
    from rx200_learn.sim.world import SimConfig, SimWorld

    w = SimWorld(SimConfig(obs_width=64, obs_height=36))
    image, colour = w.observation_intrinsics(), w.camera.intrinsics
    w.close()
    clicks = [[*_obs_pixel(goal["p1"], image, colour), *_obs_pixel(goal["p2"], image, colour)]]
    np.testing.assert_allclose(to_colour_pixel(clicks[0][:2], image, colour), goal["p1"], atol=1e-9)
    s = record(small_config(tmp_path / "click", episodes=1, source=ClickSourceConfig(mode="list", clicks=clicks)))
    assert s["kept"] == 1 and s["records"][0]["source"] == "click_list"


def test_click_prompt_reads_pixels_and_saves_the_frame(tmp_path):
    goal = make_task("click_to_grab", 1).sample_episode(np.random.default_rng(0)).goal
    env = gym.make(env_id("click_to_grab"), obs_width=64, obs_height=36)
    try:
        w = env.unwrapped.world
        image, colour = w.observation_intrinsics(), w.camera.intrinsics
        line = " ".join(f"{v:.3f}" for v in [*_obs_pixel(goal["p1"], image, colour),
                                             *_obs_pixel(goal["p2"], image, colour)])
        answers = iter(["not numbers", line, ""])
        out = io.StringIO()
        src = ClickSource("prompt", [], str(tmp_path / "frame.png"), read_line=lambda: next(answers), out=out)
        frames = []
        r = run_episode(env, lambda: src.policy(env, 0, 0), 0, 30, dataset_features(36, 64, None), frames.append)
        assert r.success and len(frames) == r.frames
        assert (tmp_path / "frame.png").is_file() and "four numbers please" in out.getvalue()
    finally:
        env.close()
