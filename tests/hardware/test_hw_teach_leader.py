"""Teach and repeat on the fake arm, and the leader arm as a teleoperator."""

import json

import numpy as np
import pytest
from hw_helpers import PORT, ZeroPoseHelper, joints_of, report_of

from rx200_learn.schema import ACTION_NAMES
from rx200_learn.scripts.rx200_teach import main

POSES = [([0.3, -0.4, 0.6, 0.9, 0.2], 1.0), ([0.3, -0.1, 0.6, 0.9, 0.2], 0.0), ([-0.4, -0.5, 0.4, 0.8, 0.0], 1.0)]
JOINTS = ("waist", "shoulder", "elbow", "wrist_angle", "wrist_rotate")


@pytest.fixture
def factory(make_follower):
    def make(cfg, clock):
        robot = make_follower()
        robot.arm.connect()  # calibrated once by the operator
        robot.calibrate()
        robot.arm.disconnect(torque_off=True)
        return robot

    return make


def test_teach_records_waypoints_moved_by_hand_then_repeat_follows_them(factory, fake_arm, vclock, tmp_path, capsys):
    from rx200_learn.hardware.motion import Clock

    closed, opened = fake_arm.gripper_limits
    answers = iter([""] + [""] * len(POSES) + ["u", "", "q"])  # start, 3 records, undo, record again, quit
    step = {"k": 0}

    def prompt(message):
        answer = next(answers)
        if "Enter = record" in message and answer == "" and step["k"] < len(POSES):
            q, g = POSES[step["k"]]
            for j, v in zip(JOINTS, q, strict=True):
                fake_arm.move_by_hand(j, v)
            fake_arm.move_by_hand("gripper", opened if g else closed)
            step["k"] += 1
        return answer

    clock = Clock(vclock.now, vclock.sleep)
    out = tmp_path / "taught.json"
    assert main([f"--port={PORT}", f"--output={out}"], robot_factory=factory, clock=clock, prompt=prompt) == 0
    taught = np.array(json.loads(out.read_text())["waypoints"])
    assert taught.shape == (3, 6)  # the third was undone and recorded again at the same pose
    np.testing.assert_allclose(taught[:, :5], [p for p, _ in POSES], atol=3e-3)
    np.testing.assert_allclose(taught[:, 5], [g for _, g in POSES], atol=0.02)
    capsys.readouterr()

    seen = []
    orig = fake_arm._start_move

    def spy(s):  # where the arm is asked to go: every waypoint, by one profile each
        orig(s)
        if s.id == 1 and s.get("Profile_Velocity") >= 2000:
            seen.append(s.goal_joint)

    fake_arm._start_move = spy
    assert main([f"--port={PORT}", f"--repeat={out}"], robot_factory=factory, clock=clock) == 0
    report = report_of(capsys.readouterr().out)
    assert report["waypoints_reached"] == 3 and report["resting"] and report["torque_off"]
    assert [round(x, 2) for x in seen[:3]] == [0.3, 0.3, -0.4]  # paper timing: >= 2 s a move
    np.testing.assert_allclose(joints_of(fake_arm), [0.0, -1.80, 1.55, 0.8, 0.0], atol=0.08)


def test_repeat_refuses_a_path_through_the_board(factory, fake_arm, vclock, tmp_path, capsys):
    from rx200_learn.hardware.motion import Clock
    from rx200_learn.hardware.teach import save_waypoints

    path = save_waypoints(tmp_path / "bad.json", [np.array([0.0, 0.9, 0.6, 1.4, 0.0, 1.0])])
    before = joints_of(fake_arm)
    assert main([f"--port={PORT}", f"--repeat={path}"], robot_factory=factory, clock=Clock(vclock.now, vclock.sleep)) \
        == 2
    assert "the tool goes below" in capsys.readouterr().err
    vclock.sleep(5.0)
    np.testing.assert_allclose(joints_of(fake_arm), before, atol=2e-3)  # nothing moved
    assert not any(s.get("Torque_Enable") for s in fake_arm.servos.values())  # it rested at sleep: torque off


