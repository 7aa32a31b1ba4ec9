"""Core (no ROS): time profiles against hand-computed values, and their spec parser."""
import math
import re
import warnings

import numpy as np
import pytest
from sea_adrc_ros.core.profiles import (Chirp, Constant, Multisine, multisine_harmonics, Piecewise,
                                        Prbs, prbs_sequence, PRBS_TAPS, profile_from_spec, Sine,
                                        Step, Sum)


def test_constant_is_its_level_everywhere_and_has_no_events():
    c = Constant(2.5)
    assert c.value(-3.0) == 2.5 and c(1e6) == 2.5 and c.constant_part(7.0) == 2.5
    assert c.breakpoints() == [] and c.sines() == []
    samples = c.sample([0, 1, 2])
    assert isinstance(samples, np.ndarray) and samples.tolist() == [2.5, 2.5, 2.5]
    assert Step(1.0, 0.0, 2.0).sample([0, 0.5, 1, 3]).tolist() == [0.0, 0.0, 2.0, 2.0]
    assert Constant().value(0.0) == 0.0


def test_step_is_right_continuous_at_its_time():
    s = Step(time=0.25, initial=-1.0, final=3.0)
    assert s(0.2499) == -1.0 and s(0.25) == 3.0 and s(9.0) == 3.0
    assert s.breakpoints() == [0.25] and s.sines() == []
    assert s.constant_part(0.3) == 3.0
    assert Step().value(-1e-9) == 0.0 and Step().value(0.0) == 1.0   # defaults 0 -> 1 at 0


@pytest.mark.parametrize('field', ['time', 'initial', 'final'])
def test_step_rejects_a_non_finite_field_by_name(field):
    with pytest.raises(ValueError, match=f'profile field {field} must be finite'):
        Step(**{field: math.inf})


def test_sine_hand_values_before_at_and_after_its_start():
    s = Sine(amplitude=2.0, frequency=3.0, phase=0.5, offset=0.25, start=1.0)
    assert s(0.999) == 0.25                                       # offset before start
    assert s(1.0) == pytest.approx(0.25 + 2.0 * math.sin(0.5))    # phase at start
    assert s(1.2) == pytest.approx(0.25 + 2.0 * math.sin(3.0 * 0.2 + 0.5))
    assert s.constant_part(1.2) == 0.25 and s.sines() == [s]
    assert s.breakpoints() == [1.0]
    assert Sine(start=0.5).breakpoints() == [0.5]
    assert Sine(start=0.0).breakpoints() == []                    # no jump inside the run
    assert Sine().value(math.pi / 2) == pytest.approx(1.0)        # defaults: sin(t)


def test_sine_frequency_must_not_be_negative_but_may_be_zero_or_small():
    assert Sine(amplitude=1.0, frequency=0.0, phase=0.3).value(5.0) == pytest.approx(
        math.sin(0.3))
    assert Sine(frequency=0.5).value(1.0) == pytest.approx(math.sin(0.5))
    with pytest.raises(ValueError, match=r'sine frequency must be >= 0 rad/s, got -1.0'):
        Sine(frequency=-1.0)


@pytest.mark.parametrize('field', ['amplitude', 'frequency', 'phase', 'offset', 'start'])
def test_sine_rejects_a_non_finite_field_by_name(field):
    with pytest.raises(ValueError, match=f'profile field {field} must be finite'):
        Sine(**{field: math.nan})


def test_constant_rejects_a_non_finite_level():
    with pytest.raises(ValueError, match='profile field value must be finite, got inf'):
        Constant(math.inf)


def test_piecewise_hold_is_a_staircase_with_right_continuous_steps():
    p = Piecewise(((1.0, 10.0), (2.0, 20.0), (4.0, 40.0)))
    assert p.interpolation == 'hold'
    assert p(0.0) == 10.0                     # before the first time: the first value
    assert p(1.0) == 10.0 and p(1.999) == 10.0
    assert p(2.0) == 20.0 and p(3.9) == 20.0  # exactly at a time: the new value
    assert p(4.0) == 40.0 and p(100.0) == 40.0
    assert p.breakpoints() == [1.0, 2.0, 4.0]
    assert p.points == ((1.0, 10.0), (2.0, 20.0), (4.0, 40.0))
    assert all(isinstance(v, float) for point in Piecewise(((0, 1),)).points for v in point)


