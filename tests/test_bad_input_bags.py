"""
Issue 9: unreadable bags and recovery that loses nothing (no ROS graph).

Each case is one line naming the file and what is wrong, exit code 1, never a traceback
(``sea_bag`` in-process through ``main(argv)``, and as the installed console script for a
representative few); ``recover`` never writes onto its input and keeps foreign channels.
"""
import json
import os
from pathlib import Path

from _bad_input_helpers import assert_one_line_error, float64_values, run_console
from _bad_input_helpers import write_float64_bag, write_json_bag
from mcap.reader import make_reader
import pytest
from sea_adrc_ros.bag.cli import format_start, main as sea_bag
from sea_adrc_ros.bag.reader import BagReader, clock_kind, MCAP_MAGIC, recover, SIM_TIME_LIMIT_NS
from sea_adrc_ros.bag.writer import BagWriter
from sea_adrc_ros.core.errors import InputError

# name -> (bytes of the file, words of its one-line error)
UNREADABLE = {
    'empty': (b'', 'empty file'),
    'random': (bytes(range(7, 256)) * 20, 'not an MCAP file'),
    'text': (b'name: force_nominal\nmode: force\n', 'not an MCAP file'),
    'magic_only': (MCAP_MAGIC, 'truncated MCAP header'),
    'eight_bytes': (MCAP_MAGIC[:5] + b'\x01\x02\x03', 'not an MCAP file'),
    'half_header': (MCAP_MAGIC + b'\x01' + (40).to_bytes(8, 'little') + b'ros', 'header'),
}


@pytest.fixture
def good_bag(tmp_path):
    """Return a complete 300-message Float64 bag in small chunks."""
    return write_float64_bag(tmp_path / 'good.mcap')


@pytest.mark.parametrize('name', sorted(UNREADABLE))
def test_info_and_recover_on_an_unreadable_file_say_one_line(tmp_path, capsys, name):
    content, words = UNREADABLE[name]
    bad = tmp_path / f'{name}.mcap'
    bad.write_bytes(content)
    with pytest.raises(InputError, match=words):
        BagReader(bad)
    assert sea_bag(['info', str(bad)]) == 1
    assert_one_line_error(1, capsys.readouterr().err, 'sea_bag: error:', str(bad), words)
    assert sea_bag(['recover', str(bad), str(tmp_path / 'out.mcap')]) == 1
    assert_one_line_error(1, capsys.readouterr().err, str(bad), words)
    assert not (tmp_path / 'out.mcap').exists()
    assert [p.name for p in tmp_path.iterdir()] == [bad.name]   # no temporary file left


@pytest.mark.parametrize('path, words', [
    ('/dev/null', 'not a regular file'),
    ('{tmp}/missing.mcap', 'no such bag file'),
    ('{tmp}', 'no .mcap file in this folder'),
])
def test_a_device_a_missing_file_and_a_folder_without_a_bag(tmp_path, capsys, path, words):
    path = path.format(tmp=tmp_path)
    assert sea_bag(['info', path]) == 1
    assert_one_line_error(1, capsys.readouterr().err, path, words)


def test_the_console_script_on_garbage_and_on_dev_null(tmp_path):
    garbage = tmp_path / 'garbage.mcap'
    garbage.write_bytes(os.urandom(4096))
    for path, words in ((garbage, 'not an MCAP file'), ('/dev/null', 'not a regular file')):
        done = run_console('sea_bag', 'info', path)
        assert done.returncode == 1
        assert_one_line_error(done.returncode, done.stderr, f'sea_bag: error: {path}', words)


def test_a_joint_state_topic_holding_float64_is_named(tmp_path):
    bag = BagReader(write_float64_bag(tmp_path / 'f64.mcap', topic='/motor/joint_state'))
    bag.require_type('/setpoint', 'std_msgs/msg/Float64')   # not recorded: nothing to say
    with pytest.raises(InputError, match='topic /motor/joint_state holds std_msgs/msg/Float64 '
                       'messages, expected sensor_msgs/msg/JointState'):
        bag.require_type('/motor/joint_state', 'sensor_msgs/msg/JointState')


