"""Core (no ROS): metric edge cases (boundaries, windows, tiny runs) on hand-made signals."""
import math
import warnings

import numpy as np
import pytest
from sea_adrc_ros.core.metrics import compute_metrics, METRIC_UNITS

T = np.arange(10) * 0.1          # 0.0, 0.1, ..., 0.9 s


def test_a_run_without_a_finite_error_reports_every_metric_as_nan():
    nan = np.full(4, np.nan)
    metrics = compute_metrics(T[:4], nan, nan, nan)
    # every metric but the control noise, which the run record adds from its noise-free twin
    assert set(metrics) == set(METRIC_UNITS) - {'control_noise_rms'}
    assert metrics['diverged'] is True
    assert all(math.isnan(v) for k, v in metrics.items() if k != 'diverged')


def test_torque_noise_of_one_and_two_samples():
    one = compute_metrics([0.0], [0.0], [0.0], [5.0])
    assert one['torque_noise_rms'] == 0.0                     # no step-to-step change yet
    assert one['steady_state_error'] == 0.0 and one['effort_rms'] == 5.0
    two = compute_metrics([0.0, 0.1], [0.0, 0.0], [0.0, 0.0], [1.0, 4.0])
    assert two['torque_noise_rms'] == 3.0                      # |4 - 1|
    assert two['peak_torque'] == 4.0


def test_steady_state_error_of_a_short_run_is_the_last_sample():
    # 5 samples, tail 10 %: int(0.5) = 0 -> at least one sample, the last
    e_last = compute_metrics(T[:5], [0.0, 0.0, 0.0, 0.2, 0.6], np.ones(5), np.zeros(5))
    assert e_last['steady_state_error'] == pytest.approx(0.4)   # 1 - 0.6, not (0.8 + 0.4)/2


def test_divergence_threshold_is_strictly_above_one_thousand():
    at = compute_metrics(T[:3], [0.0, 1e3, 0.0], np.zeros(3), np.zeros(3))
    assert at['diverged'] is False and at['peak_error'] == 1e3
    above = compute_metrics(T[:3], [0.0, -1000.5, 0.0], np.zeros(3), np.zeros(3))
    assert above['diverged'] is True and math.isnan(above['steady_state_error'])


def test_disturbance_peak_includes_the_sample_at_the_event():
    y = np.zeros(10)
    y[6] = 0.5                                    # the error peak sits exactly at t = 0.6
    y[8] = 0.2
    m = compute_metrics(T, y, np.zeros(10), np.zeros(10), disturbance_time=T[6])
    assert m['disturbance_peak_error'] == 0.5
    last = compute_metrics(T, y + 0.1, np.zeros(10), np.zeros(10), disturbance_time=T[-1])
    assert last['disturbance_peak_error'] == pytest.approx(0.1)   # only the last sample
    late = compute_metrics(T, y, np.zeros(10), np.zeros(10), disturbance_time=1.0)
    assert math.isnan(late['disturbance_peak_error'])


def _step_run(before, after, y):
    """Setpoint ``before`` for the first three samples, ``after`` from t = 0.3 s on."""
    r = np.where(np.arange(len(y)) >= 3, after, before).astype(float)
    return r, np.asarray(y, float)


def test_overshoot_is_relative_to_the_step_from_the_previous_setpoint():
    # 0.2 -> 1.2 (size 1.0); peak 1.5: 30 % (from 0 the step would be 1.2: 25 %)
    r, y = _step_run(0.2, 1.2, [0.2, 0.2, 0.2, 0.6, 1.5, 1.2, 1.2, 1.2, 1.2, 1.2])
    assert compute_metrics(T, y, r, np.zeros(10))['overshoot_pct'] == pytest.approx(30.0)
    # a unit step from zero: 1.25 peak is 25 %
    r, y = _step_run(0.0, 1.0, [0, 0, 0, 0.5, 1.25, 1, 1, 1, 1, 1])
    assert compute_metrics(T, y, r, np.zeros(10))['overshoot_pct'] == pytest.approx(25.0)


