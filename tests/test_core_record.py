"""Core (no ROS): the one run record, its derived quantities, window rule and CSV."""
import csv
import math

import numpy as np
import pytest
from sea_adrc_ros.core.params import SeaParameters
from sea_adrc_ros.core.record import (COLUMN_NAMES, controlled_output, CSV_HEADER,
                                      load_torque_estimate, metric_window, RunRecord,
                                      write_csv)


def _columns(n=5):
    t = np.arange(n) * 0.1
    return {'t': t, 'theta_m': 20.0 * (t + 0.5), 'theta_l': t, 'tau_m': np.ones(n),
            'setpoint': np.where(t >= 0.2, 1.0, 0.0), 'tau_spring': 0.48 * 0.5 * np.ones(n),
            'theta_m_meas': 20.0 * (t + 0.25), 'theta_l_meas': t + 0.01}


def test_missing_columns_are_nan_and_every_name_is_present():
    record = RunRecord('x', 'force', _columns())
    assert set(COLUMN_NAMES) <= set(record.columns)
    assert np.all(np.isnan(record.columns['f2_true']))
    assert record.steps == 5 and record.estimates.shape == (5, 0)


def test_controlled_output_per_mode_and_without_truth():
    c = _columns()
    p = SeaParameters(k=2.0, N=10.0)
    np.testing.assert_allclose(controlled_output('force', c, True), c['tau_spring'])
    # hardware: k (theta_m/N - theta_l) of the measured angles with the controller's model
    expected = 2.0 * (c['theta_m_meas'] / 10.0 - c['theta_l_meas'])
    np.testing.assert_allclose(controlled_output('force', c, False, p), expected)
    np.testing.assert_allclose(controlled_output('position', c, True), c['theta_l'])
    np.testing.assert_allclose(controlled_output('position', c, False), c['theta_l_meas'])


def test_load_torque_estimate_uses_the_controllers_own_model():
    est = np.array([[1.0, 2.0], [3.0, 4.0]])
    mismatch = SeaParameters(I_L=2.25)                  # 100x Table 1
    np.testing.assert_allclose(load_torque_estimate(('f1', 'f2'), est, mismatch),
                               [4.5, 9.0])
    # the controller's own tau_load_hat wins when it published one
    np.testing.assert_allclose(load_torque_estimate(('f2', 'tau_load_hat'), est, mismatch),
                               [2.0, 4.0])
    assert np.all(np.isnan(load_torque_estimate(('f',), est, mismatch)))


def test_metric_window_ends_at_the_first_event_after_the_setpoint_step():
    t = np.arange(100) * 0.1
    r = np.where(t >= 1.0, 1.0, 0.0)
    assert metric_window(t, r, ()) == (1.0, None)
    assert metric_window(t, r, (0.0, 5.0, 7.0)) == (1.0, 5.0)    # a sine from t = 0 is not one
    assert metric_window(t, np.zeros(100), (5.0,)) == (None, None)


def test_record_metrics_follow_the_window_and_skip_samples_without_a_torque():
    t = np.arange(1000) * 0.01
    r = np.where(t >= 1.0, 1.0, 0.0)
    y = np.where(t >= 1.0, 1.0, 0.0)
    y[(t >= 6.0) & (t < 6.5)] = 1.5                       # after the load event at 5 s
    tau = np.ones_like(t)
    tau[::10] = np.nan                                    # lost commands
    record = RunRecord('x', 'position', {'t': t, 'theta_l': y, 'setpoint': r, 'tau_m': tau},
                       events=(5.0,))
    m = record.compute_metrics()
    assert m['overshoot_pct'] == pytest.approx(0.0)      # the window ends at 5 s
    assert m['disturbance_peak_error'] == pytest.approx(0.5)
    assert m['effort_rms'] == pytest.approx(1.0)
    no_window = RunRecord('x', 'position', {'t': t, 'theta_l': y, 'setpoint': r,
                                            'tau_m': tau}).compute_metrics()
    assert no_window['overshoot_pct'] == pytest.approx(50.0)


def test_csv_has_the_one_header_and_reads_back_exactly(tmp_path):
    c = _columns()
    a = RunRecord('ladrc', 'force', dict(c), estimate_names=('f2',),
                  estimates=np.full((5, 1), 0.1), model=SeaParameters())
    b = RunRecord('dob', 'force', dict(c))
    path = tmp_path / 'runs.csv'
    write_csv(path, [a, b])
    with open(path) as stream:
        rows = list(csv.reader(stream))
    assert tuple(rows[0]) == CSV_HEADER
    assert rows[0][0] == 'controller' and rows[0][-1] == 'tau_load_estimate'
    assert [r[0] for r in rows[1:]] == ['ladrc'] * 5 + ['dob'] * 5
    assert float(rows[1][CSV_HEADER.index('theta_m')]) == c['theta_m'][0]
    assert float(rows[1][-1]) == pytest.approx(0.0225 * 0.1)
    assert math.isnan(float(rows[6][-1]))
