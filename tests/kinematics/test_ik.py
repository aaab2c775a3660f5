"""Analytic IK: exact round trips (hypothesis), every branch, limits, unreachable targets, batch = single."""

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from rx200_learn.errors import UnreachableError
from rx200_learn.kinematics import (
    default_model,
    forward,
    inverse,
    inverse_batch,
    tool_pitch,
    tool_roll,
    top_down_roll,
)
from rx200_learn.kinematics.lie import wrap_angle

M = default_model()
LO, HI = M.joint_lower, M.joint_upper

joint_vectors = st.tuples(*[
    st.floats(float(lo), float(hi), allow_nan=False, allow_infinity=False) for lo, hi in zip(LO, HI, strict=True)
]).map(np.array)


def _angle_diff(a, b):
    d = np.asarray(a) - np.asarray(b)
    return np.abs(wrap_angle(d))


@settings(max_examples=3000, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(joint_vectors)
def test_round_trip_recovers_the_pose_and_the_joint_vector(q):
    T = forward(q)
    p = T[:3, 3]
    assume(math.hypot(p[0], p[1]) > 1e-3)  # on the base axis the waist angle is arbitrary
    pitch, roll = tool_pitch(T), tool_roll(T)
    sols = inverse(p, pitch, roll)
    assert 1 <= len(sols) <= 4
    for s in sols:
        assert M.within_limits(s), s
        Ts = forward(s)
        assert np.linalg.norm(Ts[:3, 3] - p) < 1e-6
        np.testing.assert_allclose(Ts[:3, :3], T[:3, :3], atol=1e-9)  # every branch: same orientation
        assert np.all(np.isfinite(s))
    assert min(float(np.max(_angle_diff(s, q))) for s in sols) < 1e-6


def test_round_trip_vectorised_over_many_vectors():
    rng = np.random.default_rng(7)
    q = rng.uniform(LO, HI, (20000, 5))
    T = forward(q)
    p = T[:, :3, 3]
    keep = np.hypot(p[:, 0], p[:, 1]) > 1e-3
    q, T, p = q[keep], T[keep], p[keep]
    b = inverse_batch(p, tool_pitch(T), tool_roll(T))
    assert b.reachable.all()
    qs = b.q[b.valid]
    owner = np.nonzero(b.valid)[0]
    assert M.within_limits(qs).all()
    err = np.linalg.norm(forward(qs)[:, :3, 3] - p[owner], axis=1)
    assert err.max() < 1e-6
    best = np.full(len(q), np.inf)
    np.minimum.at(best, owner, _angle_diff(qs, q[owner]).max(-1))
    assert best.max() < 1e-6


def test_elbow_up_comes_before_elbow_down():
    # Near full stretch both elbow branches fit the limits (elbow-down needs elbow < -76 deg).
    q_down = np.array([0.2, 0.6, -1.5, 0.5, 0.1])
    T = forward(q_down)
    sols = inverse(T[:3, 3], tool_pitch(T), tool_roll(T))
    assert len(sols) == 4  # and the waist-flipped pair, reaching back over the top
    up, down, f_up, f_down = sols
    for f in (f_up, f_down):
        assert _angle_diff(f[0], q_down[0] + math.pi) < 1e-9
    np.testing.assert_allclose(down, q_down, atol=1e-9)
    # elbow-up's elbow sits above the elbow-down one's
    elbow_z = lambda q: 103.91 + M.links.upper_arm * math.sin(M.links.upper_arm_angle - q[1])  # noqa: E731
    assert elbow_z(up) > elbow_z(down)
    assert up[2] > -M.links.upper_arm_angle > down[2]


def test_q_ref_orders_by_joint_distance():
    T = forward(np.array([0.2, 0.6, -1.5, 0.5, 0.1]))
    p, pitch, roll = T[:3, 3], tool_pitch(T), tool_roll(T)
    sols = inverse(p, pitch, roll)
    assert len(sols) == 4
    for target in sols:
        np.testing.assert_allclose(inverse(p, pitch, roll, q_ref=target + 0.01)[0], target)


@given(
    st.floats(0, 2 * math.pi), st.floats(430.0, 2000.0), st.floats(-500.0, 900.0),
    st.one_of(st.none(), st.floats(-math.pi, math.pi)),
)
@settings(max_examples=300, deadline=None)
def test_out_of_reach_targets_raise(azimuth, extra, z, pitch):
    # tool point farther than shoulder-to-wrist + wrist-to-tool from the shoulder axis point
    reach = M.links.upper_arm + M.links.forearm + M.links.wrist_to_tool
    d = reach + extra - 430.0 + 1.0
    horiz = math.sqrt(max(d * d - (z - 103.91) ** 2, 0.0))
    if horiz == 0.0:
        z = 103.91 + math.copysign(d, z - 103.91)
    p = [horiz * math.cos(azimuth), horiz * math.sin(azimuth), z]
    with pytest.raises(UnreachableError, match="out of reach"):
        inverse(p, pitch)


def test_joint_limit_reason_is_named():
    # Straight down onto a point high and close to the base: the wrist would fold past its limit.
    with pytest.raises(UnreachableError, match="wrist_angle limit") as err:
        inverse([0.0, 80.0, 300.0], -math.pi / 2)
    assert "(0.0, 80.0, 300.0)" in str(err.value)


def test_bad_input_is_rejected_clearly():
    with pytest.raises(ValueError, match="finite"):
        inverse([np.nan, 0, 0])
    with pytest.raises(ValueError, match="position"):
        inverse([1.0, 2.0])
    with pytest.raises(ValueError, match="finite"):
        inverse([0, 300, 0], pitch=float("inf"))


def test_pitch_search_prefers_straight_down():
    sols = inverse([100.0, 250.0, 40.0])
    assert tool_pitch(forward(sols[0])) == pytest.approx(-math.pi / 2, abs=1e-12)


@given(st.floats(-0.9, 0.9), st.floats(380.0, 560.0), st.floats(0.0, 60.0))
@settings(max_examples=200, deadline=None)
def test_pitch_search_tilts_only_as_far_as_needed(azimuth, radius, z):
    p = [radius * -math.sin(azimuth), radius * math.cos(azimuth), z]
    try:
        sols = inverse(p)
    except UnreachableError:
        return
    pitch = tool_pitch(forward(sols[0]))
    assert -math.pi / 2 - 1e-12 <= pitch <= 1e-12
    for s in sols:
        assert np.linalg.norm(forward(s)[:3, 3] - p) < 1e-6
    if pitch > -math.pi / 2 + 1e-9:  # tilted: any steeper pitch must fail
        with pytest.raises(UnreachableError):
            inverse(p, pitch - 1e-6)


def _compare_batch_to_single(P, pitch, roll, q_ref=None):
    b = inverse_batch(P, pitch, roll, q_ref=q_ref)
    for i, p in enumerate(P):
        pi = None if pitch is None else float(np.broadcast_to(pitch, len(P))[i])
        ri = float(np.broadcast_to(roll, len(P))[i])
        try:
            single = inverse(p, pi, ri, q_ref=q_ref)
        except UnreachableError:
            assert not b.valid[i].any(), i
            assert np.all(np.isnan(b.q[i]))
            continue
        assert b.valid[i].sum() == len(single), i
        for k, s in enumerate(single):
            np.testing.assert_allclose(b.q[i, k], s, atol=1e-7)
        assert not np.isnan(b.q[i, : len(single)]).any()


def test_batch_equals_single_fixed_pitch():
    rng = np.random.default_rng(3)
    P = rng.uniform([-600, -400, -100], [600, 600, 600], (400, 3))
    _compare_batch_to_single(P, rng.uniform(-math.pi, math.pi, 400), rng.uniform(-math.pi, math.pi, 400))
    _compare_batch_to_single(P[:100], -math.pi / 2, 0.3, q_ref=M.sleep_pose)


def test_batch_equals_single_pitch_search():
    rng = np.random.default_rng(4)
    P = rng.uniform([-550, -300, 0], [550, 600, 300], (150, 3))
    _compare_batch_to_single(P, None, 0.0)


_coordinate = st.one_of(st.sampled_from([0.0, -0.0, 1e-12, -1e-12, 1e-9]),
                        st.floats(-700.0, 700.0, allow_nan=False, allow_infinity=False))
_angle = st.one_of(st.sampled_from([0.0, math.pi, -math.pi, math.pi / 2, -math.pi / 2]),
                   st.floats(-2 * math.pi, 2 * math.pi, allow_nan=False, allow_infinity=False))


@given(st.tuples(_coordinate, _coordinate, _coordinate), st.one_of(st.none(), _angle), _angle)
@settings(max_examples=400, deadline=None)
def test_batch_and_single_agree_on_any_target(p, pitch, roll):
    """On the base axis, at full stretch, at pitch +-pi, anywhere: the same solutions or the same refusal."""
    _compare_batch_to_single(np.array([p]), pitch, roll)


@pytest.mark.parametrize("p, pitch, roll", [([np.nan, 300, 0], -1.0, 0.0), ([0, np.inf, 0], -1.0, 0.0),
                                            ([0, 300, 0], np.nan, 0.0), ([0, 300, 0], -1.0, np.nan),
                                            ([0, 300, 0], None, np.inf), ([0, 300, 0], -np.inf, 0.0)])
def test_batch_and_single_refuse_the_same_non_finite_input(p, pitch, roll):
    with pytest.raises(ValueError, match="finite"):
        inverse(p, pitch, roll)
    with pytest.raises(ValueError, match="finite"):
        inverse_batch(np.array([p], dtype=float), pitch, roll)


def test_batch_rejects_bad_shapes():
    with pytest.raises(ValueError, match=r"\(N, 3\)"):
        inverse_batch(np.zeros(3))
    with pytest.raises(ValueError, match="finite"):
        inverse_batch(np.array([[np.inf, 0, 0]]))


@given(st.floats(-250, 250), st.floats(120, 300), st.floats(-math.pi, math.pi))
@settings(max_examples=300, deadline=None)
def test_top_down_roll_aligns_the_jaws_with_the_block_faces(x, y, yaw):
    p = [x, y, 20.0]
    roll = top_down_roll(p, yaw)
    assert abs(roll) <= math.pi / 4 + 1e-12
    q = inverse(p, -math.pi / 2, roll)[0]
    jaw = forward(q)[:3, 0]
    assert abs(jaw[2]) < 1e-9
    jaw_angle = math.atan2(jaw[1], jaw[0])
    d = (jaw_angle - yaw + math.pi / 4) % (math.pi / 2) - math.pi / 4  # 90-deg symmetry of a cube
    assert abs(d) < 1e-9
