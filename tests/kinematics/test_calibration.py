"""Joint-offset calibration recovers injected zero offsets (the paper's proposed fix for its FK error)."""

import numpy as np
import pytest

from rx200_learn.kinematics import estimate_joint_offsets, forward, suggest_calibration_poses

DEG = np.pi / 180


def _problem(seed, n=30, noise_mm=0.0, max_offset_deg=3.0):
    rng = np.random.default_rng(seed)
    offsets = np.zeros(5)
    offsets[:4] = rng.uniform(-max_offset_deg, max_offset_deg, 4) * DEG
    q_cmd = suggest_calibration_poses(n, rng)
    p_obs = forward(q_cmd + offsets)[:, :3, 3] + rng.normal(0.0, noise_mm, (n, 3))
    return offsets, q_cmd, p_obs


def test_exact_recovery_without_noise():
    for seed in range(10):
        truth, q, p = _problem(seed)
        fit = estimate_joint_offsets(q, p)
        assert np.max(np.abs(fit.offsets - truth)) < 1e-8 * DEG
        assert fit.rms_mm < 1e-6
        assert fit.rms_before_mm > 1.0


def test_recovers_offsets_to_005_deg_from_30_poses():
    # 30 poses, 0.25 mm observation noise per axis (e.g. a 1 mm-noise probe averaged over 16 touches):
    # every offset within 0.05 deg in >= 95 % of seeds. With raw 1 mm noise per axis no estimator can do
    # that: the Cramer-Rao bound for the wrist angle (174 mm lever) is ~0.07 deg; see the next test.
    worst = []
    for seed in range(40):
        truth, q, p = _problem(100 + seed, noise_mm=0.25)
        fit = estimate_joint_offsets(q, p)
        worst.append(np.max(np.abs(fit.offsets - truth)) / DEG)
    assert np.mean(np.array(worst) < 0.05) >= 0.95, np.round(worst, 3)


@pytest.mark.slow
def test_estimator_is_efficient_at_1mm_noise():
    # At 1 mm per-axis noise the errors match the fit's own 1-sigma (near the Cramer-Rao bound) and
    # shrink the raw FK error by far.
    z, errs = [], []
    for seed in range(100):
        truth, q, p = _problem(1000 + seed, noise_mm=1.0)
        fit = estimate_joint_offsets(q, p)
        e = (fit.offsets - truth)[:4]
        z.append(e / fit.std[:4])
        errs.append(np.abs(e) / DEG)
        assert fit.rms_before_mm > 3 * fit.rms_mm
    z = np.array(z)
    assert np.all(np.abs(z) < 5.0)
    assert np.std(z, axis=0) == pytest.approx(np.ones(4), abs=0.25)
    assert np.median(np.max(errs, axis=1)) < 0.12  # deg


def test_wrist_rotate_is_not_fitted_and_bad_input_is_explained():
    truth, q, p = _problem(5)
    assert estimate_joint_offsets(q, p).offsets[4] == 0.0
    with pytest.raises(ValueError, match=r"\(N, 5\)"):
        estimate_joint_offsets(q[:, :4], p)
    q_same = np.repeat(q[:1], 30, axis=0)
    with pytest.raises(ValueError, match="vary every joint"):
        estimate_joint_offsets(q_same, forward(q_same)[:, :3, 3])