def test_piecewise_linear_interpolates_between_neighbours():
    p = Piecewise(((1.0, 10.0), (2.0, 20.0), (4.0, 0.0)), 'linear')
    assert p(0.5) == 10.0                        # before: first value
    assert p(1.5) == pytest.approx(15.0)
    assert p(1.25) == pytest.approx(12.5)
    assert p(3.0) == pytest.approx(10.0)         # (20 + 0)/2 on the second segment
    assert p(3.5) == pytest.approx(5.0)
    assert p(2.0) == pytest.approx(20.0)
    assert p(4.0) == 0.0 and p(50.0) == 0.0      # after the last time: the last value
    assert p.breakpoints() == []                 # continuous: no event for the plant


def test_piecewise_rejects_bad_points_and_interpolation():
    with pytest.raises(ValueError,
                       match=r'^piecewise profile needs at least one \(time, value\) point$'):
        Piecewise(())
    with pytest.raises(ValueError, match='piecewise times must increase strictly'):
        Piecewise(((0.0, 1.0), (0.0, 2.0)))      # equal times are not increasing
    with pytest.raises(ValueError, match="interpolation must be 'hold' or 'linear', got 'cubic'"):
        Piecewise(((0.0, 1.0),), 'cubic')
    with pytest.raises(ValueError, match='profile field time must be finite'):
        Piecewise(((math.nan, 1.0),))
    with pytest.raises(ValueError, match='profile field value must be finite'):
        Piecewise(((0.0, math.inf),))


def test_sum_adds_values_and_merges_events_and_sines():
    sine = Sine(amplitude=1.0, frequency=2.0, offset=0.5, start=0.5)
    total = Sum((Step(1.0, 0.0, 2.0), sine, Step(0.5, 1.0, 0.0), Constant(0.25)))
    t = 1.5
    expected = 2.0 + (0.5 + math.sin(2.0 * 1.0)) + 0.0 + 0.25
    assert total(t) == pytest.approx(expected)
    assert total.breakpoints() == [0.5, 1.0]         # sorted, the shared 0.5 once
    assert total.constant_part(t) == pytest.approx(2.0 + 0.5 + 0.0 + 0.25)
    assert total.constant_part(0.7) == pytest.approx(0.0 + 0.5 + 0.0 + 0.25)
    assert total.sines() == [sine]
    assert Sum().value(3.0) == 0 and Sum().breakpoints() == [] and Sum().sines() == []


def test_spec_none_number_and_defaults_of_each_type():
    assert profile_from_spec(None) == Constant(0.0)
    assert profile_from_spec(3) == Constant(3.0)
    assert profile_from_spec(-1.5) == Constant(-1.5)
    assert profile_from_spec({'type': 'constant'}) == Constant(0.0)
    assert profile_from_spec({'type': 'constant', 'value': 4.0}) == Constant(4.0)
    assert profile_from_spec({'type': 'step'}) == Step(0.0, 0.0, 1.0)
    assert profile_from_spec({'type': 'step', 'time': 2, 'initial': 1, 'final': 5}) == \
        Step(2.0, 1.0, 5.0)
    assert profile_from_spec({'type': 'sine'}) == Sine(1.0, 1.0, 0.0, 0.0, 0.0)
    assert profile_from_spec({'type': 'sine', 'amplitude': 2, 'frequency': 3, 'phase': 0.1,
                              'offset': 0.2, 'start': 0.3}) == Sine(2.0, 3.0, 0.1, 0.2, 0.3)
    with pytest.raises(ValueError, match='needs at least one'):
        profile_from_spec({'type': 'piecewise'})                 # no default points
    assert profile_from_spec({'type': 'piecewise', 'points': [[1, 2]]}) == \
        Piecewise(((1.0, 2.0),), 'hold')
    assert profile_from_spec({'type': 'piecewise', 'points': [[0, 1], [1, 3]],
                              'interpolation': 'linear'}).value(0.5) == pytest.approx(2.0)


