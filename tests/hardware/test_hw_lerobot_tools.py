"""LeRobot's stock commands with ``--robot.type=rx200_follower`` against the fake servo chain: the same command lines
as on the sim arm (tests/envs/test_lerobot_sim_robot.py), only ``--robot.*`` differs. The fake arm runs in this
process behind a pty, in real time; the command runs in a subprocess and opens the pty as its serial port."""

import json
import os
import queue
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from fake_dynamixel import FakeRX200, PtyPort
from stock_helpers import dataset_frames, stock_tasks_env

from rx200_learn.schema import ACTION_NAMES

HERE = Path(__file__).parent
RUN_STOCK = HERE / "run_stock.py"  # the stock entry point with a fake L515 and a longer status timeout
CAMERA = ("{overhead: {type: rx200_l515, serial_number_or_name: '123456789', width: 320, height: 180, "
          "fps: 30}}")


class RealClock:
    def now(self) -> float:
        return time.monotonic()

    def sleep(self, dt: float) -> None:
        time.sleep(max(0.0, dt))


@pytest.fixture
def real_time_arm(tmp_path):
    arm = FakeRX200(RealClock(), assembly=(0,) * 7)  # assembled as Interbotix's factory: calibration_mode=factory
    port = PtyPort(arm, link=str(tmp_path / "ttyDXL"))
    yield arm, port
    port.close()


def stock(tool: str, *args: str, cwd: Path, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(RUN_STOCK), tool, *args], capture_output=True, text=True,
                          env=stock_tasks_env(), cwd=cwd, timeout=timeout)


def follower_args(tmp_path) -> list[str]:
    return ["--robot.type=rx200_follower", f"--robot.port={tmp_path / 'ttyDXL'}", "--robot.id=fake",
            f"--robot.calibration_dir={tmp_path / 'cal'}", "--robot.calibration_mode=factory",
            f"--robot.cameras={CAMERA}"]


@pytest.mark.slow
def test_lerobot_rollout_runs_a_checkpoint_on_the_follower(real_time_arm, tmp_path, tiny_act):
    arm, port = real_time_arm
    ckpt = tiny_act(tmp_path / "act")
    out = stock("lerobot_rollout", "--strategy.type=base", f"--policy.path={ckpt}", "--policy.device=cpu",
                *follower_args(tmp_path), "--duration=1", "--fps=30", cwd=tmp_path)
    assert out.returncode == 0, out.stderr[-3000:]
    goals = [e for e in arm.log if e[2] == "Goal_Position"]
    assert len(goals) > 30  # the policy's actions reached the servos
    assert json.loads((tmp_path / "cal" / "fake.json").read_text())  # the calibration LeRobot saved
    assert not any(s.get("Torque_Enable") for s in arm.servos.values())  # resting at the sleep pose, torque off


@pytest.mark.slow
def test_lerobot_record_keyboard_episodes_on_the_follower(real_time_arm, tmp_path):
    arm, port = real_time_arm
    root = tmp_path / "kb"
    out = stock("lerobot_record", *follower_args(tmp_path), "--teleop.type=rx200_keyboard",
                '--teleop.script=["w", "w", "w", " "]', "--dataset.repo_id=local/kb", f"--dataset.root={root}",
                "--dataset.num_episodes=1", "--dataset.episode_time_s=1", "--dataset.reset_time_s=0",
                "--dataset.push_to_hub=false", "--dataset.single_task=reach", "--display_data=false", cwd=tmp_path)
    assert out.returncode == 0, out.stderr[-3000:]
    info = json.loads((root / "meta" / "info.json").read_text())
    assert info["robot_type"] == "rx200_follower" and info["total_episodes"] == 1
    assert info["features"]["action"]["names"] == info["features"]["observation.state"]["names"] == list(ACTION_NAMES)
    frames = dataset_frames(root)
    actions = np.stack(frames["action"].to_numpy())
    assert len(frames) >= 20 and actions[0, 5] == 1.0 and actions[3, 5] == 0.0  # space closed the gripper


