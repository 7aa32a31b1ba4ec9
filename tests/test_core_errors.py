"""
Core (no ROS): the one-line error rule of every command (``core/errors.py``), by hand values.

The line ``PROG: error: WHAT`` on stderr and exit code 1 for the documented error types, a bug
keeps its traceback, ``--version`` prints ``PROG VERSION``, the help texts, the ROS arguments
split off as rcl does, and the output-file check before a run (a file or folder without write
access is refused by the option that named it).
"""
import argparse
import os
import re

import pytest
import sea_adrc_ros
from sea_adrc_ros.core.errors import (add_version_argument, check_output_file, EXIT_BAD_INPUT,
                                      help_line, InputError, one_line, run_cli, settings_epilog,
                                      without_ros_arguments)
from sea_adrc_ros.core.settings import Setting


def test_one_line_folds_the_message_or_names_the_type():
    assert one_line(InputError('bag.mcap:\n  not an MCAP file\t(magic)')) == \
        'bag.mcap: not an MCAP file (magic)'
    assert one_line(EOFError()) == 'EOFError'
    assert one_line(ValueError('   ')) == 'ValueError'


def _raise(error):
    def body():
        raise error
    return body


@pytest.mark.parametrize('error', [InputError('x.yaml: no such key'), ValueError('bad'),
                                   FileNotFoundError('missing.mcap'), EOFError('short'),
                                   UnicodeDecodeError('utf-8', b'\xff', 0, 1, 'invalid')])
def test_documented_errors_are_one_line_and_exit_1(error, capsys):
    assert run_cli('sea_tool', _raise(error)) == EXIT_BAD_INPUT == 1
    captured = capsys.readouterr()
    assert captured.out == ''
    assert captured.err == f'sea_tool: error: {one_line(error)}\n'


def test_exit_codes_and_what_propagates(capsys):
    assert run_cli('t', lambda: None) == 0
    assert run_cli('t', lambda: 3) == 3
    assert run_cli('t', lambda: True) == 1 and isinstance(run_cli('t', lambda: True), int)
    assert run_cli('t', _raise(MemoryError())) == 1
    assert capsys.readouterr().err == \
        't: error: out of memory (the run is larger than this machine)\n'
    with pytest.raises(KeyError):                       # not a documented type: a bug
        run_cli('t', _raise(KeyError('k')))
    # only the given types are bad input
    assert run_cli('t', _raise(KeyError('k')), errors=(KeyError,)) == 1
    assert capsys.readouterr().err == "t: error: 'k'\n"
    with pytest.raises(ValueError):
        run_cli('t', _raise(ValueError('v')), errors=(KeyError,))
    assert capsys.readouterr().err == ''


def test_version_prints_prog_and_the_package_version(capsys):
    parser = argparse.ArgumentParser(prog='sea_demo')
    add_version_argument(parser)
    with pytest.raises(SystemExit) as done:
        parser.parse_args(['--version'])
    assert done.value.code == 0
    assert capsys.readouterr().out == f'sea_demo {sea_adrc_ros.__version__}\n'
    assert re.search(r'--version\s+print the package version and exit\n', parser.format_help())
    assert parser.parse_args([]).__dict__ == {}          # no default stored


def test_help_line_is_the_first_docstring_line_without_literals():
    assert help_line('\n  Run the ``sea_sim`` scenario.\n\n  More text.\n') == \
        'Run the sea_sim scenario.'
    assert help_line('One line') == 'One line'


def test_ros_arguments_are_split_off_up_to_the_next_double_dash():
    argv = ['--help', '--ros-args', '-p', 'rate:=10.0', '--', '--version', '--ros-args', '-r',
            'a:=b']
    assert without_ros_arguments(argv) == ['--help', '--version']
    assert without_ros_arguments(['--', 'x']) == ['--', 'x']     # a '--' outside ROS args
    assert without_ros_arguments([]) == []


def test_settings_epilog_lists_name_unit_default_and_description():
    rows = [Setting('rate', 'float', 100.0, 'Hz', 'Publication rate'),
            Setting('controller', 'str', lambda mode: mode + '_default', '', 'Variant')]
    assert settings_epilog(rows) == (
        'parameters (--ros-args -p NAME:=VALUE):\n'
        '  rate [Hz] (default 100.0): Publication rate\n'
        "  controller (default 'force_default'): Variant")
    assert settings_epilog([], title='node parameters') == 'node parameters:'


def test_output_file_is_checked_before_the_run(tmp_path, monkeypatch):
    target = tmp_path / 'run.csv'
    assert check_output_file(target) == str(target)
    assert check_output_file(target, overwrite=False) == str(target)   # does not exist yet
    target.write_text('old')
    assert check_output_file(target, '--csv') == str(target)      # replaced by default
    cases = [
        (('', '--csv'), '--csv: empty path'),
        ((tmp_path, '--plot'), f'--plot {tmp_path}: is a folder, not a file'),
        ((target, '--csv', False), f'--csv {target}: exists (choose another name)'),
        ((tmp_path / 'no' / 'x.csv',),
         f'output {tmp_path}/no/x.csv: folder {tmp_path}/no does not exist'),
        ((target / 'x.csv', '--csv'), f'--csv {target}/x.csv: {target} is a file, not a folder'),
    ]
    for args, message in cases:
        with pytest.raises(InputError) as error:
            check_output_file(*args)
        assert str(error.value) == message
    # a relative path names its folder as given
    monkeypatch.chdir(tmp_path)
    with pytest.raises(InputError) as error:
        check_output_file('missing/x.csv', '--plot')
    assert str(error.value) == '--plot missing/x.csv: folder missing does not exist'
    assert check_output_file('here.csv') == 'here.csv'


# -- check_output_file without write access -------------------------------------------------------
def _deny_writes_to(monkeypatch, denied):
    """Make ``os.access`` refuse write access to ``denied`` (the tests may run as root)."""
    real = os.access

    def access(path, mode, *args, **kwargs):
        if os.fspath(path) == os.fspath(denied) and mode & os.W_OK:
            return False
        return real(path, mode, *args, **kwargs)
    monkeypatch.setattr(os, 'access', access)


def test_a_folder_without_write_access_is_refused(tmp_path, monkeypatch):
    target = tmp_path / 'run.csv'
    _deny_writes_to(monkeypatch, tmp_path)
    with pytest.raises(InputError) as error:
        check_output_file(target, '--csv')          # the file does not exist yet
    assert str(error.value) == f'--csv {target}: not writable'


def test_an_existing_file_without_write_access_is_refused(tmp_path, monkeypatch):
    target = tmp_path / 'run.csv'
    target.write_text('old')
    _deny_writes_to(monkeypatch, target)
    with pytest.raises(InputError) as error:
        check_output_file(target, '--plot')         # its folder is writable
    assert str(error.value) == f'--plot {target}: not writable'