def test_spec_list_is_a_sum_and_nested_lists_nest():
    spec = [1.0, {'type': 'step', 'time': 1.0, 'final': 2.0}, [0.5, 0.25]]
    p = profile_from_spec(spec)
    assert isinstance(p, Sum) and len(p.terms) == 3 and isinstance(p.terms[2], Sum)
    assert p(0.0) == pytest.approx(1.75) and p(1.0) == pytest.approx(3.75)
    assert profile_from_spec(({'type': 'constant', 'value': 1.0},)).value(0.0) == 1.0


def test_spec_errors_name_what_is_wrong():
    with pytest.raises(ValueError, match=r"profile type must be one of \['constant', "
                                         r"'piecewise', 'sine', 'step'\], got 'square'"):
        profile_from_spec({'type': 'square'})
    with pytest.raises(ValueError, match='profile type must be one of'):
        profile_from_spec({'time': 1.0})
    with pytest.raises(ValueError, match=r"unknown field\(s\) \['tme'\] for a step profile; "
                                         r"known: \['final', 'initial', 'time'\]"):
        profile_from_spec({'type': 'step', 'tme': 1})
    for kind, field in (('constant', 'level'), ('sine', 'freq'), ('piecewise', 'values')):
        with pytest.raises(ValueError, match=f"unknown field.*'{field}'.*{kind} profile"):
            profile_from_spec({'type': kind, field: 1})
    for bad in (True, 'step', object()):
        with pytest.raises(ValueError, match='cannot build a profile from'):
            profile_from_spec(bad)


# -- PRBS, chirp, multisine and sums by closed forms and independent code -------------------------
# The expected values come from closed forms or a few lines of independent code, never from the
# profile under test: maximal-length sequences by their linear recurrence, a PRBS's switching
# times from those bits, a chirp's phase and frequency by their integrals, a multisine by direct
# summation. Inputs typed other than float64 or shaped other than a vector are taken as their
# float64 values, shapes kept.
# the first maximal-length sequences written out (Fibonacci LFSR, register all ones, output the
# last stage): a(n + order) = XOR over the taps of a(n + order - tap), a(0..order-1) = 1
HAND_BITS = {2: '110', 3: '1110010', 4: '111100010011010'}


def _signs(text):
    return np.array([1.0 if c == '1' else -1.0 for c in text])


def _recurrence(order):
    """Return one period of the sequence by its linear recurrence (independent of the LFSR)."""
    taps = PRBS_TAPS[order]
    a = [1] * order
    for n in range(2 ** order - 1 - order):
        bit = 0
        for tap in taps:
            bit ^= a[n + order - tap]
        a.append(bit)
    return 2.0 * np.array(a, dtype=float) - 1.0


# -- prbs_sequence --------------------------------------------------------------------------
@pytest.mark.parametrize('order', sorted(HAND_BITS))
def test_prbs_sequence_of_low_orders_is_the_hand_written_sequence(order):
    # the phase matters (not only the maximal length): the output is the register's last stage
    assert np.array_equal(prbs_sequence(order), _signs(HAND_BITS[order]))


@pytest.mark.parametrize('order', [5, 8, 12])
def test_prbs_sequence_follows_its_linear_recurrence(order):
    bits = prbs_sequence(order)
    assert bits.dtype == np.float64
    assert np.array_equal(bits, _recurrence(order))


@pytest.mark.parametrize('order', [1, 21, 2.5, True])
def test_prbs_sequence_rejects_an_order_outside_2_to_20_naming_the_field(order):
    # 21 has no taps: the range check must catch it (a ValueError, not a KeyError)
    with pytest.raises(ValueError, match=r'profile field order must be an integer in \[2, 20\]'):
        prbs_sequence(order)


