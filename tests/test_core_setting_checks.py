"""
Core (no ROS): the checks of setting values users type: actuator names and per-mode choices.

``check_actuator_names`` (the ``actuators`` parameter of the controller and plant nodes):
names as ROS parameter prefixes (letters, digits and ``_``, starting with a letter), every
message written out by hand. A setting whose choices depend on the mode is checked for force
mode when no mode is given.
"""
import re

import pytest
from sea_adrc_ros.core.settings import check_actuator_names, CONTROLLER_SETTINGS, SettingError


# -- actuator names -------------------------------------------------------------------------------
NAME_RULE = '(letters, digits and _, starting with a letter)'
"""The rule the invalid-name message ends with, written out by hand."""


def _invalid(name):
    """Return the message for one invalid actuator name, written out by hand."""
    return f'actuators: {name!r} is not a valid actuator name {NAME_RULE}'


def _name_error(names):
    with pytest.raises(SettingError) as error:
        check_actuator_names(names)
    return str(error.value)


def test_valid_names_are_returned_as_a_tuple_in_their_order():
    """Any iterable of valid, distinct names comes back as a tuple, order kept."""
    assert check_actuator_names(['knee_2', 'hip']) == ('knee_2', 'hip')
    assert check_actuator_names(n for n in ('a', 'B', 'z9_', 'Hip_Motor_')) == \
        ('a', 'B', 'z9_', 'Hip_Motor_')
    # empty: the single-actuator form
    assert check_actuator_names([]) == ()
    # names differing only in case are distinct ROS parameter prefixes
    assert check_actuator_names(('hip', 'Hip', 'HIP')) == ('hip', 'Hip', 'HIP')


@pytest.mark.parametrize('name', [
    '', '2nd', '_hip', 'hip.mode', 'hip-motor', 'hip motor', 'hip\n', ' hip', 'genou_\u00e9',
])
def test_an_invalid_name_is_refused_with_its_repr_and_the_rule(name):
    """A string that cannot prefix a ROS parameter: the message quotes it and gives the rule."""
    assert _name_error(['ok', name]) == _invalid(name)


@pytest.mark.parametrize('name', [5, None, b'hip', ('hip',)])
def test_a_name_that_is_not_a_string_is_refused_with_the_same_text(name):
    """Not a string (a YAML number, a null, bytes): a SettingError, not a TypeError."""
    assert _name_error(['hip', name]) == _invalid(name)


def test_the_first_invalid_name_is_reported_before_any_repetition():
    assert _name_error(['ok', '1a', '2b']) == "actuators: '1a' is not a valid actuator name " \
        '(letters, digits and _, starting with a letter)'
    assert _name_error(['1a', '1a']) == _invalid('1a')


def test_a_repeated_name_is_refused_and_all_repeated_names_are_listed_sorted():
    """Twice is already too often; the repeated names are listed once each, sorted."""
    assert _name_error(['hip', 'knee', 'hip']) == 'actuators: hip given more than once'
    assert _name_error(['knee', 'knee', 'knee']) == 'actuators: knee given more than once'
    assert _name_error(['knee', 'hip', 'ankle', 'knee', 'hip']) == \
        'actuators: hip, knee given more than once'


# -- a setting whose choices depend on the mode ---------------------------------------------------
def test_a_setting_checked_without_a_mode_is_checked_for_force_mode():
    controller = next(s for s in CONTROLLER_SETTINGS if s.name == 'controller')
    controller.check('ladrc')
    controller.check('eladrc', 'position')
    expected = "controller must be one of ['ladrc', 'model_eso', 'split_eso', 'dob', 'tdc'], " \
               "got 'eladrc'"
    with pytest.raises(SettingError, match=f'^{re.escape(expected)}$'):
        controller.check('eladrc')
