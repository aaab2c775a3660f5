"""RealArmBackend (the recorder's --backend=real) and the scripted expert on the real-arm path, on the fakes."""

import numpy as np
import pytest
from hw_helpers import joints_of

from rx200_learn.hardware.errors import UnsafeMotionError
from rx200_learn.vision.object_state import PerceptionError


@pytest.fixture
def backend_of(follower, l515, vclock):
    from rx200_learn.cameras.l515.rx200_l515 import open_l515
    from rx200_learn.hardware.backend import RealArmBackend
    from rx200_learn.hardware.motion import Clock

    made = []

    def make(obs_width=320, obs_height=180, **kw):
        from rx200_learn.hardware.backend import camera_size

        (w, h), _ = camera_size(obs_width, obs_height)
        cam = open_l515(l515.serial, width=w, height=h)
        b = RealArmBackend(obs_width, obs_height, fps=30, robot=follower, camera=cam,
                           clock=Clock(vclock.now, vclock.sleep), **kw)
        made.append(b)
        return b

    yield make
    for b in made:
        b.camera.disconnect() if b.camera.is_connected else None


def test_observations_have_the_sim_envs_keys(backend_of, fake_arm, vclock, board_scene):
    b = backend_of(include_depth=True, max_episode_seconds=1.0)
    obs, info = b.reset(seed=7)
    assert set(obs) == {"pixels", "agent_pos", "environment_state", "depth"} and info["seed"] == 7
    assert obs["environment_state"].dtype == np.float32 and obs["environment_state"].shape == (b.state_size,)
    assert b.observation_space.contains(obs)
    present = obs["environment_state"][:5 * b.max_blocks].reshape(-1, 5)[:, 4]
    assert present.sum() == board_scene[4]  # every cube of the board in a slot
    assert obs["pixels"]["overhead"].shape == (180, 320, 3) and obs["pixels"]["overhead"].dtype == np.uint8
    assert obs["depth"]["overhead"].shape == (180, 320, 1) and obs["depth"]["overhead"].dtype == np.uint16
    assert obs["agent_pos"].dtype == np.float32 and obs["agent_pos"].shape == (6,)
    np.testing.assert_allclose(obs["agent_pos"][:5], joints_of(fake_arm), atol=3e-3)
    t0 = vclock.now()
    truncated = False
    for _ in range(30):
        obs, reward, terminated, truncated, info = b.step(np.append(joints_of(fake_arm), 1.0))
    assert vclock.now() - t0 == pytest.approx(1.0, abs=0.05) and truncated and not terminated
    with pytest.raises(UnsafeMotionError):
        b.step(np.full(6, np.nan))


def test_the_real_arm_is_an_arm_backend(backend_of):
    from rx200_learn.envs.backend import ArmBackend, is_sim

    b = backend_of(env_state=None, task="click_to_grab")
    assert isinstance(b, ArmBackend) and not is_sim(b) and b.unwrapped is b


def test_env_state_none_keeps_the_observations_without_the_state(backend_of):
    b = backend_of(env_state=None, task="click_to_grab")  # no clicks needed without environment_state
    obs, _ = b.reset()
    assert set(obs) == {"pixels", "agent_pos"} and "environment_state" not in b.observation_space.spaces


def test_a_4_3_observation_is_centre_cropped(backend_of):
    b = backend_of(obs_width=320, obs_height=240)
    obs, _ = b.reset()
    assert obs["pixels"]["overhead"].shape == (240, 320, 3)


def test_the_scripted_expert_runs_on_the_real_arm_path(backend_of, fake_arm, board_scene):
    from scripted_experts.real_arm import make_real_expert

    b = backend_of()
    obs, _ = b.reset()
    expert = make_real_expert("pick_and_sort", b)
    expert.reset(0)
    start = joints_of(fake_arm)
    for _ in range(60):
        obs, *_ = b.step(expert.select_action(obs))
    cal = expert.perception.calibration
    assert cal is not None and cal.reprojection_rms_px < 1.0  # calibrated from the L515 frames
    assert np.linalg.norm(cal.camera.position - board_scene[3].position) < 5.0
    assert len(expert.last_blocks) == board_scene[4]  # every block seen through the fake L515
    assert np.max(np.abs(joints_of(fake_arm) - start)) > 0.2  # and the arm is on its way


def test_click_to_grab_needs_its_clicks_on_the_real_arm(backend_of):
    from rx200_learn.errors import RX200Error
    from scripted_experts.real_arm import make_real_expert

    with pytest.raises(RX200Error, match="p1"):
        make_real_expert("click_to_grab", backend_of())