# -- Prbs -----------------------------------------------------------------------------------
def test_prbs_validation_errors_name_the_bad_field():
    with pytest.raises(ValueError, match='profile field amplitude must be finite, got nan'):
        Prbs(amplitude=math.nan)
    with pytest.raises(ValueError, match=r'profile field order must be an integer in \[2, 20\], '
                                         r'got 1'):
        Prbs(order=1)
    with pytest.raises(ValueError, match='prbs clock_period must be > 0 s, got 0.0'):
        Prbs(clock_period=0.0)
    with pytest.raises(ValueError, match='profile field duration must be finite, got inf'):
        Prbs(duration=math.inf)
    with pytest.raises(ValueError, match='prbs duration must be > 0 s, got 0.0'):
        Prbs(duration=0.0)
    with pytest.raises(ValueError, match='prbs duration must be > 0 s, got -1.0'):
        Prbs(duration=-1)


def test_prbs_of_order_two_with_a_given_duration():
    # order 2 (the lowest) is valid: 1, 1, -1 repeated; an explicit duration is kept as a float
    p = Prbs(amplitude=0.5, clock_period=0.1, order=2, offset=0.25, duration=0.5)
    assert p.duration == 0.5 and type(p.duration) is float
    t = np.array([0.05, 0.15, 0.25, 0.35, 0.45, 0.55])
    assert np.allclose(p.sample(t), [0.75, 0.75, -0.25, 0.75, 0.75, 0.25], rtol=0, atol=1e-15)


def test_prbs_order_given_as_a_float_is_stored_as_an_int():
    p = Prbs(order=4.0, clock_period=0.5)
    assert p.order == 4 and type(p.order) is int
    assert p.duration == pytest.approx(15 * 0.5)                 # the default: one period


def test_prbs_breakpoints_are_the_start_its_switches_and_its_end():
    # bits 1110010 at 0.1 s: switches after bits 3, 5 and 6; the run ends at 0.7 s
    assert Prbs(clock_period=0.1, order=3).breakpoints() == pytest.approx(
        [0.0, 0.3, 0.5, 0.6, 0.7], rel=1e-12)
    # cut at 0.3 s: the switch at 3 * 0.1 = 0.30000000000000004 s is the end, not a 2nd point
    assert Prbs(clock_period=0.1, order=3, duration=0.3).breakpoints() == [0.0, 0.3]


def test_prbs_sample_outside_its_run_is_the_offset_without_any_warning():
    p = Prbs(amplitude=2.0, clock_period=0.1, order=3, start=1.0, offset=-0.5)
    t = np.array([0.0, 0.99, 1.05, 1.65, 1.7 + 1e-9, 5.0])
    with warnings.catch_warnings():
        warnings.simplefilter('error')              # e.g. no invalid cast of a masked time
        x = p.sample(t)
    assert x.tolist() == [-0.5, -0.5, 1.5, -2.5, -0.5, -0.5]


def test_prbs_sample_takes_float32_times_as_their_float64_values():
    # float32(100.65) = 100.6500015 s is 1.5e-6 s past the switch from bit 5 (+1) to bit 6 (-1)
    # of a run started at 100.05 s: the bit after it (a float32 subtraction of the start
    # would round to 0.5999985 s, before the switch)
    p = Prbs(amplitude=1.0, clock_period=0.1, order=3, start=100.05)
    t32 = np.array([100.1, 100.3, 100.55, 100.65, 100.74], dtype=np.float32)
    tau = t32.astype(np.float64) - 100.05
    expected = _signs(HAND_BITS[3])[np.floor(tau / 0.1 + 1e-9).astype(int)]
    assert expected.tolist() == [1.0, 1.0, 1.0, -1.0, -1.0]
    assert np.array_equal(p.sample(t32), expected)


