"""Controller node alone, fed by a test probe: triggering, parameters, limits, staleness."""
import math

from diagnostic_msgs.msg import DiagnosticStatus
from node_helpers import ControllerRig, spin_for, spin_until
import pytest
from rcl_interfaces.msg import ParameterType
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, ReliabilityPolicy
from sea_adrc_ros.core.config import ControllerConfig
from sea_adrc_ros.core.controllers import make_controller
from sea_adrc_ros.nodes.controller_node import ControllerNode
from sea_adrc_ros.nodes.controller_topics import EXTRA_ESTIMATES
from sea_adrc_ros.ros.msgs import joint_state, named_values_to_dict, stamp_to_ns
from sea_adrc_ros.ros.qos import COMMAND_QOS
from std_msgs.msg import Float64, Float64MultiArray

MS = 1_000_000


class Rig(ControllerRig):
    """The controller node plus a probe playing plant and setpoint source (sample numbers)."""

    def __init__(self, ctx, **params):
        super().__init__(ctx, listen_estimates=True, **params)

    def send(self, k, theta_m, theta_l, wait=True):
        self.motor.publish(joint_state(k * MS, 'motor_joint', theta_m))
        self.load.publish(joint_state(k * MS, 'load_joint', theta_l))
        if wait:
            answer = []

            def answered():
                answer[:] = [c for c in self.commands[-3:]
                             if stamp_to_ns(c.header.stamp) == k * MS]
                return bool(answer)
            assert spin_until(self.ex, answered, timeout=5.0), f'no answer to sample {k}'
            return answer[-1].effort[0]

    def set_setpoint(self, value):
        self.setpoint.publish(Float64(data=value))
        spin_until(self.ex, lambda: self.node._setpoint == value, timeout=5.0)


def test_a_new_measurement_timeout_also_paces_the_watchdog(ros_context):
    node = ControllerNode(context=ros_context)
    assert node.set_parameters([Parameter('measurement_timeout', value=0.2)])[0].successful
    assert node._watchdog.timer_period_ns == 50_000_000          # timeout / 4
    node.destroy_node()


def test_defaults_need_no_yaml_and_have_descriptors(ros_context):
    node = ControllerNode(context=ros_context)
    assert node.get_parameter('mode').value == 'force'
    assert node.get_parameter('controller').value == 'ladrc'
    assert node.get_parameter('rate').value == 1000.0
    assert node.get_parameter('observer_bandwidth').value == 40.0
    assert node.get_parameter('control_bandwidth').value == 10.0
    assert node.get_parameter('trigger').value == 'measurement'
    for name in node._parameters:
        if name in ('use_sim_time', 'start_type_description_service'):
            continue
        d = node.describe_parameter(name)
        assert d.description, name
        if d.type == ParameterType.PARAMETER_DOUBLE:
            assert d.floating_point_range, name
    for name in ('mode', 'rate', 'trigger', 'motor_joint', 'load_joint'):
        assert node.describe_parameter(name).read_only, name
    pos = ControllerNode(context=ros_context, parameter_overrides=[
        Parameter('mode', value='position')])
    assert pos.get_parameter('controller').value == 'eladrc'
    assert pos.get_parameter('control_bandwidth').value == 20.0