def test_a_damaged_chunk_of_a_complete_file_is_named_and_recover_keeps_the_rest(tmp_path):
    path = write_float64_bag(tmp_path / 'bag.mcap', n=2000)
    with open(path, 'rb') as stream:
        chunks = make_reader(stream).get_summary().chunk_indexes
    middle = chunks[len(chunks) // 2].chunk_start_offset
    # opcode, length, start/end time, uncompressed size and crc, 'zstd', records length
    frame = middle + 1 + 8 + 8 + 8 + 8 + 4 + 4 + 4 + 8
    data = bytearray(Path(path).read_bytes())
    assert data[frame:frame + 4] == b'\x28\xb5\x2f\xfd'   # the zstd frame's magic number
    data[frame:frame + 4] = b'\x00' * 4
    Path(path).write_bytes(bytes(data))
    reader = BagReader(path)
    assert reader.complete   # the summary at the end is intact
    with pytest.raises(InputError, match='damaged MCAP chunk'):
        list(reader.messages())
    fixed, writer = recover(path, str(tmp_path / 'fixed.mcap'))
    assert not fixed.complete and 0 < writer.message_count < 2000
    values = float64_values(BagReader(tmp_path / 'fixed.mcap'))
    assert values == [float(k) for k in range(writer.message_count)]   # the prefix, in order


@pytest.mark.parametrize('how', ['same path', 'symlink', 'hard link', 'bag folder'])
def test_recover_never_writes_onto_its_input(tmp_path, capsys, good_bag, how):
    before = Path(good_bag).read_bytes()
    if how == 'same path':
        target = good_bag
    elif how == 'symlink':
        target = str(tmp_path / 'link.mcap')
        os.symlink(good_bag, target)
    elif how == 'hard link':
        target = str(tmp_path / 'hard.mcap')
        os.link(good_bag, target)
    else:   # a bag folder whose file is the output's file
        folder = tmp_path / 'run'
        folder.mkdir()
        good_bag = str(folder / 'run_0.mcap')
        Path(good_bag).write_bytes(before)
        target = str(folder)
    assert sea_bag(['recover', good_bag, target, '--force']) == 1
    assert_one_line_error(1, capsys.readouterr().err, 'is the input bag')
    assert Path(good_bag).read_bytes() == before
    assert BagReader(good_bag).message_count == 300


def test_recover_force_replaces_the_output_only_when_complete(tmp_path, good_bag):
    out = tmp_path / 'out.mcap'
    out.write_bytes(b'an older file')
    with pytest.raises(FileExistsError, match='exists'):
        recover(good_bag, str(out))
    assert out.read_bytes() == b'an older file'
    damaged = tmp_path / 'damaged.mcap'
    damaged.write_bytes(b'garbage')
    with pytest.raises(InputError):
        recover(str(damaged), str(out), overwrite=True)
    assert out.read_bytes() == b'an older file'   # a failed recovery leaves it as it was
    recover(good_bag, str(out), overwrite=True)
    assert float64_values(BagReader(out)) == [float(k) for k in range(300)]
    assert sorted(p.name for p in tmp_path.iterdir()) == ['damaged.mcap', 'good.mcap',
                                                          'out.mcap']   # no .partial left
    assert oct(out.stat().st_mode & 0o777) == oct(0o666 & ~_umask())


def _umask():
    mask = os.umask(0)
    os.umask(mask)
    return mask


def test_recover_keeps_a_foreign_channel_as_it_was(tmp_path):
    path = write_json_bag(tmp_path / 'foreign.mcap')
    assert sea_bag(['recover', path, str(tmp_path / 'fixed.mcap')]) == 0
    fixed = BagReader(tmp_path / 'fixed.mcap').topics['/pose']
    assert (fixed.message_encoding, fixed.schema_encoding, fixed.msg_type) == \
        ('json', 'jsonschema', 'Pose')
    assert fixed.definition == '{"type": "object", "properties": {"x": {}}}'
    assert fixed.channel_metadata == {'origin': 'foreign'}
    data = [json.loads(m.data) for m in BagReader(tmp_path / 'fixed.mcap').messages()]
    assert data == [{'x': k} for k in range(50)]


def test_recover_output_under_a_file_or_onto_a_folder_is_one_line(tmp_path, capsys, good_bag):
    for target, words in ((f'{good_bag}/x.mcap', 'is a file, not a folder'),
                          (f'{tmp_path}/dir.mcap', 'is a folder')):
        if target.endswith('dir.mcap'):
            os.mkdir(target)
        assert sea_bag(['recover', good_bag, target]) == 1
        assert_one_line_error(1, capsys.readouterr().err, words)


def test_bag_writer_rejects_bad_compression_and_chunk_size(tmp_path):
    for kwargs, words in (({'compression': 'gzip'}, 'compression must be one of'),
                          ({'chunk_size': 1}, 'chunk_size must be an integer >= 1024'),
                          ({'chunk_size': 4096.5}, 'chunk_size must be an integer')):
        with pytest.raises(InputError, match=words):
            BagWriter(str(tmp_path / 'a.mcap'), **kwargs)
    assert not (tmp_path / 'a.mcap').exists()


def test_info_prints_sim_time_bags_in_sim_time_and_wall_clock_bags_as_dates(tmp_path, capsys):
    sim = write_float64_bag(tmp_path / 'sim.mcap', start_ns=2_500_000_000)
    wall = write_float64_bag(tmp_path / 'wall.mcap', start_ns=1_797_000_000 * 10 ** 9)
    assert sea_bag(['info', sim]) == 0
    assert 'Start:             2.500000000 s sim time' in capsys.readouterr().out
    assert sea_bag(['info', wall]) == 0
    assert 'Start:             2026-12-11T' in capsys.readouterr().out
    assert sea_bag(['info', sim, '--json']) == 0
    assert json.loads(capsys.readouterr().out)['clock'] == 'sim'
    assert (clock_kind(SIM_TIME_LIMIT_NS - 1), clock_kind(SIM_TIME_LIMIT_NS)) == ('sim', 'wall')
    assert format_start(0, messages=0) == '- (no messages)'
