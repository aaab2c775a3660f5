"""Motion timing: the paper's rule, and a fast profile that never exceeds the joint limits."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rx200_learn.kinematics import default_model, fast_move_time, paper_move_time, plan_fast, plan_paper

M = default_model()
K = M.timing.seconds_per_radian


def test_paper_rule_numbers():
    # small moves are clipped to 2 s, accel 1/6 of the move
    T, ta = paper_move_time(np.zeros(5), np.full(5, 0.3))
    assert T == pytest.approx(2.0)
    assert ta == pytest.approx(2.0 / 6, rel=1e-6)
    # large moves: proportional to the largest joint change
    q1 = np.array([0.2, -1.5, 0.4, 0.0, 0.1])
    T, ta = paper_move_time(np.zeros(5), q1)
    assert T == pytest.approx(K * 1.5)
    assert ta / T == pytest.approx(0.1667, abs=1e-4)  # the paper's 16.67 %
    T2, _ = paper_move_time(np.zeros(5), 2 * q1)
    assert T2 == pytest.approx(2 * T)


def test_sampled_trajectory_hits_the_waypoints_and_is_smooth():
    wps = [M.sleep_pose, np.zeros(5), np.array([0.5, 0.3, -0.2, 1.0, 0.4])]
    traj = plan_paper(wps)
    t, q = traj.sample(30.0)
    np.testing.assert_allclose(q[0], wps[0])
    np.testing.assert_allclose(q[-1], wps[-1])
    assert t[-1] == pytest.approx(traj.duration)
    np.testing.assert_allclose(traj.position(traj.start_times[1]), wps[1], atol=1e-12)
    # each segment is monotone per joint (no overshoot)
    for seg in traj.segments:
        ts = np.linspace(0, seg.duration, 200)
        d = np.diff(seg.position(ts), axis=0) * np.sign(seg.q1 - seg.q0)
        assert np.all(d >= -1e-12)
    # position is continuous: no jump larger than peak velocity * dt
    peak = max(float(np.max(s.peak_velocity())) for s in traj.segments)
    assert np.max(np.abs(np.diff(q, axis=0))) <= peak / 30.0 + 1e-9


def test_trapezoid_velocity_matches_numeric_derivative():
    seg = plan_paper([np.zeros(5), np.array([1.0, -0.5, 0.2, 0.3, 0.0])]).segments[0]
    ts = np.linspace(0.01, seg.duration - 0.01, 400)
    eps = 1e-6
    num = (seg.position(ts + eps) - seg.position(ts - eps)) / (2 * eps)
    np.testing.assert_allclose(seg.velocity(ts), num, atol=1e-5)
    assert np.max(np.abs(seg.velocity(ts))) == pytest.approx(seg.peak_velocity().max(), rel=1e-3)


joint_vec = st.tuples(*[st.floats(float(lo), float(hi)) for lo, hi in zip(M.joint_lower, M.joint_upper,
                                                                          strict=True)]).map(np.array)


@given(joint_vec, joint_vec, st.floats(0.1, 1.0))
@settings(max_examples=500, deadline=None)
def test_fast_profile_never_exceeds_limits_and_is_tight(q0, q1, scale):
    traj = plan_fast([q0, q1], velocity_scale=scale, acceleration_scale=scale)
    seg = traj.segments[0]
    vmax, amax = M.velocity_limits * scale, M.acceleration_limits * scale
    assert np.all(seg.peak_velocity() <= vmax * (1 + 1e-9))
    assert np.all(seg.peak_acceleration() <= amax * (1 + 1e-9))
    if np.max(np.abs(q1 - q0)) > 1e-9:
        # time-optimal for a shared profile: some joint sits on its acceleration limit
        assert np.max(seg.peak_acceleration() / amax) == pytest.approx(1.0, rel=1e-6)
        # dense samples agree with the analytic peaks
        ts = np.linspace(0, seg.duration, 1001)
        v = seg.velocity(ts)
        assert np.all(np.abs(v) <= vmax * (1 + 1e-9))
        np.testing.assert_allclose(seg.position(seg.duration), q1, atol=1e-12)


def test_fast_is_faster_than_the_paper_rule_for_typical_moves():
    q0, q1 = np.zeros(5), np.array([0.6, 0.3, -0.4, 0.8, 0.2])
    assert plan_fast([q0, q1]).duration < plan_paper([q0, q1]).duration
    assert fast_move_time(q0, q0, M.velocity_limits, M.acceleration_limits) == (0.0, 0.0)
    # a subnormal change (hypothesis found 5e-324 rad) is no move, not a ramp whose peaks round above the limits
    tiny = np.array([0.0, 0.0, 5e-324, 0.0, 0.0])
    assert fast_move_time(q0 * 0, tiny, M.velocity_limits, M.acceleration_limits) == (0.0, 0.0)


def test_bad_trajectory_input():
    with pytest.raises(ValueError, match="two waypoints"):
        plan_paper([np.zeros(5)])
    with pytest.raises(ValueError, match="finite"):
        plan_fast([np.zeros(5), np.full(5, np.nan)])
    with pytest.raises(ValueError, match="scale"):
        plan_fast([np.zeros(5), np.ones(5)], velocity_scale=2.0)
    with pytest.raises(ValueError, match="rate_hz"):
        plan_paper([np.zeros(5), np.ones(5)]).sample(0)
