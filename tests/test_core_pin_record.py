"""
Core (no ROS): the run record's edge cases, by hand values.

Written against the mutation run's survivors in ``core/record.py`` (docs/testing.md): empty
and one-row estimates, a missing estimate, the metric window's strict ``after``, runs with
lost or no commands, and the CSV's exact bytes.
"""
import math

import numpy as np
import pytest
from sea_adrc_ros.core.params import SeaParameters
from sea_adrc_ros.core.record import (COLUMN_NAMES, empty_columns, load_torque_estimate,
                                      metric_window, RunRecord, write_csv)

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
