"""Hardware in the loop: the scripted expert (or a learned policy) drives the real-arm code (RealArmBackend ->
RX200Follower -> LeRobot's SerialMotorsBus -> rustypot packets on a pty) against a fake RX200 whose joints and
gripper are the MuJoCo arm's, and sees the board through the sim camera (also the perceived object state of
environment_state). The task is judged from the simulator's truth."""

from pathlib import Path

import numpy as np
import pytest
from fake_dynamixel import FakeRX200, install
from hw_helpers import PORT, ZeroPoseHelper

from rx200_learn.hardware.servos import gripper_ticks_from_command, ticks_to_rad

OPEN_RATE = 3.0  # normalised opening per s at full PWM (~130 mm/s of jaw gap)
CLICK_SEED = 110001  # click_to_grab level 1: the expert (and the earlier ACT checkpoints) solve it in the sim
CLICK_MODEL = Path(__file__).resolve().parents[2] / "models" / "click_to_grab_act"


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


class BlackL515(SimL515):
    """A camera that sees nothing (lens cap on, lights off): black colour frames."""

    def full_frames(self):
        colour, depth = super().full_frames()
        return np.zeros_like(colour), depth


def coupled_backend(world, vclock, monkeypatch, tmp_path, camera=None, **kw):
    """(RealArmBackend on a follower calibrated against a SimCoupledRX200 of ``world``, that fake arm)."""
    from rx200_learn.hardware.backend import RealArmBackend
    from rx200_learn.hardware.motion import Clock
    from rx200_learn.robots.rx200_follower.config_rx200_follower import RX200FollowerConfig
    from rx200_learn.robots.rx200_follower.rx200_follower import RX200Follower

    arm = SimCoupledRX200(vclock, world)
    install(monkeypatch, {PORT: arm})
    clock = Clock(vclock.now, vclock.sleep)
    cfg = RX200FollowerConfig(port=PORT, id="hil", calibration_dir=tmp_path, calibration_mode="factory")
    robot = RX200Follower(cfg, clock=clock, prompt=ZeroPoseHelper(arm))
    robot.arm.connect()  # lerobot-calibrate, factory offsets (this fake arm has no assembly errors)
    robot.calibrate()
    robot.arm.disconnect(torque_off=True)
    backend = RealArmBackend(320, 180, fps=30, robot=robot, camera=camera or SimL515(world), clock=clock, **kw)
    return backend, arm


def clicks(episode) -> dict:
    """click_to_grab's goal as the GUI gives it: the pixels p1 (the cube) and p2 (the place point)."""
    return {k: list(episode.goal[k]) for k in ("p1", "p2")}


def structure(obs) -> dict:
    """{key path: (dtype, shape)} of an observation."""
    return {f"{k}/{n}" if isinstance(v, dict) else k: (a.dtype, a.shape)
            for k, v in obs.items() for n, a in (v.items() if isinstance(v, dict) else [("", v)])}


