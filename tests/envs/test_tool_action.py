"""Tool-space actions (rx200_learn.envs.tool_action): joint targets -> tool pose -> joint targets is exact
for any joints within the limits, given them as the reference (hypothesis); the postprocessor step holds an
unreachable target (per batch row) and says so on a first one; a LeRobot pipeline saved with it loads back by its
registered name."""

import numpy as np
import pytest
import torch
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from rx200_learn.envs.tool_action import (
    TOOL_ACTION_NAMES,
    ToolToJointAction,
    joint_from_tool_actions,
    tool_from_joint_actions,
    with_tool_action_step,
)
from rx200_learn.kinematics import default_model

MODEL = default_model()
# the expert's working range: elbow-up, in front of the base, gripper pointing down to 30 deg below horizontal
# (its recorded actions span pitch -90..-31 deg)
JOINTS = st.tuples(st.floats(-2.3, 2.3), st.floats(-1.2, 0.6), st.floats(-0.9, 1.3), st.floats(0.9, 2.0),
                   st.floats(-0.9, 0.9), st.floats(0.0, 1.0))


@settings(max_examples=200, deadline=None)
@given(JOINTS)
def test_round_trip_gives_the_joints_back(q):
    a = np.array([q])
    assume(MODEL.within_limits(a[0, :5]))
    tool = tool_from_joint_actions(a)
    assert tool.shape == (1, len(TOOL_ACTION_NAMES))
    back, missing = joint_from_tool_actions(tool, q_ref=a[:, :5])
    assert not missing.any()
    np.testing.assert_allclose(back, a, atol=1e-6)


def test_tool_pose_is_the_forward_kinematics_in_mm():
    from rx200_learn.kinematics import forward

    q = np.array([[0.3, -0.4, 0.5, 1.2, 0.2, 0.7]])
    tool = tool_from_joint_actions(q)
    np.testing.assert_allclose(tool[0, :3], forward(q[0, :5])[:3, 3])
    assert tool[0, 5] == 0.7
    with pytest.raises(ValueError, match=r"\(N, 6\)"):
        tool_from_joint_actions(q[:, :5])
    with pytest.raises(ValueError, match="finite"):
        joint_from_tool_actions(np.full((1, 6), np.nan))


def test_step_holds_an_unreachable_target_and_refuses_a_first_one():
    step = ToolToJointAction()
    near = tool_from_joint_actions(np.array([[0.2, -0.3, 0.4, 1.3, 0.0, 1.0]]))
    first = step.action(torch.tensor(near, dtype=torch.float32))
    assert first.dtype == torch.float32 and first.shape == (1, 6)
    far = near.copy()
    far[0, :3] = [0.0, 2000.0, 100.0]  # 2 m away: out of reach at every pitch
    held = step.action(torch.tensor(far, dtype=torch.float32))
    np.testing.assert_allclose(held[0, :5].numpy(), first[0, :5].numpy())
    assert step.unreachable == 1
    steep = near.copy()
    steep[0, 3] = 0.0  # horizontal at a low point near the base: solved at the steepest reachable pitch instead
    steep[0, :3] = [0.0, 120.0, 20.0]
    q, missing = joint_from_tool_actions(steep)
    assert not missing.any() and np.all(np.isfinite(q))
    step.reset()
    assert step.unreachable == 0
    with pytest.raises(ValueError, match="out of the arm's reach at every pitch and there is no earlier target"):
        step.action(torch.tensor(far, dtype=torch.float32))


def test_step_remembers_each_row_of_a_batch():
    """lerobot-eval runs B envs in one batch: an unreachable row holds its own row's last targets."""
    step = ToolToJointAction()
    q = np.array([[0.2, -0.3, 0.4, 1.3, 0.0, 1.0], [-0.5, 0.1, 0.2, 1.1, 0.3, 0.0]])
    tool = tool_from_joint_actions(q)
    np.testing.assert_allclose(step.action(torch.tensor(tool)).numpy(), q, atol=1e-6)
    tool[1, :3] = [0.0, 2000.0, 100.0]
    out = step.action(torch.tensor(tool)).numpy()
    np.testing.assert_allclose(out, q, atol=1e-6)
    assert step.unreachable == 1


def test_pipeline_with_the_step_saves_and_loads_by_its_registered_name(tmp_path):
    from lerobot.processor import PolicyAction, PolicyProcessorPipeline
    from lerobot.processor.converters import policy_action_to_transition, transition_to_policy_action

    pipe = PolicyProcessorPipeline[PolicyAction, PolicyAction](
        steps=[], name="policy_postprocessor", to_transition=policy_action_to_transition,
        to_output=transition_to_policy_action)
    pipe = with_tool_action_step(pipe)
    assert with_tool_action_step(pipe) is pipe and len(pipe.steps) == 1  # not added twice
    pipe.save_pretrained(tmp_path)
    from rx200_learn.envs.tool_action import checkpoint_action_space

    assert checkpoint_action_space(tmp_path) == "tool"
    loaded = PolicyProcessorPipeline.from_pretrained(tmp_path, config_filename="policy_postprocessor.json",
                                                     to_transition=policy_action_to_transition,
                                                     to_output=transition_to_policy_action)
    q = np.array([[0.2, -0.3, 0.4, 1.3, 0.0, 1.0]])
    out = loaded(torch.tensor(tool_from_joint_actions(q), dtype=torch.float32))
    np.testing.assert_allclose(out.numpy(), q, atol=1e-5)


