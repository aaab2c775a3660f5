"""RX200Follower on the protocol-level fake: ids, models, drive modes, shadow, conversions, limits, errors."""

import numpy as np
import pytest
from hw_helpers import PORT, joints_of

from rx200_learn.hardware.errors import HardwareError, ServoError, UnsafeMotionError
from rx200_learn.schema import ACTION_NAMES


def test_features_match_the_sim_env(make_follower):
    robot = make_follower()
    assert tuple(robot.action_features) == ACTION_NAMES
    assert tuple(robot.observation_features) == ACTION_NAMES


def test_connect_calibrates_at_the_zero_pose_and_sets_up_the_servos(follower, fake_arm):
    s = fake_arm.servos
    assert [s[i].get("Model_Number") for i in range(1, 8)] == [1060, 1020, 1020, 1020, 1060, 1060, 1060]
    assert [s[i].get("Drive_Mode") for i in range(1, 8)] == [4, 4, 5, 5, 5, 4, 4]  # time-based + reversed
    assert [s[i].get("Operating_Mode") for i in range(1, 8)] == [3] * 6 + [16]  # gripper in PWM mode
    assert s[3].get("Secondary_ID") == 2 and all(s[i].get("Secondary_ID") == 255 for i in (1, 2, 4, 5, 6, 7))
    assert (s[2].get("Min_Position_Limit"), s[2].get("Max_Position_Limit")) == (820, 3333)
    assert (s[4].get("Min_Position_Limit"), s[4].get("Max_Position_Limit")) == (820, 3106)
    assert all(s[i].get("Torque_Enable") == 1 for i in range(1, 8))
    # the fitted offsets cancel the arm's assembly errors, so the measured joints are the true ones
    obs = follower.get_observation()
    np.testing.assert_allclose([obs[k] for k in ACTION_NAMES[:5]], joints_of(fake_arm), atol=2e-3)
    assert obs["gripper.pos"] > 0.95
    assert not fake_arm.rejected


GOAL = 116  # Goal_Position address


def test_torque_on_does_not_move_the_arm(make_follower, fake_arm):
    before = joints_of(fake_arm)
    robot = make_follower()
    robot.connect()
    fake_arm.clock.sleep(1.0)
    np.testing.assert_allclose(joints_of(fake_arm), before, atol=2e-3)


def test_actions_move_the_arm_and_the_shadow_is_never_commanded_on_its_own(follower, fake_arm):
    target = np.array([0.3, -1.6, 1.3, 0.6, -0.2])
    for _ in range(40):  # 40 streamed goals at 30 Hz
        follower.send_action({**dict(zip(ACTION_NAMES[:5], target, strict=True)), "gripper.pos": 1.0})
        fake_arm.clock.sleep(1 / 30)
    np.testing.assert_allclose(joints_of(fake_arm), target, atol=3e-3)
    assert not [a for a in fake_arm.addressed if a[1] == 3 and a[2] == GOAL]  # never Goal_Position to id 3
    s2, s3 = fake_arm.servos[2], fake_arm.servos[3]
    assert s3.get("Torque_Enable") and not s3.get("Hardware_Error_Status")  # no fight
    assert abs(s3.joint_from_present(s3.get("Goal_Position")) - target[1]) < 2e-3  # followed id 2 via Secondary_ID
    assert s2.get("Profile_Velocity") == 100 and s2.get("Profile_Acceleration") == 30


def test_the_command_stream_never_exceeds_the_velocity_limits(follower, fake_arm):
    q = joints_of(fake_arm)
    sent = []
    for k in range(30):  # ask for a 1 rad waist jump every frame
        q_goal = q + np.array([1.0, 0, 0, 0, 0]) * (k + 1)
        sent.append(follower.send_action({**dict(zip(ACTION_NAMES[:5], q_goal, strict=True)), "gripper.pos": 1.0}))
        fake_arm.clock.sleep(1 / 30)
    waist = np.array([s["waist.pos"] for s in sent])
    assert np.max(np.diff(waist)) * 30 <= np.pi + 0.01  # rad/s
    assert waist[-1] > 2.0  # but it does get there at the limit speed


