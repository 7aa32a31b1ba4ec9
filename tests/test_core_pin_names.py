"""
Core (no ROS): two texts users read, the size of a refused run and the actuator-name check.

Written against the mutation run's survivors of ``scenario._size_text`` (the memory figure in
the message of a run larger than ``MAX_STEPS``) and ``settings.check_actuator_names`` (the
``actuators`` parameter of the controller and plant nodes, docs/testing.md). Every expected
text is written out by hand: sizes in binary units (1 KiB = 1024 B) with three significant
digits, names as ROS parameter prefixes (letters, digits and ``_``, starting with a letter).
"""
import pytest
from sea_adrc_ros.core.errors import InputError
from sea_adrc_ros.core.scenario import _size_text, check_run_size
from sea_adrc_ros.core.settings import check_actuator_names, SettingError

KIB = 1024
"""One binary kilobyte, by hand (the unit step of every size)."""

NAME_RULE = '(letters, digits and _, starting with a letter)'
"""The rule the invalid-name message ends with, written out by hand."""


def _invalid(name):
    """Return the message for one invalid actuator name, written out by hand."""
    return f'actuators: {name!r} is not a valid actuator name {NAME_RULE}'


def _name_error(names):
    with pytest.raises(SettingError) as error:
        check_actuator_names(names)
    return str(error.value)


# -- sizes: each unit, and the change of unit at exactly 1024 ------------------------------------

@pytest.mark.parametrize('n_bytes, text', [
    (0, '0 B'),
    (512, '512 B'),
    # the last size in bytes (three significant digits: 1023 is written 1.02e+03)
    (1023, '1.02e+03 B'),
    # exactly 1024 of a unit is 1 of the next one (not 1.02e+03 of the smaller)
    (KIB, '1 KiB'),
    (3 * KIB // 2, '1.5 KiB'),
    (KIB ** 2, '1 MiB'),
    (5 * KIB ** 2 // 2, '2.5 MiB'),
    (KIB ** 3, '1 GiB'),
    (KIB ** 4, '1 TiB'),
    (KIB ** 5, '1 PiB'),
    # PiB is the largest unit: 1024 PiB stays in PiB (there is no EiB)
    (KIB ** 6, '1.02e+03 PiB'),
    (3 * KIB ** 6, '3.07e+03 PiB'),
])
def test_a_size_is_written_in_the_largest_binary_unit_below_1024(n_bytes, text):
    """Pin each unit's spelling (B, KiB, MiB, GiB, TiB, PiB) and the boundary at 1024."""
    assert _size_text(n_bytes) == text


def test_a_refused_run_beyond_1024_pib_stays_in_pib():
    """The public path: 1e16 steps x 288 B = 2.88e18 B = 2557.95 PiB (2.88e18 / 2**50)."""
    with pytest.raises(InputError) as error:
        check_run_size(1e12, 1e4)
    assert str(error.value) == (
        '1e+12 s at 10000 Hz is 1e+16 steps, more than the limit of 1e+07 steps per run (it '
        'would need about 2.56e+03 PiB of memory); lower the rate or the duration')


# -- actuator names: which are accepted, the texts of the refused ones --------------------------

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