def test_the_leader_arm_reads_in_the_followers_action_keys(fake_arm, tmp_path):
    from rx200_learn.teleoperators.rx200_leader.config_rx200_leader import RX200LeaderConfig
    from rx200_learn.teleoperators.rx200_leader.rx200_leader import RX200Leader

    leader = RX200Leader(RX200LeaderConfig(port=PORT, id="lead", calibration_dir=tmp_path), prompt=ZeroPoseHelper(
        fake_arm))
    assert tuple(leader.action_features) == ACTION_NAMES
    leader.connect()
    try:
        assert not any(s.get("Torque_Enable") for s in fake_arm.servos.values())  # limp: moved by hand
        for j, v in zip(JOINTS, POSES[0][0], strict=True):
            fake_arm.move_by_hand(j, v)
        fake_arm.move_by_hand("gripper", fake_arm.gripper_limits[0])
        action = leader.get_action()
        assert tuple(action) == ACTION_NAMES
        np.testing.assert_allclose([action[k] for k in ACTION_NAMES[:5]], POSES[0][0], atol=3e-3)
        assert action["gripper.pos"] == pytest.approx(0.0, abs=0.02)
    finally:
        leader.disconnect()


def test_ctrl_c_while_teaching_keeps_the_waypoints(factory, vclock, tmp_path):
    from rx200_learn.hardware.motion import Clock

    answers = iter(["", ""])

    def prompt(message):
        try:
            return next(answers)
        except StopIteration:
            raise KeyboardInterrupt from None

    out = tmp_path / "t.json"
    assert main([f"--port={PORT}", f"--output={out}"], robot_factory=factory, clock=Clock(vclock.now, vclock.sleep),
                prompt=prompt) == 0
    assert len(json.loads(out.read_text())["waypoints"]) == 1


@pytest.mark.parametrize("signals", [("SIGTERM",), ("SIGHUP",), ("SIGINT", "SIGINT"), ("SIGINT", "SIGTERM")],
                         ids=["term", "hup", "int-int", "int-term"])
def test_stop_signals_mid_repeat_hold_rest_and_torque_off_at_rest(signals, factory, fake_arm, vclock, tmp_path,
                                                                  capsys):
    """rx200-teach --repeat told to stop mid-motion by a service manager, a closed terminal or a second Ctrl-C:
    the arm holds, goes to the sleep pose, torque goes off only once it rests; exit 130."""
    import os
    import signal

    from rx200_learn.hardware.motion import Clock
    from rx200_learn.hardware.teach import save_waypoints

    path = save_waypoints(tmp_path / "w.json", [np.array([*q, g]) for q, g in POSES])
    sent = []

    def sleep(dt):
        vclock.sleep(dt)
        if not sent and any(abs(j) > 0.15 for j in joints_of(fake_arm)[:1]):  # on its way to the first waypoint
            sent.append(fake_arm.clock.now())
            for name in signals:
                os.kill(os.getpid(), getattr(signal, name))

    def signalling(cfg, clock):
        robot = factory(cfg, clock)
        robot.clock = clock  # the arm's own waits go through sleep()
        return robot

    handlers = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)}
    code = main([f"--port={PORT}", f"--repeat={path}"], robot_factory=signalling, clock=Clock(vclock.now, sleep))
    out, err = capsys.readouterr()
    report = report_of(out)
    assert code == 130 and report["status"] == "interrupted" and report["waypoints_reached"] == 0
    assert report["resting"] and report["torque_off"]
    np.testing.assert_allclose(joints_of(fake_arm), [0.0, -1.80, 1.55, 0.8, 0.0], atol=0.08)
    assert ("already stopping" in err) == (len(signals) > 1)
    assert {s: signal.getsignal(s) for s in handlers} == handlers
    after = [e for e in fake_arm.log if e[0] >= sent[0]]
    goals = [t for t, _id, reg, _v in after if reg == "Goal_Position"]
    offs = [t for t, _id, reg, v in after if reg == "Torque_Enable" and not v]
    assert goals and offs and min(offs) >= max(goals)  # moved to rest first; torque off only once there
