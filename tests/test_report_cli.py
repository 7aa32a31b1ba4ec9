"""
``sea_report`` on bad input: one stderr line naming the file or argument, exit 1 (issue 9).

Also its help (every flag explained, no raw reST) and ``--version``. The bad bags are the
cases the issue lists: random bytes, a missing file, an empty folder, a bag whose joint
state topics hold Float64; ``--out`` onto an existing file or under one.
"""
import os
from pathlib import Path
import subprocess
import sys

from _report_bags import offline_run, write_user_bag
import pytest
from sea_adrc_ros import __version__
from sea_adrc_ros.core.errors import InputError
from sea_adrc_ros.tools.report import build_parser, main, make_report


@pytest.fixture(scope='module')
def good_bag(tmp_path_factory):
    """Write a short, valid sim-time bag."""
    scenario, record = offline_run()
    return write_user_bag(tmp_path_factory.mktemp('good') / 'bench' / 'run.mcap', scenario,
                          record)


def _float64_bag(path):
    from rclpy.serialization import serialize_message
    from sea_adrc_ros.bag.writer import BagWriter
    from std_msgs.msg import Float64
    with BagWriter(str(path)) as bag:
        for topic in ('/motor/joint_state', '/load/joint_state'):
            bag.write(bag.add_topic(topic, 'std_msgs/msg/Float64'),
                      serialize_message(Float64(data=1.0)), log_time=0)
    return path


BAD_BAGS = {
    'random bytes': lambda tmp: _write(tmp / 'garbage.mcap', os.urandom(4096)),
    'empty file': lambda tmp: _write(tmp / 'empty.mcap', b''),
    'text file': lambda tmp: _write(tmp / 'notes.mcap', b'not a bag\n' * 20),
    'missing file': lambda tmp: tmp / 'missing.mcap',
    'empty folder': lambda tmp: _folder(tmp / 'empty_bag'),
    'Float64 joint states': lambda tmp: _float64_bag(tmp / 'float.mcap'),
}


def _write(path, data):
    path.write_bytes(data)
    return path


def _folder(path):
    path.mkdir()
    return path


def _one_error_line(capsys, *names):
    """Return the one stderr line, checked to be ``sea_report: error: ...`` naming ``names``."""
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, captured.err
    assert lines[0].startswith('sea_report: error: '), lines[0]
    for name in names:
        assert str(name) in lines[0], lines[0]
    assert captured.out == ''
    return lines[0]


@pytest.mark.parametrize('case', sorted(BAD_BAGS))
def test_a_bad_bag_is_one_line_and_exit_1(case, tmp_path, capsys):
    bag = BAD_BAGS[case](tmp_path)
    assert main([str(bag), '--out', str(tmp_path / 'out')]) == 1
    _one_error_line(capsys, bag.name)
    assert not (tmp_path / 'out').exists()               # nothing written


def test_a_bad_bag_among_good_ones_leaves_no_partial_report(good_bag, tmp_path):
    garbage = _write(tmp_path / 'garbage.mcap', os.urandom(512))
    with pytest.raises(InputError, match='garbage.mcap'):
        make_report([good_bag, garbage], tmp_path / 'out', progress=None)
    assert not (tmp_path / 'out').exists()


def test_out_onto_an_existing_file_is_refused_before_reading_the_bags(good_bag, tmp_path,
                                                                      capsys):
    target = _write(tmp_path / 'report.md', b'keep me\n')
    assert main([str(good_bag), '--out', str(target)]) == 1
    line = _one_error_line(capsys, '--out', target)
    assert line.endswith('exists and is not a folder')
    assert target.read_bytes() == b'keep me\n'


def test_out_under_a_file_is_refused(good_bag, tmp_path, capsys):
    parent = _write(tmp_path / 'a_file', b'')
    assert main([str(good_bag), '--out', str(parent / 'out')]) == 1
    assert _one_error_line(capsys, '--out').endswith(f'{parent} is not a folder')


def test_a_good_bag_still_reports(good_bag, tmp_path, capsys):
    assert main([str(good_bag), '--out', str(tmp_path / 'out')]) == 0
    out = capsys.readouterr().out.strip()
    assert out == str((tmp_path / 'out' / 'report.md').resolve())


def test_every_flag_has_help_and_the_help_has_no_rest_markers():
    parser = build_parser()
    for action in parser._actions:
        assert action.help and action.help.strip(), action.option_strings or action.dest
    text = parser.format_help()
    assert '``' not in text and ':func:' not in text and ':data:' not in text


def test_version_prints_the_package_version(capsys):
    with pytest.raises(SystemExit) as done:
        main(['--version'])
    assert done.value.code == 0
    assert capsys.readouterr().out.strip() == f'sea_report {__version__}'


def test_the_installed_command_prints_one_line_for_garbage(tmp_path, ros_env):
    garbage = _write(tmp_path / 'garbage.mcap', os.urandom(4096))
    exe = Path(sys.executable).with_name('sea_report')
    done = subprocess.run([str(exe), str(garbage), '--out', str(tmp_path / 'out')],
                          capture_output=True, text=True, timeout=120, env=ros_env)
    assert done.returncode == 1
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f'sea_report: error: {garbage}: '), lines
