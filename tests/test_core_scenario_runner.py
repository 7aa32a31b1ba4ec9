"""Core (no ROS): scenario validation, the offline runner's columns and metric windows."""
import ast
import math
import time

import numpy as np
import pytest
from sea_adrc_ros.core.config import ControllerConfig
from sea_adrc_ros.core.controllers import SeaController
from sea_adrc_ros.core.errors import InputError
from sea_adrc_ros.core.metrics import compute_metrics
from sea_adrc_ros.core.params import SeaParameters
from sea_adrc_ros.core.plant import SeaPlant
from sea_adrc_ros.core.profiles import profile_from_spec
from sea_adrc_ros.core.runner import (closed_loop, CSV_COLUMNS, metrics_of, run_closed_loop,
                                      run_scenario)
from sea_adrc_ros.core.scenario import (BYTES_PER_STEP, check_run_size, load_scenario, MAX_STEPS,
                                        Scenario, scenario_from_dict, SCENARIO_KEYS)
from sea_adrc_ros.core.settings import VARIANTS

BASE = {'name': 'case', 'mode': 'force', 'duration': 0.05}
ONE_SECOND = dict(BASE, duration=1.0)


def test_a_minimal_scenario_gets_the_documented_defaults():
    sc = scenario_from_dict(dict(BASE))
    assert (sc.name, sc.mode, sc.duration, sc.rate, sc.seed) == ('case', 'force', 0.05,
                                                                 1000.0, 0)
    assert sc.description == '' and sc.controller == {} and sc.source is None
    assert sc.plant == SeaParameters() and sc.controller_model == SeaParameters()
    assert sc.noise_std_deg == (0.0, 0.0) and sc.initial_state == (0.0, 0.0, 0.0, 0.0)
    assert sc.controllers == VARIANTS['force']
    assert sc.setpoint is None and sc.load_torque is None and sc.motor_torque is None
    assert scenario_from_dict({**BASE, 'mode': 'position'}).controllers == VARIANTS['position']
    assert isinstance(sc, Scenario)


def test_every_field_is_taken_and_converted():
    data = {**BASE, 'duration': 2, 'rate': 500, 'seed': '7', 'description': 42,
            'plant': {'I_L': 0.05}, 'controller_model': {'k': 0.5},
            'controller': {'observer_bandwidth': 30.0}, 'setpoint': 0.2,
            'load_torque': {'type': 'step', 'time': 1.0, 'final': 0.1},
            'motor_torque': 1e-4, 'noise_std_deg': [1, 2], 'initial_state': [1, 2, 3, 4],
            'controllers': ['model_eso']}
    sc = scenario_from_dict(data, source='here.yaml')
    assert (sc.duration, sc.rate, sc.seed, sc.description) == (2.0, 500.0, 7, '42')
    assert type(sc.duration) is float and type(sc.rate) is float
    assert sc.plant.I_L == 0.05 and sc.plant.k == 0.48
    # the controller's model starts from the (overridden) plant, then its own overrides
    assert sc.controller_model.I_L == 0.05 and sc.controller_model.k == 0.5
    assert sc.controller == {'observer_bandwidth': 30.0} and sc.controller is not data[
        'controller']
    assert (sc.setpoint, sc.motor_torque) == (0.2, 1e-4)
    assert sc.load_torque == {'type': 'step', 'time': 1.0, 'final': 0.1}
    assert sc.noise_std_deg == (1.0, 2.0) and sc.initial_state == (1.0, 2.0, 3.0, 4.0)
    assert sc.controllers == ('model_eso',) and sc.source == 'here.yaml'
    assert sc.steps == 1000


