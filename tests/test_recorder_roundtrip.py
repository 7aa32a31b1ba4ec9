"""Recorder node over real DDS: round trip of every package type, QoS matching, bursts."""
from pathlib import Path

from _bag_helpers import close_executor, make_message, PACKAGE_TOPICS, step_of
from mcap.reader import make_reader
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from rosbags.highlevel import AnyReader
from rosbags.typesys import get_types_from_msg
from sea_adrc_ros.bag.msgdefs import full_message_definition
from sea_adrc_ros.bag.qos_yaml import load_profiles
from sea_adrc_ros.bag.reader import BagReader
from sea_adrc_ros.nodes.process import spin_until
from sea_adrc_ros.nodes.recorder_node import DEFAULT_TOPICS, make_recorder, RecorderNode
from std_msgs.msg import Float64


@pytest.fixture(params=['single_threaded', 'events'])
def executor(request, ros_context):
    """Both executors the bringup can use (rclpy 7.1.6's EventsExecutor: spin_once only)."""
    if request.param == 'events':
        from rclpy.experimental import EventsExecutor
        ex = EventsExecutor(context=ros_context)
    else:
        ex = SingleThreadedExecutor(context=ros_context)
    yield ex
    close_executor(ex)


def test_default_topics_match_config_yaml():
    import yaml
    with open(Path(__file__).parent.parent / 'config' / 'recorder.yaml') as stream:
        params = yaml.safe_load(stream)['/**']['ros__parameters']
    assert params['topics'] == DEFAULT_TOPICS
    # every package topic; the emergency stop too (latched, published only on a stop)
    assert {'/' + t.lstrip('/') for t in DEFAULT_TOPICS} == \
        set(PACKAGE_TOPICS) | {'/emergency_stop'}


def test_round_trip_every_package_type(ros_context, executor, tmp_path):
    out = str(tmp_path / 'run.mcap')
    pub_node = rclpy.create_node('test_publisher', context=ros_context)
    pubs = {t: pub_node.create_publisher(cls, t, qos)
            for t, (cls, qos) in PACKAGE_TOPICS.items()}
    # the default list without /emergency_stop (nothing publishes it here)
    topics = [t for t in DEFAULT_TOPICS if t != 'emergency_stop']
    recorder = make_recorder(ros_context, out, topics=topics)
    executor.add_node(pub_node)
    executor.add_node(recorder)
    assert recorder.wait_until_subscribed(executor, timeout_sec=5.0)
    n_steps = 25
    sent = {t: [] for t in PACKAGE_TOPICS}
    for k in range(n_steps):
        for topic, pub in pubs.items():
            msg = make_message(topic, k)
            pub.publish(msg)
            sent[topic].append(msg)
        executor.spin_once(timeout_sec=0.0)
    total = n_steps * len(PACKAGE_TOPICS)
    assert spin_until(executor, lambda: recorder.stats()['messages'] >= total, 5.0), \
        recorder.stats()
    hashes = {t: str(pub_node.get_publishers_info_by_topic(t)[0].topic_type_hash)
              for t in PACKAGE_TOPICS}
    executor.remove_node(recorder)
    recorder.destroy_node()
    assert recorder.stats()['messages'] == total

    # 1. the mcap library
    got = {t: [] for t in PACKAGE_TOPICS}
    with open(out, 'rb') as stream:
        reader = make_reader(stream)
        summary = reader.get_summary()
        channels = {c.topic: c for c in summary.channels.values()}
        assert set(channels) == set(PACKAGE_TOPICS)
        last_log = 0
        for schema, channel, message in reader.iter_messages(log_time_order=True):
            cls = PACKAGE_TOPICS[channel.topic][0]
            assert schema.name == cls.__module__.split('.')[0] + '/msg/' + cls.__name__
            assert schema.encoding == 'ros2msg'
            assert schema.data.decode() == full_message_definition(schema.name)
            assert message.log_time >= last_log
            last_log = message.log_time
            assert message.publish_time > 0
            got[channel.topic].append(deserialize_message(message.data, cls))
    for topic, (cls, qos) in PACKAGE_TOPICS.items():
        assert got[topic] == sent[topic], topic  # same messages, same order
        offered = load_profiles(channels[topic].metadata['offered_qos_profiles'])
        assert len(offered) == 1
        assert offered[0]['reliability'] == qos.reliability.name.lower()
        assert offered[0]['durability'] == qos.durability.name.lower()
        assert channels[topic].metadata['topic_type_hash'] == hashes[topic]
        assert hashes[topic].startswith('RIHS01_')

    # 2. the independent rosbags library (it also checks CDR sizes and the type hashes)
    with AnyReader([Path(out)]) as reader:
        conns = {c.topic: c for c in reader.connections}
        assert {t: c.msgcount for t, c in conns.items()} == \
            {t: n_steps for t in PACKAGE_TOPICS}
        steps = {t: [] for t in PACKAGE_TOPICS}
        for conn, _, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            steps[conn.topic].append(step_of(conn.topic, msg))
            if conn.topic == '/motor/torque_command':
                assert list(msg.effort) == pytest.approx([0.01 * steps[conn.topic][-1]])
            if conn.topic == '/diagnostics':
                assert msg.status[0].values[0].value == str(steps[conn.topic][-1])
            if conn.topic == '/plant/true_state':
                assert list(msg.name) == ['theta_m', 'omega_m', 'f1_hat']
        assert steps == {t: list(range(n_steps)) for t in PACKAGE_TOPICS}
        for conn in reader.connections:
            qos = conn.ext.offered_qos_profiles[0]
            assert qos.reliability.name.lower() == \
                PACKAGE_TOPICS[conn.topic][1].reliability.name.lower()
            assert get_types_from_msg(conn.msgdef.data.split('\n' + '=' * 80)[0],
                                      conn.msgtype)


