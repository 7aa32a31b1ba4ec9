"""
Issue 9: bad scenario files, run sizes and output paths in ``sea_sim`` and ``sea_bringup``.

Every case ends before any run (and before ROS starts, for ``sea_bringup``) with one line
naming the file or the argument, exit code 1; ``main(argv)`` in-process, the console scripts
for a representative few.
"""
from pathlib import Path
import time

from _bad_input_helpers import assert_one_line_error, run_console
import pytest
from sea_adrc_ros.core.errors import InputError
from sea_adrc_ros.core.runner import run_closed_loop
from sea_adrc_ros.core.scenario import BYTES_PER_STEP, load_scenario, MAX_STEPS
from sea_adrc_ros.tools.bringup import main as bringup_main
from sea_adrc_ros.tools.sim import main as sim_main

NOMINAL = Path(__file__).resolve().parents[1] / 'config' / 'scenarios' / 'force_nominal.yaml'
BASE = 'name: case\nmode: force\nduration: 0.05\n'

# file text -> words of its one-line error (after the file name)
BAD_FILES = {
    'malformed': ('name: x\nmode: [force\n', 'not valid YAML at line 3'),
    'tabs': ('name: x\nmode: force\n\tduration: 1\n', 'YAML does not allow tabs'),
    'duration_list': (BASE.replace('0.05', '[1]'), 'scenario duration must be a number'),
    'noise_scalar': (BASE + 'noise_std_deg: 0.1\n', 'noise_std_deg must be a list of 2'),
    'plant_number': (BASE + 'plant: 5\n', 'plant must be a mapping'),
    'controller_list': (BASE + 'controller: [1, 2]\n', 'controller must be a mapping'),
    'typo': (BASE + 'controller: {obsrver_bandwidth: 30.0}\n',
             "unknown controller setting(s) ['obsrver_bandwidth']"),
    'controllers_string': (BASE + 'controllers: ladrc\n',
                           'controllers must be a list such as [ladrc], got the string'),
    'huge_duration': (BASE.replace('0.05', '1e12'), 'more than the limit of 1e+07 steps'),
    'not_a_mapping': ('- name\n- mode\n', 'a scenario must be a mapping'),
    'binary': (b'\xff\xfe\x00garbage', 'not a text file'),
}


def _write(tmp_path, name):
    text, words = BAD_FILES[name]
    path = tmp_path / f'{name}.yaml'
    if isinstance(text, bytes):
        path.write_bytes(text)
    else:
        path.write_text(text)
    return path, words


@pytest.mark.parametrize('name', sorted(BAD_FILES))
def test_a_bad_scenario_file_is_one_line_in_sea_sim_and_sea_bringup(tmp_path, capsys, name):
    path, words = _write(tmp_path, name)
    with pytest.raises(InputError, match=None):
        load_scenario(path)
    for main, prog in ((sim_main, 'sea_sim'), (bringup_main, 'sea_bringup')):
        assert main([str(path)]) == 1
        err = capsys.readouterr().err
        assert_one_line_error(1, err, f'{prog}: error: {path}', words)


def test_the_typo_names_the_closest_known_setting(tmp_path):
    path, _ = _write(tmp_path, 'typo')
    with pytest.raises(InputError, match="did you mean 'observer_bandwidth'"):
        load_scenario(path)


def test_a_missing_file_and_a_folder(tmp_path, capsys):
    for path, words in ((tmp_path / 'none.yaml', 'no such scenario file'),
                        (tmp_path, 'is a folder')):
        assert sim_main([str(path)]) == 1
        assert_one_line_error(1, capsys.readouterr().err, str(path), words)


@pytest.mark.parametrize('rate, words', [
    ('1e9', 'is 6e+09 steps, more than the limit of 1e+07 steps'),
    ('inf', 'scenario rate must be > 0 Hz, got inf'),
    ('nan', 'scenario rate must be > 0 Hz, got nan'),
    ('0', 'scenario rate must be > 0 Hz'),
])
def test_run_size_is_bounded_before_anything_is_allocated(capsys, rate, words):
    start = time.perf_counter()
    assert sim_main([str(NOMINAL), '--rate', rate]) == 1
    assert time.perf_counter() - start < 5.0   # refused, not attempted (29 GiB at 1e9 Hz)
    err = capsys.readouterr().err
    line = assert_one_line_error(1, err, 'sea_sim: error:', words)
    assert 'running' not in err
    if rate == '1e9':
        steps = 6.0 * 1e9
        assert f'{steps * BYTES_PER_STEP / 2 ** 40:.3g} TiB of memory' in line


def test_the_runner_refuses_more_steps_than_the_limit():
    class _Plant:
        dt = 1e-3

    with pytest.raises(InputError, match='more than the limit'):
        run_closed_loop(_Plant(), None, None, MAX_STEPS + 1)


@pytest.mark.parametrize('flag', ['--csv', '--plot'])
@pytest.mark.parametrize('where, words', [
    ('{tmp}/missing/out', 'folder {tmp}/missing does not exist'),
    ('{tmp}', 'is a folder, not a file'),
    ('{tmp}/file.txt/out', 'is a file, not a folder'),
])
def test_output_paths_are_checked_before_the_run(tmp_path, capsys, flag, where, words):
    (tmp_path / 'file.txt').write_text('in the way')
    path = where.format(tmp=tmp_path)
    for main, prog in ((sim_main, 'sea_sim'), (bringup_main, 'sea_bringup')):
        if prog == 'sea_bringup' and flag == '--plot':
            continue   # sea_bringup writes no figure
        assert main([str(NOMINAL), '--controller', 'ladrc', flag, path]) == 1
        err = capsys.readouterr().err
        assert_one_line_error(1, err, f'{prog}: error: {flag} {path}',
                              words.format(tmp=tmp_path))
        assert 'running' not in err and 'steps' not in err   # nothing ran first


def test_sea_bringup_refuses_duration_zero_instead_of_running_the_scenario(capsys):
    for duration in ('0', '-1', 'inf'):
        assert bringup_main([str(NOMINAL), '--controller', 'ladrc', '--duration',
                             duration]) == 1
        assert_one_line_error(1, capsys.readouterr().err, 'sea_bringup: error: --duration:',
                              'scenario duration must be > 0 s')


def test_sea_bringup_checks_record_and_controller_before_ros(tmp_path, capsys):
    existing = tmp_path / 'old.mcap'
    existing.write_bytes(b'x')
    cases = (([str(NOMINAL), '--controller', 'ladrc', '--record', str(existing)],
              f'--record {existing}: exists'),
             ([str(NOMINAL), '--record', str(tmp_path / 'new.mcap')],
              '--record takes one --controller'),
             ([str(NOMINAL), '--controller', 'gpio'], '--controller gpio: not a force '
              'controller'))
    for argv, words in cases:
        assert bringup_main(argv) == 1
        assert_one_line_error(1, capsys.readouterr().err, 'sea_bringup: error:', words)
    assert existing.read_bytes() == b'x' and not (tmp_path / 'new.mcap').exists()


def test_the_console_scripts_on_tabs_and_a_huge_rate(tmp_path):
    path, _ = _write(tmp_path, 'tabs')
    for prog in ('sea_sim', 'sea_bringup'):
        done = run_console(prog, path)
        assert_one_line_error(done.returncode, done.stderr, f'{prog}: error: {path}',
                              'YAML does not allow tabs')
    done = run_console('sea_sim', NOMINAL, '--rate', '1e9')
    assert done.returncode == 1
    assert_one_line_error(done.returncode, done.stderr, 'more than the limit')
