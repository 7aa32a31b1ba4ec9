"""
All nodes in one executor (the bringup), every paper scenario, against the offline runner.

Lockstep is deterministic: the ROS path must reproduce ``core.runner.run_scenario`` to 1e-9
in every column (noise cases included: same seed, same draws per sample). Durations are
shortened; for each scenario one controller runs past the scenario's last event (setpoint
step, load step) so the events are compared too.
"""
from dataclasses import replace
import glob
import os

import numpy as np
import pytest

from sea_adrc_ros.core.profiles import profile_from_spec
from sea_adrc_ros.core.record import CSV_HEADER
from sea_adrc_ros.core.runner import run_scenario
from sea_adrc_ros.core.scenario import is_multi_actuator_file, load_scenario
from sea_adrc_ros.tools.bringup import CSV_COLUMNS, main as bringup_main, run_ros_scenario
from sea_adrc_ros.tools.sim import main as sim_main

HERE = os.path.dirname(os.path.abspath(__file__))
SCENARIOS = sorted(path for path in
                   glob.glob(os.path.join(HERE, '..', 'config', 'scenarios', '*.yaml'))
                   if not is_multi_actuator_file(path))   # K actuators: not one bringup
SHORT = 0.25   # [s] simulated, for the controllers after the first


def _cases():
    cases = []
    for path in SCENARIOS:
        sc = load_scenario(path)
        events = (profile_from_spec(sc.setpoint).breakpoints()
                  + profile_from_spec(sc.load_torque).breakpoints()
                  + profile_from_spec(sc.motor_torque).breakpoints())
        long = min(sc.duration, max(events, default=0.0) + 0.05)
        for i, variant in enumerate(sc.controllers):
            cases.append(pytest.param(path, variant, long if i == 0 else SHORT,
                                      id=f'{sc.name}-{variant}'))
    return cases


def test_every_scenario_is_covered():
    assert len(SCENARIOS) >= 7
    assert len(_cases()) >= 14


@pytest.mark.parametrize('path, variant, duration', _cases())
def test_ros_lockstep_equals_offline_runner(path, variant, duration, domain_id):
    scenario = replace(load_scenario(path), duration=duration)
    offline = run_scenario(scenario, variant)
    ros = run_ros_scenario(scenario, variant, domain_id=domain_id)
    n = scenario.steps
    # Lockstep: the plant sends sample k+1 only after the command for sample k arrived, so
    # every sample is answered and no keep-last queue can overflow, however loaded the
    # machine. A republish would mean a lost message or a step stalled > 0.5 s (the plant's
    # republish_after, wall time): generous, and the only time bound here.
    assert ros.steps == n and ros.configuration['plant_counters']['republished'] == 0
    for column in CSV_COLUMNS:
        a, b = offline.columns[column], ros.columns[column]
        assert len(b) == n and not np.isnan(b).any(), column
        np.testing.assert_allclose(b, a, rtol=0, atol=1e-9, err_msg=column)
    if duration > SHORT:   # the long case crossed the setpoint step: the loop did work
        assert np.abs(ros.columns['tau_m']).max() > 0
        assert np.ptp(ros.columns['setpoint']) > 0


def test_bringup_cli_writes_the_runner_columns_for_two_controllers(tmp_path, domain_id,
                                                                   monkeypatch):
    monkeypatch.setenv('ROS_DOMAIN_ID', str(domain_id))
    path = os.path.join(HERE, '..', 'config', 'scenarios', 'force_nominal.yaml')
    out = tmp_path / 'run.csv'
    code = bringup_main([path, '--controller', 'ladrc', '--controller', 'model_eso',
                         '--duration', '0.1', '--csv', str(out)])
    assert code == 0
    lines = out.read_text().splitlines()
    assert lines[0].split(',') == list(CSV_HEADER)
    assert len(lines) == 1 + 2 * 100
    assert {line.split(',')[0] for line in lines[1:]} == {'ladrc', 'model_eso'}
    # sea_sim writes the same header (one writer) and, noise-free, the same values
    offline = tmp_path / 'offline.csv'
    assert sim_main([path, '--controller', 'model_eso', '--csv', str(offline)]) == 0
    sim_lines = offline.read_text().splitlines()
    assert sim_lines[0] == lines[0]
    ros_rows = [line.split(',') for line in lines[1:] if line.startswith('model_eso,')]
    sim_rows = [line.split(',') for line in sim_lines[1:101]]
    np.testing.assert_allclose(np.array([r[1:] for r in ros_rows], float),
                               np.array([r[1:] for r in sim_rows], float), rtol=0, atol=1e-9)


def test_bringup_cli_reports_a_bad_scenario(tmp_path, capsys):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('name: x\nmode: speed\nduration: 1\n')
    assert bringup_main([str(bad)]) == 1          # bad input: one line, exit code 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(bad) in err[0] and 'speed' in err[0], err


def test_bringup_rejects_an_unknown_flag(capsys):
    """A mistyped option is an error, not silently ignored."""
    with pytest.raises(SystemExit) as exit_info:
        bringup_main(['config/scenarios/force_nominal.yaml', '--contoller', 'gpio'])
    assert exit_info.value.code == 2
    assert 'unrecognized arguments: --contoller' in capsys.readouterr().err


def test_a_single_scenario_binds_the_single_names_and_a_k_scenario_the_prefixed_ones():
    from sea_adrc_ros.core.scenario import load_multi_scenario
    from sea_adrc_ros.tools.bringup import (as_run, controller_parameters, plant_parameters,
                                            setpoint_parameters)
    single = load_scenario(SCENARIOS[0])
    names = {p.name for p in controller_parameters(single, 'ladrc')}
    assert 'actuators' not in names and {'rate', 'observer_bandwidth', 'soft_engage'} <= names
    assert {p.name for p in plant_parameters(single)} >= {'seed', 'sea.I_L', 'load_torque'}
    assert {p.name for p in setpoint_parameters(single)} >= {'profile', 'rate'}
    leg = load_multi_scenario(os.path.join(HERE, '..', 'config', 'scenarios',
                                           'leg_three_actuators.yaml'))
    k_names = {p.name for p in controller_parameters(leg)}
    assert {'actuators', 'rate', 'soft_engage', 'hip.observer_bandwidth'} <= k_names
    assert 'observer_bandwidth' not in k_names and 'hip.rate' not in k_names
    assert {p.name for p in plant_parameters(leg)} >= {'actuators', 'hip.seed', 'knee.sea.I_L'}
    assert {p.name for p in setpoint_parameters(leg)} >= {'actuators', 'hip.profile'}
    # one run: a single scenario needs its variant, a K one has its own
    assert as_run(single, 'ladrc').actuators[0].variant == 'ladrc'
    with pytest.raises(ValueError, match='needs the variant'):
        as_run(single)
    with pytest.raises(ValueError, match='each actuator its variant'):
        as_run(leg, 'ladrc')
