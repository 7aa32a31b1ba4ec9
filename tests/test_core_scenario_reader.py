"""
Core (no ROS): the scenario reader's messages and the forms it accepts, written out in full.

A folder, a path through a file and invalid YAML (docs/errors.md: the message names the file
and what is wrong, YAML's line and column), values of the wrong kind, the strings that are
taken (a string controller setting, a seed with a sign and blanks), a low rate refused by the
controller's range, and a one-actuator K-scenario changing its rate and duration.
"""
import re

import pytest
from sea_adrc_ros.core.errors import InputError
from sea_adrc_ros.core.scenario import load_scenario, multi_scenario_from_dict, read_scenario_yaml


# -- files that are not scenario files ------------------------------------------------------------
def test_reading_a_folder_as_a_scenario_names_it(tmp_path):
    expected = f'{tmp_path}: is a folder, not a scenario file'
    with pytest.raises(InputError, match=f'^{re.escape(expected)}$'):
        read_scenario_yaml(tmp_path)


def test_reading_below_a_file_names_the_path_and_the_reason(tmp_path):
    # a path through a regular file: NotADirectoryError, an OSError other than "not found"
    plain = tmp_path / 'plain.yaml'
    plain.write_text('a: 1\n')
    expected = f'{plain / "x.yaml"}: cannot read: Not a directory'
    with pytest.raises(InputError, match=f'^{re.escape(expected)}$'):
        read_scenario_yaml(plain / 'x.yaml')


@pytest.mark.parametrize('text, where', [
    ('a: 1\n  b: 2\n', 'at line 2, column 4: mapping values are not allowed here'),
    ('a: 1\nb: [1, 2\n', "at line 3, column 1: expected ',' or ']', but got '<stream end>'"),
    ('a:\n\tb: 1\n', "at line 2, column 1: found character '\\t' that cannot start any token"
                     ' (YAML does not allow tabs for indentation)'),
])
def test_invalid_yaml_is_named_with_its_line_column_and_problem(tmp_path, text, where):
    path = tmp_path / 'bad.yaml'
    path.write_text(text)
    with pytest.raises(InputError) as caught:
        read_scenario_yaml(path)
    assert str(caught.value) == f'{path}: not valid YAML {where}'


# -- values of the wrong kind, and the strings that are taken -------------------------------------
MINIMAL = ('name: pinned\nmode: force\nduration: 0.01\nrate: 1000.0\n'
           'setpoint: {type: step, time: 0.0, initial: 0.0, final: 1.0}\n')


@pytest.mark.parametrize('extra, message', [
    ('controller: {eso_form: 3}', 'controller eso_form must be a string, got 3'),
    ('controller: {observer_bandwidth: fast}',
     "controller observer_bandwidth must be a number, got 'fast'"),
    ('noise_std_deg: [0.1, x]',
     'noise_std_deg must be a list of 2 finite numbers [motor, load] in deg, '
     "got [0.1, 'x']"),
    ('seed: 2147483648', 'scenario seed must be an integer in [0, 2147483648), '
                         'got 2147483648'),
    ('plant_coulomb_friction: -0.1', 'scenario plant_coulomb_friction must be a finite '
                                     'number >= 0 N m, got -0.1'),
    ('controller_model: {k: -1}', 'controller_model: SEA parameter k must be > 0, got -1'),
    ("seed: '-3'", "scenario seed must be an integer in [0, 2147483648), got '-3'"),
])
def test_a_scenario_value_of_the_wrong_kind_is_named(tmp_path, extra, message):
    path = tmp_path / 'pinned.yaml'
    path.write_text(MINIMAL + extra + '\n')
    with pytest.raises(InputError) as caught:
        load_scenario(path)
    assert str(caught.value) == f'{path}: {message}'


def test_a_string_controller_setting_is_taken(tmp_path):
    path = tmp_path / 'pinned.yaml'
    path.write_text(MINIMAL + 'controller: {eso_form: predictor}\n')
    assert load_scenario(path).controller['eso_form'] == 'predictor'


def test_a_seed_written_as_a_signed_string_is_taken(tmp_path):
    path = tmp_path / 'pinned.yaml'
    path.write_text(MINIMAL + "seed: ' +7 '\n")
    assert load_scenario(path).seed == 7


def test_a_non_mapping_a_short_list_and_a_too_low_rate_are_refused_by_name():
    from sea_adrc_ros.core.scenario import scenario_from_dict
    with pytest.raises(ValueError, match=r'^a scenario must be a mapping$'):
        scenario_from_dict([1, 2])
    with pytest.raises(ValueError, match=r'^noise_std_deg needs 2 values, initial_state 4$'):
        scenario_from_dict({'name': 'x', 'mode': 'force', 'duration': 1,
                            'noise_std_deg': [1.0]})
    # 0.5 Hz passes the scenario's own check (> 0); the controller's range then refuses it
    with pytest.raises(ValueError, match=r'^scenario x, controller ladrc: rate must be'):
        scenario_from_dict({'name': 'x', 'mode': 'force', 'duration': 1, 'rate': 0.5,
                            'controllers': ['ladrc']})


# -- a K-actuator scenario at another rate or duration --------------------------------------------
def test_a_one_actuator_scenario_changes_rate_and_duration():
    one = multi_scenario_from_dict({'name': 'one', 'duration': 1.0, 'rate': 1000.0,
                                    'actuators': [{'name': 'knee', 'mode': 'force'}]})
    slow = one.with_rate(500.0)
    assert slow.rate == 500.0 and slow.actuators[0].scenario.rate == 500.0
    short = one.with_duration(0.25)
    assert short.duration == 0.25 and short.actuators[0].scenario.duration == 0.25
    assert short.steps == 250
