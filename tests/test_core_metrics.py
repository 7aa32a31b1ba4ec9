"""Core (no ROS): run metrics on synthetic signals whose values are worked out by hand."""
import math

import numpy as np
import pytest
from sea_adrc_ros.core.metrics import compute_metrics, step_time

DT = 0.01


def _signals():
    """
    Return a 10 s run sampled at 100 Hz: the setpoint steps 0 -> 2 at t = 1 s.

    The output is 0 before the step, then 2.5 on [1, 1.5) (25 % overshoot), 2.1 on
    [1.5, 2) (outside a 2 % band of 0.04), 2.02 on [2, 9) (inside it), and 1.9 on the last
    second [9, 10) (the steady-state tail, error +0.1). The torque is 3 before 5 s and -1
    after, with one spike of 7 at t = 4 s.
    """
    t = np.arange(1000) * DT
    r = np.where(t >= 1.0, 2.0, 0.0)
    y = np.zeros_like(t)
    y[(t >= 1.0) & (t < 1.5)] = 2.5
    y[(t >= 1.5) & (t < 2.0)] = 2.1
    y[(t >= 2.0) & (t < 9.0)] = 2.02
    y[t >= 9.0] = 1.9
    u = np.where(t < 5.0, 3.0, -1.0)
    u[400] = 7.0
    return t, y, r, u


def _index(t, value):
    return int(np.argmin(np.abs(t - value)))


def test_step_time_is_the_sample_after_the_largest_jump():
    t = np.arange(6) * 0.5
    assert step_time(np.array([0.0, 0.0, 1.0, 1.0, 4.0, 4.0]), t) == 2.0
    assert step_time(np.array([1.0, 1.0, 1.0]), t[:3]) is None
    assert step_time(np.array([2.0]), t[:1]) is None


def test_every_metric_of_a_synthetic_run():
    t, y, r, u = _signals()
    m = compute_metrics(t, y, r, u)
    e = r - y
    n = {'before': 100, 'over': 50, 'band': 50, 'inside': 700, 'tail': 100}
    # squared errors: 0 before, 0.25 overshoot, 0.01, 0.0004 inside the band, 0.01 in the tail
    sq = n['over'] * 0.25 + n['band'] * 0.01 + n['inside'] * 0.0004 + n['tail'] * 0.01
    assert m['rms_error'] == pytest.approx(math.sqrt(sq / 1000))
    assert m['peak_error'] == pytest.approx(0.5)
    assert m['overshoot_pct'] == pytest.approx(25.0)
    # last sample outside the 2 % band (|y - 2| > 0.04) before the tail: t = 1.99 s
    assert m['settling_time'] == pytest.approx(math.nan, nan_ok=True)   # the tail leaves it
    assert m['steady_state_error'] == pytest.approx(0.1)                # mean of the last 10 %
    assert m['steady_state_error'] == pytest.approx(float(np.mean(e[-100:])))
    effort = math.sqrt((499 * 9.0 + 49.0 + 500 * 1.0) / 1000)
    assert m['effort_rms'] == pytest.approx(effort)
    assert m['peak_torque'] == 7.0
    # torque differences: +4 and -4 around the spike, -4 at 5 s; 999 differences
    assert m['torque_noise_rms'] == pytest.approx(math.sqrt(3 * 16.0 / 999))
    assert m['diverged'] is False
    assert math.isnan(m['disturbance_peak_error'])


def test_settling_time_when_the_output_settles_for_good():
    t, y, r, u = _signals()
    y[t >= 9.0] = 2.02                       # the tail stays in the band now
    m = compute_metrics(t, y, r, u)
    assert m['settling_time'] == pytest.approx(1.99 - 1.0)
    assert m['steady_state_error'] == pytest.approx(-0.02)


def test_the_tail_fraction_is_the_last_part_of_the_run():
    t, y, r, u = _signals()
    m = compute_metrics(t, y, r, u, tail=0.3)
    # last 300 samples: 200 at error -0.02, 100 at +0.1
    assert m['steady_state_error'] == pytest.approx((200 * -0.02 + 100 * 0.1) / 300)


def test_window_end_limits_overshoot_and_settling_and_the_disturbance_peak_follows():
    t, y, r, u = _signals()
    y[_index(t, 6.0)] = 3.0                  # a disturbance kick at 6 s (error -1)
    no_window = compute_metrics(t, y, r, u)
    assert no_window['overshoot_pct'] == pytest.approx(50.0)
    m = compute_metrics(t, y, r, u, window_end=5.0, disturbance_time=5.0)
    assert m['overshoot_pct'] == pytest.approx(25.0)
    assert m['settling_time'] == pytest.approx(0.99)
    assert m['disturbance_peak_error'] == pytest.approx(1.0)
    assert m['peak_error'] == pytest.approx(1.0)


def test_a_negative_step_measures_overshoot_below_the_setpoint():
    t, y, r, u = _signals()
    m = compute_metrics(t, -y, -r, u)
    assert m['overshoot_pct'] == pytest.approx(25.0)
    assert m['steady_state_error'] == pytest.approx(-0.1)


def test_no_setpoint_step_has_no_overshoot_or_settling():
    t = np.arange(100) * DT
    m = compute_metrics(t, np.sin(t), np.zeros_like(t), np.ones_like(t))
    assert math.isnan(m['overshoot_pct']) and math.isnan(m['settling_time'])
    assert m['rms_error'] == pytest.approx(math.sqrt(np.mean(np.sin(t) ** 2)))


@pytest.mark.filterwarnings('ignore:invalid value encountered')
def test_divergence_is_flagged_by_size_and_by_non_finite_values():
    t, y, r, u = _signals()
    big = y.copy()
    big[-1] = 1001.0
    m = compute_metrics(t, big, r, u)
    assert m['diverged'] is True
    assert math.isnan(m['steady_state_error']) and math.isnan(m['settling_time'])
    assert compute_metrics(t, np.where(t > 9.5, np.nan, y), r, u)['diverged'] is True
    assert compute_metrics(t, y, r, np.where(t > 9.5, np.inf, u))['diverged'] is True
    assert compute_metrics(t, np.where(t > 0, 999.0, 0.0), r, u)['diverged'] is False
    nothing = compute_metrics(t, np.full_like(t, np.nan), r, u)
    assert nothing['diverged'] is True and math.isnan(nothing['rms_error'])


# -- the tables' format ---------------------------------------------------------------------------
def test_a_metric_in_a_table_is_yes_no_a_dash_when_missing_or_four_significant_digits():
    from sea_adrc_ros.core.metrics import format_metric
    assert (format_metric(True), format_metric(False)) == ('yes', 'no')
    assert format_metric(None) == '-' and format_metric(math.nan) == '-'
    assert format_metric(math.inf) == '-' and format_metric(-math.inf) == '-'
    assert format_metric(0.123456) == '0.1235' and format_metric(3) == '3'
    assert format_metric(12345.0) == '1.234e+04'