def _goal_episode():
    """Joint targets of a short pick-and-place: reach the pick point open, close, carry to the place point, open;
    with its goal rows (pick at (150, 200), place at (-120, 240) mm)."""
    from rx200_learn.kinematics.ik import inverse_batch

    pick, place = np.array([150.0, 200.0]), np.array([-120.0, 240.0])
    path = np.concatenate([np.linspace([0.0, 250.0], pick, 8), np.repeat(pick[None], 4, 0),
                           np.linspace(pick, place, 8), np.repeat(place[None], 4, 0)])
    z = np.full(len(path), 60.0)
    z[8:12], z[-4:] = 20.0, 20.0
    sol = inverse_batch(np.c_[path, z], np.full(len(path), -np.pi / 2), np.zeros(len(path)))
    assert sol.reachable.all()
    grip = np.ones(len(path))
    grip[10:20] = 0.0  # closed from the grasp to the place
    actions = np.c_[sol.best(), grip]
    goal = np.tile(np.r_[pick, place], (len(path), 1))
    return actions, goal


def test_goal_actions_round_trip_through_the_phase_and_the_goal():
    """Goal-relative actions decode to the tool poses they came from; the phase is 1 until the carry leaves for
    the place point after the close, and a wrong shape is refused."""
    from rx200_learn.envs.tool_action import (
        GOAL_ACTION_NAMES,
        goal_from_joint_actions,
        pick_phase,
        tool_from_goal_actions,
    )

    actions, goal = _goal_episode()
    phase = pick_phase(actions, goal)
    leave = int(np.argmin(phase))
    assert phase[:leave].min() == 1.0 and phase[leave:].max() == 0.0
    assert 12 < leave < 20  # after the close (frame 10), half way along the carry
    ga = goal_from_joint_actions(actions, goal, phase)
    assert ga.shape == (len(actions), len(GOAL_ACTION_NAMES))
    np.testing.assert_allclose(ga[8:12, 0:2], 0.0, atol=1e-6)  # at the grasp: no offset from the pick point
    np.testing.assert_allclose(ga[-4:, 2:4], 0.0, atol=1e-6)  # at the place: none from the place point
    np.testing.assert_allclose(tool_from_goal_actions(ga, goal), tool_from_joint_actions(actions), atol=1e-6)
    blended = ga.copy()
    blended[:, 8] = 0.5  # either decoding gives the same point for an exact action
    np.testing.assert_allclose(tool_from_goal_actions(blended, goal)[:, :2], tool_from_joint_actions(actions)[:, :2],
                               atol=1e-6)
    never = actions.copy()
    never[:, 5] = 1.0
    assert pick_phase(never, goal).min() == 1.0  # never closes: all about the pick point
    with pytest.raises(ValueError, match=r"\(N, 9\)"):
        tool_from_goal_actions(ga[:, :6], goal)
    with pytest.raises(ValueError, match=r"goal must be \(N, >=4\)"):
        goal_from_joint_actions(actions, goal[:, :2], phase)


def test_goal_steps_decode_each_row_with_the_goal_its_observation_held(tmp_path):
    """ObserveGoal keeps each batch row's goal; GoalToJointAction decodes that row with it and solves the IK; the
    two saved pipelines load back by name and share their token; without an observed goal it is a clear error."""
    from lerobot.processor import PolicyAction, PolicyProcessorPipeline
    from lerobot.processor.converters import policy_action_to_transition, transition_to_policy_action

    from rx200_learn.envs.tool_action import (
        GoalToJointAction,
        ObserveGoal,
        checkpoint_action_space,
        goal_from_joint_actions,
        pick_phase,
        with_goal_action_steps,
    )

    actions, goal = _goal_episode()
    ga = goal_from_joint_actions(actions, goal, pick_phase(actions, goal))
    rows = [9, 22]  # one at the grasp, one at the place
    goal_start = 80
    env = np.zeros((2, goal_start + 4 + 7))
    env[:, goal_start:goal_start + 4] = goal[rows]
    env[1, goal_start:goal_start + 4] += [5.0, -5.0, 30.0, 10.0]  # row 1's place point moved: its decode follows

    def pipe(name):
        return PolicyProcessorPipeline[PolicyAction, PolicyAction](
            steps=[], name=name, to_transition=policy_action_to_transition, to_output=transition_to_policy_action)

    pre, post = with_goal_action_steps(pipe("policy_preprocessor"), pipe("policy_postprocessor"), goal_start)
    (observe,), (decode,) = pre.steps, post.steps
    assert isinstance(observe, ObserveGoal) and isinstance(decode, GoalToJointAction)
    assert observe.token == decode.token and len(observe.token) == 32
    assert with_goal_action_steps(pre, post, goal_start) == (pre, post) and len(pre.steps) == 1  # not twice
    post.save_pretrained(tmp_path)
    assert checkpoint_action_space(tmp_path) == "goal"
    loaded = PolicyProcessorPipeline.from_pretrained(tmp_path, config_filename="policy_postprocessor.json",
                                                     to_transition=policy_action_to_transition,
                                                     to_output=transition_to_policy_action)
    (step,) = loaded.steps
    assert isinstance(step, GoalToJointAction) and step.token == observe.token
    with pytest.raises(ValueError, match="no goal points observed"):
        GoalToJointAction(token="never-seen").action(torch.tensor(ga[rows]))
    observe.observation({"observation.environment_state": torch.tensor(env)})
    out = loaded(torch.tensor(ga[rows])).numpy()
    np.testing.assert_allclose(out[0], actions[rows[0]], atol=1e-5)
    moved = tool_from_joint_actions(out[1:2])[0, :2]
    np.testing.assert_allclose(moved, tool_from_joint_actions(actions[rows[1]:rows[1] + 1])[0, :2] + [30.0, 10.0],
                               atol=1e-4)  # the place phase: decoded about the moved place point
    with pytest.raises(ValueError, match="needs observation.environment_state"):
        observe.observation({"observation.state": torch.zeros(1, 6)})