# -- Chirp ----------------------------------------------------------------------------------
def test_chirp_validation_errors_name_the_bad_field():
    with pytest.raises(ValueError, match='profile field f0 must be finite, got nan'):
        Chirp(f0=math.nan)
    with pytest.raises(ValueError, match=r'profile field method must be one of '
                                         r"\['linear', 'logarithmic'\], got 'cubic'"):
        Chirp(method='cubic')
    with pytest.raises(ValueError, match='chirp duration must be > 0 s, got 0.0'):
        Chirp(duration=0.0)
    with pytest.raises(ValueError, match='chirp f0 must be >= 0 Hz, got -1.0'):
        Chirp(f0=-1.0)
    with pytest.raises(ValueError, match=r'chirp f1 must be > 0 \(logarithmic\) Hz, got 0.0'):
        Chirp(f0=1.0, f1=0.0, method='logarithmic')


def test_linear_chirp_may_start_at_zero_hertz_and_last_under_a_second():
    # f = 0.5 tau / 0.5 Hz: phase 2 pi (0.5 tau^2), 0.25 pi at the end
    c = Chirp(amplitude=1.0, f0=0.0, f1=0.5, duration=0.5)
    assert c.frequency_at(np.array([0.0, 0.25, 0.5])) == pytest.approx([0.0, 0.25, 0.5])
    assert c.phase(0.5) == pytest.approx(0.25 * math.pi, rel=1e-14)


def test_log_chirp_phase_and_frequency_by_closed_form():
    # f0 = 2, f1 = 8 Hz over 4 s: f = 2 * 4^(tau/4) = 2 * 2^(tau/2), phase = 2 pi int f
    # = 2 pi * 2 * 4 / ln 4 * (4^(tau/4) - 1) = (8 pi / ln 2) (2^(tau/2) - 1)
    c = Chirp(f0=2.0, f1=8.0, duration=4.0, method='logarithmic')
    tau = np.array([0.0, 1.0, 2.0, 4.0])
    assert c.frequency_at(tau) == pytest.approx([2.0, 2.0 * math.sqrt(2.0), 4.0, 8.0],
                                                rel=1e-14)
    assert c.phase(tau) == pytest.approx(
        8.0 * math.pi / math.log(2.0) * (2.0 ** (tau / 2.0) - 1.0), rel=1e-14, abs=1e-14)


def test_log_chirp_of_one_frequency_is_a_sine():
    c = Chirp(amplitude=0.5, f0=3.0, f1=3.0, duration=1.0, method='logarithmic')
    tau = np.array([0.0, 0.1, 0.5, 0.9])
    assert c.phase(tau) == pytest.approx(6.0 * math.pi * tau, rel=1e-14, abs=1e-14)
    assert c.sample(tau) == pytest.approx(0.5 * np.sin(6.0 * math.pi * tau), abs=1e-14)


@pytest.mark.parametrize('method', ['linear', 'logarithmic'])
def test_chirp_phase_and_frequency_of_float32_times_are_double_precision(method):
    tau32 = np.array([0.1, 1.3, 3.7], dtype=np.float32)
    tau = tau32.astype(np.float64)
    c = Chirp(f0=1.0, f1=41.0, duration=4.0, method=method)
    if method == 'linear':
        f = 1.0 + 10.0 * tau
        phase = 2.0 * math.pi * (tau + 5.0 * tau ** 2)
    else:
        f = 41.0 ** (tau / 4.0)
        phase = 2.0 * math.pi * 4.0 / math.log(41.0) * (41.0 ** (tau / 4.0) - 1.0)
    assert c.frequency_at(tau32).dtype == c.phase(tau32).dtype == np.float64
    np.testing.assert_allclose(c.frequency_at(tau32), f, rtol=1e-13)
    np.testing.assert_allclose(c.phase(tau32), phase, rtol=1e-13)


def test_chirp_sample_of_float32_times_subtracts_the_start_in_double_precision():
    c = Chirp(amplitude=1.0, f0=1.0, f1=41.0, duration=4.0, start=0.1)
    t32 = np.array([0.35, 0.9, 1.7, 3.3], dtype=np.float32)
    tau = t32.astype(np.float64) - 0.1
    expected = np.sin(2.0 * math.pi * (tau + 5.0 * tau ** 2))
    np.testing.assert_allclose(c.sample(t32), expected, rtol=0, atol=1e-12)


