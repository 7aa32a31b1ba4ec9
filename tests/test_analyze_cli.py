"""
sea_analyze (issue 11, items 2 and 4): the JSON keys, the Bode figure, sweeps, bad input.

Run in-process through ``main`` (no ROS); the sweep uses one worker process so the test
does not compete for the cores.
"""
import csv
import json
from pathlib import Path

import pytest
from sea_adrc_ros.core import lti
from sea_adrc_ros.core.scenario import load_scenario
from sea_adrc_ros.tools.analyze import configuration, main, parse_sweep, sweep_grid

SCENARIOS = Path(__file__).resolve().parents[1] / 'config' / 'scenarios'

ISSUE_KEYS = ('stable', 'spectral_radius', 'gain_margin_db', 'phase_margin_deg',
              'delay_margin_s', 'sensitivity_peak', 'bandwidth_rad_s', 'noise_torque_rms',
              'noise_output_rms', 'stable_I_L_factor', 'stable_k_factor')
FORCE_ISSUE_KEYS = ('torque_bandwidth_rad_s', 'passive', 'passivity_violation_band_rad_s')


def test_json_holds_every_key_of_the_issue_per_variant_and_the_figure_is_written(
        tmp_path, capsys):
    out, png = tmp_path / 'force.json', tmp_path / 'force.png'
    assert main([str(SCENARIOS / 'force_noise.yaml'), '--json', str(out),
                 '--plot', str(png)]) == 0
    document = json.loads(out.read_text())
    assert set(document['controllers']) == {'model_eso', 'dob'}
    for variant, result in document['controllers'].items():
        for key in ISSUE_KEYS + FORCE_ISSUE_KEYS:
            assert key in result, (variant, key)
        assert result['stable'] is True
        assert len(result['stable_I_L_factor']) == 2
    assert png.stat().st_size > 10_000
    table = capsys.readouterr().out
    assert '| noise_torque_rms |' in table and '| model_eso | dob |' in table


def test_position_mode_has_no_force_criteria_and_controller_selects(tmp_path):
    out = tmp_path / 'position.json'
    assert main([str(SCENARIOS / 'position_inertia_mismatch.yaml'), '--controller', 'gpio',
                 '--json', str(out), '--no-robustness']) == 0
    result = json.loads(out.read_text())['controllers']['gpio']
    assert result['stable'] is False                       # the paper's x2 divergence
    assert 'torque_bandwidth_rad_s' not in result and 'stable_I_L_factor' not in result


def test_sweep_list_and_range_give_the_product_grid_as_csv_and_heat_maps(tmp_path, capsys):
    table, png = tmp_path / 'sweep.csv', tmp_path / 'sweep.png'
    assert main([str(SCENARIOS / 'position_noise.yaml'), '--controller', 'model_eso',
                 '--sweep', 'rate=500,1000', '--sweep', 'observer_bandwidth=20:40:10',
                 '--csv', str(table), '--plot', str(png), '--jobs', '1',
                 '--no-robustness', '--keys', 'noise_torque_rms,phase_margin_deg']) == 0
    rows = list(csv.DictReader(table.open()))
    assert [(float(r['rate']), float(r['observer_bandwidth'])) for r in rows] == \
        [(500.0, 20.0), (500.0, 30.0), (500.0, 40.0), (1000.0, 20.0), (1000.0, 30.0),
         (1000.0, 40.0)]
    noise = {(float(r['rate']), float(r['observer_bandwidth'])): float(r['noise_torque_rms'])
             for r in rows}
    # the paper's argument made quantitative: a faster observer lets more noise through
    assert noise[1000.0, 20.0] < noise[1000.0, 30.0] < noise[1000.0, 40.0]
    assert png.stat().st_size > 10_000
    assert 'design' in capsys.readouterr().out


def test_sweeps_of_model_and_plant_fields_agree_with_the_stable_factor_range():
    sc = load_scenario(SCENARIOS / 'position_nominal.yaml')
    base = lti.analyze(sc.controller_config('gpio'), sc.plant)
    lo, hi = base['stable_I_L_factor']                  # model I_L / plant I_L
    name, values = parse_sweep('plant.I_L=0.009,0.0125,0.03,0.045')
    for changes in sweep_grid([(name, values)]):
        config, plant = configuration(sc, 'gpio', changes)
        factor = config.model.I_L / plant.I_L
        stable = lti.analyze(config, plant, robustness=False)['stable']
        assert stable == (lo < factor < hi), (factor, lo, hi)
    # the controller's model doubled is the paper's diverging gpio (Figs 14-17)
    name, values = parse_sweep('model.I_L=0.045')
    config, plant = configuration(sc, 'gpio', sweep_grid([(name, values)])[0])
    assert config.model.I_L == 0.045 and plant.I_L == 0.0225
    assert lti.analyze(config, plant, robustness=False)['stable'] is False


@pytest.mark.parametrize('args, words', [
    (['--sweep', 'nonsense=1,2'], ['nonsense', 'not a setting']),
    (['--sweep', 'rate'], ['NAME=a,b,c']),
    (['--sweep', 'rate=1:0:1'], ['lo <= hi']),
    (['--sweep', 'rate=a,b'], ['numbers']),
    (['--sweep', 'eso_form=current,other'], ['current or predictor']),
    (['--controller', 'gpio'], ['gpio', 'not a force controller']),
    (['--csv', 'x.csv'], ['--csv', 'needs --sweep']),
    (['--keys', 'wrong'], ['--keys', 'wrong']),
    (['--jobs', '0'], ['--jobs']),
])
def test_bad_input_is_one_line_and_exit_code_1(args, words, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code = main([str(SCENARIOS / 'force_nominal.yaml'), *args])
    err = capsys.readouterr().err
    assert code == 1
    lines = [line for line in err.splitlines() if line]
    assert len(lines) == 1 and lines[0].startswith('sea_analyze: error:'), err
    for word in words:
        assert word in lines[0]
    assert list(tmp_path.iterdir()) == []


def test_a_missing_scenario_is_one_line(capsys, tmp_path):
    assert main([str(tmp_path / 'none.yaml')]) == 1
    assert 'none.yaml' in capsys.readouterr().err