def test_actions_are_clipped_to_the_joint_limits_and_per_step(follower, fake_arm):
    start = joints_of(fake_arm)
    sent = follower.send_action({**dict(zip(ACTION_NAMES[:5], [0.0, 3.0, 1.55, 0.8, 0.0], strict=True)),
                                 "gripper.pos": 2.0})
    lead = follower.max_lead  # 0.1 s at the velocity limits
    assert sent["shoulder.pos"] == pytest.approx(start[1] + lead[1], abs=2e-3)  # one step toward the goal, no more
    assert sent["gripper.pos"] == 1.0
    for _ in range(200):
        sent = follower.send_action({**dict(zip(ACTION_NAMES[:5], [0.0, 3.0, 1.55, 0.8, 0.0], strict=True)),
                                     "gripper.pos": 1.0})
        fake_arm.clock.sleep(0.1)
    assert sent["shoulder.pos"] == pytest.approx(1.97222, abs=2e-3)  # stops at the limit
    assert joints_of(fake_arm)[1] <= 1.97222 + 1e-3
    assert not fake_arm.rejected  # the servo never had to refuse a goal


@pytest.mark.parametrize("bad", [float("nan"), float("inf")])
def test_non_finite_actions_are_refused_before_anything_is_sent(follower, fake_arm, bad):
    n = len(fake_arm.addressed)
    action = {k: 0.0 for k in ACTION_NAMES} | {"elbow.pos": bad}
    with pytest.raises(UnsafeMotionError, match="non-finite"):
        follower.send_action(action)
    with pytest.raises(UnsafeMotionError, match="lacks"):
        follower.send_action({"waist.pos": 0.0})
    assert len(fake_arm.addressed) == n


def test_a_servo_error_is_reported_by_name(follower, fake_arm):
    fake_arm.inject_error(4)
    with pytest.raises(ServoError, match=r"elbow \(id 4\): overload"):
        follower.get_observation()


def test_a_missing_servo_is_named_at_connect(make_follower, fake_arm):
    fake_arm.missing = {5}
    with pytest.raises(HardwareError, match=r"Missing motor IDs:\n  - 5"):
        make_follower().connect()


def test_factory_offsets_leave_shoulder_and_shadow_apart_and_torque_off(make_follower, fake_arm):
    robot = make_follower(calibration_mode="factory")
    with pytest.raises(HardwareError, match="would fight"):
        robot.connect()
    assert not any(fake_arm.servos[i].get("Torque_Enable") for i in range(1, 8))


def test_a_wrongly_reversed_servo_is_caught_by_the_sleep_pose_check(make_follower, fake_arm):
    robot = make_follower(reversed_joints=["wrist_angle"])  # the elbow is reversed on the arm
    with pytest.raises(HardwareError, match="elbow reads .* counts the wrong way"):
        robot.connect()


def test_disconnect_goes_to_sleep_then_turns_the_torque_off(follower, fake_arm):
    follower.move_to([0.2, -0.5, 0.5, 0.3, 0.1])
    np.testing.assert_allclose(joints_of(fake_arm), [0.2, -0.5, 0.5, 0.3, 0.1], atol=0.08)
    follower.disconnect()
    np.testing.assert_allclose(joints_of(fake_arm), [0.0, -1.80, 1.55, 0.8, 0.0], atol=0.08)
    torque_offs = [t for t, _, reg, v in fake_arm.log if reg == "Torque_Enable" and v == 0]
    last_goal = max(t for t, _, reg, _ in fake_arm.log if reg == "Goal_Position")
    assert torque_offs and min(torque_offs[-7:]) > last_goal  # torque off only after the last move ended ...
    assert not any(fake_arm.servos[i].get("Torque_Enable") for i in range(1, 8))  # ... and on every servo


def test_the_gripper_closes_on_a_block_in_pwm_mode_and_reads_like_the_sim(follower, fake_arm):
    from rx200_learn.hardware.servos import horn_from_finger

    fake_arm.object_horn = float(horn_from_finger(25.0 / 2 + 9.0))  # a 25 mm cube between the pads
    q = joints_of(fake_arm)
    for _ in range(30):
        follower.send_action({**dict(zip(ACTION_NAMES[:5], q, strict=True)), "gripper.pos": 0.0})
        fake_arm.clock.sleep(1 / 30)
    assert fake_arm.servos[7].get("Goal_PWM") == -250  # keeps squeezing at 150 + 200 * 0.5
    assert follower.get_observation()["gripper.pos"] == pytest.approx((25 - 12) / 44, abs=0.01)


