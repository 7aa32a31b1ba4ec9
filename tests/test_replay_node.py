"""
Replay node over real DDS: order, rate, selection, remapping, offset, loop, /clock, CLI.

Deadlines are checked exactly with a fake clock given to ``play(pacer=...)``; over real DDS
only order, counts and generous total bounds are asserted (a loaded machine stalls any
process for tens of ms, so wall-clock intervals are not a test).
"""
import os
import struct
import subprocess
import sys
import time

from _bag_helpers import close_executor
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sea_adrc_ros.bag.schedule import Pacer
from sea_adrc_ros.bag.writer import BagWriter
from sea_adrc_ros.nodes.process import spin_until
from sea_adrc_ros.nodes.replay_node import make_replay
from std_msgs.msg import Float64

INF = {'sec': 9223372036, 'nsec': 854775807}
LATCHED = {'history': 'unknown', 'depth': 0, 'reliability': 'reliable',
           'durability': 'transient_local', 'deadline': INF, 'lifespan': INF,
           'liveliness': 'automatic', 'liveliness_lease_duration': INF,
           'avoid_ros_namespace_conventions': False}
BEST_EFFORT = dict(LATCHED, reliability='best_effort', durability='volatile')
T0 = 1_700_000_000_000_000_000  # [ns] log time of the first message
DT_A = 10_000_000               # [ns] /a period
N_A = 40


def float64_cdr(value):
    return b'\x00\x01\x00\x00' + struct.pack('<d', value)


@pytest.fixture
def bag(tmp_path):
    """Write /a: 40 messages every 10 ms (value = index); /b: every 20 ms, 3 ms after /a."""
    path = str(tmp_path / 'replay.mcap')
    with BagWriter(path) as writer:
        a = writer.add_topic('/a', 'std_msgs/msg/Float64', [LATCHED])
        b = writer.add_topic('/b', 'std_msgs/msg/Float64', [BEST_EFFORT])
        for i in range(N_A):
            writer.write(a, float64_cdr(i), T0 + i * DT_A)
            if i % 2 == 0:
                writer.write(b, float64_cdr(-i), T0 + i * DT_A + 3_000_000)
    return path


class Listener:
    """Subscriber node recording (value, DDS reception time [ns]) per topic."""

    def __init__(self, context, topics):
        self.node = rclpy.create_node('listener', context=context)
        self.got = {t: [] for t in topics}
        for topic in topics:
            if topic == '/clock':
                self.node.create_subscription(
                    Clock, topic, lambda m, i, t=topic: self.got[t].append(
                        (m.clock.sec * 1_000_000_000 + m.clock.nanosec,
                         i['received_timestamp'])),
                    QoSProfile(depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT))
            else:  # reliable where the bag's publisher was (it then is on replay too)
                reliability = ReliabilityPolicy.BEST_EFFORT if topic == '/b' else \
                    ReliabilityPolicy.RELIABLE
                self.node.create_subscription(
                    Float64, topic, lambda m, i, t=topic: self.got[t].append(
                        (m.data, i['received_timestamp'])),
                    QoSProfile(depth=1000, reliability=reliability))


@pytest.fixture
def executor(ros_context):
    ex = SingleThreadedExecutor(context=ros_context)
    yield ex
    close_executor(ex)


def play(context, executor, listen, bag, **kwargs):
    listener = Listener(context, listen)
    replay = make_replay(context, bag, wait_for_subscribers=5.0, **kwargs)
    executor.add_node(listener.node)
    executor.add_node(replay)
    stats = replay.play(executor)
    expected = stats['published'] + stats['clock']
    spin_until(executor, lambda: sum(len(v) for v in listener.got.values()) >= expected, 2.0)
    return replay, listener, stats


@pytest.mark.parametrize('rate', [1.0, 2.0])
def test_replay_order_total_duration_and_qos(ros_context, executor, bag, rate):
    """
    Over real DDS only what a loaded machine cannot break: order, counts, generous bounds.

    The deadlines themselves are checked exactly on a fake clock (below and in
    test_replay_schedule.py); wall-clock intervals here would fail under load.
    """
    listener = Listener(ros_context, ['/a', '/b'])
    replay = make_replay(ros_context, bag, rate=rate)
    executor.add_node(listener.node)
    executor.add_node(replay)
    assert replay.wait_for_subscribers(executor, timeout_sec=5.0)
    start = time.monotonic()
    stats = replay.play(executor)
    elapsed = time.monotonic() - start
    assert stats['published'] == N_A + N_A // 2 and stats['loops'] == 1
    assert spin_until(executor, lambda: len(listener.got['/a']) >= N_A, 5.0)
    assert [v for v, _ in listener.got['/a']] == [float(i) for i in range(N_A)]
    # best effort: /b may lose a sample under load, but never reorders or invents one
    b = [v for v, _ in listener.got['/b']]
    assert b == sorted(b, reverse=True) and set(b) <= {float(-i) for i in range(0, N_A, 2)}
    # never early (absolute deadlines after a 20 ms lead-in), and not stuck
    nominal = (N_A - 1) * DT_A / 1e9 / rate   # [s] from the first to the last message
    assert nominal < elapsed < nominal + 3.0, (elapsed, stats)
    # replay offers the recorded QoS
    info = replay.get_publishers_info_by_topic('/a')[0].qos_profile
    assert info.reliability == ReliabilityPolicy.RELIABLE
    assert info.durability == DurabilityPolicy.TRANSIENT_LOCAL
    info_b = replay.get_publishers_info_by_topic('/b')[0].qos_profile
    assert info_b.reliability == ReliabilityPolicy.BEST_EFFORT
    # a second play() is a fresh run with its own statistics
    again = replay.play(executor)
    assert again['published'] == stats['published'] and again['loops'] == 1


