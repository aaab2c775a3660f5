"""rx200-replay: the safety checks refuse unsafe episodes before anything moves; Ctrl-C and servo errors end at
rest with the torque off; the dry run reports recorded vs reached joints."""

import os
import signal

import numpy as np
import pytest
from hw_helpers import PORT, expert_like_episode, joints_of, report_of, write_dataset

from rx200_learn.hardware.safety import trajectory_problems
from rx200_learn.kinematics import forward
from rx200_learn.scripts.rx200_replay import main

SLEEP = [0.0, -1.80, 1.55, 0.8, 0.0]


@pytest.fixture(scope="module")
def episode():
    return expert_like_episode()


@pytest.fixture
def dataset(tmp_path, episode):
    actions, states = episode
    return write_dataset(tmp_path / "ds", [(actions, states), (actions[:40], states[:40])])


@pytest.fixture
def replay(make_follower, vclock):
    """Run rx200-replay --backend=real on the fake arm; returns (exit code, report, built robots)."""
    from rx200_learn.hardware.motion import Clock

    built = []

    def factory(cfg, clock):
        robot = make_follower()
        robot.config.sleep_on_disconnect = False
        robot.arm.connect()  # the operator ran lerobot-calibrate before
        robot.calibrate()
        robot.arm.disconnect(torque_off=True)
        built.append(robot)
        return robot

    def run(root, *args, on_frame=None, capsys=None):
        code = main([f"--dataset.root={root}", "--backend=real", f"--port={PORT}", *args],
                    robot_factory=factory, clock=Clock(vclock.now, vclock.sleep), on_frame=on_frame)
        return code, built

    return run


def test_a_safe_episode_replays_and_ends_resting(dataset, replay, fake_arm, episode, capsys):
    code, _ = replay(dataset)
    captured = capsys.readouterr()
    assert code == 0, captured.err
    report = report_of(captured.out)
    assert code == 0 and report["status"] == "done" and report["replayed"] == len(episode[0])
    dev = report["reached_vs_commanded"]  # lags the command by about one streamed profile (0.1 s)
    assert max(dev["mean"][j] for j in ("waist", "shoulder", "elbow", "wrist_angle")) < 0.08  # 0.6 rad/s x 0.1 s
    assert max(dev["max"][j] for j in ("waist", "shoulder", "elbow", "wrist_angle")) < 0.25
    assert report["stop"]["torque_off"] and report["stop"]["resting"]
    np.testing.assert_allclose(joints_of(fake_arm), SLEEP, atol=0.08)
    assert not any(s.get("Torque_Enable") for s in fake_arm.servos.values())
    assert not fake_arm.rejected and not any(s.get("Hardware_Error_Status") for s in fake_arm.servos.values())


def _unsafe(episode, kind):
    a = episode[0].copy()
    if kind == "limit":
        a[50, 2] = 1.8  # elbow beyond 1.623 rad
    elif kind == "fast":
        a[50:, 0] += 0.4  # a 0.4 rad waist jump in one frame: 12 rad/s
    elif kind == "board":
        q = np.array([0.0, 0.9, 0.6, 1.4, 0.0])
        assert forward(q)[2, 3] < 0
        a[60:, :5] = q
    return a


@pytest.mark.parametrize(("kind", "message"), [("limit", "elbow outside its limits"), ("fast", "waist too fast"),
                                               ("board", "the tool goes below")])
def test_unsafe_episodes_are_refused_before_anything_moves(tmp_path, episode, replay, fake_arm, kind, message,
                                                           capsys):
    bad = _unsafe(episode, kind)
    root = write_dataset(tmp_path / kind, [(bad, bad)])
    code, built = replay(root)
    assert code == 2 and message in capsys.readouterr().err
    assert not built and not fake_arm.addressed  # the arm was never even connected


def test_velocity_scale_makes_a_fast_episode_safe(episode):
    a = episode[0]
    fast = np.repeat(a[::3], 1, axis=0)  # every 3rd frame: 3x the speed
    assert any("too fast" in p for p in trajectory_problems(fast, 30.0))
    assert not [p for p in trajectory_problems(fast, 30.0, time_scale=0.5) if "too fast" in p]


