"""MCAP layout, QoS YAML, truncated reading and recover: no ROS graph (rclpy not imported)."""
import os
from pathlib import Path
import struct
import subprocess
import sys

from mcap.exceptions import McapError
from mcap.reader import make_reader
import pytest
from rosbags.highlevel import AnyReader
from rosbags.typesys import get_types_from_msg, get_typestore, Stores
from sea_adrc_ros.bag import msgdefs, qos_yaml
from sea_adrc_ros.bag.reader import BagReader, recover
from sea_adrc_ros.bag.schedule import parse_remaps, ReplaySchedule
from sea_adrc_ros.bag.writer import BagWriter
import yaml

VENV_BIN = os.path.dirname(sys.executable)
INF = {'sec': 9223372036, 'nsec': 854775807}
BEST_EFFORT = {'history': 'keep_last', 'depth': 5, 'reliability': 'best_effort',
               'durability': 'volatile', 'deadline': INF, 'lifespan': INF,
               'liveliness': 'automatic', 'liveliness_lease_duration': INF,
               'avoid_ros_namespace_conventions': False}
LATCHED = dict(BEST_EFFORT, reliability='reliable', durability='transient_local', depth=1)
TYPES = ['sensor_msgs/msg/JointState', 'std_msgs/msg/Float64', 'rosgraph_msgs/msg/Clock',
         'diagnostic_msgs/msg/DiagnosticArray']


# RIHS01 hash of std_msgs/msg/Float64, computed independently by rosbags
FLOAT64_HASH = get_typestore(Stores.ROS2_JAZZY).hash_rihs01('std_msgs/msg/Float64')


def float64_cdr(value):
    """Exact CDR of std_msgs/Float64 (little endian)."""
    return b'\x00\x01\x00\x00' + struct.pack('<d', value)


# -- message definitions ---------------------------------------------------------------------
@pytest.mark.parametrize('type_name', TYPES)
def test_definition_is_installed_msg_text_with_dependencies(type_name):
    text = msgdefs.full_message_definition(type_name)
    pkg, _, name = msgdefs.split_type_name(type_name)
    with open(msgdefs.find_msg_file(type_name), encoding='utf-8') as stream:
        top = stream.read()
    assert text.startswith(top)
    sections = text.split('\n' + '=' * 80 + '\n')
    assert sections[0] == top
    seen = set()
    for section in sections[1:]:
        first, _, body = section.partition('\n')
        assert first.startswith('MSG: ')
        dep = first[len('MSG: '):]
        assert '/' in dep and dep not in seen
        seen.add(dep)
        with open(msgdefs.find_msg_file(dep), encoding='utf-8') as stream:
            assert body == stream.read()
    # rosbags parses the top-level definition; every referenced type is in the text
    types = get_types_from_msg(top, type_name)
    assert type_name in types
    if type_name == 'sensor_msgs/msg/JointState':
        assert seen == {'std_msgs/Header', 'builtin_interfaces/Time'}
    if type_name == 'diagnostic_msgs/msg/DiagnosticArray':
        assert {'diagnostic_msgs/DiagnosticStatus', 'diagnostic_msgs/KeyValue',
                'std_msgs/Header', 'builtin_interfaces/Time'} == seen


def test_missing_definition_raises():
    with pytest.raises(msgdefs.DefinitionNotFoundError):
        msgdefs.full_message_definition('no_such_pkg/msg/Nothing')
    with pytest.raises(ValueError):
        msgdefs.split_type_name('not a type')


# -- QoS YAML --------------------------------------------------------------------------------
def test_qos_yaml_round_trip_and_int_form():
    text = qos_yaml.dump_profiles([BEST_EFFORT, LATCHED])
    assert text.startswith('- history: keep_last\n  depth: 5\n  reliability: best_effort')
    assert qos_yaml.load_profiles(text) == [BEST_EFFORT, LATCHED]
    legacy = yaml.safe_dump([dict(BEST_EFFORT, history=1, reliability=2, durability=2,
                                  liveliness=1)])
    assert qos_yaml.load_profiles(legacy) == [BEST_EFFORT]
    with pytest.raises(ValueError):
        qos_yaml.load_profiles('- {history: keep_last}')


def test_adapt_request_follows_rosbag2():
    req = qos_yaml.adapt_request_to_offers([LATCHED, LATCHED], 100)
    assert (req['reliability'], req['durability'], req['depth']) == \
        ('reliable', 'transient_local', 100)
    req = qos_yaml.adapt_request_to_offers([LATCHED, BEST_EFFORT], 100)
    assert (req['reliability'], req['durability']) == ('best_effort', 'volatile')
    with pytest.raises(ValueError):
        qos_yaml.adapt_request_to_offers([LATCHED], 0)


