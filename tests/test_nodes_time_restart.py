"""
Time that can restart (issue 8 item 4), as hardware has it: the controller node over DDS.

One bad stamp must not lock control out; a driver restarting its clock, a looping replay
and a restarted lockstep plant are each handled as a time reset (WARN, observer
re-initialised, soft engage), and control resumes within 0.5 s. Two publishers on a state,
setpoint or ``/clock`` topic are a WARN and a diagnostics entry.
"""
import os
import signal
import subprocess
import sys
import time

from builtin_interfaces.msg import Time
from node_helpers import make_executor, MS, spin_until
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sea_adrc_ros.core.scenario import load_scenario
from sea_adrc_ros.nodes.controller_node import ControllerNode
from sea_adrc_ros.nodes.plant_node import LockstepTimeout, PlantNode
from sea_adrc_ros.ros.msgs import stamp_to_ns
from sea_adrc_ros.ros.qos import CLOCK_QOS, SENSOR_QOS
from sea_adrc_ros.tools.bringup import plant_parameters, run_ros_scenario
from sensor_msgs.msg import JointState

BIN = os.path.dirname(sys.executable)
RESUME_S = 0.5          # issue 8: control resumes within 0.5 s
YEAR_2033_NS = 1_988_150_400 * 1_000_000_000


def _resume_time(r, stamps):
    """Send pairs stamped ``stamps``; return the wall time [s] until the first is answered."""
    start = time.monotonic()
    for stamp in stamps:
        if r.send(0.01, 0.0, stamp_ns=stamp, timeout=0.05) is not None:
            return time.monotonic() - start
    return float('inf')


def test_one_pair_stamped_in_2033_does_not_lock_control_out(controller_rig):
    r = controller_rig()
    for k in range(1, 20):
        assert r.send(0.01, 0.0, stamp_ns=k * MS) is not None
    assert r.send(0.01, 0.0, stamp_ns=YEAR_2033_NS) is not None   # answered, but then ...
    waited = _resume_time(r, [k * MS for k in range(20, 40)])      # ... back to normal time
    print(f'resumed after {1e3 * waited:.1f} ms')
    assert waited <= RESUME_S, waited
    assert r.node.safety.time_resets == 1
    _, _, values = r.status()
    assert values['time_resets'] == '1'
    assert all(r.send(0.01, 0.0, stamp_ns=k * MS) is not None for k in range(40, 45))


def test_an_unnormalised_nanosec_is_rejected_as_malformed_and_locks_nothing(controller_rig):
    r = controller_rig()
    for k in range(1, 10):
        assert r.send(0.01, 0.0, stamp_ns=k * MS) is not None
    bad = JointState(name=['motor_joint'], position=[0.0])
    bad.header.stamp = Time(sec=0, nanosec=4294967295)                 # "4.29 s"
    r.motor.publish(bad)
    bad_load = JointState(name=['load_joint'], position=[0.0])
    bad_load.header.stamp = Time(sec=0, nanosec=4294967295)
    r.load.publish(bad_load)
    assert spin_until(r.ex, lambda: r.node.rejected['load']['malformed_stamp'] == 1, 5.0)
    assert r.node.rejected['motor']['malformed_stamp'] == 1
    assert all(r.send(0.01, 0.0, stamp_ns=k * MS) is not None for k in range(10, 20))
    assert r.node.safety.time_resets == 0


