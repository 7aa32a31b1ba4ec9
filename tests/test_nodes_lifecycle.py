"""
The managed controller (issue 8 items 1-3): lifecycle services, soft engage, stop ramp, e-stop.

Everything goes over DDS: the lifecycle transitions through the node's standard services
(``lifecycle_msgs``), the emergency stop as a latched ``std_msgs/Bool``, measurements from a
probe or from the simulated plant.
"""
import math

from lifecycle_msgs.msg import Transition
from node_helpers import ControllerRig, make_executor, Probe, spin_until
import numpy as np
import pytest
from rclpy.lifecycle import TransitionCallbackReturn
from rclpy.parameter import Parameter
from sea_adrc_ros.core.controllers import make_controller
from sea_adrc_ros.core.scenario import load_scenario
from sea_adrc_ros.nodes.controller_node import ControllerNode
from sea_adrc_ros.nodes.plant_node import PlantNode
from sea_adrc_ros.ros.msgs import stamp_to_ns
from sea_adrc_ros.ros.qos import COMMAND_QOS, EMERGENCY_STOP_QOS, SETPOINT_QOS
from sea_adrc_ros.tools.bringup import plant_parameters
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool, Float64


# -- lifecycle ------------------------------------------------------------------------------
def test_autostart_is_active_at_once_and_without_it_the_node_waits_unconfigured(controller_rig):
    auto = controller_rig(engage_ramp_time=0.0)
    assert auto.state() == 'active'
    assert auto.node.lifecycle_state == 'active'
    assert auto.send(0.1, 0.0) not in (None, 0.0)    # spring torque error: a real command


def test_the_standard_transitions_over_the_lifecycle_services(controller_rig):
    r = controller_rig(autostart=False, engage_ramp_time=0.0, stop_ramp_time=0.0)
    assert r.state() == 'unconfigured'
    assert r.send(0.1, 0.0) is None                   # nothing to answer with
    assert r.transition(Transition.TRANSITION_CONFIGURE)
    assert r.state() == 'inactive'
    assert r.send(0.1, 0.0) == 0.0                    # configured, inactive: zero torque
    assert r.transition(Transition.TRANSITION_ACTIVATE)
    assert r.state() == 'active'
    assert r.send(0.1, 0.0) != 0.0
    assert r.transition(Transition.TRANSITION_DEACTIVATE)
    assert r.send(0.1, 0.0) == 0.0
    assert r.transition(Transition.TRANSITION_CLEANUP)
    assert r.state() == 'unconfigured'
    assert r.send(0.1, 0.0) is None


def test_activate_before_configure_is_refused(controller_rig):
    r = controller_rig(autostart=False)
    assert not r.transition(Transition.TRANSITION_ACTIVATE)
    assert r.state() == 'unconfigured'
    assert r.send(0.1, 0.0) is None


def test_deactivation_ramps_the_torque_to_zero_over_stop_ramp_time(controller_rig):
    """
    Ramp: the law's torque times a scale falling by 1/N per period to exactly 0.

    The law's torque comes from a twin core controller fed the same pairs, setpoint and
    applied torques (so its observer sees what the node's saw).
    """
    ramp_steps = 20
    r = controller_rig(engage_ramp_time=0.0, stop_ramp_time=ramp_steps / 1000.0,
                       torque_limit=math.inf, torque_rate_limit=math.inf)
    r.setpoint.publish(Float64(data=1.0))
    assert spin_until(r.ex, lambda: r.node.has_setpoint, timeout=5.0)
    twin = make_controller(r.node.controller.config)
    pairs = [(0.01 * k, 0.0005 * k) for k in range(40)]
    twin.engage(pairs[0], ramp_time=0.0, setpoint=1.0)
    law, sent = [], []
    for k, pair in enumerate(pairs):
        if k == 10:
            assert r.transition(Transition.TRANSITION_DEACTIVATE)
        sent.append(r.send(*pair))
        law.append(twin.step(pair, 1.0, applied=sent[-1]))
    sent, law = np.array(sent), np.array(law)
    np.testing.assert_allclose(sent[:10], law[:10], rtol=1e-12, atol=1e-15)   # full torque
    scale = sent[10:10 + ramp_steps] / law[10:10 + ramp_steps]
    np.testing.assert_allclose(np.diff(scale), -1.0 / ramp_steps, atol=1e-9)
    assert scale[0] == pytest.approx(1.0 - 1.0 / ramp_steps)     # a ramp, not a cut ...
    assert sent[10 + ramp_steps - 1] == 0.0                      # ... reaching 0 in N periods
    assert np.all(sent[10 + ramp_steps:] == 0.0)                 # then exactly zero


