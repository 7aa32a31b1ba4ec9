"""Core (no ROS): time profiles against hand-computed values, and their spec parser."""
import math

import numpy as np
import pytest
from sea_adrc_ros.core.profiles import (Constant, Piecewise, profile_from_spec, Sine, Step,
                                        Sum)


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