def test_log_chirp_sampled_far_from_its_sweep_raises_no_floating_point_error():
    # a 1 s sweep 0.1 -> 100 Hz at 300 s in a 600 s record: the phase is evaluated on the sweep
    # only (1000^(tau) for tau = -300 or +299 would underflow or overflow)
    c = Chirp(amplitude=1.0, f0=0.1, f1=100.0, duration=1.0, method='logarithmic',
              start=300.0, offset=0.2)
    with np.errstate(all='raise'):
        x = c.sample(np.array([0.0, 100.0, 299.0, 301.0, 450.0, 600.0]))
    assert x.tolist() == [0.2] * 6


# -- Multisine ------------------------------------------------------------------------------
# lines at 1, 2, 3, 4 Hz (period 1 s); Schroeder's phases -2 pi sum_{l<i} (h_i - h_l) / 4
# = 0, -pi/2, -3 pi/2, -3 pi, i.e. (mod 2 pi) 0, 3 pi/2, pi/2, pi
H = np.array([1.0, 2.0, 3.0, 4.0])


PHI = np.array([0.0, 1.5, 0.5, 1.0]) * math.pi


def _multisine(start):
    return Multisine(amplitude=0.7, f_min=1.0, f_max=4.0, lines=4, period=1.0,
                     spacing='linear', start=start, offset=0.3)


def _direct(t, start):
    """Return the multisine by direct summation, its peak scaled to 0.7 on a dense grid."""
    grid = np.arange(4096) / 4096.0
    unit_peak = np.max(np.abs(np.sin(2.0 * math.pi * np.outer(grid, H) + PHI).sum(axis=1)))
    tau = np.asarray(t, dtype=np.float64) - start
    waves = np.sin(2.0 * math.pi * tau[..., None] * H + PHI).sum(axis=-1)
    return 0.3 + np.where(tau >= 0, 0.7 / unit_peak * waves, 0.0)


def test_multisine_phases_and_sample_by_direct_summation():
    m = _multisine(start=0.25)
    assert m.phases == pytest.approx(PHI, abs=1e-12)
    t = np.array([[0.0, 0.1, 0.25, 0.4], [0.77, 1.0, 1.3, 2.9]])     # two before the start
    x = m.sample(t)
    assert x.shape == (2, 4)
    assert x[0, :2].tolist() == [0.3, 0.3]                            # the offset, exactly
    np.testing.assert_allclose(x, _direct(t, 0.25), rtol=0, atol=1e-12)


def test_multisine_sample_of_float32_times_subtracts_the_start_in_double_precision():
    m = _multisine(start=0.1)
    t32 = np.array([0.35, 0.9, 1.7, 3.3], dtype=np.float32)
    np.testing.assert_allclose(m.sample(t32), _direct(t32, 0.1), rtol=0, atol=1e-12)


def test_multisine_breakpoints_are_its_start_only_after_zero():
    assert _multisine(start=0.0).breakpoints() == []
    assert _multisine(start=-1.0).breakpoints() == []
    assert _multisine(start=0.5).breakpoints() == [0.5]


# -- Sum ------------------------------------------------------------------------------------
def test_sum_sample_adds_its_terms():
    s = Sum((Step(time=0.5, initial=1.0, final=3.0), Sine(2.0, 3.0, 0.1, 0.5, 0.0)))
    t = [0.0, 0.25, 0.5, 2]                                          # a list, an int
    x = s.sample(t)
    tt = np.array(t, dtype=float)
    expected = np.where(tt >= 0.5, 3.0, 1.0) + 0.5 + 2.0 * np.sin(3.0 * tt + 0.1)
    assert x.shape == (4,)
    np.testing.assert_allclose(x, expected, rtol=1e-15)


def test_empty_sum_samples_to_zeros_of_the_times_shape():
    x = Sum(()).sample([0.0, 1.0, 2.0])
    assert isinstance(x, np.ndarray) and x.shape == (3,) and x.tolist() == [0.0, 0.0, 0.0]


