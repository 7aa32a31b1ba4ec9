"""
``sea_reeval``: bad input is one stderr line and exit 1; outputs are checked before the work.

The cases of issue 9 (random bytes, a missing file, an empty folder; ``--csv``/``--plot`` into
a missing folder or onto a folder), the units of every printed difference, the figure's load
torque estimate ``I_L f2_hat`` in N m, the help and ``--version``.
"""
import os
from pathlib import Path
import re
import subprocess
import sys

from _report_bags import offline_run, WALL_ORIGIN_NS, write_user_bag
import numpy as np
import pytest
from sea_adrc_ros import __version__
from sea_adrc_ros.tools.analysis import reevaluate
from sea_adrc_ros.tools.bag_records import load_recorded_run
from sea_adrc_ros.tools.reeval import build_parser, main, plot_reevaluation


@pytest.fixture(scope='module')
def bag(tmp_path_factory):
    """Write 0.5 s of a real-time split_eso run: wall-clock stamps, a start transient."""
    scenario, record = offline_run()
    return write_user_bag(tmp_path_factory.mktemp('reeval') / 'bench' / 'run.mcap', scenario,
                          record, origin_ns=WALL_ORIGIN_NS, transient=20, truth_delay=5)


def _one_error_line(capsys, *names):
    """Return the one stderr line, checked to be ``sea_reeval: error: ...`` naming ``names``."""
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, captured.err
    assert lines[0].startswith('sea_reeval: error: '), lines[0]
    for name in names:
        assert str(name) in lines[0], lines[0]
    assert captured.out == '', 'the work started before the error'
    return lines[0]


@pytest.mark.parametrize('case', ['random bytes', 'missing file', 'empty folder'])
def test_a_bad_bag_is_one_line_and_exit_1(case, tmp_path, capsys):
    path = tmp_path / 'bag.mcap'
    if case == 'random bytes':
        path.write_bytes(os.urandom(4096))
    elif case == 'empty folder':
        path = tmp_path / 'empty_bag'
        path.mkdir()
    assert main([str(path), '--controller', 'ladrc']) == 1
    _one_error_line(capsys, path)


@pytest.mark.parametrize('flag', ['--csv', '--plot'])
@pytest.mark.parametrize('where', ['missing folder', 'onto a folder', 'under a file'])
def test_an_output_path_is_checked_before_the_work(bag, tmp_path, capsys, flag, where):
    name = 'out.csv' if flag == '--csv' else 'out.png'
    if where == 'missing folder':
        target, reason = tmp_path / 'no_such_folder' / name, 'does not exist'
    elif where == 'onto a folder':
        target, reason = tmp_path / 'a_folder', 'is a folder, not a file'
        target.mkdir()
    else:
        (tmp_path / 'a_file').write_text('')
        target, reason = tmp_path / 'a_file' / name, 'is a file, not a folder'
    assert main([str(bag), '--controller', 'ladrc', flag, str(target)]) == 1
    assert _one_error_line(capsys, flag, target).endswith(reason)


def test_a_plot_in_a_format_matplotlib_cannot_write_is_refused_first(bag, tmp_path, capsys):
    assert main([str(bag), '--controller', 'ladrc', '--plot', str(tmp_path / 'f.xyz')]) == 1
    assert '.xyz is not an image format' in _one_error_line(capsys, '--plot')


def test_a_controller_of_the_other_mode_is_one_line(bag, capsys):
    assert main([str(bag), '--controller', 'gpio']) == 1
    assert 'not a force controller' in _one_error_line(capsys)


def test_a_bad_model_item_is_an_argparse_error_naming_it(bag, capsys):
    with pytest.raises(SystemExit) as done:
        main([str(bag), '--controller', 'ladrc', '--model', 'I_X=1'])
    assert done.value.code == 2
    assert "argument --model: 'I_X=1': expected FIELD=VALUE" in capsys.readouterr().err


def test_every_printed_difference_carries_its_unit(bag, tmp_path, capsys):
    csv_path, png_path = tmp_path / 'e.csv', tmp_path / 'e.png'
    assert main([str(bag), '--controller', 'model_eso', '--csv', str(csv_path),
                 '--plot', str(png_path)]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert lines[0].endswith('re-evaluated model_eso at 1000 Hz over 480 steps')
    units = {}
    for line in lines[1:]:
        key, value = line.strip().split(': ', 1)
        units[key] = re.sub(r'^\S+ ?', '', value)
    assert units == {
        'steps': '', 'command_rms_difference': 'N m', 'recorded_command_rms': 'N m',
        'load_torque_estimate_rms_difference': 'N m',
        'estimate_rms_difference.theta_m': 'rad', 'estimate_rms_difference.theta_l': 'rad',
        'estimate_rms_difference.omega_m': 'rad/s', 'estimate_rms_difference.omega_l': 'rad/s',
        'estimate_rms_difference.f1': 'rad/s^2', 'estimate_rms_difference.f2': 'rad/s^2'}
    rows = csv_path.read_text().splitlines()
    assert rows[0].startswith('t,tau_recorded,tau_new') and rows[1].startswith('0.0,')
    assert png_path.stat().st_size > 10000


def test_the_figure_shows_the_load_torque_estimate_in_n_m(bag, tmp_path):
    run = load_recorded_run(bag)
    config = run.configuration['controller_config'].replace(variant='model_eso')
    result = reevaluate(run, config)
    shown = plot_reevaluation(run, result, tmp_path / 'f.png', 'model_eso')
    assert shown['ylabel'] == 'load torque [N m]'
    assert shown['labels'] == ['I_L·f̂2 re-evaluated (model_eso)',
                               'I_L·f̂2 recorded (split_eso)', 'τL true (sim)']
    assert shown['xlabel'] == 'time since the first sample [s] (wall clock)'
    assert result['t'][0] == 0.0 and np.all(np.diff(result['t']) > 0)


def test_every_flag_has_help_and_the_help_has_no_rest_markers(capsys):
    parser = build_parser()
    for action in parser._actions:
        assert action.help and action.help.strip(), action.option_strings or action.dest
    with pytest.raises(SystemExit) as done:
        main(['--help'])                 # formats every help text (a bare % would raise)
    assert done.value.code == 0
    text = capsys.readouterr().out
    assert '--eso-form' in text and '--torque-rate-limit' in text
    assert '``' not in text and ':func:' not in text


def test_version_prints_the_package_version(capsys):
    with pytest.raises(SystemExit) as done:
        main(['--version'])
    assert done.value.code == 0
    assert capsys.readouterr().out.strip() == f'sea_reeval {__version__}'


def test_the_installed_command_prints_one_line_for_garbage(tmp_path, ros_env):
    garbage = tmp_path / 'garbage.mcap'
    garbage.write_bytes(os.urandom(4096))
    exe = Path(sys.executable).with_name('sea_reeval')
    done = subprocess.run([str(exe), str(garbage), '--controller', 'ladrc'],
                          capture_output=True, text=True, timeout=120, env=ros_env)
    assert done.returncode == 1
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f'sea_reeval: error: {garbage}: '), lines
