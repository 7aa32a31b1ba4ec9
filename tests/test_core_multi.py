"""
K-actuator scenarios offline (issue 12): the file format and ``run_multi_scenario``.

The oracle of the runner is the single-actuator runner: each actuator of a K-actuator run
must be ``run_scenario(case.scenario, case.variant)`` of that actuator alone, its columns and
estimates to 1e-12 of the run's magnitudes (the bank's block-diagonal products round
differently from one controller's, ~1e-16 relative per step; the closed loop carries that
to a few 1e-14 of each column's scale over 4000 steps, measured).
"""
from pathlib import Path

import numpy as np
import pytest
from sea_adrc_ros.core.errors import InputError
from sea_adrc_ros.core.record import CONTROL_NOISE_METRIC
from sea_adrc_ros.core.runner import run_multi_scenario, run_scenario
from sea_adrc_ros.core.scenario import (ACTUATOR_KEYS, is_multi_actuator_file, load_any_scenario,
                                        load_multi_scenario, load_scenario,
                                        multi_scenario_from_dict, scenario_from_dict)
from sea_adrc_ros.core.settings import VARIANTS

SCENARIOS = Path(__file__).resolve().parents[1] / 'config' / 'scenarios'
LEG = SCENARIOS / 'leg_three_actuators.yaml'
UNLIMITED = {'torque_limit': float('inf'), 'torque_rate_limit': float('inf')}


def assert_same_run(multi_record, alone):
    """Columns and estimates of two records equal to 1e-12 of the run's largest magnitude."""
    values = [np.abs(c[np.isfinite(c)]) for c in alone.columns.values()]
    values.append(np.abs(alone.estimates[np.isfinite(alone.estimates)]))
    scale = max(float(v.max()) for v in values if v.size)
    for name, column in alone.columns.items():
        np.testing.assert_allclose(multi_record.columns[name], column, rtol=1e-12,
                                   atol=1e-12 * scale, err_msg=name)
    assert multi_record.estimate_names == alone.estimate_names
    np.testing.assert_allclose(multi_record.estimates, alone.estimates, rtol=1e-12,
                               atol=1e-12 * scale)


def noisy_three():
    """Three actuators, mixed modes and variants, two with noise of different seeds."""
    return multi_scenario_from_dict({
        'name': 'noisy_three', 'duration': 1.5, 'rate': 1000.0, 'actuators': [
            {'name': 'a', 'mode': 'force', 'variant': 'dob', 'noise_std_deg': [0.2, 0.2],
             'seed': 3, 'controller': dict(UNLIMITED, observer_bandwidth=60.0),
             'setpoint': {'type': 'step', 'time': 0.2, 'final': 0.5},
             'load_torque': [{'type': 'sine', 'amplitude': 1.0, 'frequency': 3.0}]},
            {'name': 'b', 'mode': 'position', 'variant': 'gpio_steady',
             'noise_std_deg': [0.1, 0.3], 'seed': 11, 'plant': {'I_L': 0.03},
             'controller': UNLIMITED, 'initial_state': [0.2, 0.01, 0.0, 0.0],
             'setpoint': {'type': 'step', 'time': 0.3, 'final': 0.4}},
            {'name': 'c', 'mode': 'force', 'variant': 'tdc', 'plant_command_delay': 0.0015,
             'controller': {'torque_limit': 2.0, 'torque_rate_limit': 400.0},
             'setpoint': {'type': 'step', 'time': 0.1, 'final': 1.0},
             'load_torque': [{'type': 'step', 'time': 0.9, 'final': -0.4}]},
        ]})


def test_leg_file_has_three_actuators_in_two_modes_with_different_inertias():
    leg = load_multi_scenario(LEG)
    assert leg.names == ('hip', 'knee', 'ankle') and leg.steps == 4000 and leg.rate == 1000.0
    assert [c.scenario.mode for c in leg.actuators] == ['position', 'position', 'force']
    assert len({c.variant for c in leg.actuators}) == 3
    assert len({c.scenario.plant.I_L for c in leg.actuators}) == 3
    for case in leg.actuators:
        assert case.scenario.controllers == (case.variant,)
        assert case.scenario.duration == leg.duration and case.scenario.rate == leg.rate
        assert case.scenario.name == f'leg_three_actuators/{case.name}'
        # the controller model defaults to the actuator's own plant
        assert case.scenario.controller_model == case.scenario.plant