def test_steps_round_to_the_nearest_period_and_configs_follow_the_rate():
    assert scenario_from_dict({**BASE, 'duration': 0.0029}).steps == 3     # 2.9 periods
    assert scenario_from_dict({**BASE, 'duration': 0.0031}).steps == 3
    sc = scenario_from_dict({**BASE, 'controller': {'control_bandwidth': 5.0},
                             'controller_model': {'N': 10.0}})
    cfg = sc.controller_config('dob')
    assert (cfg.mode, cfg.variant, cfg.rate, cfg.control_bandwidth) == ('force', 'dob',
                                                                        1000.0, 5.0)
    assert cfg.observer_bandwidth == 40.0 and cfg.model.N == 10.0
    assert sc.controller_config('dob', rate=250).rate == 250.0
    assert sc.controller == {'control_bandwidth': 5.0}      # not changed by a config
    slow = sc.with_rate(200)
    assert slow.rate == 200.0 and type(slow.rate) is float and sc.rate == 1000.0
    assert slow.steps == 10 and slow.controller_config('ladrc').rate == 200.0


@pytest.mark.parametrize('data,words', [
    ([('name', 'x')], 'a scenario must be a mapping'),
    ({**BASE, 'rat': 1, 'zz': 2}, r"unknown scenario key\(s\) \['rat', 'zz'\]; known: "
                                  r"\['controller', 'controller_model'"),
    ({'mode': 'force', 'duration': 1}, r"scenario needs 'name' \(scenario name\)"),
    ({'name': 'x', 'duration': 1}, r"scenario needs 'mode' \(force \| position\)"),
    ({'name': 'x', 'mode': 'force'}, r"scenario needs 'duration' \(simulated time \[s\]\)"),
    ({**BASE, 'mode': 'torque'}, r"scenario mode must be one of \['force', 'position'\], "
                                 r"got 'torque'"),
    ({**BASE, 'duration': 0}, 'scenario duration must be > 0 s, got 0.0'),
    ({**BASE, 'duration': -1}, 'scenario duration must be > 0 s'),
    ({**BASE, 'duration': math.inf}, 'scenario duration must be > 0 s, got inf'),
    ({**BASE, 'duration': math.nan}, 'scenario duration must be > 0 s'),
    ({**BASE, 'rate': 0}, 'scenario rate must be > 0 Hz, got 0.0'),
    ({**BASE, 'rate': math.inf}, 'scenario rate must be > 0 Hz'),
    ({**BASE, 'controllers': ['ladrc', 'gpio']},
     r"controller 'gpio' is not a force controller; choose from \['ladrc', 'model_eso', "
     r"'split_eso', 'dob', 'tdc'\]"),
    ({**BASE, 'noise_std_deg': [1.0]}, 'noise_std_deg needs 2 values, initial_state 4'),
    ({**BASE, 'initial_state': [0, 0, 0]}, 'noise_std_deg needs 2 values, initial_state 4'),
    ({**BASE, 'setpoint': {'type': 'ramp'}}, 'profile type must be one of'),
    ({**BASE, 'load_torque': {'type': 'step', 'tim': 1}}, 'unknown field'),
    ({**BASE, 'motor_torque': 'big'}, 'cannot build a profile'),
    ({**BASE, 'plant': {'k': -1}}, 'k must be > 0'),
    ({**BASE, 'controller_model': {'J': 1}}, 'unknown SEA parameter'),
    ({**BASE, 'controllers': ['dob'], 'controller': {'q_filter_cutoff': 5000.0}},
     r'scenario case, controller dob: q_filter_cutoff 5000 rad/s is at or beyond the Nyquist'),
])
def test_invalid_scenarios_are_rejected_with_the_reason(data, words):
    with pytest.raises(ValueError, match=words):
        scenario_from_dict(data)


def test_empty_optional_sections_mean_defaults():
    sc = scenario_from_dict({**BASE, 'plant': None, 'controller_model': {}, 'controller': None,
                             'controllers': [], 'noise_std_deg': None, 'initial_state': []})
    assert sc.plant == SeaParameters() and sc.controllers == VARIANTS['force']
    assert sc.noise_std_deg == (0.0, 0.0) and sc.initial_state == (0.0,) * 4
    assert sc.controller == {}
    assert set(SCENARIO_KEYS) >= {'name', 'mode', 'duration', 'rate', 'controllers'}


def test_load_scenario_reads_yaml_and_records_its_source(tmp_path):
    path = tmp_path / 'case.yaml'
    path.write_text('name: tiny\nmode: position\nduration: 0.01\nrate: 500\n'
                    'controllers: [eladrc]\nsetpoint: {type: step, time: 0.002, final: 0.1}\n')
    sc = load_scenario(path)
    assert (sc.name, sc.mode, sc.steps, sc.controllers) == ('tiny', 'position', 5, ('eladrc',))
    assert sc.source == str(path)
    load_scenario(str(path))                                   # a str path works too