def test_a_driver_restarting_its_clock_at_zero_resumes(controller_rig):
    r = controller_rig()
    for k in range(5000, 5020):                       # the driver has run 5 s
        assert r.send(0.01, 0.0, stamp_ns=k * MS) is not None
    waited = _resume_time(r, [k * MS for k in range(1, 30)])   # restarted: clock from 0
    print(f'resumed after {1e3 * waited:.1f} ms')
    assert waited <= RESUME_S, waited
    assert r.node.safety.time_resets == 1
    assert r.node._engage_pending is False            # the soft engage happened
    assert all(r.send(0.01, 0.0, stamp_ns=k * MS) is not None for k in range(2, 30))
    # a small step back (a reordered sample) is still an old sample, not a reset
    assert r.send(0.01, 0.0, stamp_ns=29 * MS - MS // 2) is None
    assert r.node.rejected['motor']['old_stamp'] >= 1 and r.node.safety.time_resets == 1


def test_every_loop_of_a_looping_replay_is_answered(tmp_path, ros_context, ros_env):
    """``sea_replay --loop --clock`` of a recorded run: each loop restarts time at 0."""
    bag = tmp_path / 'run.mcap'
    scenario = load_scenario('config/scenarios/force_nominal.yaml')
    run_ros_scenario(scenario, 'ladrc', duration=0.4, record=str(bag),
                     domain_id=int(ros_env['ROS_DOMAIN_ID']))
    controller = ControllerNode(context=ros_context, parameter_overrides=[
        Parameter('measurement_timeout', value=1.0)])
    stamps = []
    probe = controller.create_subscription(
        JointState, 'motor/torque_command',
        lambda m: stamps.append(stamp_to_ns(m.header.stamp)), 10)
    assert probe is not None
    ex = make_executor(ros_context)
    ex.add_node(controller)
    replay = subprocess.Popen(
        [f'{BIN}/sea_replay', str(bag), '--loop', '--clock', '--topics', '/motor/joint_state',
         '/load/joint_state', '/clock', '--wait-for-subscribers', '10'],
        env=ros_env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        loops = lambda: sum(1 for a, b in zip(stamps, stamps[1:]) if b < a)  # noqa: E731
        assert spin_until(ex, lambda: loops() >= 3, timeout=30.0), (loops(), len(stamps))
    finally:
        replay.send_signal(signal.SIGINT)
        out, _ = replay.communicate(timeout=20)
        ex.shutdown()
        controller.destroy_node()
    # every loop after the first restarts time: a reset each, and each loop is answered
    segments, current = [], [stamps[0]]
    for a, b in zip(stamps, stamps[1:]):
        if b < a:
            segments.append(current)
            current = []
        current.append(b)
    full = segments[1:]                                # complete loops after the first
    assert len(full) >= 2
    for segment in full:
        assert len(segment) >= 0.8 * 400, len(segment)   # 400 pairs per loop (best effort)
    assert controller.safety.time_resets >= len(full)
    assert replay.returncode == 0, out


def test_a_restarted_lockstep_plant_never_takes_the_watchdog_zero_as_an_answer(ros_context):
    """
    The controller answered a plant up to t = 0.3 s; the plant restarts at t = 0.

    Either the controller re-synchronises (a time reset: every new sample is answered by a
    real command) or the plant raises LockstepTimeout; it never steps on the watchdog's
    zero torque, which carries the stamp of the last answered pair.
    """
    scenario = load_scenario('config/scenarios/force_nominal.yaml')
    controller = ControllerNode(context=ros_context, parameter_overrides=[
        Parameter('use_sim_time', value=True), Parameter('measurement_timeout', value=0.05)])
    ex = make_executor(ros_context)
    ex.add_node(controller)

    def run_plant(duration):
        plant = PlantNode(context=ros_context, parameter_overrides=plant_parameters(
            scenario, duration=duration) + [Parameter('lockstep_timeout', value=2.0)])
        ex.add_node(plant)
        assert spin_until(ex, plant.controller_connected, timeout=10.0)
        plant.start()
        try:
            assert spin_until(ex, lambda: plant.finished, timeout=30.0)
        finally:
            ex.remove_node(plant)
            plant.destroy_node()
        return plant

    try:
        first = run_plant(0.3)
        assert first.commands == 300
        time.sleep(0.2)                                # the watchdog fires meanwhile
        spin_until(ex, lambda: controller.stale_commands > 0, timeout=1.0)
        assert controller.stale_commands > 0
        try:
            second = run_plant(0.2)
        except LockstepTimeout:
            return                                     # the other allowed outcome
        assert second.commands == 200
        assert controller.safety.time_resets == 1
        # the plant's steps were answered by the controller's own commands, not the zero
        # torque: the spring-torque error after the restart drives a non-zero command
        assert second.tau != 0.0
    finally:
        ex.shutdown()
        controller.destroy_node()


def test_a_second_publisher_on_a_state_topic_or_clock_is_a_warn_and_a_diagnostic(controller_rig):
    r = controller_rig(diagnostics_period=0.1)
    intruder = r.probe.create_publisher(JointState, 'motor/joint_state', SENSOR_QOS)
    clocks = [r.probe.create_publisher(Clock, '/clock', CLOCK_QOS) for _ in range(2)]
    try:
        assert spin_until(r.ex, lambda: r.node.publisher_counts['motor'] == 2
                          and r.node.publisher_counts['clock'] == 2, timeout=5.0)
        level, message, values = r.status()
        assert level == 1 and 'more than one publisher' in message
        assert values['publishers./motor/joint_state'] == '2'
        assert values['publishers./clock'] == '2'
        assert values['publishers./load/joint_state'] == '1'
    finally:
        r.probe.destroy_publisher(intruder)
        for c in clocks:
            r.probe.destroy_publisher(c)


def test_the_plant_publishes_its_own_status_under_its_full_name(ros_context):
    """Issue 8 item 8: plant_node's DiagnosticStatus, distinct across namespaces."""
    from diagnostic_msgs.msg import DiagnosticArray
    from node_helpers import Probe
    from sea_adrc_ros.ros.qos import DIAGNOSTICS_QOS
    plant = PlantNode(context=ros_context, namespace='left_leg', parameter_overrides=[
        Parameter('timing', value='realtime'), Parameter('rate', value=100.0),
        Parameter('diagnostics_period', value=0.1)])
    probe = Probe(ros_context)
    probe.listen('/diagnostics', DiagnosticArray, DIAGNOSTICS_QOS)
    ex = make_executor(ros_context)
    ex.add_node(plant)
    ex.add_node(probe)
    try:
        received = probe.received['/diagnostics']

        def stepping():   # a status from after the first steps (a loaded machine is slow)
            return received and int({kv.key: kv.value for kv in
                                     received[-1].status[0].values}['k']) > 0
        assert spin_until(ex, stepping, timeout=10.0)
    finally:
        ex.shutdown()
        plant.destroy_node()
        probe.destroy_node()
    status = received[-1].status[0]
    assert status.name == '/left_leg/plant_node: simulated SEA'
    values = {kv.key: kv.value for kv in status.values}
    assert values['timing'] == 'realtime' and int(values['k']) > 0
    assert values['publishers./clock'] == '0'
