"""
Hostile conditions on files and command-line tools (issue 23, cases 17 and 19-22, 24).

docs/errors.md, "Hostile conditions: files and command-line tools": a run in which nothing
can be designed ends in one line; number-shaped YAML scalars are numbers; all-NaN angles are
named as such; a full disk names the file being written and leaves no partial file; the
identification table's columns never run together; a standard output closed by its reader
ends the tool quietly with exit code 141. The full disk is a real 64 KiB tmpfs (root only;
skipped elsewhere), the closed output a real pipe.
"""
from dataclasses import replace
import math
import os
from pathlib import Path
import re
import subprocess
import sys
from types import SimpleNamespace

from _report_bags import offline_run, write_user_bag
import pytest
from sea_adrc_ros.bag.cli import main as bag_main
from sea_adrc_ros.core.errors import EXIT_STDOUT_CLOSED, run_cli
from sea_adrc_ros.core.params import SEA_FIELDS
from sea_adrc_ros.core.runner import run_scenario
from sea_adrc_ros.core.scenario import load_scenario
from sea_adrc_ros.core.yaml_loader import load_yaml
from sea_adrc_ros.tools import identify as identify_cli
from sea_adrc_ros.tools.analyze import main as analyze_main
from sea_adrc_ros.tools.model_file import read_sea_model
from sea_adrc_ros.tools.report import main as report_main
from sea_adrc_ros.tools.sim import main as sim_main
from sea_adrc_ros.tools.tune import main as tune_main

ROOT = Path(__file__).resolve().parents[1]
OPEN_LOOP = ROOT / 'config' / 'scenarios' / 'identify_open_loop.yaml'


def _scenario(folder, name='hostile', mode='position', controllers=None, **sections):
    lines = [f'name: {name}', f'mode: {mode}', 'duration: 0.05', 'rate: 1000.0',
             'setpoint: {type: step, time: 0.0, initial: 0.0, final: 0.1}']
    if controllers:
        lines.append(f'controllers: [{", ".join(controllers)}]')
    lines += [f'{key}: {value}' for key, value in sections.items()]
    path = Path(folder) / f'{name}.yaml'
    path.write_text('\n'.join(lines) + '\n')
    return path


def _one_line(err, prog):
    """Return the one error line of ``err``: its last line (progress lines may precede it)."""
    lines = [line for line in err.splitlines() if line]
    assert 'Traceback' not in err and lines, err
    assert lines[-1].startswith(f'{prog}: error: '), err
    assert [line for line in lines if 'error' in line] == lines[-1:], err
    return lines[-1]


# -- 17: nothing can be designed --------------------------------------------------------------
def test_sea_analyze_exits_1_naming_the_file_when_its_only_controller_cannot_be_designed(
        tmp_path, capsys):
    path = _scenario(tmp_path, controllers=['eladrc'], controller_model='{k: 1.0e-300}')
    assert analyze_main([str(path), '--no-robustness']) == 1
    out, err = capsys.readouterr()
    line = _one_line(err, 'sea_analyze')
    assert str(path) in line and 'cannot be designed' in line and 'eladrc' in line
    assert 'unstable' in line                           # the design error itself
    assert out == ''                                    # no table of design_error rows
    assert sim_main([str(path)]) == 1                   # sea_sim agrees on the same file
    assert str(path) in _one_line(capsys.readouterr().err, 'sea_sim')


def test_sea_analyze_keeps_the_table_when_some_controllers_can_be_designed(tmp_path, capsys):
    path = _scenario(tmp_path, mode='force', controllers=['tdc', 'ladrc'],
                     controller='{tdc_inertia: 1.0e-300}')
    assert analyze_main([str(path), '--no-robustness']) == 0
    table = capsys.readouterr().out
    assert '| tdc | ladrc |' in table and '| design_error |' in table


def test_a_sweep_in_which_no_combination_can_be_designed_exits_1(tmp_path, capsys):
    path = _scenario(tmp_path, controllers=['eladrc'])
    out = tmp_path / 'sweep.csv'
    assert analyze_main([str(path), '--no-robustness', '--jobs', '1', '--csv', str(out),
                         '--sweep', 'model.k=1e-300,2e-300']) == 1
    line = _one_line(capsys.readouterr().err, 'sea_analyze')
    assert 'cannot be designed' in line and "{'model.k': 1e-300}" in line
    assert not out.exists()