class Log:
    """A subprocess's merged output, read on a thread; ``wait_for`` blocks until a line contains a text."""

    def __init__(self, proc: subprocess.Popen):
        self.proc = proc
        self.lines: queue.Queue[str] = queue.Queue()
        self.seen: list[str] = []
        threading.Thread(target=lambda: [self.lines.put(line) for line in proc.stdout], daemon=True).start()

    def wait_for(self, text: str, timeout: float = 120.0) -> bool:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            try:
                line = self.lines.get(timeout=0.5)
            except queue.Empty:
                if self.proc.poll() is not None and self.lines.empty():
                    return False  # the command ended without saying it
                continue
            self.seen.append(line)
            if text in line:
                return True
        return False


@pytest.mark.slow
def test_lerobot_rollout_dagger_with_the_keyboard_as_the_human(real_time_arm, tmp_path, tiny_act):
    """DAgger's controls on the command's terminal (space pauses, tab starts and ends a correction), the jog keys
    on a second terminal (``--teleop.terminal``): the correction is recorded as an episode of interventions."""
    arm, port = real_time_arm
    ckpt = tiny_act(tmp_path / "act")
    controls, controls_tty = os.openpty()  # the command's stdin: DAgger's key listener reads it
    jog, jog_tty = os.openpty()  # the keyboard teleoperator's terminal
    root = tmp_path / "dagger"
    cmd = [sys.executable, str(RUN_STOCK), "lerobot_rollout", "--strategy.type=dagger", f"--policy.path={ckpt}",
           "--policy.device=cpu", *follower_args(tmp_path), "--teleop.type=rx200_keyboard",
           f"--teleop.terminal={os.ttyname(jog_tty)}", "--dataset.repo_id=local/rollout_dagger",
           f"--dataset.root={root}", "--dataset.push_to_hub=false", "--dataset.single_task=reach",
           "--strategy.num_episodes=1", "--duration=120"]
    proc = subprocess.Popen(cmd, stdin=controls_tty, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            env=stock_tasks_env(), cwd=tmp_path)
    log = Log(proc)
    try:
        assert log.wait_for("keep this terminal focused"), "".join(log.seen)[-3000:]
        time.sleep(1.0)
        os.write(controls, b" ")
        assert log.wait_for("Pausing engine"), "".join(log.seen)[-3000:]
        os.write(controls, b"\t")
        assert log.wait_for("Entering correction mode"), "".join(log.seen)[-3000:]
        time.sleep(1.0)
        for _ in range(20):  # 20 x 5 mm forward, then close the gripper
            os.write(jog, b"w")
            time.sleep(0.05)
        os.write(jog, b" ")
        time.sleep(1.0)
        os.write(controls, b"\t")
        assert log.wait_for("Correction 1/1 saved"), "".join(log.seen)[-3000:]
        assert proc.wait(timeout=120) == 0, "".join(log.seen)[-3000:]
    finally:
        if proc.poll() is None:
            proc.kill()
        for fd in (controls, controls_tty, jog, jog_tty):
            os.close(fd)
    frames = dataset_frames(root)
    assert frames["intervention"].all() and len(frames) >= 30
    actions = np.stack(frames["action"].to_numpy())
    assert actions[0, 5] == 1.0 and actions[-1, 5] == 0.0  # the gripper closed during the correction