def _plant_and_controller(**plant_args):
    sc = scenario_from_dict(BASE)
    controller = SeaController(sc.controller_config('model_eso'))
    return SeaPlant(SeaParameters(), 1e-3, **plant_args), controller


def test_runner_columns_mean_what_the_csv_header_says():
    load = {'type': 'step', 'time': 0.01, 'final': 0.3}
    plant, controller = _plant_and_controller(load_torque=load, motor_torque=2e-4,
                                              x0=[0.2, 0.005, 0.0, 0.0])
    setpoint = {'type': 'step', 'time': 0.005, 'final': 0.1}
    columns, estimates = run_closed_loop(plant, controller, setpoint, 20)
    assert tuple(columns) == CSV_COLUMNS
    assert all(columns[name].shape == (20,) for name in CSV_COLUMNS)
    p = SeaParameters()
    np.testing.assert_allclose(columns['t'], np.arange(20) * 1e-3, atol=1e-15)
    assert columns['theta_m'][0] == 0.2 and columns['theta_l'][0] == 0.005   # sampled first
    np.testing.assert_array_equal(columns['setpoint'], np.where(np.arange(20) >= 5, 0.1, 0.0))
    np.testing.assert_allclose(columns['tau_spring'],
                               p.k * (columns['theta_m'] / p.N - columns['theta_l']))
    np.testing.assert_array_equal(columns['tau_load'], np.where(np.arange(20) >= 10, 0.3, 0.0))
    np.testing.assert_array_equal(columns['f2_true'], columns['tau_load'] / p.I_L)
    np.testing.assert_allclose(columns['f1_true'], 2e-4 / p.I_M)
    np.testing.assert_array_equal(columns['theta_m_meas'], columns['theta_m'])   # no noise
    np.testing.assert_array_equal(columns['theta_l_meas'], columns['theta_l'])
    assert columns['omega_m'][0] == 0.0 and columns['omega_l'][5] > 0.0
    # row k+1 is the plant after applying row k's torque for one period
    check = SeaPlant(SeaParameters(), 1e-3, load_torque=load, motor_torque=2e-4,
                     x0=[0.2, 0.005, 0.0, 0.0])
    for k in range(19):
        check.step(columns['tau_m'][k])
        np.testing.assert_allclose(check.x, [columns[n][k + 1] for n in
                                             ('theta_m', 'theta_l', 'omega_m', 'omega_l')],
                                   rtol=1e-12, atol=1e-15)
    assert estimates.shape == (20, len(controller.estimate_names))
    assert np.all(np.isfinite(estimates))
    assert plant.t == pytest.approx(0.02, abs=1e-15)


def test_runner_measures_with_noise_and_reports_progress():
    plant, controller = _plant_and_controller(noise_std_deg=(1.0, 2.0), seed=1)
    calls = []
    columns, _ = run_closed_loop(plant, controller, 0.0, 2001,
                                 progress=lambda k, n: calls.append((k, n)))
    assert calls == [(0, 2001), (1000, 2001), (2000, 2001)]
    noise = np.rad2deg(np.column_stack([columns['theta_m_meas'] - columns['theta_m'],
                                        columns['theta_l_meas'] - columns['theta_l']]))
    # 2001 samples: the std estimate has a relative standard error of 1/sqrt(2 n) = 1.6 %
    np.testing.assert_allclose(noise.std(axis=0), [1.0, 2.0], rtol=0.08)