def test_one_command_per_pair_stamped_like_the_measurement(ros_context):
    rig = Rig(ros_context, controller='model_eso', measurement_timeout=30.0)
    rig.set_setpoint(0.5)
    # the node's own config: the paper's design with the node's finite default limits
    assert rig.node.controller.config == ControllerConfig.default(
        'force', variant='model_eso', torque_limit=1.0, torque_rate_limit=100.0)
    ref = make_controller(rig.node.controller.config)
    for k in range(20):
        y = (1e-3 * k, 2e-4 * k)
        if k == 0:    # the node soft-engages on its first pair (ramp 0.1 s, this setpoint)
            ref.engage(y, ramp_time=0.1, setpoint=0.5)
        tau = rig.send(k, *y)
        assert tau == ref.step(y, 0.5)                    # exactly the core controller
        assert stamp_to_ns(rig.commands[-1].header.stamp) == k * MS
        assert list(rig.commands[-1].name) == ['motor_joint']
    assert len(rig.commands) == 20
    est = rig.probe.received['controller/estimates']
    assert spin_until(rig.ex, lambda: len(est) == 20, timeout=5.0)
    values = named_values_to_dict(est[-1])
    assert tuple(values) == rig.node.controller.estimate_names + EXTRA_ESTIMATES
    assert values['setpoint'] == 0.5 and values['tau_m'] == rig.commands[-1].effort[0]
    # a motor sample alone does not trigger; an old pair is not answered twice
    rig.motor.publish(joint_state(25 * MS, 'motor_joint', 0.0))
    rig.motor.publish(joint_state(19 * MS, 'motor_joint', 0.0))
    rig.load.publish(joint_state(19 * MS, 'load_joint', 0.0))
    spin_for(rig.ex, 0.1)
    assert len(rig.commands) == 20 and rig.node.steps == 20
    assert rig.node.rejected['motor']['old_stamp'] == 1


def test_valid_change_swaps_bumplessly_invalid_keeps_old(ros_context):
    rig = Rig(ros_context, controller='model_eso', measurement_timeout=30.0)
    rig.set_setpoint(0.2)
    taus = [rig.send(k, 1e-3 * k, 1e-4 * k) for k in range(50)]
    old = rig.node.controller
    # beyond Nyquist: rejected by the core's design, with its reason; nothing changes
    result = rig.node.set_parameters([Parameter('observer_bandwidth', value=5000.0)])[0]
    assert not result.successful and 'Nyquist' in result.reason
    assert rig.node.get_parameter('observer_bandwidth').value == 40.0
    assert rig.node.controller is old
    # wrong variant for the mode
    result = rig.node.set_parameters([Parameter('controller', value='gpio')])[0]
    assert not result.successful and 'not a force controller' in result.reason
    # descriptor range and read-only
    assert not rig.node.set_parameters([Parameter('control_bandwidth', value=-1.0)])[0] \
        .successful
    assert not rig.node.set_parameters([Parameter('mode', value='position')])[0].successful
    assert not rig.node.set_parameters([Parameter('rate', value=500.0)])[0].successful
    assert rig.node.controller is old
    # a parameter we do not own is not rejected
    assert rig.node.set_parameters([Parameter('use_sim_time', value=False)])[0].successful
    assert rig.node.controller is old
    # valid: a new observer bandwidth, swapped without a torque jump (states carried over)
    result = rig.node.set_parameters([Parameter('observer_bandwidth', value=45.0)])
    assert all(r.successful for r in result)
    assert rig.node.controller is not old
    assert rig.node.controller.config.observer_bandwidth == 45.0
    assert rig.node.controller.last_torque == old.last_torque
    nxt = rig.send(50, 50e-3, 50e-4)
    step = abs(taus[-1] - taus[-2])
    assert abs(nxt - taus[-1]) < 3 * step + 1e-9, (taus[-2:], nxt)
    # another variant of the mode (its states are named differently: only the torque and the
    # measurement history carry over)
    assert rig.node.set_parameters([Parameter('controller', value='split_eso')])[0].successful
    assert rig.node.controller.config.variant == 'split_eso'
    assert rig.node.controller.config.observer_bandwidth == 45.0
    assert math.isfinite(rig.send(51, 51e-3, 51e-4))
    # the controller's model is a parameter of its own
    assert rig.node.set_parameters([Parameter('model.I_L', value=0.045)])[0].successful
    assert rig.node.controller.config.model.I_L == 0.045