def test_lockstep_burst_has_no_gaps(ros_context, executor, tmp_path):
    """6 topics published every step, in bursts, as fast as possible: one message per step."""
    topics = ['/motor/joint_state', '/load/joint_state', '/setpoint', '/motor/torque_command',
              '/controller/estimates', '/plant/true_state']
    n_steps = 3000
    out = str(tmp_path / 'burst.mcap')
    pub_node = rclpy.create_node('lockstep', context=ros_context)
    pubs = [(t, pub_node.create_publisher(PACKAGE_TOPICS[t][0], t, PACKAGE_TOPICS[t][1]))
            for t in topics]
    recorder = make_recorder(ros_context, out, topics=[t.lstrip('/') for t in topics])
    executor.add_node(pub_node)
    executor.add_node(recorder)
    assert recorder.wait_until_subscribed(executor, timeout_sec=5.0)
    msgs = {t: [make_message(t, k) for k in range(n_steps)] for t in topics}
    step = [0]
    burst = 50  # steps published per executor turn (a busy lockstep executor gets behind)

    def publish_step():
        for _ in range(burst):
            k = step[0]
            if k >= n_steps:
                return
            for topic, pub in pubs:
                pub.publish(msgs[topic][k])
            step[0] += 1

    pub_node.create_timer(0.0, publish_step)
    assert spin_until(executor, lambda: step[0] >= n_steps, 30.0)
    assert spin_until(executor, lambda: recorder.stats()['messages'] >= 6 * n_steps, 5.0), \
        recorder.stats()
    stats = recorder.stats()
    executor.remove_node(recorder)
    recorder.destroy_node()
    assert stats['sequence_gaps'] == 0
    reader = BagReader(out)
    steps = {t: [] for t in topics}
    for msg in reader.messages(log_time_order=False):
        steps[msg.topic].append(step_of(msg.topic, deserialize_message(
            msg.data, PACKAGE_TOPICS[msg.topic][0])))
    for topic in topics:
        assert steps[topic] == list(range(n_steps)), topic