def test_runner_stops_recording_when_the_plant_state_diverges():
    plant, controller = _plant_and_controller(x0=[2e9, 0.0, 0.0, 0.0])
    columns, estimates = run_closed_loop(plant, controller, 0.0, 5)
    assert all(np.all(np.isnan(columns[n])) for n in CSV_COLUMNS)
    assert np.all(np.isnan(estimates)) and controller.steps == 0
    plant, controller = _plant_and_controller(x0=[1e9, 0.0, 0.0, 0.0])   # at the bound: runs
    columns, _ = run_closed_loop(plant, controller, 0.0, 1)
    assert columns['theta_m'][0] == 1e9 and controller.steps == 1
    plant, controller = _plant_and_controller(x0=[0.0, -2e9, 0.0, 0.0])  # |x|, either sign
    assert np.isnan(run_closed_loop(plant, controller, 0.0, 1)[0]['t'][0])


def test_run_scenario_result_and_the_metric_window_at_the_next_event():
    data = {**BASE, 'duration': 0.3, 'controllers': ['model_eso'],
            'setpoint': {'type': 'step', 'time': 0.05, 'final': 0.2},
            'motor_torque': {'type': 'step', 'time': 0.02, 'final': 1e-4},   # before: ignored
            'load_torque': [{'type': 'step', 'time': 0.2, 'final': 0.3},
                            {'type': 'step', 'time': 0.25, 'final': 0.1}],
            'initial_state': [0.1, 0.0, 0.0, 0.0]}
    sc = scenario_from_dict(data)
    start = time.perf_counter()
    result = run_scenario(sc, 'model_eso')
    assert 0.0 < result.wall_time <= time.perf_counter() - start
    assert (result.scenario, result.controller, result.mode) == ('case', 'model_eso', 'force')
    assert result.columns['theta_m'][0] == 0.1                         # the initial state
    assert result.columns['f1_true'][-1] == pytest.approx(1e-4 / SeaParameters().I_M)
    assert result.estimate_names == SeaController(sc.controller_config('model_eso')
                                                  ).estimate_names
    assert len(result.columns['t']) == 300
    c = result.columns
    np.testing.assert_array_equal(result.output, c['tau_spring'])
    np.testing.assert_array_equal(result.estimate('f2'),
                                  result.estimates[:, result.estimate_names.index('f2')])
    e = c['setpoint'] - c['tau_spring']
    after = c['t'] >= 0.2 - 1e-12
    assert result.metrics['disturbance_peak_error'] == pytest.approx(np.max(np.abs(e[after])))
    expected = compute_metrics(c['t'], c['tau_spring'], c['setpoint'], c['tau_m'],
                               window_end=0.2, disturbance_time=0.2)
    assert result.metrics == pytest.approx(expected)
    assert metrics_of(result, sc) == pytest.approx(expected)
    faster = run_scenario(sc, 'model_eso', rate=500)
    assert len(faster.columns['t']) == 150 and faster.columns['t'][1] == pytest.approx(2e-3)


def test_run_scenario_without_a_setpoint_step_has_no_window_and_its_seed_decides_noise():
    sc = scenario_from_dict({**BASE, 'duration': 0.02, 'mode': 'position', 'setpoint': 0.1,
                             'load_torque': {'type': 'step', 'time': 0.01, 'final': 0.1},
                             'noise_std_deg': [1.0, 1.0], 'seed': 5,
                             'controllers': ['eladrc']})
    result = run_scenario(sc, 'eladrc')
    np.testing.assert_array_equal(result.output, result.columns['theta_l'])
    assert math.isnan(result.metrics['overshoot_pct'])
    assert math.isnan(result.metrics['disturbance_peak_error'])    # no window: no event time
    again = run_scenario(sc, 'eladrc')
    other = run_scenario(sc, 'eladrc', seed=6)
    np.testing.assert_array_equal(again.columns['theta_l_meas'],
                                  result.columns['theta_l_meas'])
    assert not np.array_equal(other.columns['theta_l_meas'], result.columns['theta_l_meas'])
    plant = SeaPlant(SeaParameters(), 1e-3, noise_std_deg=(1.0, 1.0), seed=5)
    assert plant.measure()[1] == result.columns['theta_l_meas'][0]      # the scenario's seed


# -- messages for unknown keys and oversized runs, with_duration and with_rate, written out
# by hand (mutation kills: the closest-key hint, the memory in binary units, the copies)


def _message(call, *args):
    with pytest.raises(InputError) as error:
        call(*args)
    return str(error.value)