# -- multisine_harmonics and Multisine's fields ---------------------------------------------------
def test_the_default_spacing_is_geometric():
    # band [1, 100] Hz, period 1 s: harmonics 1..100; geomspace(1, 100, 5) = 10^(0, .5, 1,
    # 1.5, 2) = 1, 3.162, 10, 31.62, 100 -> rounded 1, 3, 10, 32, 100 (linear spacing would
    # give 1, 26, 50, 75, 100)
    h = multisine_harmonics(1.0, 100.0, 5, 1.0)
    np.testing.assert_array_equal(h, [1, 3, 10, 32, 100])


def test_a_band_with_exactly_enough_harmonics_gives_all_of_them():
    # period 2 s: lines at multiples of 0.5 Hz; [5, 6] Hz holds h = 10, 11, 12 (three)
    np.testing.assert_array_equal(multisine_harmonics(5.0, 6.0, 3, 2.0), [10, 11, 12])
    np.testing.assert_array_equal(multisine_harmonics(5.0, 6.0, 3, 2.0, spacing='linear'),
                                  [10, 11, 12])


def test_a_band_one_harmonic_short_is_refused_with_the_count_and_spacing():
    # the same band asked for four lines: three harmonics of 1/period = 0.5 Hz, one too few
    message = ('multisine band [5, 6] Hz holds 3 harmonics of 1/period = 0.5 Hz, fewer than '
               'the 4 lines asked for (lengthen the period or widen the band)')
    with pytest.raises(ValueError, match=f'^{re.escape(message)}$'):
        multisine_harmonics(5.0, 6.0, 4, 2.0)


def test_a_band_between_two_harmonics_holds_none():
    # period 2 s, band [0.6, 0.9] Hz = h in [1.2, 1.8]: no integer, so 0 harmonics (not 1)
    message = ('multisine band [0.6, 0.9] Hz holds 0 harmonics of 1/period = 0.5 Hz, fewer '
               'than the 1 lines asked for (lengthen the period or widen the band)')
    with pytest.raises(ValueError, match=f'^{re.escape(message)}$'):
        multisine_harmonics(0.6, 0.9, 1, 2.0)


def test_one_line_is_the_lowest_harmonic_and_two_lines_are_the_band_edges():
    # period 2 s, band [2.5, 7] Hz = h in [5, 14]: one line is h = 5; two lines are the two
    # ends of the geometric (and of the linear) grid, h = 5 and 14
    np.testing.assert_array_equal(multisine_harmonics(2.5, 7.0, 1, 2.0), [5])
    np.testing.assert_array_equal(multisine_harmonics(2.5, 7.0, 2, 2.0), [5, 14])
    np.testing.assert_array_equal(multisine_harmonics(2.5, 7.0, 2, 2.0, spacing='linear'),
                                  [5, 14])


def test_crowded_low_lines_are_pushed_up_to_distinct_harmonics():
    # band [1, 100] Hz, period 1 s, 20 log-spaced lines: 10^(2k/19) = 1, 1.27, 1.62, 2.07,
    # 2.64, 3.36, 4.28, 5.46, 6.95, 8.86, 11.29, 14.38, 18.33, 23.36, 29.76, 37.93, 48.33,
    # 61.59, 78.48, 100 rounds to 1, 1, 2, 2, 3, 3, 4, 5, 7, 9, 11, ...: the repeats are moved
    # up one by one (each line at least one harmonic above the one before) until the grid is
    # above the pushed lines again at 11
    h = multisine_harmonics(1.0, 100.0, 20, 1.0)
    np.testing.assert_array_equal(
        h, [1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 14, 18, 23, 30, 38, 48, 62, 78, 100])
    assert h.dtype.kind == 'i'        # harmonic numbers, as documented: integers


def test_linear_spacing_spreads_the_lines_evenly():
    # h in [1, 100], five lines: linspace = 1, 25.75, 50.5, 75.25, 100 -> 1, 26, 50 (half to
    # even), 75, 100; the geometric default gives 1, 3, 10, 32, 100 (above)
    h = multisine_harmonics(1.0, 100.0, 5, 1.0, spacing='linear')
    np.testing.assert_array_equal(h, [1, 26, 50, 75, 100])
    assert h.dtype.kind == 'i'


