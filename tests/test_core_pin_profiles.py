"""
Core (no ROS): the excitation profiles (PRBS, chirp, multisine) and sums pinned by hand.

Written against the mutation run's survivors in ``core/profiles.py`` (docs/testing.md). The
expected values come from closed forms or a few lines of independent code, never from the
profile under test: the maximal-length sequences by their linear recurrence (and the short
ones written out), a PRBS's switching times from those bits, a chirp's phase and
instantaneous frequency by their integrals, a multisine by direct summation of its sines (its
peak scaled on a dense grid). The validation errors are pinned by type and by the field the
message names. Inputs typed other than float64 (float32 times, an integer order) and shaped
other than a vector are taken as their float64 values, and shapes are kept.
"""
import math
import warnings

import numpy as np
import pytest
from sea_adrc_ros.core.profiles import (Chirp, Multisine, Prbs, prbs_sequence, PRBS_TAPS,
                                        Sine, Step, Sum)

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
