"""Stiffness estimator: bands, RANSAC with intercept, weights; and recovery in the simulator."""

from __future__ import annotations

import numpy as np
import pytest
from control_episodes import run_until_regulate

from touchteleop.config import EstimatorConfig, load_config
from touchteleop.control.stiffness import EstimationError, StiffnessEstimator


def test_ransac_with_intercept_ignores_offset_and_outliers() -> None:
    rng = np.random.default_rng(1)
    est = StiffnessEstimator(EstimatorConfig())
    k_true, offset_m = 8000.0, 2e-4  # a wrong contact point shifts every indentation
    for i, f in enumerate(np.linspace(1.0, 10.0, 200)):
        f_meas = f + rng.normal(0.0, 0.03)
        if i % 17 == 0:
            f_meas += 2.0  # outliers
        est.add(i * 0.005, f_meas, f / k_true + offset_m)
    result = est.estimate(force_noise_std_n=0.03)
    assert result.stiffness_n_per_m == pytest.approx(k_true, rel=0.03)
    assert all(k is not None for k in result.band_stiffness_n_per_m)


def test_a_band_the_ramp_barely_entered_is_left_out() -> None:
    """A ramp the force lags ends early: the top band's few tenths of a newton are left out, not averaged in."""
    k_true = 300.0
    samples = [(f, f / k_true) for f in np.linspace(1.0, 7.0, 240)]
    samples += [(f, 7.0 / k_true + (f - 7.0) / (1.6 * k_true)) for f in np.linspace(7.0, 7.3, 30)]  # read too steep
    est, spanless = StiffnessEstimator(EstimatorConfig()), StiffnessEstimator(EstimatorConfig(min_band_span=0.0))
    for i, (f, d) in enumerate(samples):
        est.add(i * 0.005, f, d)
        spanless.add(i * 0.005, f, d)
    result = est.estimate(force_noise_std_n=0.02)
    assert result.band_stiffness_n_per_m[2] is None
    assert result.stiffness_n_per_m == pytest.approx(k_true, rel=0.01)
    assert spanless.estimate(0.02).stiffness_n_per_m > 1.1 * k_true  # what averaging the sliver in reads


def test_no_samples_is_an_error() -> None:
    with pytest.raises(EstimationError):
        StiffnessEstimator(EstimatorConfig()).estimate(0.05)


@pytest.mark.parametrize("stiffness", [500.0, 30000.0])
def test_stiffness_recovered_against_the_simulator(stiffness: float) -> None:
    """Soft and hard plate on a spring of known k: |k_est / k - 1| within the issue's targets."""
    cfg = load_config(None, [f"surface.stiffness_n_per_m={stiffness}"])
    ep = run_until_regulate(cfg, timeout_s=7.0)
    assert ep.controller.estimate is not None
    err = abs(ep.controller.estimate.stiffness_n_per_m / stiffness - 1.0)
    assert err <= (0.10 if stiffness <= 10000 else 0.30)
    assert ep.max_torque_rate_nm_s <= cfg.controller.tau_rate_max_nm_s * (1 + 1e-9)


def test_damping_at_the_ramp_start_is_not_read_as_stiffness() -> None:
    """The indentation accelerates at the ramp's start; a damper adds c delta_dot to the force."""
    k_true, c_damp = 500.0, 45.0  # the 500 N/m plate and its critical damping with 1 kg
    t = np.arange(0.0, 1.0, 0.005)
    delta = 0.018 * (t - 0.1 * (1.0 - np.exp(-t / 0.1)))  # settles to 18 mm/s after ~0.2 s
    rate = 0.018 * (1.0 - np.exp(-t / 0.1))
    rng = np.random.default_rng(2)
    est = StiffnessEstimator(EstimatorConfig())
    for ti, d, v in zip(t, delta, rate):
        est.add(ti, 1.0 + k_true * d + c_damp * v + rng.normal(0.0, 0.02), d)
    assert est.estimate(0.02).stiffness_n_per_m == pytest.approx(k_true, rel=0.03)
    line = StiffnessEstimator(EstimatorConfig(rate_term=False))
    for ti, d, v in zip(t, delta, rate):
        line.add(ti, 1.0 + k_true * d + c_damp * v, d)
    assert line.estimate(0.02).stiffness_n_per_m > 1.05 * k_true  # what the plain line reads