def test_each_leg_actuator_equals_its_run_alone_and_tracks():
    leg = load_multi_scenario(LEG)
    records = run_multi_scenario(leg)
    assert list(records) == ['hip', 'knee', 'ankle']
    # numbers from a run of this file (end error over the last 0.2 s: hip 1.7e-8 rad,
    # knee 4.6e-4 rad with its encoder noise, ankle 1.2e-2 N m of a 1 N m tau_d)
    final_error = {'hip': 1e-6, 'knee': 2e-3, 'ankle': 0.03}
    for case in leg.actuators:
        record = records[case.name]
        alone = run_scenario(case.scenario, case.variant)
        assert_same_run(record, alone)
        assert record.label == f'{case.name}/{case.variant}' and record.variant == case.variant
        assert record.scenario == case.scenario.name and record.mode == case.scenario.mode
        assert record.events == alone.events
        for key, value in record.metrics.items():
            if isinstance(value, float) and key != 'settling_time':
                assert np.isfinite(value), (case.name, key)
                assert value == pytest.approx(alone.metrics[key], rel=1e-9, abs=1e-12), key
        assert not record.metrics['diverged']
        end = record.columns['t'] > leg.duration - 0.2
        error = np.abs(record.output[end] - record.columns['setpoint'][end]).max()
        assert error < final_error[case.name], (case.name, error)
        assert np.ptp(record.columns['setpoint']) > 0 and np.ptp(record.columns['tau_load']) > 0
    # the knee is noisy: its record has the clean twin's control noise, as run alone
    assert records['knee'].metrics[CONTROL_NOISE_METRIC] == pytest.approx(
        run_scenario(leg.case('knee').scenario, 'eladrc').metrics[CONTROL_NOISE_METRIC],
        rel=1e-9)
    assert CONTROL_NOISE_METRIC not in records['hip'].metrics


def test_noise_with_different_seeds_limits_and_delay_equal_each_run_alone():
    multi = noisy_three()
    records = run_multi_scenario(multi)
    for case in multi.actuators:
        assert_same_run(records[case.name], run_scenario(case.scenario, case.variant))
    # each plant draws its own noise: a and b are not the same sequence
    noise_a = records['a'].columns['theta_l_meas'] - records['a'].columns['theta_l']
    noise_b = records['b'].columns['theta_l_meas'] - records['b'].columns['theta_l']
    assert np.std(noise_a) > 0 and np.std(noise_b) > 0
    assert abs(np.corrcoef(noise_a, noise_b)[0, 1]) < 0.1
    assert records['c'].metrics['peak_torque'] <= 2.0        # its limit applied, not others'
    assert records['a'].metrics[CONTROL_NOISE_METRIC] > 0
    assert CONTROL_NOISE_METRIC not in run_multi_scenario(multi, clean_twin=False)['a'].metrics


def test_a_diverging_actuator_leaves_nan_rows_and_the_others_go_on():
    mismatch = load_scenario(SCENARIOS / 'position_inertia_mismatch.yaml')
    multi = multi_scenario_from_dict({
        'name': 'one_bad', 'duration': mismatch.duration, 'actuators': [
            {'name': 'bad', 'mode': 'position', 'variant': 'gpio',
             'controller_model': {'I_L': 0.045}, 'controller': mismatch.controller,
             'setpoint': mismatch.setpoint, 'load_torque': mismatch.load_torque},
            {'name': 'good', 'mode': 'force', 'variant': 'model_eso',
             'controller': UNLIMITED,
             'setpoint': {'type': 'step', 'time': 1.0, 'final': 1.0}}]})
    records = run_multi_scenario(multi)
    bad_alone = run_scenario(multi.case('bad').scenario, 'gpio')
    lost = ~np.isfinite(bad_alone.columns['tau_m'])
    assert 0 < lost.sum() < multi.steps                      # it does diverge mid-run
    assert records['bad'].metrics['diverged']
    np.testing.assert_array_equal(np.isfinite(records['bad'].columns['tau_m']), ~lost)
    assert_same_run(records['bad'], bad_alone)
    assert np.isfinite(records['good'].columns['tau_m']).all()
    assert_same_run(records['good'], run_scenario(multi.case('good').scenario, 'model_eso'))