class FakeClock:
    """Steady time [ns] that moves only when the replay sleeps or polls (exact deadlines)."""

    def __init__(self, start_ns=3_000_000_000):
        self.now = start_ns

    def sleep(self, seconds):
        self.now += round(seconds * 1e9)

    def poll(self):
        self.now += 1_000


def test_the_node_publishes_at_the_exact_deadlines_of_a_fake_clock(ros_context, executor,
                                                                   bag):
    """Rate, start offset, topic interleaving and the loop restart, through the node."""
    listener = Listener(ros_context, ['/a', '/b'])
    replay = make_replay(ros_context, bag, rate=2.0, start_offset=0.1, wait_for_subscribers=5.0)
    executor.add_node(listener.node)
    executor.add_node(replay)
    clock = FakeClock()
    start = clock.now
    published = []
    stats = replay.play(executor, loops=2,
                        pacer=Pacer(lambda: clock.now, clock.sleep, clock.poll),
                        before_publish=lambda topic, log_ns: published.append(
                            (topic, log_ns, clock.now)))
    assert stats['loops'] == 2 and stats['max_late_ms'] == 0.0
    origin = T0 + 100_000_000                      # the 0.1 s offset
    one_pass = sorted([('/a', T0 + i * DT_A) for i in range(10, N_A)]
                      + [('/b', T0 + i * DT_A + 3_000_000) for i in range(10, N_A, 2)],
                      key=lambda e: e[1])
    span = round((one_pass[-1][1] - origin) / 2.0)   # [ns] one pass at rate 2
    lead_in = 20_000_000
    want = [(topic, log_ns, start + lead_in + p * span + round((log_ns - origin) / 2.0))
            for p in range(2) for topic, log_ns in one_pass]
    assert published == want
    # and the messages really went out over DDS, in order
    assert spin_until(executor, lambda: len(listener.got['/a']) >= 2 * (N_A - 10), 5.0)
    assert [v for v, _ in listener.got['/a']] == [float(i) for i in range(10, N_A)] * 2


def test_selection_remap_and_start_offset(ros_context, executor, bag):
    replay, listener, stats = play(
        ros_context, executor, ['/a', '/b', '/replayed/a'], bag, topics=['/a'],
        remap=['/a:=/replayed/a'], start_offset=0.1)
    assert replay.topic_names == {'/a': '/replayed/a'}
    assert listener.got['/a'] == [] and listener.got['/b'] == []
    # 0.1 s offset skips the first 10 messages of /a
    assert [v for v, _ in listener.got['/replayed/a']] == [float(i) for i in range(10, N_A)]
    assert stats['topics'] == {'/a': N_A - 10}


def test_loop_and_clock(ros_context, executor, bag):
    listener = Listener(ros_context, ['/a', '/clock'])
    replay = make_replay(ros_context, bag, rate=4.0, topics=['/a'], loop=True,
                         publish_clock=True, wait_for_subscribers=5.0)
    executor.add_node(listener.node)
    executor.add_node(replay)
    stats = replay.play(executor, loops=2)
    assert stats['loops'] == 2 and stats['published'] == 2 * N_A
    spin_until(executor, lambda: len(listener.got['/a']) >= 2 * N_A
               and len(listener.got['/clock']) >= 2 * N_A, 2.0)
    values = [v for v, _ in listener.got['/a']]
    assert values == [float(i) for i in range(N_A)] * 2
    clock = [c for c, _ in listener.got['/clock']]
    assert clock == [T0 + i * DT_A for i in range(N_A)] * 2  # the bag's log times
    # (the loop restart's timing is checked exactly on a fake clock above)


def test_bad_arguments(ros_context, bag):
    with pytest.raises(ValueError):
        make_replay(ros_context, bag, topics=['/nope'])
    with pytest.raises(ValueError):
        make_replay(ros_context, bag, rate=0.0)
    with pytest.raises(ValueError):
        make_replay(ros_context, bag, remap=['/a'])


def test_sea_replay_cli(ros_context, ros_env, executor, bag):
    listener = Listener(ros_context, ['/a', '/b'])
    executor.add_node(listener.node)
    cli = os.path.join(os.path.dirname(sys.executable), 'sea_replay')
    proc = subprocess.Popen([cli, bag, '--rate', '4', '--topics', '/a',
                             '--wait-for-subscribers', '10'], env=ros_env,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        spin_until(executor, lambda: proc.poll() is not None, 20.0)
        spin_until(executor, lambda: len(listener.got['/a']) >= N_A, 2.0)
    finally:
        if proc.poll() is None:
            proc.kill()
        out = proc.communicate()[0]
    assert proc.returncode == 0, out
    # reliable across processes: every message arrives, in order; /b was not selected
    assert [v for v, _ in listener.got['/a']] == [float(i) for i in range(N_A)], out
    assert listener.got['/b'] == []
