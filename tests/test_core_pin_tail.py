"""
Core (no ROS): ``multisine_harmonics``' spacing, line repair and band message; ``Multisine``.

Written against the mutation run's survivors (docs/testing.md): the default ``spacing`` is
geometric (callers that leave it out get log-spaced lines), the band check counts the
harmonics ``h/period`` in ``[f_min, f_max]`` exactly (a band holding one line fewer than asked
for is refused, one holding exactly enough is not), and the message a user reads names the
count and the line spacing ``1/period`` in Hz. ``Multisine`` checks its fields with
messages that name the field, and takes ``lines`` from 1 to 100000 as an ``int``. Expected
values are worked out by hand below.
"""
import re

import numpy as np
import pytest
from sea_adrc_ros.core.profiles import Multisine, multisine_harmonics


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