def test_the_real_backend_gives_the_sim_envs_environment_state(vclock, monkeypatch, tmp_path):
    """The same keys, dtypes, shapes and observation space as the sim env, and on the same world the same
    environment_state (the seen cube, the located goal, the flags, the tool features) within a few mm."""
    import gymnasium as gym

    import rx200_learn  # noqa: F401
    from rx200_learn.envs.registration import env_id
    from rx200_learn.envs.state_layout import environment_state_names

    env = gym.make(env_id("click_to_grab"), level=1, env_state="perceived")
    try:
        sim_obs, _ = env.reset(seed=0)
        u = env.unwrapped
        backend, _ = coupled_backend(u.world, vclock, monkeypatch, tmp_path, task="click_to_grab",
                                     goal=clicks(u.episode))
        obs, _ = backend.reset()
        assert structure(obs) == structure(sim_obs) and backend.observation_space == env.observation_space
        assert backend.environment_state_names == environment_state_names(u.max_blocks, u.goal_size, "perceived",
                                                                           u.tool_state, u.near_field)
        b, g = 5 * u.max_blocks, u.goal_size
        real, sim = obs["environment_state"], sim_obs["environment_state"]
        slot_r, slot_s = real[:b].reshape(-1, 5), sim[:b].reshape(-1, 5)
        assert slot_s[0, 4] == slot_r[0, 4] == 1 and not slot_s[1:, 4].any() and not slot_r[1:, 4].any()
        np.testing.assert_allclose(slot_r[0, :3], slot_s[0, :3], atol=3.0)  # mm, the cube's centre
        assert abs(slot_r[0, 3] - slot_s[0, 3]) < 0.05  # rad, its yaw
        np.testing.assert_allclose(real[b:b + g], sim[b:b + g], atol=3.0)  # mm, the goal located from the clicks
        np.testing.assert_array_equal(real[b + g:b + g + 3 * u.max_blocks], sim[b + g:b + g + 3 * u.max_blocks])
        np.testing.assert_allclose(real[b + g + 3 * u.max_blocks:], sim[b + g + 3 * u.max_blocks:], atol=3.0)
        np.testing.assert_allclose(slot_r[0, :3], u.truth_state()[:3], atol=5.0)  # and the truth
        for _ in range(13):  # two more looks, the arm still: the slot stays on the cube
            obs, *_ = backend.step(np.append(obs["agent_pos"][:5], 1.0))
        slot = obs["environment_state"][:5]
        np.testing.assert_allclose(slot[:3], u.truth_state()[:3], atol=5.0)
        assert slot[4] == 1 and obs["environment_state"][b + g] == 1  # present, seen
    finally:
        env.close()


def test_the_real_backend_appends_the_grasp_poses_as_the_sim_env_does(vclock, monkeypatch, tmp_path):
    """grasp_state=True: the backend's environment_state ends with the grasp poses of its own slots and goal, the
    names and the observation space as the sim env's with the option."""
    import gymnasium as gym

    import rx200_learn  # noqa: F401
    from rx200_learn.envs.grasp_state import grasp_state
    from rx200_learn.envs.registration import env_id

    env = gym.make(env_id("click_to_grab"), level=1, env_state="perceived", grasp_state=True)
    try:
        env.reset(seed=0)
        u = env.unwrapped
        backend, _ = coupled_backend(u.world, vclock, monkeypatch, tmp_path, task="click_to_grab",
                                     goal=clicks(u.episode), grasp_state=True)
        obs, _ = backend.reset()
        assert backend.observation_space == env.observation_space
        names = backend.environment_state_names
        assert len(names) == u.state_size and names[-1] == "grasp.goal_point1.wrist_rotate"
        state, plain = obs["environment_state"], 5 * u.max_blocks + u.goal_size
        np.testing.assert_array_equal(state[-90:], grasp_state(state[:plain], u.max_blocks))
        assert np.any(state[-90:-85] != 0)  # the seen cube's grasp pose
    finally:
        env.close()


def test_the_perceived_state_without_tags_in_view_is_a_clear_error(vclock, monkeypatch, tmp_path):
    from rx200_learn.sim import SimWorld
    from rx200_learn.tasks.registry import make_task
    from rx200_learn.vision.object_state import PerceptionError

    episode = make_task("pick_and_sort", 1).sample_episode(np.random.default_rng(0))
    with SimWorld() as world:
        world.reset(episode.layout, seed=0, gripper=1.0)
        backend, _ = coupled_backend(world, vclock, monkeypatch, tmp_path, camera=BlackL515(world),
                                     task="pick_and_sort")
        with pytest.raises(PerceptionError, match="AprilTags are in view"):
            backend.reset()
        with pytest.raises(PerceptionError, match="reset"):
            backend.step(np.append(world.joint_positions(), 1.0))


@pytest.mark.parametrize("seed", [0])
def test_the_scripted_expert_sorts_the_cubes_through_the_real_arm_code(seed, vclock, monkeypatch, tmp_path):
    """pick_and_sort level 1 (six cubes, about a minute of arm time): every grasp with the PWM gripper, every
    move through the 0.1 s streamed profiles and the velocity-limited command stream."""
    from rx200_learn.sim import SimWorld
    from rx200_learn.tasks.base import observe_world
    from rx200_learn.tasks.registry import make_task
    from scripted_experts.real_arm import make_real_expert

    task = make_task("pick_and_sort", 1)
    episode = task.sample_episode(np.random.default_rng(seed))
    with SimWorld() as world:
        world.reset(episode.layout, seed=seed, gripper=1.0)
        backend, arm = coupled_backend(world, vclock, monkeypatch, tmp_path, env_state=None)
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


