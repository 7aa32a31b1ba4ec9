"""Core (no ROS): the offline runner CLI, scenario files, and that the core never needs rclpy."""
import csv
import os
from pathlib import Path
import subprocess
import sys

import pytest

from sea_adrc_ros.core.runner import CSV_COLUMNS
from sea_adrc_ros.core.scenario import load_scenario, scenario_from_dict
from sea_adrc_ros.tools.sim import main

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / 'config' / 'scenarios'
PAPER_CASES = ['force_nominal', 'force_dob_comparison', 'force_inertia_mismatch', 'force_noise',
               'position_nominal', 'position_inertia_mismatch', 'position_noise']


def test_every_paper_case_is_a_scenario_file_with_its_comparison():
    expected = {'force_nominal': {'ladrc', 'model_eso'}, 'force_dob_comparison': {'dob'},
                'force_noise': {'dob'}, 'position_nominal': {'eladrc', 'gpio', 'gpio_steady'},
                'position_inertia_mismatch': {'eladrc', 'gpio_steady'},
                'position_noise': {'eladrc', 'model_eso'},
                'force_inertia_mismatch': {'model_eso'}}
    for name in PAPER_CASES:
        scenario = load_scenario(SCENARIOS / f'{name}.yaml')
        assert scenario.name == name
        assert expected[name] <= set(scenario.controllers)
    assert load_scenario(SCENARIOS / 'force_inertia_mismatch.yaml').controller_model.I_L == 2.25
    assert load_scenario(SCENARIOS / 'position_inertia_mismatch.yaml').controller_model.I_L \
        == 0.045
    assert load_scenario(SCENARIOS / 'position_noise.yaml').controller[
        'observer_bandwidth'] == 20.0
    assert load_scenario(SCENARIOS / 'force_noise.yaml').noise_std_deg == (1.14, 1.14)


def test_sim_cli_prints_metrics_and_writes_csv_and_plot(tmp_path, capsys):
    out_csv, out_png = tmp_path / 'run.csv', tmp_path / 'run.png'
    code = main([str(SCENARIOS / 'force_nominal.yaml'), '--controller', 'ladrc',
                 '--controller', 'model_eso', '--rate', '500', '--csv', str(out_csv),
                 '--plot', str(out_png)])
    assert code == 0
    table = capsys.readouterr().out
    assert 'RMS err' in table and 'ladrc' in table and 'model_eso' in table
    with out_csv.open() as stream:
        rows = list(csv.DictReader(stream))
    assert set(CSV_COLUMNS) | {'controller'} <= set(rows[0])
    assert len(rows) == 2 * 6.0 * 500
    assert {r['controller'] for r in rows} == {'ladrc', 'model_eso'}
    t = [float(r['t']) for r in rows if r['controller'] == 'ladrc']
    assert t[1] - t[0] == pytest.approx(1 / 500)
    last = rows[-1]
    spring = 0.48 * (float(last['theta_m']) / 20 - float(last['theta_l']))
    assert float(last['tau_spring']) == pytest.approx(spring)
    assert out_png.stat().st_size > 20000 and out_png.read_bytes()[:4] == b'\x89PNG'


def test_sim_cli_prints_the_design_of_an_open_loop_scenario(capsys):
    # --design on the identification scenario once ended in an AttributeError after the run
    # (the summary read a spectral radius that open_loop controllers never compute)
    code = main([str(SCENARIOS / 'identify_open_loop.yaml'), '--rate', '250', '--design'])
    out = capsys.readouterr().out
    assert code == 0
    assert 'force open_loop at 250 Hz' in out
    assert '  open loop: the setpoint is the motor torque, no closed loop to check' in out


def test_sim_cli_rejects_a_bad_scenario_with_a_message(tmp_path, capsys):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('name: x\nmode: force\nduration: 1\ncontrollers: [gpio]\n')
    assert main([str(bad)]) == 1                 # bad input: one line, exit code 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and 'not a force controller' in err[0] and str(bad) in err[0], err


def test_scenario_keys_are_validated():
    with pytest.raises(ValueError, match='unknown scenario key'):
        scenario_from_dict({'name': 'x', 'mode': 'force', 'duration': 1, 'durration': 2})
    with pytest.raises(ValueError, match='Nyquist'):
        scenario_from_dict({'name': 'x', 'mode': 'force', 'duration': 1, 'rate': 20})


def test_console_script_and_module_entry_run(tmp_path):
    script = Path(sys.executable).with_name('sea_sim')
    for command in ([str(script)], [sys.executable, '-m', 'sea_adrc_ros.tools.sim']):
        done = subprocess.run(command + [str(SCENARIOS / 'position_noise.yaml'), '--controller',
                                         'model_eso', '--rate', '250'],
                              capture_output=True, text=True, timeout=120)
        assert done.returncode == 0, done.stderr
        assert 'model_eso' in done.stdout


def test_the_core_imports_and_runs_with_rclpy_unavailable():
    code = (
        'import sys\n'
        'class Block:\n'
        '    def find_spec(self, name, path=None, target=None):\n'
        '        if name.split(".")[0] == "rclpy":\n'
        '            raise ImportError("rclpy blocked by the test")\n'
        'sys.meta_path.insert(0, Block())\n'
        'from sea_adrc_ros.core.config import ControllerConfig\n'
        'from sea_adrc_ros.core.controllers import make_controller\n'
        'from sea_adrc_ros.core.runner import run_scenario\n'
        'from sea_adrc_ros.core.scenario import load_scenario\n'
        'import sea_adrc_ros.tools.sim\n'
        'import sea_adrc_ros.core.safety, sea_adrc_ros.core.health, sea_adrc_ros.core.tdc\n'
        f'r = run_scenario(load_scenario({str(SCENARIOS / "force_nominal.yaml")!r}), "ladrc")\n'
        'assert not r.metrics["diverged"]\n'
        'assert not [m for m in sys.modules if m.startswith("rclpy")]\n'
        'print("ok")\n')
    done = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                          timeout=120, env={**os.environ, 'PYTHONPATH': str(ROOT)})
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == 'ok'


def test_metrics_of_a_run_that_diverged_part_way():
    """A diverged run leaves NaN rows; the metrics must still come out (diverged=yes)."""
    import numpy as np
    from sea_adrc_ros.core.metrics import compute_metrics
    t = np.arange(10) * 0.1
    setpoint = np.array([0.5, 0.5, 1.0, 1.0, 1.0, 1.0, np.nan, np.nan, np.nan, np.nan])
    output = np.array([0.0, 0.4, 0.8, 1.2, 5e3, 1e6, np.nan, np.nan, np.nan, np.nan])
    metrics = compute_metrics(t, output, setpoint, np.ones(10))
    assert metrics['diverged'] is True
    assert metrics['overshoot_pct'] > 100