def test_unknown_keys_are_listed_sorted_with_the_closest_known_one():
    message = _message(scenario_from_dict, dict(ONE_SECOND, durration=2.0, zzz=1))
    assert message.startswith("unknown scenario key(s) ['durration', 'zzz']; known: ['")
    known = ast.literal_eval(message.split('; known: ')[1].split(' (did you mean')[0])
    assert known == sorted(known) and {'controllers', 'duration', 'rate'} <= set(known)
    assert message.endswith("(did you mean 'duration' for 'durration'?)")
    # no close match: no hint at all
    plain = _message(scenario_from_dict, dict(ONE_SECOND, zzz=1))
    assert plain.endswith("']") and 'did you mean' not in plain
    two = _message(scenario_from_dict, dict(ONE_SECOND, rat=1.0, seeds=2))
    assert two.endswith("(did you mean 'rate' for 'rat', 'seed' for 'seeds'?)")
    setting = _message(scenario_from_dict, dict(ONE_SECOND, controller={'torque_limt': 1.0}))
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
    scenario = scenario_from_dict(dict(ONE_SECOND, rate=500.0))
    longer = scenario.with_duration(4)
    assert (longer.duration, longer.rate, longer.steps) == (4.0, 500.0, 2000)
    assert isinstance(longer.duration, float) and scenario.duration == 1.0
    assert _message(scenario.with_duration, 0.0) == 'scenario duration must be > 0 s, got 0.0'
    assert _message(scenario.with_duration, 'long') == \
        "scenario duration must be a number > 0 s, got 'long'"
    assert _message(scenario.with_duration, 1e5).startswith('100000 s at 500 Hz is 5e+07 steps')


def test_with_rate_names_the_rate_and_its_unit():
    scenario = scenario_from_dict(ONE_SECOND)
    assert scenario.with_rate(2000).rate == 2000.0
    assert _message(scenario.with_rate, -1) == 'scenario rate must be > 0 Hz, got -1.0'
    assert _message(scenario.with_rate, None) == 'scenario rate must be a number > 0 Hz, got None'


# -- the one closed loop: K = 1 is the controller's own step, K > 1 one bank ---------------
def _plain_loop(plant, controller, profile, steps):
    """Run the closed loop written out by hand: measure, setpoint, step, apply (the oracle)."""
    torques = []
    for _ in range(steps):
        t = plant.t
        u = controller.step(plant.measure(), profile.value(t))
        torques.append(u)
        plant.step(u)
    return np.array(torques)


def _pair(variant, mode='force', seed=2):
    config = ControllerConfig.default(mode, variant=variant)
    return (SeaPlant(SeaParameters(), config.dt, noise_std_deg=(0.2, 0.2), seed=seed),
            SeaController(config))


def test_the_closed_loop_of_one_actuator_is_its_controllers_own_step():
    spec = {'type': 'step', 'time': 0.01, 'final': 0.5}
    plant, controller = _pair('model_eso')
    (columns, estimates), = closed_loop([plant], [controller], [spec], 300)
    plant, controller = _pair('model_eso')
    expected = _plain_loop(plant, controller, profile_from_spec(spec), 300)
    assert np.array_equal(columns['tau_m'], expected)        # bit for bit
    plant, controller = _pair('model_eso')
    single, _ = run_closed_loop(plant, controller, spec, 300)
    assert all(np.array_equal(single[k], columns[k], equal_nan=True) for k in columns)


def test_the_closed_loop_of_k_actuators_is_each_run_alone_to_rounding():
    spec = {'type': 'step', 'time': 0.01, 'final': 0.3}
    variants = [('force', 'ladrc'), ('position', 'gpio'), ('force', 'split_eso')]
    pairs = [_pair(v, m, seed=i) for i, (m, v) in enumerate(variants)]
    runs = closed_loop([p for p, _ in pairs], [c for _, c in pairs], [spec] * 3, 400)
    for i, (m, v) in enumerate(variants):
        plant, controller = _pair(v, m, seed=i)
        alone = _plain_loop(plant, controller, profile_from_spec(spec), 400)
        assert np.allclose(runs[i][0]['tau_m'], alone, rtol=0, atol=1e-9 * np.abs(alone).max())
