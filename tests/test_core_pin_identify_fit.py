"""
Core (no ROS): identify's helpers around the fit, pinned on hand-made inputs (no fit runs).

Written against the mutation run's survivors in ``core/identify.py`` (docs/testing.md):
``motor_velocity_sign`` (the friction regressor) against the known sign of a sine's slope,
against an independent Savitzky-Golay derivative (a quadratic ``numpy.polyfit`` over each
window, its 11 ms length and scipy's ``interp`` edges) and against central differences by
hand, with its zero velocity; ``segments_from_columns`` splitting hand-made columns at NaNs
and time gaps, its two-sample minimum and its messages; ``FitResult.as_dict`` (the ``--json``
fit report) and ``relative_errors`` of a FitResult built by hand.
"""
import json
import math

import numpy as np
import pytest
from sea_adrc_ros.core.errors import InputError
from sea_adrc_ros.core.identify import (FitResult, IdentificationData, motor_velocity_sign,
                                        segments_from_columns)
from sea_adrc_ros.core.params import SeaParameters


def _savgol_slope(x, window, dt):
    """Return the slope of a quadratic least-squares fit over each window (scipy's interp)."""
    half, n = window // 2, x.size
    k = np.arange(window) * dt
    slope = np.empty(n)
    for i in range(half, n - half):             # interior: the fit's slope at its centre
        slope[i] = np.polyval(np.polyder(np.polyfit(k, x[i - half:i + half + 1], 2)), k[half])
    for first, rows in ((0, range(half)), (n - window, range(n - half, n))):   # edges
        poly = np.polyder(np.polyfit(k, x[first:first + window], 2))
        for i in rows:
            slope[i] = np.polyval(poly, k[i - first])
    return slope


def _central_differences(x, dt):
    """Return np.gradient's slope by hand: central inside, one-sided at both ends."""
    slope = np.empty(x.size)
    slope[1:-1] = (x[2:] - x[:-2]) / (2.0 * dt)
    slope[0], slope[-1] = (x[1] - x[0]) / dt, (x[-1] - x[-2]) / dt
    return slope


def _noise(samples, seed=7):
    return np.random.default_rng(seed).standard_normal(samples)


# -- motor_velocity_sign --------------------------------------------------------------------
@pytest.mark.parametrize('smooth', [True, False])
def test_velocity_sign_of_a_sine_is_the_sign_of_its_cosine(smooth):
    # theta = sin(w t + phi): the slope's sign is that of cos(w t + phi). Inside, both
    # derivatives are cos(w t + phi) times a positive factor (antisymmetric weights on a
    # sine); at 3.7 Hz and phase 0.4 no sample is near a turn, nor are the ends
    dt = 1e-3
    t = np.arange(1000) * dt
    phase = 2.0 * math.pi * 3.7 * t + 0.4
    expected = np.sign(np.cos(phase))
    assert set(expected) == {-1.0, 1.0}
    assert np.array_equal(motor_velocity_sign(np.sin(phase), dt, smooth=smooth), expected)


def test_velocity_sign_of_a_standing_motor_by_differences_is_zero():
    # zero velocity gives 0 (no friction torque), not +1 or -1: np.gradient of a constant
    # is exactly 0, for a short record and for the prediction (smooth=False)
    for samples, smooth in ((3, True), (11, True), (200, False)):
        sign = motor_velocity_sign(np.full(samples, 0.25), 1e-3, smooth=smooth)
        assert np.array_equal(sign, np.zeros(samples))


@pytest.mark.parametrize('angle', [0.25, 10.0, -37.3, 1000.0])
def test_a_measured_motor_at_rest_has_no_friction_sign(angle):
    # The Savitzky-Golay derivative of a constant angle is rounding (1e-13 rad/s at 10 rad),
    # whose sign used to come out as a random mix of +1 and -1: an encoder at rest got the
    # full +-F_c friction torque. At rest it is 0, before, between and after motion, while a
    # slow real motion (1e-2 rad/s, the velocity resolution of a 1e-4 rad encoder over the
    # 11 ms window) keeps its sign.
    dt = 1e-3
    t = np.arange(300) * dt
    ramp = np.clip(t - 0.1, 0.0, 0.1) * 1e-2            # rest, 0.1 s at 1e-2 rad/s, rest
    sign = motor_velocity_sign(angle + ramp, dt)
    assert np.array_equal(sign[:90], np.zeros(90))       # the window is 11 samples
    assert np.array_equal(sign[115:195], np.ones(80))
    assert np.array_equal(sign[210:], np.zeros(90))
    assert np.array_equal(motor_velocity_sign(np.full(300, angle), dt), np.zeros(300))


