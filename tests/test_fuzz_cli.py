"""
Fuzzing (issue 9): random argument lists into the ``main(argv)`` of every tool of part A.

Each call returns 0 or 1 (one line on bad input, :func:`~sea_adrc_ros.core.errors.run_cli`)
or ends in argparse's ``SystemExit`` (0 for ``--help``/``--version``, 2 for a usage error);
nothing else escapes. Arguments are drawn from each tool's own vocabulary (its flags, good and
bad values, good and bad files), so most lists get past the parser. Runs stay tiny: the one
valid scenario lasts 20 ms, and ``sea_bringup`` and ``sea_replay`` are only given inputs that
fail before ROS starts; the nodes' own parsers are fuzzed without starting a node.
"""
import os
import tempfile

from _bad_input_helpers import write_float64_bag
from _fuzz_settings import fuzz_settings
from hypothesis import given, strategies as st
import pytest
from sea_adrc_ros.core.errors import without_ros_arguments

NUMBERS = ['0', '-1', '1', '250', '1000', '1e9', '1e400', 'inf', '-inf', 'nan', 'x', '',
           '0.5', '2**31', '99999999999']


@pytest.fixture(scope='module')
def files(tmp_path_factory):
    """Return named input files: a tiny valid scenario, bad ones, a good bag, garbage."""
    folder = tmp_path_factory.mktemp('inputs')
    (folder / 'tiny.yaml').write_text('name: tiny\nmode: force\nduration: 0.02\n'
                                      'controllers: [ladrc]\n')
    (folder / 'tabs.yaml').write_text('name: x\n\tmode: force\n')
    (folder / 'typo.yaml').write_text('name: x\nmode: force\nduration: 1\n'
                                      'controller: {obsrver_bandwidth: 3}\n')
    (folder / 'garbage.mcap').write_bytes(bytes(range(256)))
    (folder / 'file.txt').write_text('in the way')
    write_float64_bag(folder / 'good.mcap', n=20)
    (folder / 'empty').mkdir()
    return {name: str(folder / name) for name in
            ('tiny.yaml', 'tabs.yaml', 'typo.yaml', 'garbage.mcap', 'good.mcap', 'file.txt')} \
        | {'missing': str(folder / 'missing.yaml'), 'folder': str(folder),
           'empty_folder': str(folder / 'empty'),
           'under_file': str(folder / 'file.txt' / 'out.csv')}


def call(main, argv):
    """Call ``main(argv)``; return its exit code (argparse's SystemExit code included)."""
    try:
        code = main(argv)
    except SystemExit as stop:
        assert stop.code in (0, 2), (argv, stop.code)
        return stop.code
    assert code in (0, 1), (argv, code)
    return code


def argv_from(data, vocabulary, positional):
    """Draw an argument list: positionals and flags with values, in any order."""
    words = data.draw(st.lists(st.one_of(st.sampled_from(vocabulary), st.text(max_size=6)),
                               max_size=6))
    head = data.draw(st.lists(st.sampled_from(positional), max_size=2))
    return data.draw(st.permutations(head + words))


@fuzz_settings(40)
@given(st.data())
def test_sea_sim(files, data):
    from sea_adrc_ros.tools.sim import main
    with tempfile.TemporaryDirectory() as out:
        vocabulary = ['--controller', 'ladrc', 'gpio', 'tdc', '--rate', '--seed', '--csv',
                      '--plot', '--design', '--help', '--version', os.path.join(out, 'r.csv'),
                      files['folder'], files['under_file']] + NUMBERS
        call(main, argv_from(data, vocabulary, [files['tiny.yaml'], files['tabs.yaml'],
                                                files['typo.yaml'], files['missing']]))


@fuzz_settings(40)
@given(st.data())
def test_sea_bringup_before_ros(files, data):
    from sea_adrc_ros.tools.bringup import main
    vocabulary = ['--controller', 'ladrc', 'gpio', '--csv', '--record', '--duration',
                  '--executor', 'events', 'single_threaded', '--help', '--version',
                  files['good.mcap'], files['under_file'], files['folder']] + NUMBERS
    argv = argv_from(data, vocabulary, [files['tabs.yaml'], files['typo.yaml'],
                                        files['missing'], files['garbage.mcap']])
    if not any(a in (files['tabs.yaml'], files['typo.yaml'], files['missing'],
                     files['garbage.mcap']) for a in argv):
        argv = [files['missing']] + argv   # never a valid scenario: no ROS run
    call(main, argv)


@fuzz_settings(40)
@given(st.data())
def test_sea_bag(files, data):
    from sea_adrc_ros.bag.cli import main
    with tempfile.TemporaryDirectory() as out:
        vocabulary = ['info', 'recover', '--json', '--force', '--compression', 'zstd', 'lz4',
                      'none', 'bz2', '--help', '--version', os.path.join(out, 'fixed.mcap'),
                      files['folder'], files['under_file']]
        call(main, argv_from(data, vocabulary, [files['good.mcap'], files['garbage.mcap'],
                                                files['missing'], files['file.txt']]))


@fuzz_settings(30)
@given(st.data())
def test_sea_replay_before_ros(files, data):
    from sea_adrc_ros.tools.replay_cli import main
    vocabulary = ['--rate', '--topics', '/setpoint', '--remap', 'a:=b', 'a', '--start-offset',
                  '--loop', '--clock', '--qos-depth', '--wait-for-subscribers', '--help',
                  '--version'] + NUMBERS
    bad = [files['garbage.mcap'], files['missing'], files['empty_folder'], files['file.txt']]
    argv = argv_from(data, vocabulary, bad)
    if not any(a in bad for a in argv):
        argv = [files['missing']] + argv   # a bad bag: fails before ROS starts
    call(main, argv)


@fuzz_settings(40)
@given(st.lists(st.one_of(st.sampled_from(['--help', '-h', '--version', '--ros-args', '--',
                                           '-p', 'output:=x.mcap', '--bogus', '-r']),
                          st.text(max_size=6)), max_size=6))
def test_the_nodes_command_lines_without_starting_a_node(argv):
    from sea_adrc_ros.nodes.recorder_node import build_parser as recorder_parser
    from sea_adrc_ros.nodes.replay_node import build_parser as replay_parser
    for parser in (recorder_parser(), replay_parser()):
        call(lambda args: parser.parse_args(without_ros_arguments(args)) and 0, argv)