# -- emergency stop ------------------------------------------------------------------------
def test_emergency_stop_zeroes_the_next_command_and_holds_until_false_and_activation(
        controller_rig):
    r = controller_rig(engage_ramp_time=0.0)
    assert r.send(0.1, 0.0) != 0.0
    r.estop.publish(Bool(data=True))
    assert spin_until(r.ex, lambda: r.node.estop_held, timeout=5.0)
    assert r.send(0.1, 0.0) == 0.0
    level, message, values = r.status()
    assert level == 2 and 'emergency stop' in message
    assert values['emergency_stop'] == 'true' and values['lifecycle_state'] == 'inactive'
    # a parameter change (a controller swap) during the stop does not release it
    assert r.node.set_parameters([Parameter('controller', value='model_eso')])[0].successful
    assert r.send(0.1, 0.0) == 0.0
    # activation is refused while the stop is in force
    assert not r.transition(Transition.TRANSITION_ACTIVATE)
    assert r.send(0.1, 0.0) == 0.0
    r.estop.publish(Bool(data=False))
    assert spin_until(r.ex, lambda: not r.node.estop_commanded, timeout=5.0)
    assert r.send(0.1, 0.0) == 0.0                    # released, but not yet activated
    assert r.transition(Transition.TRANSITION_ACTIVATE)
    assert r.send(0.1, 0.0) != 0.0
    _, _, values = r.status()
    assert values['emergency_stop'] == 'false' and values['emergency_stop_events'] == '2'


def test_a_latched_stop_reaches_a_controller_that_starts_later(ros_context):
    probe = Probe(ros_context, 'estop_source')
    estop = probe.publisher('emergency_stop', Bool, EMERGENCY_STOP_QOS)
    estop.publish(Bool(data=True))                 # before the controller exists
    r = ControllerRig(ros_context, engage_ramp_time=0.0)
    r.ex.add_node(probe)
    try:
        assert spin_until(r.ex, lambda: r.node.estop_held, timeout=5.0)
        assert r.send(0.1, 0.0) == 0.0
    finally:
        r.close()
        probe.destroy_node()


# -- soft engage against a moving load -----------------------------------------------------
@pytest.mark.parametrize('variant', ['ladrc', 'model_eso', 'split_eso', 'tdc', 'dob'])
def test_engaging_against_a_moving_load_is_soft(ros_context, variant):
    """
    Issue 8 item 1: engaging after 2 s of force_nominal's 4 sin(3t) N m load is soft.

    The inactive controller answers zero torque meanwhile; then it is activated. The peak
    |tau| in the first 0.25 s must be <= 3x the RMS torque of the same controller in its last
    second (with ``soft_engage`` false it is far above: the test can fail).
    """
    scenario = load_scenario('config/scenarios/force_nominal.yaml')
    plant = PlantNode(context=ros_context, parameter_overrides=plant_parameters(
        scenario, duration=4.0))
    controller = ControllerNode(context=ros_context, parameter_overrides=[
        Parameter('use_sim_time', value=True), Parameter('controller', value=variant),
        Parameter('autostart', value=False), Parameter('measurement_timeout', value=60.0)])
    probe = Probe(ros_context)
    probe.listen('motor/torque_command', JointState, COMMAND_QOS)
    ex = make_executor(ros_context)
    for n in (plant, controller, probe):
        ex.add_node(n)
    try:
        assert controller.trigger_configure() == TransitionCallbackReturn.SUCCESS
        assert spin_until(ex, plant.controller_connected, timeout=10.0)
        plant.start()
        assert spin_until(ex, lambda: plant.plant.t >= 2.0, timeout=60.0)
        assert controller.trigger_activate() == TransitionCallbackReturn.SUCCESS
        engaged_at = plant.plant.t
        assert spin_until(ex, lambda: plant.finished, timeout=60.0)
    finally:
        ex.shutdown()
        for n in (plant, controller, probe):
            n.destroy_node()
    stamps = np.array([stamp_to_ns(c.header.stamp) * 1e-9 for c in
                       probe.received['motor/torque_command']])
    tau = np.array([c.effort[0] for c in probe.received['motor/torque_command']])
    first = tau[(stamps >= engaged_at) & (stamps < engaged_at + 0.25)]
    last = tau[stamps >= stamps.max() - 1.0]
    rms = float(np.sqrt(np.mean(last ** 2)))
    ratio = float(np.max(np.abs(first))) / rms
    print(f'{variant}: engage peak {np.max(np.abs(first)):.4f} N m, last-second RMS '
          f'{rms:.4f} N m, ratio {ratio:.2f}')
    assert np.all(tau[stamps < engaged_at - 1e-9] == 0.0)       # inactive: zero torque
    assert ratio <= 3.0


