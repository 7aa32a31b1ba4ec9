"""The bad-input catalogue: nothing malformed reaches the observer or crashes the node."""
import math

from node_helpers import make_executor, Probe, spin_for, spin_until
import pytest
from rclpy.parameter import Parameter
from sea_adrc_ros.nodes.controller_node import ControllerNode
from sea_adrc_ros.ros.msgs import joint_state, stamp_to_ns
from sea_adrc_ros.ros.qos import COMMAND_QOS, SENSOR_QOS, SETPOINT_QOS
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

MS = 1_000_000


def _js(k, names, positions, velocities=()):
    m = JointState()
    m.header.stamp.sec, m.header.stamp.nanosec = divmod(k * MS, 1_000_000_000)
    m.name = list(names)
    m.position = [float(p) for p in positions]
    m.velocity = [float(v) for v in velocities]
    return m


CATALOGUE = [  # (description, topic, message builder for sample k, expected category)
    ('NaN position', 'motor', lambda k: _js(k, ['motor_joint'], [math.nan]), 'non_finite'),
    ('+inf position', 'load', lambda k: _js(k, ['load_joint'], [math.inf]), 'non_finite'),
    ('-inf position', 'motor', lambda k: _js(k, ['motor_joint'], [-math.inf]), 'non_finite'),
    ('empty message', 'motor', lambda k: _js(k, [], []), 'empty'),
    ('names without positions', 'load', lambda k: _js(k, ['load_joint'], []), 'empty'),
    ('more names than positions', 'motor',
     lambda k: _js(k, ['motor_joint', 'x'], [0.1]), 'size_mismatch'),
    ('more positions than names', 'load',
     lambda k: _js(k, ['load_joint'], [0.1, 0.2]), 'size_mismatch'),
    ('velocity length mismatch', 'motor',
     lambda k: _js(k, ['motor_joint'], [0.1], [1.0, 2.0]), 'size_mismatch'),
    ('unknown joint', 'motor', lambda k: _js(k, ['elbow'], [0.1]), 'unknown_joint'),
    ('joint given twice', 'load',
     lambda k: _js(k, ['load_joint', 'load_joint'], [0.1, 0.2]), 'duplicate_joint'),
]


def test_bad_measurements_are_rejected_counted_and_never_reach_the_observer(ros_context):
    node = ControllerNode(context=ros_context, parameter_overrides=[
        Parameter('controller', value='model_eso'), Parameter('measurement_timeout',
                                                              value=30.0)])
    probe = Probe(ros_context)
    pubs = {'motor': probe.publisher('motor/joint_state', JointState, SENSOR_QOS),
            'load': probe.publisher('load/joint_state', JointState, SENSOR_QOS)}
    setpoint = probe.publisher('setpoint', Float64, SETPOINT_QOS)
    probe.listen('motor/torque_command', JointState, COMMAND_QOS)
    ex = make_executor(ros_context)
    ex.add_node(node)
    ex.add_node(probe)
    assert spin_until(ex, lambda: all(p.get_subscription_count() for p in pubs.values())
                      and setpoint.get_subscription_count(), timeout=5.0)
    setpoint.publish(Float64(data=0.3))
    assert spin_until(ex, lambda: node.has_setpoint, timeout=5.0)

    def good(k):
        pubs['motor'].publish(joint_state(k * MS, 'motor_joint', 1e-3 * k))
        pubs['load'].publish(joint_state(k * MS, 'load_joint', 1e-4 * k))

    k = 0
    for description, topic, build, category in CATALOGUE:
        steps = node.steps
        good(k)
        assert spin_until(ex, lambda: node.steps == steps + 1, timeout=5.0), description
        k += 1
        state_before = node.controller.state
        steps_before = node.steps
        count_before = node.rejected[topic][category]
        pubs[topic].publish(build(k))           # the bad one, paired with a good partner
        other = 'load' if topic == 'motor' else 'motor'
        joint = other + '_joint'
        pubs[other].publish(joint_state(k * MS, joint, 0.0))
        assert spin_until(ex, lambda: node.rejected[topic][category] == count_before + 1,
                          timeout=5.0), description
        spin_for(ex, 0.02)
        assert node.steps == steps_before, description
        assert (node.controller.state == state_before).all(), description
        k += 1
    # the node survived all of it and still controls
    good(k)
    assert spin_until(ex, lambda: node.steps > 0 and stamp_to_ns(
        probe.received['motor/torque_command'][-1].header.stamp) == k * MS, timeout=5.0)
    assert all(math.isfinite(c.effort[0]) for c in probe.received['motor/torque_command'])
    assert node.rejected_total == len(CATALOGUE)
    status = node.diagnostic_status()
    values = {kv.key: kv.value for kv in status.values}
    assert values['rejected.motor.non_finite'] == '2'


def test_nan_setpoint_rejected_and_old_setpoint_kept(ros_context):
    node = ControllerNode(context=ros_context)
    probe = Probe(ros_context)
    sp = probe.publisher('setpoint', Float64, SETPOINT_QOS)
    ex = make_executor(ros_context)
    ex.add_node(node)
    ex.add_node(probe)
    assert spin_until(ex, lambda: sp.get_subscription_count(), timeout=5.0)
    sp.publish(Float64(data=0.7))
    assert spin_until(ex, lambda: node._setpoint == 0.7, timeout=5.0)
    for i, bad in enumerate((math.nan, math.inf, -math.inf)):
        sp.publish(Float64(data=bad))     # keep-last-1: one at a time
        assert spin_until(ex, lambda: node.rejected['setpoint']['non_finite'] == i + 1,
                          timeout=5.0)
    assert node._setpoint == 0.7


@pytest.mark.filterwarnings('ignore::RuntimeWarning')
def test_diverging_controller_never_sends_nan_and_limit_holds(ros_context):
    # huge measurements make any linear law's output overflow to inf/NaN
    node = ControllerNode(context=ros_context, parameter_overrides=[
        Parameter('torque_limit', value=2e-3), Parameter('measurement_timeout', value=30.0)])
    probe = Probe(ros_context)
    m = probe.publisher('motor/joint_state', JointState, SENSOR_QOS)
    ld = probe.publisher('load/joint_state', JointState, SENSOR_QOS)
    probe.listen('motor/torque_command', JointState, COMMAND_QOS)
    ex = make_executor(ros_context)
    ex.add_node(node)
    ex.add_node(probe)
    assert spin_until(ex, lambda: m.get_subscription_count() and ld.get_subscription_count(),
                      timeout=5.0)
    for k, value in enumerate([1e308, -1e308, 1e308, 0.0, 1e-3]):
        m.publish(joint_state(k * MS, 'motor_joint', value))
        ld.publish(joint_state(k * MS, 'load_joint', -value))
        assert spin_until(ex, lambda: node.steps == k + 1, timeout=5.0)
    cmds = probe.received['motor/torque_command']
    assert spin_until(ex, lambda: len(cmds) == 5, timeout=5.0)
    assert all(math.isfinite(c.effort[0]) and abs(c.effort[0]) <= 2e-3 for c in cmds)