def test_the_lerobot_calibrate_flow(make_follower, fake_arm):
    """lerobot-calibrate: connect(calibrate=False) with no calibration, calibrate(), disconnect(); then a normal
    connect uses the saved file."""
    robot = make_follower()
    robot.connect(calibrate=False)
    assert not any(s.get("Torque_Enable") for s in fake_arm.servos.values())
    with pytest.raises(HardwareError, match="lerobot-calibrate"):
        robot.send_action(dict.fromkeys(ACTION_NAMES, 0.0))
    robot.calibrate()
    robot.disconnect()
    assert robot.calibration_fpath.is_file()
    again = make_follower()
    again.connect(calibrate=False)
    assert all(fake_arm.servos[i].get("Torque_Enable") for i in range(1, 8))
    np.testing.assert_allclose([again.get_observation()[k] for k in ACTION_NAMES[:5]], joints_of(fake_arm), atol=2e-3)


def test_lerobot_record_flags_build_a_follower_with_the_overhead_camera(fake_arm, l515, tmp_path):
    """What lerobot-record does with our flags: parse (plugins), build the robot by its type, observe."""
    import draccus
    from hw_helpers import ZeroPoseHelper
    from lerobot.robots.utils import make_robot_from_config
    from lerobot.scripts.lerobot_record import RecordConfig
    from lerobot.utils.import_utils import register_third_party_plugins

    register_third_party_plugins()
    cfg = draccus.parse(RecordConfig, args=[
        "--robot.type=rx200_follower", f"--robot.port={PORT}", "--robot.id=rec",
        f"--robot.calibration_dir={tmp_path}",
        f"--robot.cameras={{overhead: {{type: rx200_l515, serial_number_or_name: '{l515.serial}', width: 320, "
        f"height: 180, fps: 30}}}}",
        "--teleop.type=rx200_leader", "--teleop.port=/dev/leader", "--dataset.repo_id=local/x",
        f"--dataset.root={tmp_path / 'ds'}", "--dataset.single_task=sort", "--dataset.push_to_hub=false"])
    robot = make_robot_from_config(cfg.robot)
    assert type(robot).__name__ == "RX200Follower"
    assert robot.observation_features == {**dict.fromkeys(ACTION_NAMES, float), "overhead": (180, 320, 3)}
    robot.prompt = ZeroPoseHelper(fake_arm)
    robot.connect()
    try:
        obs = robot.get_observation()
        assert obs["overhead"].shape == (180, 320, 3) and set(obs) == set(robot.observation_features)
    finally:
        robot.config.sleep_on_disconnect = False
        robot.disconnect()


def test_a_stop_near_the_board_lifts_the_tool_first(follower, fake_arm):
    from rx200_learn.kinematics import forward, inverse

    low = inverse([120.0, 260.0, 20.0], -np.pi / 2, 0.0)[0]
    follower.move_to(low)
    heights = []
    orig = fake_arm._start_move

    def spy(s):
        orig(s)
        if s.id == 1:
            heights.append(forward(np.array([fake_arm.servos[i].joint_from_present(fake_arm.servos[i].get(
                "Goal_Position")) for i in (1, 2, 4, 5, 6)]))[2, 3])

    fake_arm._start_move = spy
    report = follower.stop_and_rest()
    assert report.torque_off
    moves = [h for h in heights if h > 25.0]  # goals after the hold (which stays at 20 mm)
    assert moves[0] == pytest.approx(20.0 + 60.0, abs=1.0)  # straight up 60 mm first, then to sleep
    np.testing.assert_allclose(joints_of(fake_arm), [0.0, -1.80, 1.55, 0.8, 0.0], atol=0.08)


def test_recover_port_drops_what_a_cut_off_transaction_left_in_the_port(follower, fake_arm):
    expected = follower.arm.present_ticks()
    with fake_arm.lock:
        fake_arm._status(1, 0, (1234).to_bytes(4, "little"))  # a late Present_Position of id 1 ...
        late = bytes(fake_arm.rx)
        fake_arm.rx.clear()
    fake_arm.pty.send_unasked(late + late[:9])  # ... and the start of another
    follower.arm.recover_port()
    assert fake_arm.pty.pending() == 0
    assert follower.arm.present_ticks() == expected