def test_ctrl_c_stops_holds_and_rests(dataset, replay, fake_arm, capsys):
    def on_frame(k):
        if k == 20:
            os.kill(os.getpid(), signal.SIGINT)

    handler = signal.getsignal(signal.SIGINT)
    code, _ = replay(dataset, on_frame=on_frame)
    report = report_of(capsys.readouterr().out)
    assert code == 130 and report["status"] == "interrupted" and 20 <= report["replayed"] <= 22
    assert report["stop"]["resting"] and report["stop"]["torque_off"]
    np.testing.assert_allclose(joints_of(fake_arm), SLEEP, atol=0.08)
    assert signal.getsignal(signal.SIGINT) is handler  # the handler is put back


@pytest.mark.parametrize("signals", [(signal.SIGTERM,), (signal.SIGHUP,), (signal.SIGINT, signal.SIGINT),
                                     (signal.SIGINT, signal.SIGTERM)], ids=["term", "hup", "int-int", "int-term"])
def test_stop_signals_mid_motion_hold_rest_and_torque_off_at_rest(signals, dataset, replay, fake_arm, capsys):
    """SIGTERM (a service manager), SIGHUP (a closed terminal) and a second signal while stopping all end as one
    Ctrl-C does: the replay stops, the arm goes to the sleep pose, torque goes off only once it rests."""
    signalled = []

    def on_frame(k):
        if k == 20:
            signalled.append(fake_arm.clock.now())
            for sig in signals:
                os.kill(os.getpid(), sig)

    handlers = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)}
    code, _ = replay(dataset, on_frame=on_frame)
    out, err = capsys.readouterr()
    report = report_of(out)
    assert code == 130 and report["status"] == "interrupted" and 20 <= report["replayed"] <= 22
    assert report["stop"]["resting"] and report["stop"]["torque_off"]
    np.testing.assert_allclose(joints_of(fake_arm), SLEEP, atol=0.08)
    assert not any(s.get("Torque_Enable") for s in fake_arm.servos.values())
    assert ("already stopping" in err) == (len(signals) > 1)
    assert {s: signal.getsignal(s) for s in handlers} == handlers  # the handlers are put back
    after = [e for e in fake_arm.log if e[0] >= signalled[0]]
    goals = [t for t, _id, reg, _v in after if reg == "Goal_Position"]
    offs = [t for t, _id, reg, v in after if reg == "Torque_Enable" and not v]
    assert goals and offs and min(offs) >= max(goals)  # moved to rest first; torque off only once there


def test_a_servo_error_mid_replay_stops_and_rests_without_the_limp_servo(dataset, replay, fake_arm, capsys):
    def on_frame(k):
        if k == 30:
            fake_arm.inject_error(6)  # wrist_rotate overloads

    code, _ = replay(dataset, on_frame=on_frame)
    captured = capsys.readouterr()
    assert "{" in captured.out, captured.err[-3000:]
    report = report_of(captured.out)
    assert code == 1 and report["status"] == "error" and "wrist_rotate (id 6): overload" in report["message"]
    assert report["stop"]["resting"] and "wrist_rotate limp" in report["stop"]["message"]
    np.testing.assert_allclose(joints_of(fake_arm)[:4], SLEEP[:4], atol=0.08)
    assert not any(s.get("Torque_Enable") for s in fake_arm.servos.values())


def test_dry_run_replays_in_the_sim_and_reports_deviation(dataset, capsys):
    assert main([f"--dataset.root={dataset}", "--episode=1", "--dry_run=true"]) == 0
    report = report_of(capsys.readouterr().out)
    assert report["backend"] == "sim" and report["replayed"] == 40
    dev = report["reached_vs_recorded_state"]["max"]
    assert set(dev) == {"waist", "shoulder", "elbow", "wrist_angle", "wrist_rotate", "gripper"}
    assert max(dev[j] for j in ("waist", "shoulder", "elbow", "wrist_angle")) < 0.15


def test_bad_arguments_are_clear(dataset, tmp_path, capsys):
    assert main([f"--dataset.root={dataset}", "--episode=5", "--dry_run=true"]) == 2
    assert "episodes 0..1" in capsys.readouterr().err
    assert main([f"--dataset.root={tmp_path}", "--dry_run=true"]) == 2
    assert "not a LeRobotDataset" in capsys.readouterr().err
