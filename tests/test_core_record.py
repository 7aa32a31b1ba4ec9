"""Core (no ROS): the one run record, its derived quantities, window rule and CSV."""
import csv
import math

import numpy as np
import pytest
from sea_adrc_ros.core.params import SeaParameters
from sea_adrc_ros.core.record import (COLUMN_NAMES, controlled_output, CSV_HEADER, empty_columns,
                                      load_torque_estimate, metric_window, RunRecord, write_csv)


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


# -- edge cases by hand values: empty, one row, no estimate, lost commands, bytes -----------------
I_L = 0.0225
"""Table 1's load inertia [kg m^2]."""


def test_empty_columns_are_every_column_as_nans():
    columns = empty_columns(3)
    assert tuple(columns) == COLUMN_NAMES
    for name in COLUMN_NAMES:
        assert columns[name].shape == (3,) and columns[name].dtype == float
        assert np.all(np.isnan(columns[name]))
    assert all(c.shape == (0,) for c in empty_columns(0).values())


def test_load_torque_estimate_of_no_samples_is_empty():
    for nothing in (None, [], np.zeros((0, 2))):
        result = load_torque_estimate(('f1', 'f2'), nothing, SeaParameters())
        assert isinstance(result, np.ndarray) and result.shape == (0,)
        assert result.dtype == float                   # a float series, even when empty


def test_load_torque_estimate_of_one_and_of_integer_samples():
    one = load_torque_estimate(('f2',), [[2.0]], SeaParameters())
    np.testing.assert_allclose(one, [2.0 * I_L])
    # integer estimates are converted to floats, not truncated
    halves = load_torque_estimate(('tau_load_hat',), np.array([[1], [3]]), None)
    assert halves.dtype == float
    np.testing.assert_array_equal(halves, [1.0, 3.0])
    halves[0] = 7.0                                   # a copy, not a view of the estimates
    source = np.array([[0.5, 1.5]])
    load_torque_estimate(('tau_load_hat', 'f2'), source, None)[0] = 9.0
    assert source[0, 0] == 0.5


def test_load_torque_estimate_is_one_nan_per_sample_when_unknown():
    three_samples = np.ones((3, 1))
    unknown = load_torque_estimate(('f1',), three_samples, SeaParameters())
    assert unknown.shape == (3,) and np.all(np.isnan(unknown))
    # f2 without a model: no I_L to scale it with
    no_model = load_torque_estimate(('f2',), three_samples, None)
    assert no_model.shape == (3,) and np.all(np.isnan(no_model))


def test_metric_window_takes_events_strictly_after_the_step_and_skips_nan_samples():
    t = np.arange(20) * 0.5                              # 0 ... 9.5 s
    r = np.where(t >= 2.0, 1.0, 0.0)
    assert metric_window(t, r, (2.0,)) == (2.0, None)   # an event at the step is not after it
    assert metric_window(t, r, (6.0, 2.0, 4.0)) == (2.0, 4.0)
    # NaN setpoints (a lost setpoint message) and NaN times are left out, not a jump
    gaps = r.copy()
    gaps[[1, 10]] = np.nan
    assert metric_window(t, gaps, ()) == (2.0, None)
    stamps = t.copy()
    stamps[4] = np.nan                                   # the sample at the step has no time
    assert metric_window(stamps, r, ()) == (2.5, None)
    # integer inputs are times and values like any other
    assert metric_window([0, 1, 2, 3], [0, 0, 5, 5], [3]) == (2.0, 3)


def test_a_missing_estimate_is_a_float_nan_series():
    record = RunRecord('x', 'force', {'t': np.arange(4.0)}, estimate_names=('f',),
                       estimates=np.ones((4, 1)))
    missing = record.estimate('f2')
    assert missing.shape == (4,) and missing.dtype == float and np.all(np.isnan(missing))
    np.testing.assert_array_equal(record.estimate('f'), np.ones(4))
    unrecorded = RunRecord('x', 'force', {'t': np.arange(4.0)}, estimate_names=('f1', 'f2'))
    assert unrecorded.estimates.shape == (4, 2) and unrecorded.estimates.dtype == float
    assert np.all(np.isnan(unrecorded.estimate('f2')))
    assert np.all(np.isnan(unrecorded.load_torque_estimate))
    assert np.all(np.isnan(RunRecord('x', 'force', {'t': np.arange(4.0)}).load_torque_estimate))


def _position_run(tau):
    t = np.arange(100) * 0.01
    r = np.where(t >= 0.2, 1.0, 0.0)
    y = np.where(t >= 0.3, 1.0, 0.0)                      # follows 0.1 s late, exactly
    return RunRecord('x', 'position', {'t': t, 'theta_l': y, 'setpoint': r, 'tau_m': tau})


def test_lost_commands_are_left_out_of_the_metrics_not_a_divergence():
    tau = np.full(100, 2.0)
    tau[::4] = np.nan
    m = _position_run(tau).compute_metrics()
    assert m['diverged'] is False
    assert m['effort_rms'] == 2.0 and m['peak_torque'] == 2.0
    assert m['steady_state_error'] == 0.0
    # 10 of the 100 samples have an error of 1 (t = 0.20 ... 0.29); 3 of them lost commands
    assert m['rms_error'] == pytest.approx(math.sqrt(7 / 75))


@pytest.mark.filterwarnings('ignore::RuntimeWarning')      # numpy: the torque is all NaN
def test_a_run_without_any_command_reports_a_divergence_over_all_samples():
    m = _position_run(np.full(100, np.nan)).compute_metrics()
    assert m['diverged'] is True
    assert m['rms_error'] == pytest.approx(math.sqrt(10 / 100))
    assert m['peak_error'] == 1.0
    assert math.isnan(m['effort_rms']) and math.isnan(m['steady_state_error'])


def test_the_csv_bytes(tmp_path):
    columns = {name: np.array([0.5]) for name in COLUMN_NAMES}
    columns['t'] = np.array([0.1])
    record = RunRecord('ladrc', 'force', columns, estimate_names=('tau_load_hat',),
                       estimates=np.array([[0.25]]))
    path = tmp_path / 'run.csv'
    write_csv(path, [record])
    header = 'controller,' + ','.join(COLUMN_NAMES) + ',tau_load_estimate'
    row = 'ladrc,0.1,' + ','.join(['0.5'] * (len(COLUMN_NAMES) - 1)) + ',0.25'
    assert path.read_bytes() == f'{header}\r\n{row}\r\n'.encode()