def test_a_block_without_variant_runs_the_modes_first_variant():
    multi = multi_scenario_from_dict({'name': 'x', 'duration': 0.01, 'actuators': [
        {'name': 'f', 'mode': 'force'}, {'name': 'p', 'mode': 'position'}]})
    expected = [VARIANTS['force'][0], VARIANTS['position'][0]]
    assert [c.variant for c in multi.actuators] == expected
    assert set(ACTUATOR_KEYS) >= {'name', 'mode', 'variant', 'plant', 'controller_model',
                                  'controller', 'setpoint', 'load_torque', 'motor_torque',
                                  'noise_std_deg', 'seed', 'initial_state',
                                  'plant_coulomb_friction', 'plant_command_delay'}
    assert not set(ACTUATOR_KEYS) & {'duration', 'rate', 'controllers'}


def test_load_scenario_names_a_k_actuator_file_and_the_probe_tells_them_apart(tmp_path):
    with pytest.raises(InputError, match='K-actuator scenario .3 actuators') as caught:
        load_scenario(LEG)
    assert str(LEG) in str(caught.value) and 'load_multi_scenario' in str(caught.value)
    assert is_multi_actuator_file(LEG)
    assert not is_multi_actuator_file(SCENARIOS / 'force_nominal.yaml')
    assert not is_multi_actuator_file(tmp_path / 'missing.yaml')
    (tmp_path / 'bad.yaml').write_text('a: [\n')
    assert not is_multi_actuator_file(tmp_path / 'bad.yaml')
    with pytest.raises(InputError, match='single-actuator scenario'):
        load_multi_scenario(SCENARIOS / 'force_nominal.yaml')


BLOCK = {'name': 'hip', 'mode': 'position'}
BAD_FILES = [
    ({'name': 'x', 'duration': 1.0, 'actuators': []}, 'actuators is empty'),
    ({'name': 'x', 'duration': 1.0, 'actuators': {'hip': {}}}, 'actuators must be a list'),
    ({'name': 'x', 'duration': 1.0}, "needs 'actuators'"),
    ({'name': 'x', 'actuators': [BLOCK]}, "needs 'duration'"),
    ({'name': 'x', 'duration': -1.0, 'actuators': [BLOCK]}, 'duration must be > 0'),
    ({'name': 'x', 'duration': 1.0, 'rate': 'fast', 'actuators': [BLOCK]}, 'rate must be'),
    ({'name': 'x', 'duration': 1e4, 'rate': 1e4, 'actuators': [BLOCK]}, 'limit of'),
    ({'name': 'x', 'duration': 1.0, 'actuatros': [BLOCK]},
     "'actuators' for 'actuatros'"),
    ({'name': 'x', 'duration': 1.0, 'mode': 'force', 'actuators': [BLOCK]},
     'per-actuator settings go in each block'),
    ({'name': 'x', 'duration': 1.0, 'actuators': [BLOCK, 'knee']},
     r'actuators\[1\] must be a mapping'),
    ({'name': 'x', 'duration': 1.0, 'actuators': [BLOCK, dict(BLOCK)]},
     r"actuators\[1\]: name 'hip' is already the name of actuators\[0\]"),
    ({'name': 'x', 'duration': 1.0, 'actuators': [{'mode': 'force'}]},
     r"actuators\[0\] needs 'name'"),
    ({'name': 'x', 'duration': 1.0, 'actuators': [dict(BLOCK, name='left hip')]},
     r'name must match \[A-Za-z\]'),
    ({'name': 'x', 'duration': 1.0, 'actuators': [dict(BLOCK, name='2hip')]},
     'name must match'),
    ({'name': 'x', 'duration': 1.0, 'actuators': [dict(BLOCK, name=7)]}, 'name must match'),
    ({'name': 'x', 'duration': 1.0, 'actuators': [dict(BLOCK, varient='gpio')]},
     r"actuators\[0\] \(hip\): unknown actuator key.*'variant' for 'varient'"),
    ({'name': 'x', 'duration': 1.0, 'actuators': [dict(BLOCK, rate=500.0)]},
     'duration and rate are shared'),
    ({'name': 'x', 'duration': 1.0, 'actuators': [dict(BLOCK, controllers=['gpio'])]},
     'runs one controller: variant'),
    ({'name': 'x', 'duration': 1.0, 'actuators': [dict(BLOCK, variant='ladrc')]},
     r"\(hip\): variant 'ladrc' is not a position controller"),
    ({'name': 'x', 'duration': 1.0, 'actuators': [dict(BLOCK, mode='torque')]},
     r'\(hip\): mode must be one of'),
    ({'name': 'x', 'duration': 1.0, 'actuators': [dict(BLOCK, noise_std_deg=[1.0])]},
     r'\(hip\): noise_std_deg needs 2 values'),
    ({'name': 'x', 'duration': 1.0,
      'actuators': [dict(BLOCK, controller={'obsrver_bandwidth': 3.0})]},
     r"\(hip\): unknown controller setting.*'observer_bandwidth'"),
    ({'name': 'x', 'duration': 1.0, 'actuators': [dict(BLOCK, plant={'I_L': -1.0})]},
     r'\(hip\): plant'),
    ({'name': 'x', 'duration': 1.0,
      'actuators': [dict(BLOCK, setpoint={'type': 'stair'})]}, r'\(hip\): setpoint'),
    ({'name': '', 'duration': 1.0, 'actuators': [BLOCK]}, 'name must be a non-empty'),
    (['hip'], 'must be a mapping'),
]