def test_adapt_offer_for_replay():
    offer = qos_yaml.adapt_offer_to_recorded([dict(LATCHED, history='unknown', depth=0)], 7)
    assert (offer['history'], offer['depth'], offer['reliability'], offer['durability']) == \
        ('keep_last', 7, 'reliable', 'transient_local')
    mixed = qos_yaml.adapt_offer_to_recorded([LATCHED, BEST_EFFORT], 7)
    assert (mixed['reliability'], mixed['durability']) == ('reliable', 'volatile')


# -- writer / reader -------------------------------------------------------------------------
def write_bag(path, n=200, **kwargs):
    with BagWriter(path, **kwargs) as bag:
        a = bag.add_topic('/a', 'std_msgs/msg/Float64', [BEST_EFFORT], FLOAT64_HASH)
        b = bag.add_topic('/b', 'std_msgs/msg/Float64', [LATCHED])
        for i in range(n):
            bag.write(a, float64_cdr(i), 1_000_000_000 + i * 1000, publish_time=5 + i,
                      sequence=i + 1)
            if i % 2 == 0:
                bag.write(b, float64_cdr(-i), 1_000_000_000 + i * 1000 + 1)
    return bag


@pytest.mark.parametrize('compression', ['zstd', 'lz4', 'none'])
def test_mcap_layout_matches_rosbag2(tmp_path, compression):
    path = str(tmp_path / 'x.mcap')
    write_bag(path, compression=compression, chunk_size=2048)
    with open(path, 'rb') as stream:
        reader = make_reader(stream)
        assert reader.get_header().profile == 'ros2'
        summary = reader.get_summary()
        assert summary.statistics.message_count == 300
        assert len(summary.chunk_indexes) > 1
        expected = '' if compression == 'none' else compression
        assert {c.compression for c in summary.chunk_indexes} == {expected}
        assert all(c.message_index_length > 0 for c in summary.chunk_indexes)
        schema = next(iter(summary.schemas.values()))
        assert (schema.name, schema.encoding) == ('std_msgs/msg/Float64', 'ros2msg')
        assert schema.data.decode() == msgdefs.full_message_definition('std_msgs/msg/Float64')
        ch = {c.topic: c for c in summary.channels.values()}
        assert ch['/a'].message_encoding == 'cdr'
        assert qos_yaml.load_profiles(ch['/a'].metadata['offered_qos_profiles']) == \
            [BEST_EFFORT]
        assert ch['/a'].metadata['topic_type_hash'] == FLOAT64_HASH
        metas = [m for m in reader.iter_metadata() if m.name == 'rosbag2']
        assert len(metas) == 2  # at open and at close, like rosbag2
        meta = yaml.safe_load(metas[-1].metadata['serialized_metadata'])
        assert metas[-1].metadata['ROS_DISTRO'] == 'jazzy'
        assert meta['version'] == 9 and meta['storage_identifier'] == 'mcap'
        assert meta['ros_distro'] == 'jazzy' and meta['message_count'] == 300
        counts = {t['topic_metadata']['name']: t['message_count']
                  for t in meta['topics_with_message_count']}
        assert counts == {'/a': 200, '/b': 100}
        assert meta['duration']['nanoseconds'] == 199 * 1000
        msgs = list(reader.iter_messages(topics=['/a']))
        assert [m.sequence for _, _, m in msgs] == list(range(1, 201))
        assert [m.publish_time for _, _, m in msgs] == [5 + i for i in range(200)]


def test_rosbags_reads_file_and_bag_folder(tmp_path):
    write_bag(str(tmp_path / 'x.mcap'))
    write_bag(str(tmp_path / 'folder'))
    assert (tmp_path / 'folder' / 'metadata.yaml').exists()
    assert (tmp_path / 'folder' / 'folder_0.mcap').exists()
    for path in (tmp_path / 'x.mcap', tmp_path / 'folder'):
        with AnyReader([Path(path)]) as reader:
            conns = {c.topic: c for c in reader.connections}
            assert conns['/a'].msgcount == 200
            qos = conns['/b'].ext.offered_qos_profiles[0]
            assert (qos.reliability.name, qos.durability.name) == \
                ('RELIABLE', 'TRANSIENT_LOCAL')
            values = [reader.deserialize(raw, c.msgtype).data
                      for c, _, raw in reader.messages(connections=[conns['/a']])]
            assert values == [float(i) for i in range(200)]