def test_click_to_grab_without_its_clicks_is_refused_before_anything_is_connected():
    from rx200_learn.errors import ConfigError
    from rx200_learn.hardware.backend import RealArmBackend

    no_arm = "/dev/no_such_port"  # refused before the port is opened
    with pytest.raises(ConfigError, match=r"needs goal=\{'p1': \[u, v\], 'p2': \[u, v\]\}.*env_state=None"):
        RealArmBackend(task="click_to_grab", port=no_arm)
    with pytest.raises(ConfigError, match="needs goal="):
        RealArmBackend(task="click_to_grab", goal={"p1": [640.0, 360.0]}, port=no_arm)
    with pytest.raises(ConfigError, match=r"goal\['p2'\] must be a pixel"):
        RealArmBackend(task="click_to_grab", goal={"p1": [640.0, 360.0], "p2": [float("nan"), 1.0]}, port=no_arm)
    with pytest.raises(ConfigError, match="the real arm has none"):
        RealArmBackend(task="pick_and_sort", env_state="truth", port=no_arm)


def test_the_goal_comes_from_the_clicks_located_on_the_depth(backend_of, board_scene):
    clicked = np.array([[600.0, 300.0], [700.0, 400.0]])  # pixels of the 1280x720 colour stream
    b = backend_of(task="click_to_grab", goal={"p1": clicked[0].tolist(), "p2": clicked[1].tolist()})
    obs, _ = b.reset()
    goal = obs["environment_state"][5 * b.max_blocks:5 * b.max_blocks + 4].reshape(2, 2)
    points = np.array([b.perception.locate(uv) for uv in clicked])
    np.testing.assert_allclose(goal, points[:, :2], atol=1e-3)
    uv, _ = board_scene[3].project(points)  # the true camera sees the located points under the clicks
    assert np.max(np.linalg.norm(uv - clicked, axis=1)) < 3.0
    b = backend_of(task="click_to_grab", goal={"p1": [5000.0, 300.0], "p2": [700.0, 400.0]})
    with pytest.raises(PerceptionError, match="could not locate the goal"):
        b.reset()


def test_torque_off_for_teaching_then_on_holds_where_the_hand_left_it(backend_of, fake_arm, vclock):
    b = backend_of()
    b.reset()
    b.set_torque(False)
    fake_arm.move_by_hand("waist", 0.5)
    b.set_torque(True)
    vclock.sleep(1.0)
    assert joints_of(fake_arm)[0] == pytest.approx(0.5, abs=3e-3)  # held there, no jump back


def test_the_recorder_points_the_backend_at_the_arm_through_the_environment(make_follower, fake_arm, l515, tmp_path,
                                                                           monkeypatch, vclock):
    from hw_helpers import PORT

    from rx200_learn.hardware.backend import RealArmBackend
    from rx200_learn.hardware.motion import Clock

    robot = make_follower()  # the operator calibrated this arm (id "test") before
    robot.arm.connect()
    robot.calibrate()
    robot.arm.disconnect(torque_off=True)
    for k, v in {"RX200_PORT": PORT, "RX200_ROBOT_ID": "test", "RX200_CALIBRATION_DIR": str(tmp_path / "cal"),
                 "RX200_CAMERA": l515.serial}.items():
        monkeypatch.setenv(k, v)
    b = RealArmBackend(obs_width=320, obs_height=180, fps=30, include_depth=False, task="pick_and_sort",
                       env_state="perceived", clock=Clock(vclock.now, vclock.sleep))  # what rx200_learn.data passes
    try:
        assert b.robot.config.port == PORT and b.robot.is_connected and b.camera.is_connected
        obs, _ = b.reset()
        assert obs["pixels"]["overhead"].shape == (180, 320, 3) and obs["environment_state"].shape == (b.state_size,)
    finally:
        b.robot.config.sleep_on_disconnect = False
        b.close()


def test_the_frames_task_is_the_tasks_instruction():
    from rx200_learn.hardware.backend import instruction_for

    assert instruction_for("pick_and_sort") == "sort the blocks: small ones to the left, large ones to the right"
    assert instruction_for("teach_and_repeat") == "teach_and_repeat"  # names the sampled blocks: not on the arm
    assert instruction_for("put the red cube on the tag") == "put the red cube on the tag"


def test_rx200_record_backend_real_records_the_perceived_state(backend_of, tmp_path):
    from rx200_learn.data.record import DatasetConfig, RecordConfig, plan
    from rx200_learn.errors import ConfigError
    from rx200_learn.schema import ENV_STATE_KEY, TRUTH_KEY

    def config(**kw):
        dataset = DatasetConfig(root=str(tmp_path / "ds"), environment_state=kw.pop("environment_state", True))
        return RecordConfig(**{"task": "pick_and_sort", "backend": "real", "dataset": dataset, **kw})

    p = plan(config())
    assert p.backend.env_state == "perceived" and TRUTH_KEY not in p.features
    assert p.features[ENV_STATE_KEY]["names"] == backend_of(task="pick_and_sort").environment_state_names
    p = plan(config(environment_state=False))
    assert p.backend.env_state is None and ENV_STATE_KEY not in p.features
    with pytest.raises(ConfigError, match="no simulator truth"):
        plan(config(env_state="truth"))
    with pytest.raises(ConfigError, match="clicks"):
        plan(config(task="click_to_grab"))
    assert plan(config(task="click_to_grab", environment_state=False)).backend.env_state is None
    assert not list(tmp_path.glob("ds*"))  # nothing written