def test_measured_angles_are_differentiated_by_an_11_ms_quadratic_savgol_filter():
    # at 1 kHz the window is 2 round(5) + 1 = 11 samples; on white noise every other window
    # length or polynomial order changes many signs
    dt = 1e-3
    x = _noise(60)
    expected = np.sign(_savgol_slope(x, 11, dt))
    assert np.array_equal(motor_velocity_sign(x, dt), expected)
    assert not np.array_equal(expected, np.sign(_savgol_slope(x, 9, dt)))
    assert not np.array_equal(expected, np.sign(_savgol_slope(x, 13, dt)))


def test_a_slow_sample_rate_keeps_a_five_sample_window():
    # at 100 Hz 0.005/dt rounds to 0 (half to even): the window is the floor of 5 samples
    dt = 0.01
    x = _noise(30, seed=3)
    assert np.array_equal(motor_velocity_sign(x, dt), np.sign(_savgol_slope(x, 5, dt)))
    assert not np.array_equal(np.sign(_savgol_slope(x, 5, dt)),
                              np.sign(_savgol_slope(x, 7, dt)))


def test_a_recording_no_longer_than_the_window_takes_central_differences():
    # 11 samples at 1 kHz: not longer than the 11-sample window, so np.gradient's slope
    dt = 1e-3
    x = _noise(11, seed=5)
    expected = np.sign(_central_differences(x, dt))
    assert np.array_equal(motor_velocity_sign(x, dt), expected)
    assert not np.array_equal(expected, np.sign(_savgol_slope(x, 11, dt)))


def test_a_short_recording_by_hand_with_a_standstill():
    # slopes (1, 0.5, 0, 1, 2)/dt: the flat middle (0) is no motion
    sign = motor_velocity_sign([0.0, 1.0, 1.0, 1.0, 3.0], 1e-3)
    assert np.array_equal(sign, [1.0, 1.0, 0.0, 1.0, 1.0])


def test_a_noise_free_prediction_takes_central_differences():
    # smooth=False (the model's prediction): np.gradient's slope even on a long record
    dt = 1e-3
    x = _noise(60, seed=11)
    expected = np.sign(_central_differences(x, dt))
    assert np.array_equal(motor_velocity_sign(x, dt, smooth=False), expected)
    assert not np.array_equal(expected, np.sign(_savgol_slope(x, 11, dt)))


# -- segments_from_columns ------------------------------------------------------------------
def test_columns_split_at_unanswered_samples_and_time_gaps():
    # 20 samples 1 ms apart; the step 3 -> 4 is 1.2 ms (20 % off: no gap), 7 -> 8 is 1.3 ms
    # (30 % off: a gap), torque 13 and theta_l 17 are NaN. With min_samples 3 the segments
    # are 0-7, 8-12 and 14-16; 18-19 is too short
    steps = np.full(19, 1e-3)
    steps[3], steps[7] = 1.2e-3, 1.3e-3
    t = np.concatenate([[0.0], np.cumsum(steps)])
    u = np.sin(np.arange(20.0))
    ym, yl = 0.1 * np.arange(20.0), -0.2 * np.arange(20.0)
    u[13], yl[17] = np.nan, np.nan
    segments = segments_from_columns(t, u, ym, yl, label='bag', min_samples=3)
    assert [s.samples for s in segments] == [8, 5, 3]
    for s, (a, b) in zip(segments, ((0, 8), (8, 13), (14, 17))):
        assert isinstance(s, IdentificationData) and s.label == 'bag'
        assert s.dt == pytest.approx(1e-3, rel=1e-9)            # the median step
        assert np.array_equal(s.torque, u[a:b]) and np.array_equal(s.theta_m, ym[a:b])
        assert np.array_equal(s.theta_l, yl[a:b])


def test_a_step_exactly_a_quarter_period_off_is_no_gap_and_a_last_step_gap_ends_a_segment():
    # period 1 s (the median; binary-exact times): a step of 1.25 s is exactly 25 % off, the
    # limit of "more than 25 %", so no gap; a gap in the very last step still ends the
    # segment before it (the last sample alone is too short and dropped)
    t = np.array([0.0, 1.0, 2.0, 3.25, 4.25, 5.25, 6.25, 7.25, 8.25, 20.0])
    u = np.sin(np.arange(10.0))
    ym, yl = 0.1 * np.arange(10.0), -0.2 * np.arange(10.0)
    segments = segments_from_columns(t, u, ym, yl, label='bag', min_samples=3)
    assert [s.samples for s in segments] == [9]
    assert np.array_equal(segments[0].torque, u[:9])


