"""
Core (no ROS): the control-noise metric RMS(u - u_clean) of the run metrics (issue 11, item 1).

The noise part of a run's torque is the torque minus that of the same run without
measurement noise (the loop is linear below its limits). The offline runner makes the twin
whenever the scenario has noise; the step-to-step change RMS(diff(u)) it replaces mixes the
setpoint and disturbance transients with noise.
"""
from dataclasses import replace
import math
from pathlib import Path

import numpy as np
import pytest
from sea_adrc_ros.core.record import CONTROL_NOISE_METRIC, control_noise_rms
from sea_adrc_ros.core.runner import noise_free_torque, run_scenario
from sea_adrc_ros.core.scenario import load_scenario, scenario_from_dict

SCENARIOS = Path(__file__).resolve().parents[1] / 'config' / 'scenarios'

SHORT_NOISY = {
    'name': 'short_noisy', 'mode': 'force', 'duration': 0.6, 'rate': 1000.0, 'seed': 3,
    'noise_std_deg': [0.5, 0.2],
    'setpoint': {'type': 'step', 'time': 0.2, 'initial': 0.0, 'final': 1.0},
    'load_torque': [{'type': 'sine', 'amplitude': 1.0, 'frequency': 3.0}],
    'controllers': ['model_eso'],
}


def test_control_noise_rms_is_the_rms_of_the_difference_on_a_synthetic_signal():
    t = np.arange(1000) * 1e-3
    clean = np.sin(2.0 * np.pi * t)                   # any transient cancels exactly
    noise = np.where(np.arange(1000) % 2 == 0, 0.3, -0.3)
    assert control_noise_rms(clean + noise, clean) == pytest.approx(0.3, rel=1e-12)


def test_control_noise_rms_leaves_out_missing_samples_and_refuses_other_lengths():
    u = np.array([1.0, np.nan, 3.0, 2.0])
    clean = np.array([0.0, 5.0, np.nan, 0.0])
    assert control_noise_rms(u, clean) == pytest.approx(math.sqrt((1.0 + 4.0) / 2.0))
    assert math.isnan(control_noise_rms([np.nan], [1.0]))
    with pytest.raises(ValueError, match='clean twin has 2 torque samples, the run 3'):
        control_noise_rms([1.0, 2.0, 3.0], [1.0, 2.0])


def test_a_noisy_scenario_gets_its_clean_twin_and_the_metric_automatically():
    scenario = scenario_from_dict(SHORT_NOISY)
    record = run_scenario(scenario, 'model_eso')
    twin = run_scenario(replace(scenario, noise_std_deg=(0.0, 0.0)), 'model_eso')
    assert CONTROL_NOISE_METRIC not in twin.metrics       # no noise: no twin, no metric
    np.testing.assert_array_equal(record.clean_torque, twin.columns['tau_m'])
    np.testing.assert_array_equal(noise_free_torque(scenario, 'model_eso'), record.clean_torque)
    expected = math.sqrt(np.mean((record.columns['tau_m'] - twin.columns['tau_m']) ** 2))
    assert record.metrics[CONTROL_NOISE_METRIC] == pytest.approx(expected, rel=1e-12)
    assert 0.0 < record.metrics[CONTROL_NOISE_METRIC] < record.metrics['torque_noise_rms']
    assert record.compute_metrics()[CONTROL_NOISE_METRIC] == pytest.approx(expected)
    assert CONTROL_NOISE_METRIC not in run_scenario(scenario, 'model_eso',
                                                    clean_twin=False).metrics


def test_fig_19_control_noise_of_the_proposed_adrc_is_under_a_third_of_eladrcs():
    # The figures for position_noise's seed: 0.0153 (eladrc) and 0.0040 N m.
    scenario = load_scenario(SCENARIOS / 'position_noise.yaml')
    noise = {v: run_scenario(scenario, v).metrics[CONTROL_NOISE_METRIC]
             for v in ('eladrc', 'model_eso')}
    assert noise['eladrc'] == pytest.approx(0.0153, abs=5e-4)
    assert noise['model_eso'] == pytest.approx(0.0040, abs=2e-4)
    assert noise['eladrc'] / noise['model_eso'] > 3.0