# -- Multisine's field checks ------------------------------------------------------------------
def _message(text):
    return f'^{re.escape(text)}$'


def test_multisine_names_a_field_that_is_not_finite():
    with pytest.raises(ValueError, match=_message('profile field period must be finite, got inf')):
        Multisine(period=float('inf'))


def test_multisine_lines_run_from_one_to_100000_and_are_stored_as_int():
    # a whole float count is taken (as the int 4); h = 1..4 for [1, 4] Hz over 1 s
    m = Multisine(f_min=1.0, f_max=4.0, lines=4.0, period=1.0)
    assert m.lines == 4 and type(m.lines) is int
    np.testing.assert_array_equal(m.frequencies, [1.0, 2.0, 3.0, 4.0])
    # one line is allowed: the lowest harmonic, 1 Hz
    np.testing.assert_array_equal(Multisine(f_min=1.0, f_max=4.0, lines=1, period=1.0)
                                  .frequencies, [1.0])
    for bad in (0, 100001):
        text = f'profile field lines must be an integer in [1, 100000], got {bad}'
        with pytest.raises(ValueError, match=_message(text)):
            Multisine(f_min=1.0, f_max=4.0, lines=bad, period=1.0)


def test_multisine_names_an_unknown_spacing():
    text = "profile field spacing must be one of ['log', 'linear'], got 'cubic'"
    with pytest.raises(ValueError, match=_message(text)):
        Multisine(spacing='cubic')


def test_multisine_refuses_a_period_that_is_not_positive():
    # 0 s is refused too (the lines would be multiples of 1/0 Hz)
    for bad in (0.0, -1.0):
        with pytest.raises(ValueError,
                           match=_message(f'multisine period must be > 0 s, got {bad}')):
            Multisine(period=bad)


def test_multisine_refuses_a_band_from_zero_or_upside_down():
    # f_min = 0 is refused (a DC line is not a sine), as is f_min > f_max
    for low, high in ((0.0, 4.0), (-1.0, 4.0), (5.0, 4.0)):
        text = f'multisine band needs 0 < f_min <= f_max [Hz], got [{low}, {high}]'
        with pytest.raises(ValueError, match=_message(text)):
            Multisine(f_min=low, f_max=high, lines=2, period=1.0)


def test_multisine_takes_a_band_of_one_frequency():
    # f_min == f_max = 2 Hz over 1 s: the single harmonic h = 2
    np.testing.assert_array_equal(Multisine(f_min=2.0, f_max=2.0, lines=1, period=1.0)
                                  .frequencies, [2.0])


def test_multisine_passes_its_spacing_on():
    # the same five lines as multisine_harmonics above: log by default, linear when asked
    np.testing.assert_array_equal(Multisine(f_min=1.0, f_max=100.0, lines=5, period=1.0)
                                  .frequencies, [1.0, 3.0, 10.0, 32.0, 100.0])
    np.testing.assert_array_equal(Multisine(f_min=1.0, f_max=100.0, lines=5, period=1.0,
                                            spacing='linear').frequencies,
                                  [1.0, 26.0, 50.0, 75.0, 100.0])


@pytest.mark.parametrize('lines', [4, 30, 200])
def test_a_multisine_up_to_the_1000th_harmonic_keeps_its_peak_within_the_grid_bound(lines):
    """
    The peak is scaled on a grid of at least 16 samples per period of the highest harmonic.

    A sine's peak between grid points is at most ``1/cos(pi/16)`` (1.96 %) above the grid's;
    the 1000th harmonic (100 Hz in a 10 s period) needs a grid of 16384, four times the
    4096 minimum. Measured here on 128 samples per 100 Hz period (at most 0.03 % low).
    """
    profile = Multisine(amplitude=0.5, f_min=1.0, f_max=100.0, lines=lines, period=10.0)
    peak = float(np.max(np.abs(profile.sample(np.arange(0.0, 10.0, 1.0 / 12800.0)))))
    assert 0.5 * (1.0 - 3e-4) <= peak <= 0.5 / np.cos(np.pi / 16)