def test_torque_limit_and_rate_limit_hold(ros_context):
    rig = Rig(ros_context, controller='ladrc', torque_limit=1e-3, torque_rate_limit=0.5,
              forward_command=True, measurement_timeout=30.0)
    fwd = []
    rig.probe.listen('forward_command', Float64MultiArray, COMMAND_QOS, fwd.append)
    spin_until(rig.ex, lambda: rig.node.count_subscribers('/forward_command'), timeout=5.0)
    rig.set_setpoint(1.0)
    taus = [rig.send(k, 0.0, -0.1) for k in range(30)]
    assert max(abs(t) for t in taus) <= 1e-3
    assert all(abs(b - a) <= 0.5 * 1e-3 + 1e-15 for a, b in zip([0.0] + taus, taus))
    assert max(abs(t) for t in taus) == 1e-3 and rig.node.saturated_steps > 0
    assert spin_until(rig.ex, lambda: len(fwd) == 30, timeout=5.0)
    assert [m.data[0] for m in fwd] == taus
    # lowering the limit at runtime applies at once
    assert rig.node.set_parameters([Parameter('torque_limit', value=5e-4)])[0].successful
    assert abs(rig.send(30, 0.0, -0.1)) <= 5e-4


def test_stale_measurements_give_zero_torque_and_error_then_recover(ros_context):
    rig = Rig(ros_context, controller='ladrc', measurement_timeout=0.05,
              diagnostics_period=0.05)
    rig.set_setpoint(1.0)
    for k in range(10):
        rig.send(k, 0.0, -0.01)
    assert rig.commands[-1].effort[0] != 0.0
    n = len(rig.commands)
    assert spin_until(rig.ex, lambda: rig.node.stale, timeout=5.0)
    assert spin_until(rig.ex, lambda: len(rig.commands) > n, timeout=5.0)
    assert rig.commands[-1].effort[0] == 0.0
    diags = rig.probe.received['/diagnostics']
    assert spin_until(rig.ex, lambda: diags and diags[-1].status[0].level
                      == DiagnosticStatus.ERROR, timeout=5.0)
    assert 'stale' in diags[-1].status[0].message
    # fresh data: control resumes, diagnostics back to OK
    tau = rig.send(100, 0.0, -0.01)
    assert tau != 0.0 and not rig.node.stale
    # a driver keeps sending (the node goes stale again 50 ms after the last pair)
    for k in range(101, 2000):
        rig.send(k, 0.0, -0.01)
        if diags[-1].status[0].level == DiagnosticStatus.OK:
            break
    assert diags[-1].status[0].level == DiagnosticStatus.OK, diags[-1].status[0].message
    keys = {kv.key for kv in diags[-1].status[0].values}
    assert {'command_rate_hz', 'rejected.motor.non_finite', 'saturated_fraction',
            'stale'} <= keys


def test_timer_trigger_holds_latest_measurements(ros_context):
    rig = Rig(ros_context, controller='ladrc', trigger='timer', rate=200.0,
              measurement_timeout=0.5)
    rig.set_setpoint(0.1)
    rig.send(1, 0.0, 0.0, wait=False)
    assert spin_until(rig.ex, lambda: len(rig.commands) >= 10, timeout=5.0)
    # every command answers the one measurement pair we sent (held)
    assert {stamp_to_ns(c.header.stamp) for c in rig.commands} == {1 * MS}
    assert rig.node.steps >= 10


def test_command_qos(ros_context):
    node = ControllerNode(context=ros_context)
    pub = node.get_publishers_info_by_topic('/motor/torque_command')[0].qos_profile
    assert pub.reliability == ReliabilityPolicy.RELIABLE
    sp = node.get_subscriptions_info_by_topic('/setpoint')[0].qos_profile
    assert sp.durability == DurabilityPolicy.TRANSIENT_LOCAL
    js = node.get_subscriptions_info_by_topic('/motor/joint_state')[0].qos_profile
    assert js.reliability == ReliabilityPolicy.BEST_EFFORT


def test_bad_mode_fails_at_construction(ros_context):
    with pytest.raises(ValueError, match='mode'):
        ControllerNode(context=ros_context, parameter_overrides=[Parameter('mode',
                                                                           value='speed')])
    with pytest.raises(ValueError, match='trigger'):
        ControllerNode(context=ros_context, parameter_overrides=[Parameter('trigger',
                                                                           value='often')])
    assert ControllerNode(context=ros_context).controller.config.torque_limit == 1.0