def test_overshoot_when_the_previous_setpoint_differs_from_the_one_before():
    # r: 0.3, 0.2 then 1.2 from the third sample: the step is 0.2 -> 1.2 (size 1)
    r = np.array([0.3, 0.2, 1.2, 1.2, 1.2, 1.2])
    y = np.array([0.3, 0.2, 0.5, 1.4, 1.2, 1.2])
    m = compute_metrics(T[:6], y, r, np.zeros(6))
    assert m['overshoot_pct'] == pytest.approx(20.0)          # 0.2/1.0, not 0.2/0.9
    # a step at the second sample: before is r[0] = 0.5, size 1
    r = np.array([0.5, 1.5, 1.5, 1.5])
    y = np.array([0.5, 1.0, 1.6, 1.5])
    assert compute_metrics(T[:4], y, r, np.zeros(4))['overshoot_pct'] == pytest.approx(10.0)


def test_the_window_ends_before_its_end_time_and_only_after_the_step():
    r, y = _step_run(0.0, 1.0, [0, 0, 0, 0.5, 1.1, 1.0, 1.4, 1.0, 1.0, 1.0])
    assert compute_metrics(T, y, r, np.zeros(10), window_end=T[6])['overshoot_pct'] == \
        pytest.approx(10.0)                                    # 1.4 at t = 0.6 is outside
    assert compute_metrics(T, y, r, np.zeros(10), window_end=T[7])['overshoot_pct'] == \
        pytest.approx(40.0)
    # a window end at (or before) the step means no window end at all
    assert compute_metrics(T, y, r, np.zeros(10), window_end=T[3])['overshoot_pct'] == \
        pytest.approx(40.0)


def test_settling_band_edge_counts_as_settled():
    # band 50 % of a unit step: 1.5 is on the edge (settled), 1.6 outside
    r, y = _step_run(0.0, 1.0, [0, 0, 0, 1.0, 1.5, 1.0, 1.0, 1.0, 1.0, 1.0])
    assert compute_metrics(T, y, r, np.zeros(10), settle_band=0.5)['settling_time'] == 0.0
    r, y = _step_run(0.0, 1.0, [0, 0, 0, 1.0, 1.6, 1.0, 1.0, 1.0, 1.0, 1.0])
    assert compute_metrics(T, y, r, np.zeros(10), settle_band=0.5)['settling_time'] == \
        pytest.approx(0.1)                                     # last outside at 0.4 s


def test_settling_time_with_one_sample_outside_and_outside_at_the_end():
    r, y = _step_run(0.0, 1.0, [0, 0, 0, 1.0, 1.0, 1.3, 1.0, 1.0, 1.0, 1.0])
    assert compute_metrics(T, y, r, np.zeros(10))['settling_time'] == pytest.approx(0.2)
    r, y = _step_run(0.0, 1.0, [0, 0, 0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.3, 1.0])
    assert compute_metrics(T, y, r, np.zeros(10))['settling_time'] == pytest.approx(0.5)
    r, y = _step_run(0.0, 1.0, [0, 0, 0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.3])
    assert math.isnan(compute_metrics(T, y, r, np.zeros(10))['settling_time'])   # not yet


def test_metrics_of_integer_inputs_equal_those_of_floats():
    r, y = _step_run(0, 2, [0, 0, 0, 1, 3, 2, 2, 2, 2, 2])
    with warnings.catch_warnings():
        warnings.simplefilter('error')
        ints = compute_metrics(list(range(10)), y.astype(int).tolist(), r.astype(int).tolist(),
                               [1] * 10)
    floats = compute_metrics(np.arange(10.0), y, r, np.ones(10))
    assert ints == pytest.approx(floats, nan_ok=True)
    assert ints['overshoot_pct'] == pytest.approx(50.0)
