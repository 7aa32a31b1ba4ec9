"""The installed ``recorder_node`` console script under SIGINT, SIGTERM and SIGKILL."""
import os
from pathlib import Path
import signal
import subprocess
import sys

from _bag_helpers import make_message, step_of
from mcap.exceptions import McapError
from mcap.reader import make_reader
import pytest
import rclpy
from rclpy.duration import Duration
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from rosbags.highlevel import AnyReader
from sea_adrc_ros.bag.reader import BagReader, recover
from sea_adrc_ros.nodes.process import spin_until
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

RECORDER = os.path.join(os.path.dirname(sys.executable), 'recorder_node')
RELIABLE = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
N_STEPS = 400


def _scan_count(path):
    try:
        return BagReader(path).message_count
    except Exception:  # header not written yet
        return -1


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM, signal.SIGKILL],
                         ids=['SIGINT', 'SIGTERM', 'SIGKILL'])
def test_recorder_signal_leaves_readable_bag(ros_context, ros_env, tmp_path, sig):
    out = str(tmp_path / 'rec.mcap')
    proc = subprocess.Popen(
        [RECORDER, '--ros-args', '-p', f'output:={out}',
         '-p', 'topics:=[setpoint, motor/joint_state]', '-p', 'flush_period:=0.2',
         '-p', 'chunk_size:=4096'],
        env=ros_env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    node = rclpy.create_node('signal_test_publisher', context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    try:
        setpoint = node.create_publisher(Float64, '/setpoint', RELIABLE)
        joint = node.create_publisher(JointState, '/motor/joint_state', RELIABLE)
        assert spin_until(executor, lambda: setpoint.get_subscription_count() > 0
                          and joint.get_subscription_count() > 0, 15.0), \
            'recorder subprocess never subscribed'
        for k in range(N_STEPS):  # ~1 kHz for 0.4 s
            setpoint.publish(make_message('/setpoint', k))
            joint.publish(make_message('/motor/joint_state', k))
            executor.spin_once(timeout_sec=0.001)
        assert setpoint.wait_for_all_acked(Duration(seconds=5))
        assert joint.wait_for_all_acked(Duration(seconds=5))
        total = 2 * N_STEPS
        if sig == signal.SIGKILL:
            # everything acked is written once the periodic flush has finished the chunk
            assert spin_until(executor, lambda: _scan_count(out) == total, 5.0), \
                _scan_count(out)
        proc.send_signal(sig)
        rc = proc.wait(timeout=15)
    finally:
        executor.remove_node(node)
        node.destroy_node()
        executor.shutdown()
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    log = proc.stdout.read()

    if sig == signal.SIGKILL:
        assert rc == -signal.SIGKILL
        reader = BagReader(out)
        assert not reader.complete
        with open(out, 'rb') as stream, pytest.raises(McapError):
            list(make_reader(stream).iter_messages())
        fixed = str(tmp_path / 'recovered.mcap')
        recover(out, fixed)
        out = fixed
    else:
        assert rc == 0, log
        assert 'closed' in log, log
    reader = BagReader(out)
    assert reader.complete
    assert reader.message_count == total, log
    steps = {'/setpoint': [], '/motor/joint_state': []}
    classes = {'/setpoint': Float64, '/motor/joint_state': JointState}
    for msg in reader.messages(log_time_order=False):
        steps[msg.topic].append(step_of(msg.topic, deserialize_message(msg.data,
                                                                       classes[msg.topic])))
    assert steps == {t: list(range(N_STEPS)) for t in steps}
    with AnyReader([Path(out)]) as any_reader:
        assert sum(1 for _ in any_reader.messages()) == total
