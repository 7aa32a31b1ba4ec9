"""Setpoint node alone in an executor: profiles, sim time, parameters, QoS."""
from node_helpers import make_executor, Probe, spin_for, spin_until
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sea_adrc_ros.nodes.setpoint_node import SetpointNode
from sea_adrc_ros.ros.msgs import ns_to_stamp
from sea_adrc_ros.ros.qos import CLOCK_QOS, SETPOINT_QOS
from std_msgs.msg import Float64

STEP = '{type: step, time: 0.5, initial: 0.0, final: 2.0}'


def _setup(ctx, **params):
    node = SetpointNode(context=ctx, parameter_overrides=[Parameter(k, value=v)
                                                          for k, v in params.items()])
    probe = Probe(ctx)
    ex = make_executor(ctx)
    ex.add_node(node)
    ex.add_node(probe)
    return node, probe, ex


def test_qos_is_reliable_transient_local_and_a_late_subscriber_gets_the_value(ros_context):
    node, probe, ex = _setup(ros_context, profile=1.5, rate=10.0)
    info = node.get_publishers_info_by_topic('/setpoint')
    assert len(info) == 1
    assert info[0].qos_profile.reliability == ReliabilityPolicy.RELIABLE
    assert info[0].qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL
    spin_for(ex, 0.05)
    probe.listen('setpoint', Float64, SETPOINT_QOS)     # joins late
    assert spin_until(ex, lambda: probe.received['setpoint'], timeout=5.0)
    assert probe.received['setpoint'][0].data == 1.5


def test_step_profile_follows_sim_time(ros_context):
    node, probe, ex = _setup(ros_context, profile=STEP, rate=200.0, use_sim_time=True)
    probe.listen('setpoint', Float64, SETPOINT_QOS)
    clock = probe.publisher('/clock', Clock, CLOCK_QOS)
    assert spin_until(ex, lambda: probe.received['setpoint'], timeout=5.0)
    assert probe.received['setpoint'][-1].data == 0.0
    assert spin_until(ex, lambda: clock.get_subscription_count() > 0, timeout=5.0)
    for _ in range(3):     # the step is at 0.5 s of *sim* time
        clock.publish(Clock(clock=ns_to_stamp(600_000_000)))
        spin_for(ex, 0.05)
    assert spin_until(ex, lambda: probe.received['setpoint'][-1].data == 2.0, timeout=5.0)


def test_sync_to_clock_publishes_the_next_sample_on_change_only(ros_context):
    node, probe, ex = _setup(ros_context, profile=STEP, rate=1000.0, sync_to_clock=True,
                             lookahead_steps=1)
    probe.listen('setpoint', Float64, SETPOINT_QOS)
    clock = probe.publisher('/clock', Clock, CLOCK_QOS)
    assert spin_until(ex, lambda: probe.received['setpoint'] and clock.get_subscription_count(),
                      timeout=5.0)
    for k in (497, 498, 499):          # sample k+1 = 500 is the step at 0.5 s
        clock.publish(Clock(clock=ns_to_stamp(k * 1_000_000)))
        spin_for(ex, 0.03)
    values = [m.data for m in probe.received['setpoint']]
    assert values == [0.0, 2.0], values
    assert node.published == 2


def test_invalid_profile_is_rejected_with_reason_and_old_kept(ros_context):
    node, probe, ex = _setup(ros_context, profile=STEP)
    result = node.set_parameters([Parameter('profile', value='{type: ramp}')])[0]
    assert not result.successful and 'profile type' in result.reason
    result = node.set_parameters([Parameter('profile', value='{type: step, time: .nan}')])[0]
    assert not result.successful and 'finite' in result.reason
    assert node.get_parameter('profile').value == STEP
    assert node.value_at(1.0) == 2.0
    # a number is a constant; a piecewise list works too
    assert node.set_parameters([Parameter('profile', value=0.25)])[0].successful
    assert node.value_at(9.0) == 0.25
    pw = '{type: piecewise, points: [[0, 0.0], [1, 0.5], [2, -0.5]]}'
    assert node.set_parameters([Parameter('profile', value=pw)])[0].successful
    assert node.value_at(1.5) == 0.5 and node.value_at(2.0) == -0.5
    # read-only
    assert not node.set_parameters([Parameter('rate', value=5.0)])[0].successful


def test_a_rejected_parameter_set_leaves_the_profile_unchanged(ros_context):
    """Validation only validates: a set refused by a later callback commits nothing."""
    from rcl_interfaces.msg import SetParametersResult
    node, _, _ = _setup(ros_context, profile=1.5, rate=10.0)
    veto = {'on': True}
    # rclpy runs the last-registered callback first; a veto that runs AFTER the node's own
    # validation is one registered before it, e.g. by a composed component: appended here
    node._on_set_parameters_callbacks.append(
        lambda params: SetParametersResult(successful=not veto['on'], reason='vetoed'))
    result = node.set_parameters([Parameter('profile', value=2.5)])[0]
    assert not result.successful and result.reason == 'vetoed'
    assert node.value_at(0.0) == 1.5 and node.get_parameter('profile').value == 1.5
    veto['on'] = False
    assert node.set_parameters([Parameter('profile', value=2.5)])[0].successful
    assert node.value_at(0.0) == 2.5


def test_the_k_form_publishes_one_array_of_per_actuator_profiles(ros_context):
    """Three actuators: hip steps, knee has its own constant, ankle takes the node's."""
    from std_msgs.msg import Float64MultiArray

    node, probe, ex = _setup(ros_context, actuators=['hip', 'knee', 'ankle'], profile=0.25,
                             rate=1000.0, sync_to_clock=True, lookahead_steps=1,
                             **{'hip.profile': STEP, 'knee.profile': -0.5})
    probe.listen('setpoints', Float64MultiArray, SETPOINT_QOS)
    clock = probe.publisher('/clock', Clock, CLOCK_QOS)
    assert spin_until(ex, lambda: probe.received['setpoints'] and clock.get_subscription_count(),
                      timeout=5.0)
    for k in (498, 499):               # sample 500 is hip's step at 0.5 s
        clock.publish(Clock(clock=ns_to_stamp(k * 1_000_000)))
        spin_for(ex, 0.03)
    values = [list(m.data) for m in probe.received['setpoints']]
    assert values == [[0.0, -0.5, 0.25], [2.0, -0.5, 0.25]], values
    # a runtime change of one actuator's profile; a bad one is refused, naming it
    assert node.set_parameters([Parameter('knee.profile', value=1.0)])[0].successful
    bad = node.set_parameters([Parameter('ankle.profile', value='{type: nope}')])[0]
    assert not bad.successful and 'ankle.profile' in bad.reason
    clock.publish(Clock(clock=ns_to_stamp(600 * 1_000_000)))
    assert spin_until(ex, lambda: list(probe.received['setpoints'][-1].data)
                      == [2.0, 1.0, 0.25], timeout=5.0)
    assert not node.get_publishers_info_by_topic('/setpoint')   # not the single form's topic