def test_no_long_enough_stretch_is_refused_with_its_length_in_seconds():
    # min_samples 4 at a 10 ms period: 0.04 s, named in the message (each stretch has 3)
    t = np.arange(7) * 0.01
    u = np.array([0.0, 1.0, 0.5, np.nan, 0.2, 0.1, 0.3])
    with pytest.raises(InputError) as error:
        segments_from_columns(t, u, np.zeros(7), np.zeros(7), label='run.mcap', min_samples=4)
    assert str(error.value) == ('run.mcap: too short to identify: no contiguous stretch of '
                                '4 answered samples (0.04 s)')


def test_two_samples_are_enough_when_min_samples_allows_and_the_label_defaults_to_empty():
    segments = segments_from_columns([0.0, 0.01], [0.0, 1.0], [0.0, 0.5], [0.0, 0.1],
                                     min_samples=2)
    assert len(segments) == 1
    s = segments[0]
    assert s.samples == 2 and s.dt == 0.01 and s.label == ''
    assert np.array_equal(s.torque, [0.0, 1.0])


def test_a_single_sample_is_refused_with_its_count():
    with pytest.raises(InputError) as error:
        segments_from_columns([0.0], [1.0], [0.0], [0.0], label='bag.mcap')
    assert str(error.value) == 'bag.mcap: 1 samples, too short to identify (at least 500)'


def test_sample_times_that_stand_still_are_refused():
    # a median step of 0 s is no sample period: refused here, not as a 0 s IdentificationData
    n = 600
    with pytest.raises(InputError) as error:
        segments_from_columns(np.zeros(n), np.sin(np.arange(n)), np.zeros(n), np.zeros(n),
                              label='bag.mcap')
    assert str(error.value) == 'bag.mcap: sample times do not increase'


def test_a_recording_without_commands_says_which_topic_may_be_missing():
    n = 600
    with pytest.raises(InputError) as error:
        segments_from_columns(np.arange(n) * 1e-3, np.full(n, np.nan), np.zeros(n),
                              np.zeros(n), label='bag.mcap')
    assert str(error.value) == ('bag.mcap: no torque commands answering the measurements '
                                '(no command topic?)')


# -- FitResult ------------------------------------------------------------------------------
# powers of two, so that the ratios below are exact
PARAMS = SeaParameters(I_M=0.5, I_L=2.0, C_M=0.25, C_L=0.125, K_L=1.0, k=4.0, N=2.0)
START = SeaParameters(I_M=1.0, I_L=1.0, C_M=0.5, C_L=0.5, K_L=2.0, k=8.0, N=2.0)


def _fit(**changes):
    data = IdentificationData(0.002, np.sin(np.arange(6.0)), np.zeros(6), np.zeros(6), 'a.mcap')
    values = {
        'params': PARAMS, 'free': ('I_M', 'k'),
        'standard_errors': {'I_M': 0.0625, 'I_L': 0.0, 'C_M': 0.0, 'C_L': 0.0, 'K_L': 0.0,
                            'k': 1.0, 'N': 0.0},
        'correlation': np.array([[1.0, -0.5], [-0.5, 1.0]]),
        'nrmse': [{'theta_m': 0.01, 'theta_l': 0.02}],
        'vaf': [{'theta_m': 99.99, 'theta_l': 99.96}],
        'noise_std': np.array([math.pi / 180.0, math.pi / 90.0]),
        'condition_number': 12.5, 'warnings': ['w1', 'w2'],
        'residual_spectrum': {'f': np.zeros(3), 'theta_m': np.zeros(3),
                              'theta_l': np.zeros(3)},
        'predictions': [np.zeros((6, 2))], 'initial_states': [np.zeros(4)],
        'offsets': [np.zeros(2)], 'band': (0.5, 40.0), 'resonance': 7.25, 'start': START,
        'cost': 0.375, 'evaluations': 42, 'datasets': [data], 'coulomb_friction': 0.03,
        'coulomb_friction_se': 0.004}
    values.update(changes)
    return FitResult(**values)


