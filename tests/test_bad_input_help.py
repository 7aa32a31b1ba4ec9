"""
Issue 9, help: every flag of part A's tools has help text, no raw reST, and ``--version``.

The parsers are checked in-process (every action, sub-commands included); the console
scripts answer ``--help`` and ``--version`` as installed, with the package version.
"""
import argparse

from _bad_input_helpers import run_console
import pytest
from sea_adrc_ros import __version__

SCRIPTS = ['sea_sim', 'sea_bag', 'sea_bringup', 'sea_replay', 'sea_demo', 'recorder_node',
           'replay_node']


def parsers():
    """Return ``{name: parser}`` of every tool of part A (sub-commands as their own)."""
    from sea_adrc_ros.bag.cli import build_parser as bag
    from sea_adrc_ros.nodes.recorder_node import build_parser as recorder
    from sea_adrc_ros.nodes.replay_node import build_parser as replay
    from sea_adrc_ros.tools.bringup import build_parser as bringup
    from sea_adrc_ros.tools.replay_cli import build_parser as sea_replay
    from sea_adrc_ros.tools.sim import build_parser as sim
    out = {'sea_sim': sim(), 'sea_bag': bag(), 'sea_bringup': bringup(),
           'sea_replay': sea_replay(), 'recorder_node': recorder(), 'replay_node': replay()}
    for action in out['sea_bag']._actions:
        if isinstance(action, argparse._SubParsersAction):
            out.update({f'sea_bag {name}': sub for name, sub in action.choices.items()})
    return out


@pytest.mark.parametrize('name', sorted(parsers()))
def test_every_flag_has_help_and_no_rest_markup(name):
    parser = parsers()[name]
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            continue
        assert action.help and action.help != argparse.SUPPRESS, (name, action.dest)
    text = parser.format_help()
    assert '``' not in text and ':class:' not in text and ':func:' not in text, text


@pytest.mark.parametrize('script', SCRIPTS)
def test_console_scripts_answer_help_and_version(tmp_path, script):
    version = run_console(script, '--version', cwd=tmp_path)
    assert version.returncode == 0, version.stderr
    assert version.stdout.strip() == f'{script} {__version__}'
    shown = run_console(script, '--help', cwd=tmp_path)
    assert shown.returncode == 0 and shown.stdout.startswith(f'usage: {script}')
    assert '``' not in shown.stdout
    assert list(tmp_path.iterdir()) == []
