"""Hardware in the loop: the scripted expert drives the real-arm code (RealArmBackend -> RX200Follower -> LeRobot's
Dynamixel bus -> dynamixel_sdk packets) against a fake RX200 whose joints and gripper are the MuJoCo arm's, and
sees the board through the sim camera. The task is judged from the simulator's truth."""

import numpy as np
import pytest
from fake_dynamixel import FakeRX200, install
from hw_helpers import PORT, ZeroPoseHelper

from rx200_learn.hardware.servos import gripper_ticks_from_command, ticks_to_rad

OPEN_RATE = 3.0  # normalised opening per s at full PWM (~130 mm/s of jaw gap)


class SimCoupledRX200(FakeRX200):
    """The servos' profile set-points drive the sim arm; Present_Position reports the sim arm. The gripper's PWM
    closes (effort-limited) or opens the sim gripper, PWM 0 stops it; its position reads back from the sim."""

    def __init__(self, clock, world):
        self.world = world
        super().__init__(clock, q0=tuple(world.joint_positions()), gripper_horn=1.0, assembly=(0,) * 7)
        self._sim_t = clock.now()

    def _gripper_setpoint(self, pwm: int) -> float:
        """PWM as effort: closing squeezes at full effort (the grip), opening moves at a speed proportional to the
        PWM (the XL430's no-load speed at full PWM); 0 stops the fingers where they are."""
        g = self.world.gripper_position()
        if pwm < 0:
            return 0.0
        return min(1.0, g + pwm / 885 * OPEN_RATE / 30.0) if pwm > 0 else g

    def update(self):
        t = self.clock.now()
        for joint, (seg, t0) in list(self.segments.items()):
            if joint != "gripper":
                self.q[joint] = float(seg.position(t - t0))
        joints = ("waist", "shoulder", "elbow", "wrist_angle", "wrist_rotate")
        if any(self.servos[i].get("Torque_Enable") for i in (1, 2, 4, 5, 6)):
            self.world.set_joint_targets(np.array([self.q[j] for j in joints]))
        pwm = self.servos[7].get("Goal_PWM") if self.servos[7].get("Torque_Enable") else 0
        # PWM drives the fingers closed or open; PWM 0 stops them where they are
        self.world.set_gripper(self._gripper_setpoint(pwm))
        if t > self._sim_t:
            self.world.step(t - self._sim_t)
            self._sim_t = t
        measured = dict(zip(joints, self.world.joint_positions(), strict=True))
        grip = float(ticks_to_rad(gripper_ticks_from_command(self.world.gripper_position(), self.world.robot.gripper)))
        for s in self.servos.values():
            q = grip if s.joint == "gripper" else measured[s.joint]
            s.set("Present_Position", s.present_from_joint(q))
            seg = self.segments.get(s.joint)
            s.set("Moving", int(seg is not None and t - seg[1] < seg[0].duration))


class SimL515:
    """The sim camera where RealArmBackend expects its RX200L515: full frames, intrinsics, delivered frames."""

    is_connected = True

    def __init__(self, world):
        self.world = world
        self.intrinsics_full = world.camera.intrinsics

    def full_frames(self):
        return self.world.render_rgb(), self.world.render_depth()[..., None]

    def read_latest(self):
        return self.world.render_observation()

    def disconnect(self):
        self.is_connected = False


@pytest.mark.parametrize("seed", [0])
def test_the_scripted_expert_sorts_the_cubes_through_the_real_arm_code(seed, vclock, monkeypatch, tmp_path):
    """pick_and_sort level 1 (six cubes, about a minute of arm time): every grasp with the PWM gripper, every
    move through the 0.1 s streamed profiles and the velocity-limited command stream."""
    from rx200_learn.hardware.backend import RealArmBackend
    from rx200_learn.hardware.config_rx200_follower import RX200FollowerConfig
    from rx200_learn.hardware.expert import make_real_expert
    from rx200_learn.hardware.motion import Clock
    from rx200_learn.hardware.rx200_follower import RX200Follower
    from rx200_learn.sim import SimWorld
    from rx200_learn.tasks.base import observe_world
    from rx200_learn.tasks.registry import make_task

    task = make_task("pick_and_sort", 1)
    episode = task.sample_episode(np.random.default_rng(seed))
    with SimWorld() as world:
        world.reset(episode.layout, seed=seed, gripper=1.0)
        arm = SimCoupledRX200(vclock, world)
        install(monkeypatch, {PORT: arm})
        clock = Clock(vclock.now, vclock.sleep)
        cfg = RX200FollowerConfig(port=PORT, id="hil", calibration_dir=tmp_path, calibration_mode="factory")
        robot = RX200Follower(cfg, clock=clock, prompt=ZeroPoseHelper(arm))
        robot.arm.connect()  # lerobot-calibrate, factory offsets (this fake arm has no assembly errors)
        robot.calibrate()
        robot.arm.disconnect(torque_off=True)
        backend = RealArmBackend(320, 180, fps=30, robot=robot, camera=SimL515(world), clock=clock)
        obs, _ = backend.reset()
        expert = make_real_expert(task, backend)
        expert.reset(seed)
        steps = 0
        while not expert.done and steps < 30 * 180:
            obs, *_ = backend.step(expert.select_action(obs))
            steps += 1
        for _ in range(15):  # let the block settle, the gripper open
            obs, *_ = backend.step(expert.select_action(obs) if not expert.done else np.append(obs["agent_pos"][:5],
                                                                                                 1.0))
        result = task.evaluate(episode, observe_world(world))
        backend.close()
    assert expert.done and result.success, (result.reason, expert.log[-3:])
    assert not arm.rejected and not any(s.get("Hardware_Error_Status") for s in arm.servos.values())
