"""Pure message conversion and validation (sea_adrc_ros.ros.msgs): no DDS involved."""
import math

import pytest
from sea_adrc_ros.ros import msgs
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64


def _js(names, positions, velocities=()):
    m = JointState()
    m.name = list(names)
    m.position = [float(p) for p in positions]
    m.velocity = [float(v) for v in velocities]
    return m


def test_stamp_round_trip_is_exact():
    for ns in (0, 1, 999_999_999, 1_000_000_000, 3_000_000_000, 123_456_789_012):
        assert msgs.stamp_to_ns(msgs.ns_to_stamp(ns)) == ns
    assert msgs.sec_to_ns(3.0) == 3_000_000_000
    assert msgs.sec_to_ns(0.001 * 2999) == 2_999_000_000   # rounds float noise away
    with pytest.raises(ValueError):
        msgs.ns_to_stamp(-1)
    with pytest.raises(ValueError):
        msgs.sec_to_ns(math.nan)


def test_pick_joint_by_name_from_a_multi_joint_state():
    m = _js(['load_joint', 'other', 'motor_joint'], [0.5, math.nan, -1.25], [0.1, 0.0, 2.0])
    assert msgs.pick_joint(m, 'motor_joint') == (-1.25, 2.0)
    assert msgs.pick_joint(m, 'load_joint') == (0.5, 0.1)
    # no velocity array: velocity None
    assert msgs.pick_joint(_js(['a'], [0.25]), 'a') == (0.25, None)
    # a non-finite velocity is not an error (the controller uses positions only)
    assert msgs.pick_joint(_js(['a'], [0.25], [math.inf]), 'a') == (0.25, None)


@pytest.mark.parametrize('msg, category', [
    (_js([], []), 'empty'),
    (_js(['a'], []), 'empty'),
    (_js(['a', 'b'], [0.0]), 'size_mismatch'),
    (_js(['a'], [0.0, 1.0]), 'size_mismatch'),
    (_js(['a', 'b'], [0.0, 1.0], [1.0]), 'size_mismatch'),
    (_js(['b'], [0.0]), 'unknown_joint'),
    (_js(['a', 'a'], [0.0, 1.0]), 'duplicate_joint'),
    (_js(['a'], [math.nan]), 'non_finite'),
    (_js(['a'], [math.inf]), 'non_finite'),
    (_js(['a'], [-math.inf]), 'non_finite'),
])
def test_pick_joint_rejects_with_a_category_and_reason(msg, category):
    with pytest.raises(msgs.MessageRejected) as info:
        msgs.pick_joint(msg, 'a')
    assert info.value.category == category
    assert category in msgs.REJECT_REASONS
    assert info.value.reason          # a human-readable reason
    assert isinstance(info.value, ValueError)


def test_joint_state_builder_round_trips():
    m = msgs.joint_state(1_500_000_000, 'motor_joint', 0.125, -3.0)
    assert msgs.stamp_to_ns(m.header.stamp) == 1_500_000_000
    assert msgs.pick_joint(m, 'motor_joint') == (0.125, -3.0)
    assert list(msgs.joint_state(0, 'x', 1.0).velocity) == []


def test_named_values_are_self_describing():
    values = {'theta_m': 1.0, 'f1': -2.5, "f2''": 3.0}
    m = msgs.named_values(42, values)
    assert list(m.name) == list(values)
    assert msgs.named_values_to_dict(m) == values
    m2 = msgs.named_values(42, names=('a', 'b'), data=[1, 2])
    assert msgs.named_values_to_dict(m2) == {'a': 1.0, 'b': 2.0}
    with pytest.raises(ValueError):
        msgs.named_values(0, names=('a',), data=[1.0, 2.0])
    bad = JointState(name=['a', 'b'], position=[1.0])
    with pytest.raises(msgs.MessageRejected):
        msgs.named_values_to_dict(bad)


def test_torque_command_round_trip_and_validation():
    cmd = msgs.torque_command(7_000_000, 'motor_joint', -0.02)
    assert list(cmd.name) == ['motor_joint'] and list(cmd.effort) == [-0.02]
    assert list(cmd.position) == [] and list(cmd.velocity) == []
    assert msgs.torque_from_command(cmd, 'motor_joint') == (7_000_000, -0.02)
    for bad, category in [(msgs.torque_command(0, 'motor_joint', math.nan), 'non_finite'),
                          (msgs.torque_command(0, 'other', 1.0), 'unknown_joint'),
                          (JointState(name=['motor_joint']), 'empty'),
                          (JointState(name=['motor_joint', 'x'], effort=[1.0]),
                           'size_mismatch')]:
        with pytest.raises(msgs.MessageRejected) as info:
            msgs.torque_from_command(bad, 'motor_joint')
        assert info.value.category == category


def test_forward_command_layout():
    m = msgs.forward_command([0.5], 'motor_joint')
    assert list(m.data) == [0.5]
    assert m.layout.dim[0].size == 1 and m.layout.dim[0].label == 'motor_joint'


def test_setpoint_value_rejects_non_finite():
    assert msgs.setpoint_value(Float64(data=1.5)) == 1.5
    for bad in (math.nan, math.inf, -math.inf):
        with pytest.raises(msgs.MessageRejected):
            msgs.setpoint_value(Float64(data=bad))


# -- malformed stamps (issue 8, item 4) ----------------------------------------------------
@pytest.mark.parametrize('sec, nanosec', [(0, 1_000_000_000), (5, 4_294_967_295), (-1, 0)])
def test_a_malformed_stamp_is_rejected_wherever_a_stamp_is_read(sec, nanosec):
    m = _js(['a'], [0.25])
    m.header.stamp.sec, m.header.stamp.nanosec = sec, nanosec
    assert 'malformed_stamp' in msgs.REJECT_REASONS
    for read in (lambda: msgs.checked_stamp_ns(m.header.stamp),
                 lambda: msgs.pick_joint(m, 'a')):
        with pytest.raises(msgs.MessageRejected) as info:
            read()
        assert info.value.category == 'malformed_stamp'
    command = msgs.torque_command(0, 'a', 0.5)
    command.header.stamp.sec, command.header.stamp.nanosec = sec, nanosec
    with pytest.raises(msgs.MessageRejected, match='stamp'):
        msgs.torque_from_command(command, 'a')
    # the bag tools read stamps they wrote: stamp_to_ns stays unchecked
    assert msgs.stamp_to_ns(m.header.stamp) == sec * 1_000_000_000 + nanosec


def test_the_largest_normalised_stamp_is_accepted():
    m = _js(['a'], [0.25])
    m.header.stamp.sec, m.header.stamp.nanosec = 2_147_483_647, 999_999_999
    assert msgs.checked_stamp_ns(m.header.stamp) == 2_147_483_647 * 1_000_000_000 + 999_999_999
    assert msgs.pick_joint(m, 'a') == (0.25, None)
