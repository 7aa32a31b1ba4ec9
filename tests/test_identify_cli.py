"""
``sea_identify`` on bags (issue 10): outputs a controller_node takes, and one line on bad bags.

The user bags are offline runs of ``config/scenarios/identify_open_loop.yaml`` written as the
recorder records them (``tests/_report_bags.py``); one bag is recorded by ``sea_bringup
--record`` itself, as a user would.
"""
from dataclasses import replace
import json
from pathlib import Path
import subprocess
import sys

from _report_bags import WALL_ORIGIN_NS, write_user_bag
import pytest
from sea_adrc_ros.core.config import ControllerConfig
from sea_adrc_ros.core.runner import run_scenario
from sea_adrc_ros.core.scenario import load_scenario, scenario_from_dict
from sea_adrc_ros.core.settings import CONTROLLER_SETTINGS
from sea_adrc_ros.tools.identify import main
import yaml

ROOT = Path(__file__).resolve().parents[1]
OPEN_LOOP = ROOT / 'config' / 'scenarios' / 'identify_open_loop.yaml'
CLOSED_LOOP = ROOT / 'config' / 'scenarios' / 'identify_closed_loop.yaml'
SIX = ('I_M', 'C_M', 'k', 'I_L', 'C_L', 'K_L')


def user_bag(path, duration=8.0, origin_ns=0, **changes):
    scenario = replace(load_scenario(OPEN_LOOP).with_duration(duration), **changes)
    record = run_scenario(scenario, 'open_loop')
    write_user_bag(path, scenario, record, origin_ns=origin_ns)
    return scenario


@pytest.fixture(scope='module')
def bags(tmp_path_factory):
    folder = tmp_path_factory.mktemp('identify')
    first = user_bag(folder / 'sim.mcap')
    user_bag(folder / 'wall.mcap', origin_ns=WALL_ORIGIN_NS, seed=8)
    return folder, first.plant


def test_two_bags_give_a_params_file_the_controller_takes(bags, tmp_path, capsys):
    folder, truth = bags
    out, block, fit_json, png = (tmp_path / n for n in ('p.yaml', 'b.yaml', 'f.json', 'f.png'))
    code = main([str(folder / 'sim.mcap'), str(folder / 'wall.mcap'), '--out', str(out),
                 '--scenario-out', str(block), '--json', str(fit_json), '--plot', str(png)])
    printed = capsys.readouterr()
    assert code == 0, printed.err
    params = yaml.safe_load(out.read_text())['/**']['ros__parameters']
    names = {s.name for s in CONTROLLER_SETTINGS}
    assert set(params) <= names and len(params) == 7
    config = ControllerConfig.from_settings(dict(params, mode='force', controller='model_eso'))
    for name in SIX:
        assert getattr(config.model, name) == pytest.approx(getattr(truth, name), rel=0.01)
    fit = json.loads(fit_json.read_text())
    assert len(fit['recordings']) == 2 and fit['warnings'] == []
    assert set(fit['standard_errors']) >= set(SIX) and fit['parameters']['N'] == 20.0
    scenario = scenario_from_dict({'name': 'x', 'mode': 'force', 'duration': 1.0,
                                   **yaml.safe_load(block.read_text())})
    assert scenario.controller_model.k == pytest.approx(truth.k, rel=0.01)
    assert png.read_bytes()[:4] == b'\x89PNG'
    assert 'k ' in printed.out and 'VAF' in printed.out


def test_fix_and_initial_values(bags, tmp_path, capsys):
    folder, truth = bags
    initial = tmp_path / 'initial.yaml'
    initial.write_text(yaml.safe_dump({'plant': dict(truth.as_dict(), k=0.5)}))
    fit_json = tmp_path / 'f.json'
    assert main([str(folder / 'sim.mcap'), '--initial', str(initial), '--fix', 'K_L=0.3',
                 '--json', str(fit_json)]) == 0
    fit = json.loads(fit_json.read_text())
    assert 'K_L' not in fit['free'] and fit['parameters']['K_L'] == 0.3
    assert fit['parameters']['k'] == pytest.approx(truth.k, rel=0.01)
    capsys.readouterr()