@pytest.mark.slow
def test_lerobot_record_a_leader_arm_driving_the_sim_arm(real_time_arm, tmp_path):
    """``--teleop.type=rx200_leader`` (the fake chain, moved by hand) drives ``--robot.type=sim``: the recorded
    actions are the leader's joints."""
    arm, port = real_time_arm
    arm.move_by_hand("waist", 0.4)  # the leader's torque is off: someone holds it turned 0.4 rad
    root = tmp_path / "leader"
    out = stock("lerobot_record", "--robot.type=sim", "--robot.env.type=rx200",
                "--robot.env.task=rx200_testtasks:ReachTask", "--teleop.type=rx200_leader",
                f"--teleop.port={tmp_path / 'ttyDXL'}", "--teleop.id=leader",
                f"--teleop.calibration_dir={tmp_path / 'cal'}", "--teleop.calibration_mode=factory",
                "--dataset.repo_id=local/leader", f"--dataset.root={root}", "--dataset.num_episodes=1",
                "--dataset.episode_time_s=1", "--dataset.reset_time_s=0", "--dataset.push_to_hub=false",
                "--dataset.single_task=reach", "--display_data=false", cwd=tmp_path)
    assert out.returncode == 0, out.stderr[-3000:]
    frames = dataset_frames(root)
    actions = np.stack(frames["action"].to_numpy())
    assert len(frames) >= 20 and np.allclose(actions[:, 0], 0.4, atol=0.01)  # the leader's waist, every frame
    assert not any(s.get("Torque_Enable") for s in arm.servos.values())  # a leader never takes torque


def _hangup_as_a_terminal_sends_it() -> None:
    """In the child: SIGHUP's default action (a suite started under nohup would pass it on ignored)."""
    signal.signal(signal.SIGHUP, signal.SIG_DFL)


def _recording(tmp_path, arm) -> subprocess.Popen:
    """lerobot-record on the follower (no camera), the keyboard teleoperator streaming its goals for up to 60 s;
    returns once the goals reach the servos."""
    args = [a for a in follower_args(tmp_path) if not a.startswith("--robot.cameras=")]
    cmd = [sys.executable, str(RUN_STOCK), "lerobot_record", *args, "--teleop.type=rx200_keyboard",
           '--teleop.script=["w", "w", "w", "d", "d"]', "--dataset.repo_id=local/kb",
           f"--dataset.root={tmp_path / 'kb'}", "--dataset.num_episodes=1", "--dataset.episode_time_s=60",
           "--dataset.reset_time_s=0", "--dataset.push_to_hub=false", "--dataset.single_task=reach",
           "--display_data=false"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=open(tmp_path / "stderr.txt", "w"),
                            env=stock_tasks_env(), cwd=tmp_path, preexec_fn=_hangup_as_a_terminal_sends_it)
    _wait(lambda: sum(e[2] == "Goal_Position" for e in arm.log) > 60 or proc.poll() is not None, 240)
    assert proc.poll() is None, (tmp_path / "stderr.txt").read_text()[-3000:]
    return proc


def _wait(done, timeout: float) -> None:
    end = time.monotonic() + timeout
    while not done():
        assert time.monotonic() < end, "timed out"
        time.sleep(0.02)


def _assert_rested(arm, sent: float) -> None:
    """The arm at the sleep pose, limp, and the torque turned off only after the last goal sent since ``sent``."""
    with arm.lock:
        arm.update()
        q = [arm.q[j] for j in ("waist", "shoulder", "elbow", "wrist_angle", "wrist_rotate")]
    np.testing.assert_allclose(q, [0.0, -1.80, 1.55, 0.8, 0.0], atol=0.08)
    assert not any(s.get("Torque_Enable") for s in arm.servos.values())
    after = [e for e in arm.log if e[0] >= sent]
    goals = [t for t, _id, reg, _v in after if reg == "Goal_Position"]
    offs = [t for t, _id, reg, v in after if reg == "Torque_Enable" and not v]
    assert goals and offs and min(offs) >= max(goals)  # torque off only once at rest


def _slow_move(arm) -> bool:
    """The waist servo runs a slow time-based profile (>= 2 s): a whole move such as the safe stop's, not the
    stream's 0.1 s profiles."""
    with arm.lock:
        return arm.servos[1].get("Profile_Velocity") >= 2000