def test_qos_matching_late_topics_and_all(ros_context, executor, tmp_path):
    """Latched topic published before start, mixed reliability, topic appearing later."""
    out = str(tmp_path / 'all.mcap')
    node = rclpy.create_node('qos_publishers', context=ros_context)
    latched_qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
    latched = node.create_publisher(Float64, '/latched', latched_qos)
    latched.publish(Float64(data=42.0))  # before the recorder exists
    reliable = node.create_publisher(Float64, '/mixed', QoSProfile(
        depth=10, reliability=ReliabilityPolicy.RELIABLE))
    best_effort = node.create_publisher(Float64, '/mixed', QoSProfile(
        depth=10, reliability=ReliabilityPolicy.BEST_EFFORT))
    executor.add_node(node)
    recorder = RecorderNode(context=ros_context, parameter_overrides=[
        rclpy.parameter.Parameter('output', value=out),
        rclpy.parameter.Parameter('topics', value=['all']),
        rclpy.parameter.Parameter('discovery_period', value=0.05)])
    executor.add_node(recorder)
    assert recorder.wait_until_subscribed(executor, topics=['/latched', '/mixed'],
                                          timeout_sec=5.0)
    reliable.publish(Float64(data=1.0))
    best_effort.publish(Float64(data=2.0))
    late = node.create_publisher(Float64, '/late/topic', 10)
    assert spin_until(executor, lambda: late.get_subscription_count() > 0, 5.0)
    late.publish(Float64(data=3.0))
    assert spin_until(executor, lambda: recorder.stats()['topics'].get('/late/topic') == 1
                      and recorder.stats()['topics'].get('/mixed') == 2
                      and recorder.stats()['topics'].get('/latched') == 1, 5.0), \
        recorder.stats()
    executor.remove_node(recorder)
    recorder.destroy_node()
    reader = BagReader(out)
    assert '/rosout' in reader.topics  # 'all' records every non-hidden topic
    mixed = reader.topics['/mixed']
    assert sorted(p['reliability'] for p in mixed.offered_qos_profiles) == \
        ['best_effort', 'reliable']
    assert reader.topics['/latched'].offered_qos_profiles[0]['durability'] == 'transient_local'
    values = {m.topic: [] for m in reader.messages()}
    for m in reader.messages():
        values[m.topic].append(deserialize_message(m.data, Float64).data)
    assert values['/latched'] == [42.0]
    assert sorted(values['/mixed']) == [1.0, 2.0]
    assert values['/late/topic'] == [3.0]


def test_sim_time_log_time_is_clock_time(ros_context, executor, tmp_path):
    out = str(tmp_path / 'sim.mcap')
    node = rclpy.create_node('sim', context=ros_context)
    clock_pub = node.create_publisher(PACKAGE_TOPICS['/clock'][0], '/clock',
                                      PACKAGE_TOPICS['/clock'][1])
    js_pub = node.create_publisher(PACKAGE_TOPICS['/load/joint_state'][0], '/load/joint_state',
                                   PACKAGE_TOPICS['/load/joint_state'][1])
    executor.add_node(node)
    recorder = make_recorder(ros_context, out, topics=['load/joint_state'], use_sim_time=True)
    executor.add_node(recorder)
    assert recorder.wait_until_subscribed(executor, topics=['/load/joint_state', '/clock'],
                                          timeout_sec=5.0)
    for k in range(50):
        clock_pub.publish(make_message('/clock', k))
        js_pub.publish(make_message('/load/joint_state', k))
        if k % 7 == 0:
            executor.spin_once(timeout_sec=0.0)
    assert spin_until(executor, lambda: recorder.stats()['messages'] >= 50, 5.0)
    executor.remove_node(recorder)
    recorder.destroy_node()
    reader = BagReader(out)
    assert set(reader.topics) == {'/load/joint_state'}  # /clock used, not recorded
    logs = [m.log_time for m in reader.messages()]
    assert logs == [1_000_000 * (k + 1) for k in range(50)]  # the /clock value of each step


def test_bad_parameters_fail_loudly(ros_context, tmp_path):
    with pytest.raises(ValueError):
        make_recorder(ros_context, str(tmp_path / 'x.mcap'), compression='gzip')