def test_coulomb_friction_flag_estimates_the_friction_and_writes_it_for_scenarios(
        tmp_path, capsys):
    truth = user_bag(tmp_path / 'friction.mcap', coulomb_friction=5e-4).plant
    block, fit_json = tmp_path / 'b.yaml', tmp_path / 'f.json'
    assert main([str(tmp_path / 'friction.mcap'), '--coulomb-friction', '--scenario-out',
                 str(block), '--json', str(fit_json)]) == 0
    printed = capsys.readouterr().out
    fit = json.loads(fit_json.read_text())
    assert fit['coulomb_friction'] == pytest.approx(5e-4, rel=0.02)
    assert fit['parameters']['C_M'] == pytest.approx(truth.C_M, rel=0.05)
    assert 'F_c' in printed and 'Coulomb friction' in printed
    scenario = scenario_from_dict({'name': 'x', 'mode': 'force', 'duration': 1.0,
                                   **yaml.safe_load(block.read_text())})
    assert scenario.coulomb_friction == pytest.approx(5e-4, rel=0.02)


@pytest.mark.parametrize('case, words', [
    ('missing', 'no such bag'),
    ('garbage', 'sea_identify: error: '),
    ('no_torque', 'no torque commands'),
    ('short', 'too short'),
    ('constant', 'no excitation'),
    ('bad_fix', "'X' is not a parameter"),
])
def test_bad_or_unsuitable_bags_end_in_one_line(case, words, tmp_path, capsys):
    bag = tmp_path / 'bag.mcap'
    args = [str(bag)]
    if case == 'garbage':
        bag.write_bytes(b'not a bag at all' * 10)
    elif case == 'no_torque':
        scenario = load_scenario(OPEN_LOOP).with_duration(1.0)
        write_user_bag(bag, scenario, run_scenario(scenario, 'open_loop'), transient=1000)
    elif case == 'short':
        user_bag(bag, duration=0.3)
    elif case == 'constant':
        user_bag(bag, duration=1.0, setpoint=0.01)
    elif case == 'bad_fix':
        args += ['--fix', 'X']
    if case == 'bad_fix':
        with pytest.raises(SystemExit) as stop:
            main(args)
        assert stop.value.code == 2                      # argparse: usage, then the error
        assert words in capsys.readouterr().err.strip().splitlines()[-1]
        return
    assert main(args) == 1
    err = capsys.readouterr().err.strip()
    assert words in err and len(err.splitlines()) == 1, err


def test_version_and_help_create_nothing(tmp_path):
    for flag in ('--version', '--help'):
        done = subprocess.run([sys.executable, '-m', 'sea_adrc_ros.tools.identify', flag],
                              capture_output=True, text=True, cwd=tmp_path, timeout=60)
        assert done.returncode == 0 and 'sea_identify' in done.stdout
    assert list(tmp_path.iterdir()) == []


def test_a_bag_recorded_by_sea_bringup_identifies_its_plant(tmp_path, ros_env):
    bag = tmp_path / 'closed_loop.mcap'
    done = subprocess.run([sys.executable, '-m', 'sea_adrc_ros.tools.bringup', str(CLOSED_LOOP),
                           '--record', str(bag), '--duration', '6'], capture_output=True,
                          text=True, env=ros_env, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    out = tmp_path / 'identified.yaml'
    done = subprocess.run([sys.executable, '-m', 'sea_adrc_ros.tools.identify', str(bag),
                           '--out', str(out)], capture_output=True, text=True, timeout=600,
                          env=ros_env)
    assert done.returncode == 0, done.stderr[-3000:]
    params = yaml.safe_load(out.read_text())['/**']['ros__parameters']
    truth = load_scenario(CLOSED_LOOP).plant
    for name in SIX:
        assert params[f'model.{name}'] == pytest.approx(getattr(truth, name), rel=0.02), name