@pytest.mark.slow
# a second Ctrl-C while stopping: tests/hardware/test_hw_record.py
@pytest.mark.parametrize("second", [signal.SIGTERM], ids=["int-term"])
def test_a_second_signal_while_lerobot_record_disconnects_does_not_cut_the_safe_stop_short(second, real_time_arm,
                                                                                          tmp_path):
    """Ctrl-C ends lerobot-record through its ``finally``: the follower's disconnect lifts the tool, goes to the
    sleep pose and turns the torque off once resting; a second Ctrl-C or a SIGTERM that arrives during that stop is
    held back until it is done, then ends the command."""
    arm, _ = real_time_arm
    proc = _recording(tmp_path, arm)
    sent = time.monotonic()
    proc.send_signal(signal.SIGINT)
    _wait(lambda: _slow_move(arm) or proc.poll() is not None, 120)
    proc.send_signal(second)
    rc = proc.wait(timeout=120)
    err = (tmp_path / "stderr.txt").read_text()
    assert rc == -second, err[-3000:]  # the second signal ended it, once the arm rested
    _assert_rested(arm, sent)
    assert "already stopping (signal" in err


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGHUP], ids=["hup"])  # one handler for both (stops.STOP_SIGNALS); SIGTERM
# in the other hardware tests and tests/test_stops.py
def test_sigterm_or_sighup_to_lerobot_record_rests_the_arm_as_ctrl_c_does(sig, real_time_arm, tmp_path):
    """lerobot-record has no SIGTERM / SIGHUP handler; while connected the follower turns them into Ctrl-C
    (KeyboardInterrupt), so lerobot-record's ``finally`` disconnects it: the arm lifts, goes to the sleep pose and
    turns the torque off once resting, where Python's default action would have left it mid-air."""
    arm, _ = real_time_arm
    proc = _recording(tmp_path, arm)
    sent = time.monotonic()
    proc.send_signal(sig)
    rc = proc.wait(timeout=120)
    err = (tmp_path / "stderr.txt").read_text()
    assert rc != -sig and "KeyboardInterrupt" in err, (rc, err[-3000:])  # ended by its Ctrl-C path
    _assert_rested(arm, sent)


@pytest.mark.slow
def test_sigterm_to_lerobot_rollout_rests_the_arm_and_a_second_one_waits_for_it(real_time_arm, tmp_path, tiny_act):
    """lerobot-rollout turns SIGTERM into its shutdown (ProcessSignalHandler), which disconnects the follower: the
    arm rests, torque off once there. Its second signal forces the exit (status 1), held back until the arm rests."""
    arm, _ = real_time_arm
    ckpt = tiny_act(tmp_path / "act")
    proc = subprocess.Popen([sys.executable, str(RUN_STOCK), "lerobot_rollout", "--strategy.type=base",
                             f"--policy.path={ckpt}", "--policy.device=cpu", *follower_args(tmp_path),
                             "--duration=120", "--fps=30"],
                            stdout=subprocess.DEVNULL, stderr=open(tmp_path / "stderr.txt", "w"),
                            env=stock_tasks_env(), cwd=tmp_path)
    _wait(lambda: sum(e[2] == "Goal_Position" for e in arm.log) > 60 or proc.poll() is not None, 240)
    assert proc.poll() is None, (tmp_path / "stderr.txt").read_text()[-3000:]
    sent = time.monotonic()
    proc.send_signal(signal.SIGTERM)
    _wait(lambda: _slow_move(arm) or proc.poll() is not None, 120)
    proc.send_signal(signal.SIGTERM)
    rc = proc.wait(timeout=120)
    err = (tmp_path / "stderr.txt").read_text()
    assert rc == 1, err[-3000:]  # ProcessSignalHandler's forced exit, after the arm rested
    _assert_rested(arm, sent)
    assert "already stopping (signal SIGTERM" in err