def run_click_to_grab(policy, seed, vclock, monkeypatch, tmp_path, settle: int = 0):
    """One click_to_grab level-1 episode of ``policy(backend)`` through the real-arm code (environment_state
    perceived, the goal from the clicks), ended at the first success or the task's time limit, then ``settle``
    steps with the gripper open; (TaskResult, environment_state per step (N, S), the fake arm, the cube's true
    centre (3,) mm at the end)."""
    from rx200_learn.sim import SimWorld
    from rx200_learn.tasks.base import observe_world
    from rx200_learn.tasks.registry import make_task

    task = make_task("click_to_grab", 1)
    episode = task.sample_episode(np.random.default_rng(seed))
    with SimWorld() as world:
        world.reset(episode.layout, seed=seed, gripper=1.0)
        backend, arm = coupled_backend(world, vclock, monkeypatch, tmp_path, task="click_to_grab",
                                       goal=clicks(episode))
        obs, _ = backend.reset()
        policy = policy(backend)
        policy.reset(seed)
        states, result = [obs["environment_state"]], task.evaluate(episode, observe_world(world))
        assert not result.success  # not solved at the start
        while not result.success and len(states) <= task.max_episode_seconds * backend.fps and not getattr(
                policy, "done", False):
            obs, *_ = backend.step(policy.select_action(obs))
            states.append(obs["environment_state"])
            result = task.evaluate(episode, observe_world(world))
        for _ in range(settle):  # the gripper open, the block at rest
            obs, *_ = backend.step(np.append(obs["agent_pos"][:5], 1.0))
            states.append(obs["environment_state"])
        state = observe_world(world)
        result = task.evaluate(episode, state)
        cube = state.blocks[episode.goal["pick_index"]].position
        backend.close()
    return result, np.array(states), arm, cube


@pytest.mark.parametrize("seed", [CLICK_SEED])
def test_the_scripted_expert_grabs_the_clicked_cube_through_the_real_arm_code(seed, vclock, monkeypatch, tmp_path):
    """click_to_grab (the seed of the learned-policy test) with the perceived environment_state on every step: the
    cube's slot is held while the measured gripper holds it and ends where the cube was put."""
    from scripted_experts.real_arm import make_real_expert

    def expert(backend):
        return make_real_expert("click_to_grab", backend, goal=backend.episode.goal)

    result, states, arm, cube = run_click_to_grab(expert, seed, vclock, monkeypatch, tmp_path, settle=15)
    assert result.success, result.reason
    b = 5 * 16 + 4  # the status after the slots and the goal
    held = states[:, b + 1]
    assert 30 < held.sum() and held[-1] == 0  # held for a while (> 1 s), released at the end
    np.testing.assert_allclose(states[-1, :3], cube, atol=5.0)  # mm: tracked to where it was put
    assert np.linalg.norm(states[-1, :2] - states[0, :2]) > 70  # and it did move there
    assert not arm.rejected


@pytest.mark.slow
@pytest.mark.parametrize("seed", [CLICK_SEED])
def test_the_learned_policy_solves_click_to_grab_through_the_real_arm_code(seed, vclock, monkeypatch, tmp_path):
    """The shipped ACT (temporal ensembling 0.01) sees what the real arm gives it (pixels, agent_pos, the perceived
    environment_state) and its actions go out as servo packets; success is judged from the simulator's truth."""
    from rx200_learn.policies.lerobot_policy import LeRobotPolicy

    def act(backend):
        policy = LeRobotPolicy(str(CLICK_MODEL), temporal_ensemble_coeff=0.01, env_state=backend.env_state,
                               max_blocks=backend.max_blocks)
        policy.task = backend.task_description
        return policy

    result, states, arm, _ = run_click_to_grab(act, seed, vclock, monkeypatch, tmp_path)
    assert result.success, f"not solved in {len(states) - 1} steps: {result.reason}"
    assert not arm.rejected
