"""
Core (no ROS): measurement-noise results as statistics over 20 seeds, not one lucky seed.

Every bound here is at least 4 standard errors, and each standard error is derived: from the
noise model itself, or from the closed loop's stationary response to white measurement noise
(discrete Lyapunov equation and the autocovariance over the averaging window, see
``tests/closed_loop.py``). Everything is linear below the (infinite) torque limits, so the
noise part of a run is exactly the difference to its noise-free twin.
"""
from dataclasses import replace
import math
from pathlib import Path

from closed_loop import closed_loop, LOAD_ANGLE, TORQUE
import numpy as np
import pytest
from sea_adrc_ros.core.controllers import make_controller
from sea_adrc_ros.core.params import SeaParameters
from sea_adrc_ros.core.plant import SeaPlant
from sea_adrc_ros.core.runner import run_scenario
from sea_adrc_ros.core.scenario import load_scenario

SCENARIOS = Path(__file__).resolve().parents[1] / 'config' / 'scenarios'
SEEDS = range(20)
Z = 4.0
"""Every tolerance is this many standard errors."""


def mean_variance(gamma, n):
    """Variance of the mean of ``n`` samples of a stationary process with autocovariance."""
    lags = np.arange(1, n)
    return float((n * gamma[0] + 2.0 * np.sum((n - lags) * gamma[1:n])) / n ** 2)


def mean_square_variance(gamma, n):
    """Variance of the mean of squares of ``n`` samples of a zero-mean Gaussian process."""
    lags = np.arange(1, n)
    return float(2.0 * (n * gamma[0] ** 2 + 2.0 * np.sum((n - lags) * gamma[1:n] ** 2))
                 / n ** 2)


def spread_bounds(n_samples):
    """
    Range of ``s/sigma`` (sample std over its true value) at Z standard errors.

    For ``n`` Gaussian samples the standard error of ``s/sigma`` is about
    ``1/sqrt(2 (n - 1))``.
    """
    se = 1.0 / math.sqrt(2.0 * (n_samples - 1))
    return 1.0 - Z * se, 1.0 + Z * se


@pytest.mark.parametrize('seed', SEEDS)
def test_measurement_noise_has_the_stated_std_in_degrees_per_channel(seed):
    n = 5000
    std_deg = np.array([1.14, 2.0])
    plant = SeaPlant(SeaParameters(), 1e-3, noise_std_deg=std_deg, seed=seed)
    samples = np.array([plant.measure() for _ in range(n)])
    sigma = np.deg2rad(std_deg)
    assert np.all(np.abs(samples.mean(axis=0)) < Z * sigma / math.sqrt(n))
    low, high = spread_bounds(n)
    ratio = samples.std(axis=0, ddof=1) / sigma
    assert np.all((ratio > low) & (ratio < high)), ratio
    assert abs(np.corrcoef(samples.T)[0, 1]) < Z / math.sqrt(n)     # independent channels


@pytest.fixture(scope='module')
def position_noise():
    """Run the §5.2 noise case over 20 seeds, with its noise-free twin, per variant."""
    sc = load_scenario(SCENARIOS / 'position_noise.yaml')
    clean = replace(sc, noise_std_deg=(0.0, 0.0))
    return sc, {v: ([run_scenario(sc, v, seed=s, clean_twin=False) for s in SEEDS],
                    run_scenario(clean, v)) for v in sc.controllers}


@pytest.fixture(scope='module')
def force_noise():
    sc = load_scenario(SCENARIOS / 'force_noise.yaml')
    return sc, {v: [run_scenario(sc, v, seed=s, clean_twin=False) for s in SEEDS]
                for v in sc.controllers}


def _loop(sc, variant):
    return closed_loop(make_controller(sc.controller_config(variant)), sc.plant)


def test_position_steady_state_error_under_noise_is_zero_within_its_standard_error(
        position_noise):
    """The mean error over the last second is noise only: 4 standard errors from Lyapunov."""
    sc, runs = position_noise
    sigma = np.deg2rad(sc.noise_std_deg)
    for variant, (noisy, clean) in runs.items():
        tail = clean.columns['t'] > clean.columns['t'][-1] - 1.0
        n = int(tail.sum())
        gamma = _loop(sc, variant).noise_autocovariance(LOAD_ANGLE, n, sigma)
        se = math.sqrt(mean_variance(gamma, n))
        assert abs(np.mean(clean.columns['setpoint'][tail] - clean.columns['theta_l'][tail])) \
            < 1e-6
        means = np.array([np.mean(r.columns['theta_l'][tail] - clean.columns['theta_l'][tail])
                          for r in noisy])
        assert np.all(np.abs(means) < Z * se), (variant, means.max(), se)
        low, high = spread_bounds(len(means))
        assert low < np.sqrt(np.mean(means ** 2)) / se < high, variant


def test_control_noise_is_the_predicted_one_and_the_proposed_adrc_has_less(position_noise):
    """
    Fig 19's claim: less noise in the control signal than ELADRC, as RMS(u - u_clean).

    Predicted from the loop (1 s to the end, the noise response is stationary by then):
    eladrc 0.0158 N m, model_eso 0.0041 N m. Each seed's mean square lies within 4
    standard errors of the prediction, and the ratio is 3.8.
    """
    sc, runs = position_noise
    sigma = np.deg2rad(sc.noise_std_deg)
    predicted = {}
    for variant, (noisy, clean) in runs.items():
        window = clean.columns['t'] >= 1.0
        n = int(window.sum())
        gamma = _loop(sc, variant).noise_autocovariance(TORQUE, n, sigma)
        predicted[variant] = math.sqrt(gamma[0])
        se = math.sqrt(mean_square_variance(gamma, n))
        squares = np.array([np.mean((r.columns['tau_m'][window]
                                     - clean.columns['tau_m'][window]) ** 2) for r in noisy])
        assert np.all(np.abs(squares - gamma[0]) < Z * se), (variant, squares, gamma[0], se)
    assert predicted['eladrc'] == pytest.approx(0.01577, rel=1e-3)
    assert predicted['model_eso'] == pytest.approx(0.004116, rel=1e-3)
    assert predicted['eladrc'] / predicted['model_eso'] > 3.5


def test_position_noise_overshoot_does_not_differ_between_the_two(position_noise):
    """
    Fig 18's "lower overshoot" does not reproduce: it is noise.

    Without noise both setpoint responses are the same (the same K_x, N_x/N_u and zero
    disturbance estimates before the load step); with noise the paired difference over 20
    seeds is within 4 standard errors of zero (-0.012 +- 0.018 %-points seen).
    """
    sc, runs = position_noise
    clean = {v: c.metrics['overshoot_pct'] for v, (_, c) in runs.items()}
    assert clean['model_eso'] == pytest.approx(clean['eladrc'], abs=1e-6)
    d = np.array([p.metrics['overshoot_pct'] - e.metrics['overshoot_pct']
                  for p, e in zip(runs['model_eso'][0], runs['eladrc'][0])])
    assert abs(d.mean()) < Z * d.std(ddof=1) / math.sqrt(len(d))


@pytest.mark.parametrize('metric', ['rms_error', 'overshoot_pct'])
def test_claim_adrc_beats_dob_under_noise_over_20_seeds(force_noise, metric):
    """§5.1, Figs 9-10: the paired DOB - ADRC difference is positive by over 4 standard errors."""
    _, runs = force_noise
    d = np.array([dob.metrics[metric] - adrc.metrics[metric]
                  for dob, adrc in zip(runs['dob'], runs['model_eso'])])
    assert d.mean() > Z * d.std(ddof=1) / math.sqrt(len(d))
    assert np.all(d > 0)