@pytest.mark.parametrize('data, message', BAD_FILES,
                         ids=[m.replace('\\', '') for _, m in BAD_FILES])   # conftest.py
def test_every_bad_file_is_one_input_error_naming_the_file_and_the_key(
        tmp_path, data, message):
    import yaml
    path = tmp_path / 'leg.yaml'
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(InputError, match=message) as caught:
        load_multi_scenario(path)
    assert str(caught.value).startswith(f'{path}: ')
    assert '\n' not in str(caught.value)


def test_a_missing_or_broken_file_names_it(tmp_path):
    with pytest.raises(InputError, match='no such scenario file'):
        load_multi_scenario(tmp_path / 'none.yaml')
    (tmp_path / 'tab.yaml').write_text('name: x\nactuators:\n\t- {name: a}\n')
    with pytest.raises(InputError, match='not valid YAML at line'):
        load_multi_scenario(tmp_path / 'tab.yaml')


def test_rate_and_duration_change_every_actuator_and_stay_checked():
    leg = load_multi_scenario(LEG)
    fast = leg.with_rate(2000.0).with_duration(0.5)
    assert fast.steps == 1000
    assert all(c.scenario.rate == 2000.0 and c.scenario.duration == 0.5
               for c in fast.actuators)
    with pytest.raises(InputError, match='limit of'):
        leg.with_rate(1e9)
    with pytest.raises(KeyError, match='no actuator'):
        leg.case('elbow')


def test_a_single_actuator_file_is_read_as_the_k_1_case_of_the_same_reader(tmp_path):
    single = tmp_path / 'one.yaml'
    single.write_text('name: one\nmode: force\nduration: 0.05\nseed: 3\n'
                      'controllers: [ladrc, model_eso]\n', encoding='utf-8')
    read = load_any_scenario(single)
    assert not read.k_form and len(read.actuators) == 1
    case = read.actuators[0]
    assert (case.name, case.variant) == (None, None)          # the single-actuator binding
    assert read.single == case.scenario == load_scenario(single)
    assert case.scenario.controllers == ('ladrc', 'model_eso')
    assert (read.name, read.duration, read.rate, read.steps) == ('one', 0.05, 1000.0, 50)
    leg = load_any_scenario(LEG)
    assert leg.k_form and leg.single is None and leg.names == load_multi_scenario(LEG).names


def test_a_single_scenarios_one_actuator_reads_like_a_k_block():
    block = {'mode': 'position', 'seed': 4, 'plant': {'I_L': 0.05}, 'noise_std_deg': [0.1, 0.2]}
    single = scenario_from_dict(dict(block, name='leg/hip', duration=0.05,
                                     controllers=['gpio']))
    multi = multi_scenario_from_dict({'name': 'leg', 'duration': 0.05,
                                      'actuators': [dict(block, name='hip', variant='gpio')]})
    assert multi.actuators[0].scenario == single
