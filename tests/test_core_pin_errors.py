"""
Core (no ROS): the one-line error rule of every command (``core/errors.py``), by hand values.

Written against the mutation run's survivors in ``core/errors.py`` (docs/testing.md): the
line ``PROG: error: WHAT`` on stderr and exit code 1 for the documented error types, a bug
keeps its traceback, and ``--version`` prints ``PROG VERSION``.
"""
import argparse
import re

import pytest
import sea_adrc_ros
from sea_adrc_ros.core.errors import (add_version_argument, EXIT_BAD_INPUT, InputError,
                                      one_line, run_cli)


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