@pytest.mark.parametrize('main, prog', [(analyze_main, 'sea_analyze'), (sim_main, 'sea_sim')])
def test_a_degenerate_model_whose_design_divides_by_zero_is_one_line(main, prog, tmp_path,
                                                                     capsys):
    # N = 1e-300: N**2 underflows to 0 and the canonical form divides by it
    path = _scenario(tmp_path, controllers=['eladrc'], controller_model='{N: 1.0e-300}')
    assert main([str(path)]) == 1
    line = _one_line(capsys.readouterr().err, prog)
    assert str(path) in line and 'cannot be designed' in line


def test_sea_tune_names_the_model_when_no_candidate_can_be_designed(tmp_path, capsys):
    model = tmp_path / 'model.yaml'
    model.write_text('/**:\n  ros__parameters:\n    model.k: 1.0e-300\n')
    assert tune_main(['--model', str(model), '--mode', 'position', '--max-torque-noise', '1',
                      '--points', '2', '--jobs', '1', '--controller', 'eladrc']) == 1
    out, err = capsys.readouterr()
    line = _one_line(err, 'sea_tune')
    assert str(model) in line and 'no candidate can be designed' in line
    assert 'unstable' in line and out == ''


# -- 19: YAML 1.2 numbers ---------------------------------------------------------------------
def test_number_shaped_scalars_are_numbers_and_real_strings_stay_strings():
    data = load_yaml("a: 5e-1\nb: 1E3\nc: -2e+2\nd: .5e1\ne: 1.0e3\nf: '5e-1'\ng: e5\n"
                     'h: 1e\ni: 5\nj: yes\nk: 1e3.5\nl: .inf\nm: v1e3\n')
    assert data == {'a': 0.5, 'b': 1000.0, 'c': -200.0, 'd': 5.0, 'e': 1000.0, 'f': '5e-1',
                    'g': 'e5', 'h': '1e', 'i': 5, 'j': True, 'k': '1e3.5', 'l': math.inf,
                    'm': 'v1e3'}
    assert isinstance(data['i'], int) and isinstance(data['b'], float)


def test_a_scenario_reads_exponents_without_a_dot_as_numbers(tmp_path):
    path = tmp_path / 'exponents.yaml'
    path.write_text('name: exponents\ndescription: "5e-1"\nmode: force\nduration: .5e1\n'
                    'rate: 1E3\ncontroller_model: {k: 5e-1}\n'
                    'controller: {observer_bandwidth: 4e1, control_bandwidth: 1e1}\n'
                    'setpoint: {type: step, time: 1, initial: 0.0, final: -2e+2}\n'
                    'controllers: [ladrc]\n')
    scenario = load_scenario(path)
    assert scenario.duration == 5.0 and scenario.rate == 1000.0
    assert scenario.controller_model.k == 0.5 and scenario.description == '5e-1'
    config = scenario.controller_config('ladrc')
    assert config.observer_bandwidth == 40.0 and config.control_bandwidth == 10.0


def test_a_model_file_of_sea_identify_and_sea_tune_reads_exponents_as_numbers(tmp_path):
    path = tmp_path / 'model.yaml'
    path.write_text('/**:\n  ros__parameters:\n    model.k: 8e-1\n    model.I_M: 7.5E-6\n')
    model = read_sea_model(path, '--initial')
    assert model.k == 0.8 and model.I_M == 7.5e-6


# -- 20: angles that are not finite -----------------------------------------------------------
def test_all_nan_angles_are_named_with_their_count_and_topic(tmp_path, capsys):
    scenario = load_scenario(OPEN_LOOP).with_duration(1.0)
    record = run_scenario(scenario, 'open_loop')
    columns = dict(record.columns)
    columns['theta_m_meas'] = columns['theta_m_meas'] * math.nan
    columns['theta_l_meas'] = columns['theta_l_meas'] * math.nan
    bag = write_user_bag(tmp_path / 'nan.mcap', scenario, replace(record, columns=columns))
    assert identify_cli.main([str(bag)]) == 1
    line = _one_line(capsys.readouterr().err, 'sea_identify')
    assert 'no torque commands' not in line             # the command topic is there
    steps = record.steps
    assert f'motor angle theta_m (/motor/joint_state position) is not finite (NaN or inf) ' \
           f'in {steps} of {steps} samples' in line
    assert 'load angle theta_l (/load/joint_state position) is not finite' in line


