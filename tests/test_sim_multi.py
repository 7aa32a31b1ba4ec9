"""
``sea_sim`` on a K-actuator scenario (issue 12): per-actuator metrics, files and report.

Everything goes through the command line (``main()`` and the console script), as a user
runs it; the oracle of the numbers is the core's ``run_multi_scenario`` and, per actuator,
the single-actuator runner.
"""
import csv
import json
from pathlib import Path
import re
import subprocess
import sys

import numpy as np
import pytest
from sea_adrc_ros.core.record import CSV_HEADER
from sea_adrc_ros.core.runner import run_multi_scenario, run_scenario
from sea_adrc_ros.core.scenario import load_multi_scenario
from sea_adrc_ros.tools.sim import actuator_output_path, main

SCENARIOS = Path(__file__).resolve().parents[1] / 'config' / 'scenarios'
LEG = SCENARIOS / 'leg_three_actuators.yaml'
NAMES = ('hip', 'knee', 'ankle')


@pytest.fixture(scope='module')
def leg_outputs(tmp_path_factory):
    """Run ``sea_sim`` once on the leg at 500 Hz with every output; return what it made."""
    folder = tmp_path_factory.mktemp('leg')
    argv = [str(LEG), '--rate', '500', '--csv', str(folder / 'leg.csv'),
            '--plot', str(folder / 'leg.png'), '--report', str(folder / 'report')]
    done = subprocess.run([sys.executable, '-m', 'sea_adrc_ros.tools.sim', *argv],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    return folder, done.stdout, done.stderr


def test_metrics_are_printed_per_actuator_with_the_cores_values(leg_outputs):
    _, out, err = leg_outputs
    records = run_multi_scenario(load_multi_scenario(LEG).with_rate(500.0))
    lines = out.splitlines()
    assert lines[0] == 'scenario leg_three_actuators'
    assert lines[1].startswith('actuator/controller')
    rows = {line.split()[0]: line.split()[1:] for line in lines[3:]}
    assert list(rows) == [r.label for r in records.values()]
    assert list(rows) == ['hip/model_eso', 'knee/eladrc', 'ankle/split_eso']
    for record in records.values():    # first metric column: RMS err, 4 significant digits
        assert float(rows[record.label][0]) == pytest.approx(record.metrics['rms_error'],
                                                             rel=1e-3)
    assert '3 actuators: 2000 steps' in err and 'Traceback' not in err


def test_one_csv_per_actuator_holds_that_actuators_run(leg_outputs):
    folder, _, _ = leg_outputs
    leg = load_multi_scenario(LEG).with_rate(500.0)
    records = run_multi_scenario(leg)
    assert sorted(p.name for p in folder.glob('*.csv')) == sorted(
        f'leg_{n}.csv' for n in NAMES)
    for case in leg.actuators:
        with actuator_output_path(folder / 'leg.csv', case.name).open() as stream:
            rows = list(csv.reader(stream))
        assert tuple(rows[0]) == CSV_HEADER and len(rows) == 1 + 2000
        assert {row[0] for row in rows[1:]} == {f'{case.name}/{case.variant}'}
        written = {name: np.array([float(row[i]) for row in rows[1:]])
                   for i, name in enumerate(CSV_HEADER) if i > 0}
        record = records[case.name]
        for name in ('t', 'tau_m', 'theta_l', 'theta_m_meas', 'tau_load'):
            np.testing.assert_array_equal(written[name], record.columns[name], err_msg=name)
        # and that actuator alone, through the single-actuator runner
        alone = run_scenario(case.scenario, case.variant)
        np.testing.assert_allclose(written['tau_m'], alone.columns['tau_m'], rtol=1e-9,
                                   atol=1e-12)


def test_one_figure_per_actuator_and_a_report_with_a_panel_group_each(leg_outputs):
    folder, _, _ = leg_outputs
    for name in NAMES:
        png = actuator_output_path(folder / 'leg.png', name)
        assert png.read_bytes()[:4] == b'\x89PNG' and png.stat().st_size > 20000
        figure = folder / 'report' / 'figures' / f'{name}.png'
        assert figure.read_bytes()[:4] == b'\x89PNG' and figure.stat().st_size > 20000
    report = (folder / 'report' / 'report.md').read_text()
    sections = [line for line in report.splitlines() if line.startswith('## ')]
    assert sections == [f'## {n}' for n in NAMES]
    for name in NAMES:
        assert f'![{name}](figures/{name}.png)' in report
    assert 'RMS err [rad]' in report and 'RMS err [N m]' in report   # both modes' units
    metrics = json.loads((folder / 'report' / 'metrics.json').read_text())
    assert list(metrics) == sorted(NAMES)
    assert metrics['knee']['knee/eladrc']['steps'] == 2000
    assert metrics['knee']['knee/eladrc']['control_noise_rms'] > 0      # its noisy encoders
    assert not any(m['diverged'] for group in metrics.values() for m in group.values())


@pytest.mark.parametrize('flag, value, message', [
    ('--controller', 'ladrc', '--controller: .* K-actuator scenario; each actuator has its '
                              'own variant'),
    ('--seed', '3', '--seed: .* own seed'),
    ('--rate', '1e9', '--rate: .*limit of'),
])
def test_options_that_do_not_apply_end_in_one_line(flag, value, message, capsys):
    assert main([str(LEG), flag, value]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith('sea_sim: error: '), err
    assert re.search(message, err[0]), err[0]


def test_outputs_are_checked_before_the_run(tmp_path, capsys):
    blocker = tmp_path / 'file'
    blocker.write_text('')
    assert main([str(LEG), '--csv', str(blocker / 'leg.csv')]) == 1
    err = capsys.readouterr().err
    assert 'leg_hip.csv' in err and 'running' not in err
    assert main([str(LEG), '--report', str(blocker)]) == 1
    assert 'not a folder' in capsys.readouterr().err


def test_a_bad_k_actuator_file_is_one_line_naming_it_and_the_key(tmp_path, capsys):
    bad = tmp_path / 'leg.yaml'
    bad.write_text(LEG.read_text().replace('variant: eladrc', 'variant: ladrc'))
    assert main([str(bad)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(bad) in err[0]
    assert "actuators[1] (knee): variant 'ladrc' is not a position controller" in err[0]


def test_a_single_actuator_report_has_one_panel_group(tmp_path, capsys):
    out = tmp_path / 'report'
    assert main([str(SCENARIOS / 'force_nominal.yaml'), '--controller', 'ladrc',
                 '--controller', 'model_eso', '--rate', '250', '--report', str(out)]) == 0
    report = (out / 'report.md').read_text()
    assert [line for line in report.splitlines() if line.startswith('## ')] == \
        ['## force_nominal']
    assert '| ladrc |' in report and '| model_eso |' in report
    assert (out / 'figures' / 'force_nominal.png').stat().st_size > 20000