def test_rejects_bad_arguments(tmp_path):
    with pytest.raises(ValueError):
        BagWriter(str(tmp_path / 'a.mcap'), compression='bz2')
    write_bag(str(tmp_path / 'b.mcap'))
    with pytest.raises(FileExistsError):
        BagWriter(str(tmp_path / 'b.mcap'))
    with BagWriter(str(tmp_path / 'c.mcap')) as bag:
        bag.add_topic('/a', 'std_msgs/msg/Float64')
        with pytest.raises(ValueError):
            bag.add_topic('/a', 'sensor_msgs/msg/JointState')


def truncated_copy(tmp_path, cut):
    """Write a bag whose writer never closed (like SIGKILL), cut ``cut`` bytes after a flush."""
    path = str(tmp_path / 'killed.mcap')
    bag = BagWriter(path, chunk_size=1024)
    a = bag.add_topic('/a', 'std_msgs/msg/Float64', [BEST_EFFORT])
    for i in range(500):
        bag.write(a, float64_cdr(i), 1000 + i)
    bag.flush()
    flushed = os.path.getsize(path)
    for i in range(500, 520):  # in the open chunk: lost
        bag.write(a, float64_cdr(i), 1000 + i)
    with open(path, 'ab') as stream:  # half a record at the end
        stream.write(b'\x06' + (10 ** 6).to_bytes(8, 'little') + b'\x00' * cut)
    return path, flushed


@pytest.mark.parametrize('cut', [0, 7, 300])
def test_truncated_file_reads_to_last_chunk_and_recovers(tmp_path, cut):
    path, _ = truncated_copy(tmp_path, cut)
    with open(path, 'rb') as stream, pytest.raises(McapError):
        list(make_reader(stream).iter_messages())  # mcap 1.6.0 needs the footer
    reader = BagReader(path)
    assert not reader.complete
    assert [struct.unpack('<d', m.data[4:])[0] for m in reader.messages()] == \
        [float(i) for i in range(500)]
    out = str(tmp_path / 'fixed.mcap')
    recover(path, out)
    fixed = BagReader(out)
    assert fixed.complete and fixed.message_count == 500
    assert fixed.topics['/a'].offered_qos_profiles == [BEST_EFFORT]
    with AnyReader([Path(out)]) as any_reader:
        assert sum(1 for _ in any_reader.messages()) == 500


def test_sea_bag_cli(tmp_path):
    path, _ = truncated_copy(tmp_path, 3)
    out = tmp_path / 'fixed.mcap'
    info = subprocess.run([os.path.join(VENV_BIN, 'sea_bag'), 'info', path],
                          capture_output=True, text=True, check=True).stdout
    assert 'NO (truncated' in info and '/a' in info
    rec = subprocess.run([os.path.join(VENV_BIN, 'sea_bag'), 'recover', path, str(out)],
                         capture_output=True, text=True, check=True).stdout
    assert '500 messages' in rec
    info = subprocess.run([os.path.join(VENV_BIN, 'sea_bag'), 'info', str(out), '--json'],
                          capture_output=True, text=True, check=True).stdout
    data = yaml.safe_load(info)
    assert data['complete'] and data['messages'] == 500
    assert data['topics'][0]['offered_qos_profiles'][0]['reliability'] == 'best_effort'
    bad = subprocess.run([os.path.join(VENV_BIN, 'sea_bag'), 'info', str(tmp_path / 'no')],
                         capture_output=True, text=True)
    assert bad.returncode == 1


# -- replay schedule -------------------------------------------------------------------------
def test_schedule_absolute_deadlines_and_rate():
    s = ReplaySchedule(origin_ns=1000, rate=2.0)
    with pytest.raises(RuntimeError):
        s.due_ns(1000)
    s.start(50)
    assert [s.due_ns(t) for t in (1000, 1002, 3000)] == [50, 51, 1050]
    s.restart(3000)
    assert s.due_ns(1000) == 1050
    for bad in (0.0, -1.0, float('inf'), float('nan')):
        with pytest.raises(ValueError):
            ReplaySchedule(0, bad)


def test_parse_remaps():
    assert parse_remaps(['/a:=/b', 'c:=d']) == {'/a': '/b', '/c': '/d'}
    assert parse_remaps({'x': '/y'}) == {'/x': '/y'}
    for bad in (['/a'], ['/a:='], [':=/b']):
        with pytest.raises(ValueError):
            parse_remaps(bad)


def test_pure_modules_do_not_import_rclpy():
    code = ('import sys; import sea_adrc_ros.bag.writer, sea_adrc_ros.bag.reader, '
            'sea_adrc_ros.bag.cli, sea_adrc_ros.bag.schedule; '
            'assert "rclpy" not in sys.modules, "rclpy imported"')
    subprocess.run([sys.executable, '-c', code], check=True)
