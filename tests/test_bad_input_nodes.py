"""
Issue 9: the recorder and replay nodes and ``sea_replay`` on bad bags, outputs and arguments.

Console scripts as subprocesses on the test's ROS domain for a representative set (one line
naming the file or parameter, exit code 1, no traceback), the Python API in-process for the
rest. ``--help`` and ``--version`` are answered before anything is created.
"""
import os

from _bad_input_helpers import (assert_one_line_error, run_console, tmpfs_folder,
                                write_float64_bag)
import pytest
from sea_adrc_ros.core.errors import InputError
from sea_adrc_ros.nodes.recorder_node import make_recorder
from sea_adrc_ros.nodes.replay_node import make_replay
from sea_adrc_ros.tools.replay_cli import main as sea_replay


@pytest.fixture
def read_only_dir(tmp_path):
    """Yield a folder on a read-only tmpfs (root ignores chmod; a read-only mount it cannot)."""
    with tmpfs_folder(tmp_path / 'ro', 'ro,size=64k') as folder:
        yield folder


@pytest.mark.parametrize('script', ['recorder_node', 'replay_node'])
def test_help_and_version_create_nothing(tmp_path, ros_env, script):
    done = run_console(script, '--help', cwd=tmp_path, env=ros_env)
    assert done.returncode == 0 and 'usage: ' + script in done.stdout, done.stderr
    assert '``' not in done.stdout and 'parameters (--ros-args -p NAME:=VALUE)' in done.stdout
    version = run_console(script, '--version', cwd=tmp_path, env=ros_env)
    assert version.returncode == 0 and version.stdout.startswith(script + ' 0.')
    assert list(tmp_path.iterdir()) == []   # no sea_<date>.mcap (issue 9)


@pytest.mark.parametrize('output, words', [
    ('{tmp}/old.mcap', 'bag file exists'),
    ('{tmp}/file.txt/x.mcap', '{tmp}/file.txt is a file, not a folder'),
    ('{tmp}/file.txt', 'exists and is not a folder'),
])
def test_recorder_node_bad_output_is_one_line(tmp_path, ros_env, output, words):
    (tmp_path / 'old.mcap').write_bytes(b'keep me')
    (tmp_path / 'file.txt').write_text('in the way')
    done = run_console('recorder_node', '--ros-args', '-p',
                       'output:=' + output.format(tmp=tmp_path), env=ros_env)
    assert done.returncode == 1
    assert_one_line_error(1, done.stderr, 'recorder_node: error:', words.format(tmp=tmp_path))
    assert (tmp_path / 'old.mcap').read_bytes() == b'keep me'


def test_recorder_output_in_a_read_only_folder(ros_context, read_only_dir):
    with pytest.raises(InputError, match=f'{read_only_dir}/x.mcap: cannot be created, folder '
                       f'{read_only_dir} is not writable'):
        make_recorder(ros_context, str(read_only_dir / 'x.mcap'))


@pytest.mark.parametrize('setting, value, words', [
    ('compression', 'gzip', r"compression must be one of \['lz4', 'none', 'zstd'\]"),
    ('chunk_size', 1, 'chunk_size'),
    ('flush_period', -1.0, 'flush_period'),
    ('drain_period', 0.0, 'drain_period'),
    ('qos_depth', 0, 'qos_depth'),
])
def test_recorder_bad_settings_are_named_and_leave_no_file(ros_context, tmp_path, setting,
                                                           value, words):
    with pytest.raises(ValueError, match=words):
        make_recorder(ros_context, str(tmp_path / 'x.mcap'), **{setting: value})
    assert list(tmp_path.iterdir()) == []


def test_recorder_node_bad_compression_as_a_process(tmp_path, ros_env):
    done = run_console('recorder_node', '--ros-args', '-p', f'output:={tmp_path}/x.mcap',
                       '-p', 'compression:=gzip', env=ros_env)
    assert_one_line_error(done.returncode, done.stderr, 'compression must be one of')
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize('name, content, words', [
    ('garbage.mcap', bytes(range(256)) * 8, 'not an MCAP file'),
    ('empty.mcap', b'', 'empty file'),
    ('missing.mcap', None, 'no such bag file'),
    ('folder', 'dir', 'no .mcap file in this folder'),
])
def test_replay_on_a_bad_bag_is_one_line(ros_context, ros_env, tmp_path, name, content, words):
    path = tmp_path / name
    if content == 'dir':
        path.mkdir()
    elif content is not None:
        path.write_bytes(content)
    with pytest.raises(InputError, match=words):
        make_replay(ros_context, str(path))
    for argv in (['replay_node', '--ros-args', '-p', f'bag:={path}'], ['sea_replay', path]):
        done = run_console(*argv, env=ros_env)
        assert done.returncode == 1
        assert_one_line_error(1, done.stderr, str(path), words)


def test_replay_refuses_a_foreign_topic_it_was_asked_for(ros_context, tmp_path):
    from _bad_input_helpers import write_json_bag
    bag = write_json_bag(tmp_path / 'foreign.mcap')
    with pytest.raises(InputError, match='topic /pose holds json messages, not ROS 2 CDR'):
        make_replay(ros_context, bag, topics=['/pose'])
    node = make_replay(ros_context, bag)   # all topics: the foreign one is skipped, said once
    try:
        assert node.topic_names == {}
    finally:
        node.destroy_node()


@pytest.mark.parametrize('argv, words', [
    (['--rate', 'inf'], '--rate: rate must be finite'),
    (['--rate', '0'], '--rate: rate must be a number'),
    (['--qos-depth', '0'], '--qos-depth: qos_depth'),
    (['--start-offset', '-1'], '--start-offset: start_offset'),
    (['--remap', 'a'], "--remap: remap must be old:=new, got 'a'"),
])
def test_sea_replay_checks_its_flags_before_ros_starts(tmp_path, capsys, argv, words):
    bag = write_float64_bag(tmp_path / 'good.mcap')
    assert sea_replay([bag] + argv) == 1
    assert_one_line_error(1, capsys.readouterr().err, 'sea_replay: error:', words)


def test_sea_replay_missing_bag_before_ros(tmp_path, capsys):
    assert sea_replay([str(tmp_path / 'none.mcap')]) == 1
    assert_one_line_error(1, capsys.readouterr().err, 'sea_replay: error:', 'no such bag file')
    assert not os.path.exists(tmp_path / 'none.mcap')
