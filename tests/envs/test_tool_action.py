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
    from rx200_learn.envs.tool_action import has_tool_action_step

    assert has_tool_action_step(tmp_path)
    loaded = PolicyProcessorPipeline.from_pretrained(tmp_path, config_filename="policy_postprocessor.json",
                                                     to_transition=policy_action_to_transition,
                                                     to_output=transition_to_policy_action)
    q = np.array([[0.2, -0.3, 0.4, 1.3, 0.0, 1.0]])
    out = loaded(torch.tensor(tool_from_joint_actions(q), dtype=torch.float32))
    np.testing.assert_allclose(out.numpy(), q, atol=1e-5)
