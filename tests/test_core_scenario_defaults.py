"""
Core (no ROS): the scenario reader's keys, defaults and units are the settings table's.

``core/settings.py`` is the one table of every setting's default, range and unit; the
scenario reader (both forms), the runner, bringup, ``sea_tune`` and ``sea_reeval`` read it
instead of writing a value again. These tests compare the reader with the table, and look
for a literal copy of a table default in those files.
"""
from dataclasses import fields
import io
import math
from pathlib import Path
import tokenize

import pytest
from sea_adrc_ros.core.errors import InputError
from sea_adrc_ros.core.scenario import (ACTUATOR_KEYS, MULTI_SCENARIO_KEYS, read_scenario,
                                        Scenario, scenario_from_dict, SCENARIO_KEYS, SCHEMA,
                                        SHARED_KEYS)
from sea_adrc_ros.core.settings import CONTROLLER_SETTINGS, PLANT_SETTINGS, setting
from sea_adrc_ros.tools.tune import build_parser as tune_parser

PACKAGE = Path(__file__).resolve().parents[1] / 'sea_adrc_ros'
PLANT = {s.name: s for s in PLANT_SETTINGS}

#: scenario key -> (Scenario field, the setting whose default and unit it takes)
TABLE_KEYS = {
    'rate': ('rate', setting('rate')),
    'seed': ('seed', PLANT['seed']),
    'noise_std_deg': ('noise_std_deg', PLANT['noise_std_deg']),
    'initial_state': ('initial_state', PLANT['initial_state']),
    'plant_coulomb_friction': ('coulomb_friction', PLANT['coulomb_friction']),
    'plant_command_delay': ('command_delay', PLANT['command_delay']),
}

#: the files that must read the table instead of copying it
READERS = ('core/scenario.py', 'core/runner.py', 'tools/bringup.py',
           'tools/tune.py', 'tools/reeval.py')


def _as_read(value):
    return tuple(value) if isinstance(value, list) else value


@pytest.mark.parametrize('key', sorted(TABLE_KEYS))
def test_a_key_left_out_reads_as_the_table_default(key):
    name, entry = TABLE_KEYS[key]
    single = scenario_from_dict({'name': 'case', 'mode': 'force', 'duration': 0.01})
    assert getattr(single, name) == _as_read(entry.default)
    dataclass_default = {f.name: f.default for f in fields(Scenario)}[name]
    assert dataclass_default == _as_read(entry.default)
    multi = read_scenario({'name': 'leg', 'duration': 0.01,
                           'actuators': [{'name': 'hip', 'mode': 'position'}]}, k_form=True)
    assert getattr(multi.actuators[0].scenario, name) == _as_read(entry.default)


def test_the_default_rate_is_the_controllers_and_the_plants():
    single = scenario_from_dict({'name': 'case', 'mode': 'force', 'duration': 0.01})
    config = single.controller_config('ladrc')
    assert single.rate == config.rate == PLANT['rate'].default == setting('rate').default
    assert f'(default {setting("rate").default:g})' in MULTI_SCENARIO_KEYS['rate']


@pytest.mark.parametrize('key', ['rate', 'noise_std_deg', 'plant_coulomb_friction',
                                 'plant_command_delay'])
def test_a_keys_unit_is_the_tables(key):
    unit = TABLE_KEYS[key][1].unit
    assert unit and f'[{unit}]' in SCENARIO_KEYS[key]


def test_a_refused_value_names_the_tables_unit_and_range():
    with pytest.raises(InputError, match=rf'plant_command_delay must be a finite number >= 0 '
                                         rf"{PLANT['command_delay'].unit}, got -1"):
        scenario_from_dict({'name': 'case', 'mode': 'force', 'duration': 0.01,
                            'plant_command_delay': -1})
    high = PLANT['seed'].maximum + 1
    with pytest.raises(InputError, match=rf'scenario seed must be an integer in \[0, {high}\)'):
        scenario_from_dict({'name': 'case', 'mode': 'force', 'duration': 0.01,
                            'seed': high})


def test_both_forms_keys_are_views_of_one_schema():
    keys = [row[0] for row in SCHEMA]
    assert len(keys) == len(set(keys))
    assert set(SCENARIO_KEYS) | set(MULTI_SCENARIO_KEYS) | set(ACTUATOR_KEYS) == set(keys)
    # a single-actuator file is one block plus the shared keys and its compared variants
    assert set(SCENARIO_KEYS) == (set(ACTUATOR_KEYS) - {'variant'}) | set(SHARED_KEYS) \
        | {'controllers'}
    assert set(MULTI_SCENARIO_KEYS) == {'name', 'description', 'actuators'} | set(SHARED_KEYS)
    assert not set(ACTUATOR_KEYS) & set(SHARED_KEYS)


def test_sea_tune_takes_its_mode_and_rate_defaults_from_the_table():
    args = tune_parser().parse_args(['--max-torque-noise', '0.1'])
    assert args.rate == setting('rate').default and args.mode == setting('mode').default


def _table_numbers():
    """Return {value: setting} of the distinctive numeric defaults a scenario run uses."""
    numbers = {}
    for s in CONTROLLER_SETTINGS:
        value = s.default
        if isinstance(value, float) and math.isfinite(value) and value not in (0.0, 1.0):
            numbers[value] = s.name
    return numbers


def test_the_table_numbers_checked_for_copies_include_the_rate():
    assert _table_numbers()[setting('rate').default] == 'rate'


@pytest.mark.parametrize('path', READERS)
def test_no_literal_copy_of_a_table_default_remains(path):
    numbers = _table_numbers()
    source = (PACKAGE / path).read_text(encoding='utf-8')
    copies = []
    for token in tokenize.generate_tokens(io.StringIO(source).readline):
        if token.type != tokenize.NUMBER or not any(c in token.string for c in '.eE'):
            continue                  # integers (counts, periods of steps) are not settings
        if float(token.string) in numbers:
            copies.append(f'{path}:{token.start[0]}: {token.string} '
                          f'(the default of {numbers[float(token.string)]})')
    assert not copies, 'read it from core.settings instead: ' + '; '.join(copies)
