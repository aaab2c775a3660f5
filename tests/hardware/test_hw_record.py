"""rx200-record --backend=real on the fake arm and the fake L515: a stop signal mid-episode (SIGTERM, SIGHUP, a
second Ctrl-C while stopping) drops the episode in progress, keeps the committed ones and rests the arm."""

import json
import os
import signal

import numpy as np
import pytest
from hw_helpers import PORT, expert_like_episode, joints_of, write_dataset

from rx200_learn.kinematics import forward
from rx200_learn.scripts.rx200_record import main

SLEEP = [0.0, -1.80, 1.55, 0.8, 0.0]
LOW_MM = 40.0  # the replayed episode dips to ~20 mm above the board once (the grasp)


@pytest.fixture
def arm_env(make_follower, l515, tmp_path, monkeypatch):
    """The arm calibrated once (id "test"), the backend pointed at it and at the fake L515 through the environment;
    a replay source of three episodes that each dip low once."""
    robot = make_follower()
    robot.arm.connect()
    robot.calibrate()
    robot.arm.disconnect(torque_off=True)
    monkeypatch.setenv("RX200_CALIBRATION_DIR", str(tmp_path / "cal"))
    monkeypatch.setenv("RX200_CAMERA", l515.serial)
    from rx200_learn.cameras.l515.rx200_l515 import RX200L515

    read = RX200L515._read_latest  # the fake camera's thread may be late on a busy box: frames up to 5 s old pass
    monkeypatch.setattr(RX200L515, "_read_latest", lambda self, max_age_ms, read_depth=False: read(
        self, max(max_age_ms, 5000), read_depth))
    return write_dataset(tmp_path / "src", [expert_like_episode()] * 3)


class SignallingClock:
    """Virtual time that sends ``signals[0]`` on the second episode's dip (mid-motion, the tool low) and each
    further signal at the next sleep after it (the arm is then stopping); keeps the tool's path from then on."""

    def __init__(self, fake_arm, vclock, signals):
        self.arm, self.vclock, self.signals = fake_arm, vclock, list(signals)
        self.dips, self.low, self.sent_at, self.path = 0, False, None, []

    def now(self) -> float:
        return self.vclock.now()

    def sleep(self, dt: float) -> None:
        self.vclock.sleep(dt)
        tool = forward(joints_of(self.arm))[:3, 3]
        if self.sent_at is not None:
            self.path.append(tool)
            if self.signals:
                os.kill(os.getpid(), self.signals.pop(0))
            return
        low = tool[2] < LOW_MM
        self.dips += low and not self.low
        self.low = low
        if low and self.dips == 2:
            self.sent_at, self.start = self.vclock.now(), tool
            self.path.append(tool)
            os.kill(os.getpid(), self.signals.pop(0))


@pytest.mark.parametrize("signals", [(signal.SIGTERM,), (signal.SIGINT, signal.SIGINT)], ids=["term", "int-int"])
# SIGHUP and a SIGTERM after Ctrl-C: the same handlers (stops.STOP_SIGNALS), tested with lerobot-record's follower
def test_stop_signals_mid_episode_keep_the_committed_episodes_and_rest_the_arm(signals, arm_env, fake_arm, vclock,
                                                                              tmp_path, capsys):
    from rx200_learn.data.integrity import check_dataset
    from rx200_learn.data.store import read_records
    from rx200_learn.hardware.motion import Clock

    clock = SignallingClock(fake_arm, vclock, signals)
    root = tmp_path / "ds"
    handlers = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)}
    code = main(["--backend=real", "--source.type=replay", f"--source.root={arm_env}", "--episodes=3",
                 f"--dataset.root={root}", f"--port={PORT}", "--robot_id=test", "--dataset.environment_state=false",
                 "--progress=false"], clock=Clock(clock.now, clock.sleep))
    out, err = capsys.readouterr()
    assert code == 130 and clock.sent_at is not None, err[-2000:]
    assert {s: signal.getsignal(s) for s in handlers} == handlers  # the handlers are put back

    # the dataset: episode 0 committed and loadable, the one cut short not in it, the run noted as interrupted
    assert out.startswith("1 episodes in") and "(1 new of 1 attempted" in out
    assert [r["seed"] for r in read_records(root)] == [0]
    check_dataset(root)
    run = json.loads((root / "meta/rx200_recording.json").read_text())["runs"][-1]
    assert run["added"] == 1 and run["interrupted"] is True

    # the arm: held where it was, lifted straight up, to the sleep pose, torque off only once resting
    path = np.array(clock.path)
    moved_off = np.linalg.norm(path[:, :2] - clock.start[:2], axis=1) > 10.0
    lifted = path[:, 2] > clock.start[2] + 45.0
    assert lifted.any() and (not moved_off.any() or np.argmax(lifted) < np.argmax(moved_off))
    np.testing.assert_allclose(joints_of(fake_arm), SLEEP, atol=0.08)
    assert not any(s.get("Torque_Enable") for s in fake_arm.servos.values())
    after = [e for e in fake_arm.log if e[0] >= clock.sent_at]
    goals = [t for t, _id, reg, _v in after if reg == "Goal_Position"]
    offs = [t for t, _id, reg, v in after if reg == "Torque_Enable" and not v]
    assert goals and offs and min(offs) >= max(goals)
    assert ("already stopping" in err) == (len(signals) > 1)  # a second signal is noted; the stop went on