# -- 22: the identification table -------------------------------------------------------------
def test_the_identification_table_keeps_columns_apart_for_extreme_values():
    # I_M 7.5e-6 with a standard error of 5.6e-11 printed '5.6e-110.000747%' before
    fields = ('I_M', 'I_L', 'C_M', 'C_L', 'K_L', 'k', 'N')
    assert SEA_FIELDS == fields
    values = dict(zip(fields, (7.4966e-6, 1e300, math.nan, 0.0, -3.0, 0.8, 20.0)))
    errors = dict(zip(fields, (5.6e-11, 1e300, math.nan, 1e-9, 1e-9, 0.8, 0.0)))
    fit = SimpleNamespace(params=SimpleNamespace(**values), standard_errors=errors,
                          free=fields[:-1], coulomb_friction=None, nrmse=[], vaf=[],
                          datasets=[], noise_std=[0.0, 0.0], condition_number=math.inf,
                          band=(0.1, 100.0), resonance=12.0)
    initial = SimpleNamespace(**dict(values, I_M=1e300, C_M=math.nan))
    lines = identify_cli._report(fit, initial).splitlines()
    assert re.split(r' {2,}', lines[0].strip()) == ['parameter', 'identified', 'std error',
                                                    'rel.', 'initial', 'unit']
    rows = {}
    for line in lines[1:1 + len(fields)]:
        cells = re.split(r' {2,}', line.strip())
        assert len(cells) == 6, line
        rows[cells[0]] = cells
    assert list(rows) == list(fields)
    assert rows['I_M'][1:5] == ['7.4966e-06', '5.6e-11', '0.000747%', '1e+300']
    assert rows['I_L'][1:4] == ['1e+300', '1e+300', '100%']
    assert rows['C_M'][1:5] == ['nan', 'nan', 'nan%', 'nan']
    assert rows['k'][3] == '100%' and rows['N'][3] == 'fixed'
    assert rows['C_L'][3] == '-' and rows['K_L'][3] == '3.33e-08%'   # 0: no division


# -- 21: a full disk --------------------------------------------------------------------------
@pytest.fixture
def full_disk(tmp_path):
    """Mount a 64 KiB tmpfs at ``tmp_path/full`` (unmounted after the test); root only."""
    folder = tmp_path / 'full'
    folder.mkdir()
    # no skip: these machines and CI run as root, and a skipped full-disk test would hide
    # a regression of case 21; elsewhere the test fails and says why
    if os.geteuid() != 0:
        pytest.fail('the full-disk tests mount a tmpfs, which needs root')
    done = subprocess.run(['mount', '-t', 'tmpfs', '-o', 'size=64k', 'tmpfs', str(folder)],
                          capture_output=True, text=True)
    if done.returncode != 0:
        pytest.fail(f'cannot mount a tmpfs for the full-disk tests: {done.stderr.strip()}')
    try:
        yield folder
    finally:
        subprocess.run(['umount', str(folder)], check=True)


def _fill(folder):
    """Fill the file system of ``folder`` with one file until a write fails (ENOSPC)."""
    with open(folder / 'filler', 'wb', buffering=0) as stream:
        try:
            while True:
                stream.write(b'\0' * 4096)
        except OSError:
            pass


def _leftovers(folder):
    return sorted(p.name for p in folder.rglob('*') if 'partial' in p.name)


@pytest.fixture(scope='module')
def user_bag(tmp_path_factory):
    """Write a 0.5 s force bag (about 490 KiB) of one controller."""
    scenario, record = offline_run()
    return write_user_bag(tmp_path_factory.mktemp('bags') / 'force' / 'split_eso.mcap',
                          scenario, record)


def test_a_full_disk_names_the_report_file_being_written(full_disk, user_bag, capsys):
    out = full_disk / 'report'
    assert report_main([str(user_bag), '--out', str(out)]) == 1
    line = _one_line(capsys.readouterr().err, 'sea_report')
    named = re.search(r'error: (?:figure )?(\S+): cannot write: No space left on device',
                      line)
    assert named, line
    assert Path(named.group(1)).parent.parent == out or Path(named.group(1)).parent == out
    assert not Path(named.group(1)).exists() and _leftovers(full_disk) == []


def test_a_full_disk_names_the_recovered_bag(full_disk, user_bag, capsys):
    target = full_disk / 'fixed.mcap'
    assert bag_main(['recover', str(user_bag), str(target), '--compression', 'none']) == 1
    line = _one_line(capsys.readouterr().err, 'sea_bag')
    assert f'{target}: cannot write: No space left on device' in line
    assert not target.exists() and [p.name for p in full_disk.iterdir()] == []


