"""
sea_tune (issue 11, item 5): the tuned controller, run in simulation, meets its noise budget.

The params file it writes is read back through the one parameter table
(``ControllerConfig.from_settings``, what ``controller_node`` maps its parameters with) and
run by the offline runner with the same measurement noise; RMS(u - u_clean) must be within
the torque-noise budget (10 % allowed for one finite run).
"""
from pathlib import Path

import pytest
from sea_adrc_ros.core.config import ControllerConfig
from sea_adrc_ros.core.record import CONTROL_NOISE_METRIC
from sea_adrc_ros.core.runner import run_scenario
from sea_adrc_ros.core.scenario import scenario_from_dict
from sea_adrc_ros.tools.tune import main, passes, read_model
import yaml

SCENARIOS = Path(__file__).resolve().parents[1] / 'config' / 'scenarios'


def tuned_config(path) -> ControllerConfig:
    data = yaml.safe_load(Path(path).read_text())
    return ControllerConfig.from_settings(data['/**']['ros__parameters'])


@pytest.mark.parametrize('mode, variants, budget, held', [
    ('position', ['eladrc', 'model_eso'], 0.004, {}),
    ('force', ['model_eso', 'dob'], 0.003, {'feedforward_cutoff': 40.0,
                                            'q_filter_cutoff': 40.0}),
])
def test_the_tuned_controller_meets_the_torque_noise_budget_in_simulation(
        mode, variants, budget, held, tmp_path, capsys):
    out = tmp_path / 'tuned.yaml'
    args = ['--mode', mode, '--max-torque-noise', str(budget), '--noise-std-deg', '1.14',
            '--points', '5', '--jobs', '1', '--inertia-margin', '2', '--out', str(out)]
    for name, value in held.items():
        args += ['--setting', f'{name}={value}']
    for variant in variants:
        args += ['--controller', variant]
    assert main(args) == 0
    table = capsys.readouterr().out
    assert '| 1 |' in table and 'yes' in table
    config = tuned_config(out)
    assert config.mode == mode and config.variant in variants
    for name, value in held.items():
        assert getattr(config, name) == value
    scenario = scenario_from_dict({
        'name': 'tuned', 'mode': mode, 'duration': 6.0, 'rate': config.rate, 'seed': 5,
        'noise_std_deg': [1.14, 1.14],
        'controller': dict(held, observer_bandwidth=config.observer_bandwidth,
                           control_bandwidth=config.control_bandwidth),
        'setpoint': {'type': 'step', 'time': 1.0, 'initial': 0.0, 'final': 1.0},
        'load_torque': [{'type': 'step', 'time': 4.0, 'final': 0.5}],
        'controllers': [config.variant]})
    simulated = run_scenario(scenario, config.variant).metrics[CONTROL_NOISE_METRIC]
    assert simulated <= 1.10 * budget, (simulated, budget)
    header = out.read_text().splitlines()[0]
    predicted = float(header.split('predicted torque noise ')[1].split()[0])
    assert predicted <= budget
    assert simulated == pytest.approx(predicted, rel=0.10)


def test_budgets_reject_what_they_should():
    good = {'stable': True, 'noise_torque_rms': 0.001, 'phase_margin_deg': -48.0,
            'stable_I_L_factor': [0.01, 1000.0]}
    assert passes(good, 0.002, 30.0, 10.0) == (True, '')
    assert passes(dict(good, noise_torque_rms=0.003), 0.002, 30.0, 10.0)[1] == 'torque noise'
    assert passes(dict(good, phase_margin_deg=20.0), 0.002, 30.0, 10.0)[1] == 'phase margin'
    assert passes(dict(good, stable_I_L_factor=[0.2, 3.0]), 0.002, 30.0, 4.0)[1] == \
        'inertia margin'
    assert passes(dict(good, stable=False), 0.002, 30.0, 4.0)[1] == 'unstable'


def test_the_model_comes_from_a_params_file_or_a_scenario(tmp_path):
    params = tmp_path / 'identified.yaml'
    params.write_text('/**:\n  ros__parameters:\n    model.I_L: 0.05\n    model.k: 0.6\n')
    model = read_model(params)
    assert model.I_L == 0.05 and model.k == 0.6 and model.N == 20.0
    assert read_model(SCENARIOS / 'identify_open_loop.yaml').I_L == 0.035


@pytest.mark.parametrize('args, words', [
    (['--max-torque-noise', '0'], ['--max-torque-noise', '> 0']),
    (['--max-torque-noise', '1', '--inertia-margin', '0.5'], ['--inertia-margin']),
    (['--max-torque-noise', '1', '--controller', 'gpio'], ['gpio', 'not a force']),
    (['--max-torque-noise', '1', '--observer-range', '5'], ['--observer-range']),
    (['--max-torque-noise', '1', '--model', 'missing.yaml'], ['missing.yaml']),
    (['--max-torque-noise', '1', '--setting', 'rate=5'], ['--setting', 'NAME=VALUE']),
    (['--max-torque-noise', '1', '--setting', 'feedforward_cutoff=-1'], ['--setting']),
    (['--max-torque-noise', '1e-9', '--points', '2', '--controller', 'ladrc', '--jobs', '1'],
     ['no candidate meets the budgets']),
])
def test_bad_input_is_one_line_and_exit_code_1(args, words, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(args) == 1
    lines = [line for line in capsys.readouterr().err.splitlines() if line]
    assert len(lines) == 1 and lines[0].startswith('sea_tune: error:'), lines
    for word in words:
        assert word in lines[0]