def test_as_dict_is_the_json_fit_report_with_its_keys_and_units():
    d = _fit().as_dict()
    noise_deg = d.pop('noise_std_deg')                      # rad -> deg: 1 and 2 degrees
    assert noise_deg == pytest.approx([1.0, 2.0], rel=1e-12)
    assert d == {
        'parameters': {'I_M': 0.5, 'I_L': 2.0, 'C_M': 0.25, 'C_L': 0.125, 'K_L': 1.0,
                       'k': 4.0, 'N': 2.0},
        'free': ['I_M', 'k'],
        'standard_errors': {'I_M': 0.0625, 'I_L': 0.0, 'C_M': 0.0, 'C_L': 0.0, 'K_L': 0.0,
                            'k': 1.0, 'N': 0.0},
        'relative_standard_errors': {'I_M': 0.125, 'k': 0.25},     # SE / estimate
        'start': {'I_M': 1.0, 'I_L': 1.0, 'C_M': 0.5, 'C_L': 0.5, 'K_L': 2.0, 'k': 8.0,
                  'N': 2.0},
        'nrmse': [{'theta_m': 0.01, 'theta_l': 0.02}],
        'vaf_percent': [{'theta_m': 99.99, 'theta_l': 99.96}],
        'condition_number': 12.5,
        'excitation_band_hz': [0.5, 40.0],
        'spring_resonance_hz': 7.25,
        'correlation': [[1.0, -0.5], [-0.5, 1.0]],
        'warnings': ['w1', 'w2'],
        'cost': 0.375, 'evaluations': 42,
        'recordings': [{'label': 'a.mcap', 'samples': 6, 'dt': 0.002}],
        'coulomb_friction': 0.03,
        'coulomb_friction_standard_error': 0.004,
    }
    assert json.loads(json.dumps(_fit().as_dict())) == _fit().as_dict()   # JSON-ready


def test_as_dict_without_friction_reports_none():
    d = _fit(coulomb_friction=None, coulomb_friction_se=None).as_dict()
    assert d['coulomb_friction'] is None and d['coulomb_friction_standard_error'] is None


def test_relative_errors_are_of_the_free_parameters_against_the_truth():
    # (0.5 - 0.4)/0.4 = 0.25 and (4 - 5)/5 = -0.2; the fixed ones are not reported
    truth = SeaParameters(I_M=0.4, I_L=2.0, C_M=0.25, C_L=0.125, K_L=1.0, k=5.0, N=2.0)
    errors = _fit().relative_errors(truth)
    assert set(errors) == {'I_M', 'k'}
    assert errors['I_M'] == pytest.approx(0.25, rel=1e-12)
    assert errors['k'] == pytest.approx(-0.2, rel=1e-12)


@pytest.mark.parametrize('dt', [0.0, -1e-3, math.nan, math.inf, '0.001'])
def test_a_sample_period_that_is_not_a_positive_number_is_refused_by_name(dt):
    # each of the three conditions on its own refuses (a negative period is a finite float,
    # zero is not > 0), and the message names the recording, or "data" without a label
    samples = np.zeros(3)
    with pytest.raises(InputError) as error:
        IdentificationData(dt, samples, samples, samples, 'run.mcap')
    assert str(error.value) == f'run.mcap: sample period must be > 0 s, got {dt!r}'
    with pytest.raises(InputError) as error:
        IdentificationData(dt, samples, samples, samples)
    assert str(error.value) == f'data: sample period must be > 0 s, got {dt!r}'


def test_identification_data_stores_flat_float_columns_and_a_float_period():
    # a (3, 1) column of integers becomes a flat float64 array; an integer period a float
    data = IdentificationData(1, [[1], [2], [3]], [0, 1, 2], np.array([[0], [0], [1]]), 'a')
    for column in (data.torque, data.theta_m, data.theta_l):
        assert column.shape == (3,) and column.dtype == np.float64
    assert type(data.dt) is float and data.dt == 1.0
    assert np.array_equal(data.torque, [1.0, 2.0, 3.0])


@pytest.mark.parametrize('label, who', [('run.mcap', 'run.mcap'), ('', 'data')])
def test_identification_data_names_a_length_mismatch_and_a_non_finite_column(label, who):
    ok, short = np.zeros(3), np.zeros(2)
    with pytest.raises(InputError) as error:
        IdentificationData(1e-3, ok, short, ok, label)
    assert str(error.value) == f'{who}: torque and angles differ in length'
    for name in ('torque', 'theta_m', 'theta_l'):
        columns = {'torque': ok, 'theta_m': ok, 'theta_l': ok, name: np.array([0.0, np.nan, 0.0])}
        with pytest.raises(InputError) as error:
            IdentificationData(1e-3, columns['torque'], columns['theta_m'], columns['theta_l'],
                               label)
        assert str(error.value) == f'{who}: {name} holds non-finite values'