@pytest.mark.parametrize('mode, old, new', [('position', 'model_eso', 'eladrc'),
                                            ('position', 'eladrc', 'gpio'),
                                            ('force', 'model_eso', 'dob'),
                                            ('force', 'ladrc', 'tdc')])
def test_a_variant_switch_by_parameter_is_bumpless_in_a_closed_loop(ros_context, mode, old,
                                                                    new):
    """
    Issue 8 item 5 through the node: ``ros2 param set controller`` mid-run (lockstep plant).

    The torque change at the switch must be <= the largest step-to-step change of the 100
    steps before it + 1e-3 N m.
    """
    scenario = load_scenario(f'config/scenarios/{mode}_nominal.yaml')
    switch_at = 0.15          # [s] in the response to the setpoint step: the loop is moving
    plant = PlantNode(context=ros_context, parameter_overrides=plant_parameters(
        scenario, duration=switch_at + 0.3))
    controller = ControllerNode(context=ros_context, parameter_overrides=[
        Parameter('use_sim_time', value=True), Parameter('mode', value=mode),
        Parameter('controller', value=old), Parameter('measurement_timeout', value=60.0),
        Parameter('soft_engage', value=False)])
    probe = Probe(ros_context)
    probe.listen('motor/torque_command', JointState, COMMAND_QOS)
    probe.setpoint = probe.publisher('setpoint', Float64, SETPOINT_QOS)
    probe.setpoint.publish(Float64(data=0.5))
    ex = make_executor(ros_context)
    for n in (plant, controller, probe):
        ex.add_node(n)
    try:
        assert spin_until(ex, lambda: plant.controller_connected() and
                          controller.has_setpoint, timeout=10.0)
        plant.start()
        assert spin_until(ex, lambda: plant.plant.t >= switch_at, timeout=60.0)
        assert controller.set_parameters([Parameter('controller', value=new)])[0].successful
        switched_at = plant.plant.t
        assert spin_until(ex, lambda: plant.finished, timeout=60.0)
    finally:
        ex.shutdown()
        for n in (plant, controller, probe):
            n.destroy_node()
    commands = probe.received['motor/torque_command']
    stamps = np.array([stamp_to_ns(c.header.stamp) * 1e-9 for c in commands])
    tau = np.array([c.effort[0] for c in commands])
    k = int(np.searchsorted(stamps, switched_at - 1e-9))   # the first step of the new law
    before = np.max(np.abs(np.diff(tau[k - 101:k])))
    jump = abs(tau[k] - tau[k - 1])
    print(f'{mode} {old} -> {new}: jump {jump:.2e} N m, largest step before {before:.2e} N m')
    assert jump <= before + 1e-3


def test_a_destroyed_controller_node_leaves_no_dds_participant(ros_context, domain_id):
    """Destroying it ends its participant (rclpy 7.1's LifecycleNode kept its state machine)."""
    import gc

    from conftest import bound_udp_ports, domain_in_use

    def own_participant():
        return domain_in_use(domain_id, bound_udp_ports() - bound_udp_ports(exclude_own=True))

    node = ControllerNode(context=ros_context)
    assert own_participant()
    node.destroy_node()
    gc.collect()
    assert not own_participant()