@pytest.fixture(scope='module')
def identify_bag(tmp_path_factory):
    scenario = load_scenario(OPEN_LOOP).with_duration(4.0)
    return write_user_bag(tmp_path_factory.mktemp('identify') / 'open_loop.mcap', scenario,
                          run_scenario(scenario, 'open_loop'))


def test_a_full_disk_names_the_plot_and_keeps_an_existing_file(
        full_disk, identify_bag, capsys):
    plot, fit = full_disk / 'fit.png', full_disk / 'fit.json'
    fit.write_text('previous fit\n')
    assert identify_cli.main([str(identify_bag), '--plot', str(plot)]) == 1
    line = _one_line(capsys.readouterr().err, 'sea_identify')
    assert f'--plot {plot}: cannot write: No space left on device' in line
    assert not plot.exists() and _leftovers(full_disk) == []
    _fill(full_disk)
    assert identify_cli.main([str(identify_bag), '--json', str(fit)]) == 1
    line = _one_line(capsys.readouterr().err, 'sea_identify')
    assert f'--json {fit}: cannot write: No space left on device; it keeps its previous ' \
           'content' in line
    assert fit.read_text() == 'previous fit\n' and _leftovers(full_disk) == []


@pytest.mark.parametrize('tool', ['sea_sim --csv', 'sea_analyze --json'])
def test_a_full_disk_names_the_output_of_every_tool(tool, full_disk, tmp_path, capsys):
    path = _scenario(tmp_path, mode='force', controllers=['ladrc'])
    prog, flag = tool.split()
    target = full_disk / ('out.csv' if flag == '--csv' else 'out.json')
    _fill(full_disk)
    main = sim_main if prog == 'sea_sim' else analyze_main
    assert main([str(path), flag, str(target)]) == 1
    line = _one_line(capsys.readouterr().err, prog)
    assert f'{flag} {target}: cannot write: No space left on device' in line
    assert not target.exists() and _leftovers(full_disk) == []


@pytest.mark.parametrize('flag', ['--json', '--csv'])
def test_an_output_onto_dev_full_is_named_and_written_in_place(flag, tmp_path, capsys):
    # /dev/full is a device, not a regular file: written in place (no temporary beside it)
    path = _scenario(tmp_path, mode='force', controllers=['ladrc'])
    main, prog = (analyze_main, 'sea_analyze') if flag == '--json' else (sim_main, 'sea_sim')
    assert main([str(path), flag, '/dev/full']) == 1
    line = _one_line(capsys.readouterr().err, prog)
    assert f'{flag} /dev/full: cannot write: No space left on device' in line


# -- 24: a standard output closed by its reader -----------------------------------------------
def test_run_cli_ends_quietly_with_141_when_its_output_pipe_is_closed(capsys):
    read, write = os.pipe()
    os.close(read)                                      # the reader is gone (| head)
    stream = os.fdopen(write, 'w')
    saved = sys.stdout
    sys.stdout = stream
    try:
        code = run_cli('sea_tool', lambda: print('x' * 100_000))
    finally:
        sys.stdout = saved
        stream.close() if not stream.closed else None
    assert code == EXIT_STDOUT_CLOSED == 141
    assert capsys.readouterr().err == ''


@pytest.mark.parametrize('command', [
    ['sea_adrc_ros.bag.cli', 'info', '{bag}'],
    ['sea_adrc_ros.bag.cli', 'info', '{bag}', '--json'],
    ['sea_adrc_ros.tools.sim', '{scenario}'],
    ['sea_adrc_ros.tools.analyze', '{scenario}', '--no-robustness'],
    ['sea_adrc_ros.tools.report', '{bag}', '--out', '{tmp}/report'],
], ids=lambda c: ' '.join(c[:2]))
def test_every_tool_ends_quietly_when_its_reader_closed_the_pipe(command, user_bag, tmp_path):
    scenario = _scenario(tmp_path, mode='force', controllers=['ladrc'])
    args = [a.format(bag=user_bag, scenario=scenario, tmp=tmp_path) for a in command]
    read, write = os.pipe()
    os.close(read)
    try:
        done = subprocess.run([sys.executable, '-m', *args], stdout=write,
                              stderr=subprocess.PIPE, text=True, timeout=120)
    finally:
        os.close(write)
    assert done.returncode == EXIT_STDOUT_CLOSED and 'Broken pipe' not in done.stderr, \
        done.stderr
    assert 'error' not in done.stderr and 'Traceback' not in done.stderr
