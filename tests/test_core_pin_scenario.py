"""
Core (no ROS): scenario messages for unknown keys and oversized runs, ``with_duration``.

Written against the mutation run's survivors in ``core/scenario.py`` (docs/testing.md): the
closest-known-key hint, the memory figure of a refused run (binary units), and the duration
copy, with the messages written out by hand.
"""
import ast

import pytest
from sea_adrc_ros.core.errors import InputError
from sea_adrc_ros.core.scenario import (BYTES_PER_STEP, check_run_size, MAX_STEPS,
                                        scenario_from_dict)

BASE = {'name': 'case', 'mode': 'force', 'duration': 1.0}


def _message(call, *args):
    with pytest.raises(InputError) as error:
        call(*args)
    return str(error.value)


def test_unknown_keys_are_listed_sorted_with_the_closest_known_one():
    message = _message(scenario_from_dict, dict(BASE, durration=2.0, zzz=1))
    assert message.startswith("unknown scenario key(s) ['durration', 'zzz']; known: ['")
    known = ast.literal_eval(message.split('; known: ')[1].split(' (did you mean')[0])
    assert known == sorted(known) and {'controllers', 'duration', 'rate'} <= set(known)
    assert message.endswith("(did you mean 'duration' for 'durration'?)")
    # no close match: no hint at all
    plain = _message(scenario_from_dict, dict(BASE, zzz=1))
    assert plain.endswith("']") and 'did you mean' not in plain
    two = _message(scenario_from_dict, dict(BASE, rat=1.0, seeds=2))
    assert two.endswith("(did you mean 'rate' for 'rat', 'seed' for 'seeds'?)")
    setting = _message(scenario_from_dict, dict(BASE, controller={'torque_limt': 1.0}))
    assert setting.startswith("unknown controller setting(s) ['torque_limt']; known: [")
    assert setting.endswith("(did you mean 'torque_limit' for 'torque_limt'?)")


def test_a_refused_run_names_its_memory_in_binary_units():
    assert BYTES_PER_STEP == 288
    assert check_run_size(1000.0, 10000.0) == MAX_STEPS == 10_000_000     # at the limit
    # 10 000 001 steps x 288 B = 2.88e9 B = 2.68 GiB
    assert _message(check_run_size, 1000.0001, 10000.0) == (
        '1000 s at 10000 Hz is 1e+07 steps, more than the limit of 1e+07 steps per run (it '
        'would need about 2.68 GiB of memory); lower the rate or the duration')
    # 1e15 steps x 288 B = 2.88e17 B = 256 PiB (the largest unit)
    assert 'about 256 PiB of memory' in _message(check_run_size, 1e11, 1e4)
    # 1e13 steps: 2.56 PiB; 4e10 steps: 10.5 TiB
    assert 'about 2.56 PiB' in _message(check_run_size, 1e9, 1e4)
    assert 'about 10.5 TiB' in _message(check_run_size, 4e6, 1e4)


def test_with_duration_checks_and_copies():
    scenario = scenario_from_dict(dict(BASE, rate=500.0))
    longer = scenario.with_duration(4)
    assert (longer.duration, longer.rate, longer.steps) == (4.0, 500.0, 2000)
    assert isinstance(longer.duration, float) and scenario.duration == 1.0
    assert _message(scenario.with_duration, 0.0) == 'scenario duration must be > 0 s, got 0.0'
    assert _message(scenario.with_duration, 'long') == \
        "scenario duration must be a number > 0 s, got 'long'"
    assert _message(scenario.with_duration, 1e5).startswith('100000 s at 500 Hz is 5e+07 steps')


def test_with_rate_names_the_rate_and_its_unit():
    scenario = scenario_from_dict(BASE)
    assert scenario.with_rate(2000).rate == 2000.0
    assert _message(scenario.with_rate, -1) == 'scenario rate must be > 0 Hz, got -1.0'
    assert _message(scenario.with_rate, None) == 'scenario rate must be a number > 0 Hz, got None'
