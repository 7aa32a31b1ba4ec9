"""Plant node alone, driven by a test-side responder: lockstep protocol, realtime, parameters."""
from node_helpers import make_executor, Probe, spin_for, spin_until
import pytest
from rclpy.parameter import Parameter
from rclpy.qos import ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sea_adrc_ros.core.params import SeaParameters
from sea_adrc_ros.core.plant import SeaPlant
from sea_adrc_ros.nodes.plant_node import LockstepTimeout, PlantNode
from sea_adrc_ros.nodes.plant_topics import TRUTH_NAMES
from sea_adrc_ros.ros.msgs import named_values_to_dict, pick_joint, stamp_to_ns, torque_command
from sea_adrc_ros.ros.qos import ANALYSIS_QOS, CLOCK_QOS, COMMAND_QOS, SENSOR_QOS
from sensor_msgs.msg import JointState

LOAD = '[{type: sine, amplitude: 0.5, frequency: 3.0}, {type: step, time: 0.01, final: 0.1}]'


def torque_law(k):
    """Return the responder's torque for sample k [N m] (arbitrary, deterministic)."""
    return 1e-3 * ((k % 7) - 3)


class Responder:
    """Answers each motor sample with a command stamped like it (unless told to drop)."""

    def __init__(self, probe, drop=None):
        self.probe = probe
        self.drop = dict(drop or {})     # sample -> how many times to lose it
        self.answered = []
        self.pub = probe.publisher('motor/torque_command', JointState, COMMAND_QOS)
        probe.listen('motor/joint_state', JointState, SENSOR_QOS, self.on_motor)
        probe.listen('load/joint_state', JointState, SENSOR_QOS)
        probe.listen('plant/true_state', JointState, ANALYSIS_QOS)
        probe.listen('/clock', Clock, CLOCK_QOS)

    def on_motor(self, msg):
        stamp = stamp_to_ns(msg.header.stamp)
        k = round(stamp / 1e6)
        if self.drop.get(k, 0) > 0:
            self.drop[k] -= 1           # "lose" this sample
            return
        self.answered.append(k)
        self.pub.publish(torque_command(stamp, 'motor_joint', torque_law(k)))


def _plant(ctx, **params):
    base = {'duration': 0.05, 'load_torque': LOAD, 'noise_std_deg': [0.5, 0.2], 'seed': 3}
    base.update(params)
    return PlantNode(context=ctx, parameter_overrides=[Parameter(k, value=v)
                                                       for k, v in base.items()])


def test_lockstep_steps_exactly_like_the_core_plant(ros_context):
    plant = _plant(ros_context)
    probe = Probe(ros_context)
    responder = Responder(probe)  # noqa: F841 (answers the plant through the probe's subscription)
    ex = make_executor(ros_context)
    ex.add_node(plant)
    ex.add_node(probe)
    assert spin_until(ex, lambda: plant.finished, timeout=20.0), plant.describe()
    assert plant.k == 50 and plant.commands == 50 and plant.republished == 0
    # the same plant offline, same torques, same seed
    ref = SeaPlant(SeaParameters(), 1e-3, load_torque=[
        {'type': 'sine', 'amplitude': 0.5, 'frequency': 3.0},
        {'type': 'step', 'time': 0.01, 'final': 0.1}], noise_std_deg=(0.5, 0.2), seed=3)
    motor = probe.received['motor/joint_state']
    load = probe.received['load/joint_state']
    truth = probe.received['plant/true_state']
    assert len(motor) == len(load) == 50 and len(truth) == 50
    for k in range(50):
        assert stamp_to_ns(motor[k].header.stamp) == k * 1_000_000
        assert stamp_to_ns(load[k].header.stamp) == k * 1_000_000
        y = ref.measure()
        assert pick_joint(motor[k], 'motor_joint')[0] == y[0]
        assert pick_joint(load[k], 'load_joint')[0] == y[1]
        values = named_values_to_dict(truth[k])
        assert tuple(values) == TRUTH_NAMES
        assert values['theta_m'] == ref.x[0] and values['tau_load'] == ref.truth()['tau_load']
        ref.step(torque_law(k))
    clocks = [stamp_to_ns(c.clock) for c in probe.received['/clock']]
    assert clocks == [k * 1_000_000 for k in range(50)]


def test_lost_sample_is_republished_once_with_the_same_values(ros_context):
    plant = _plant(ros_context, republish_after=0.05, duration=0.02)
    probe = Probe(ros_context)
    responder = Responder(probe, drop={7: 1})
    ex = make_executor(ros_context)
    ex.add_node(plant)
    ex.add_node(probe)
    assert spin_until(ex, lambda: plant.finished, timeout=20.0), plant.describe()
    assert plant.republished == 1 and responder.answered.count(7) == 1
    seven = [m for m in probe.received['motor/joint_state']
             if stamp_to_ns(m.header.stamp) == 7_000_000]
    assert len(seven) == 2 and seven[0].position[0] == seven[1].position[0]


def test_unanswered_sample_raises_a_clear_timeout(ros_context):
    plant = _plant(ros_context, republish_after=0.02, lockstep_timeout=0.2, duration=1.0)
    probe = Probe(ros_context)
    Responder(probe, drop={3: 2})          # sample 3 and its re-publication are both lost
    ex = make_executor(ros_context)
    ex.add_node(plant)
    ex.add_node(probe)
    try:
        with pytest.raises(LockstepTimeout,
                           match=r'stamped t=0.003000000 s \(sample 3\) within 0.2'):
            spin_until(ex, lambda: plant.finished, timeout=10.0)
        assert plant.k == 3 and plant.republished == 1 and not plant.finished
    finally:
        ex.shutdown()
        plant.destroy_node()
        probe.destroy_node()


def test_commands_with_other_stamps_are_ignored(ros_context):
    plant = _plant(ros_context, republish_after=1.0, duration=0.01)
    probe = Probe(ros_context)
    pub = probe.publisher('motor/torque_command', JointState, COMMAND_QOS)
    probe.listen('motor/joint_state', JointState, SENSOR_QOS)
    probe.listen('load/joint_state', JointState, SENSOR_QOS)
    ex = make_executor(ros_context)
    ex.add_node(plant)
    ex.add_node(probe)
    assert spin_until(ex, lambda: probe.received['motor/joint_state'], timeout=10.0)
    pub.publish(torque_command(5_000_000, 'motor_joint', 1.0))        # a future stamp
    pub.publish(torque_command(0, 'other_joint', 1.0))                # wrong joint: rejected
    spin_for(ex, 0.1)
    assert plant.k == 0 and plant.ignored_commands == 1 and plant.rejected_commands == 1
    pub.publish(torque_command(0, 'motor_joint', 1.0))
    assert spin_until(ex, lambda: plant.k == 1, timeout=5.0)


def test_realtime_mode_holds_the_last_command(ros_context):
    plant = _plant(ros_context, timing='realtime', rate=200.0, duration=0.25,
                   noise_std_deg=[0.0, 0.0], load_torque='')
    probe = Probe(ros_context)
    pub = probe.publisher('motor/torque_command', JointState, COMMAND_QOS)
    probe.listen('motor/joint_state', JointState, SENSOR_QOS)
    ex = make_executor(ros_context)
    ex.add_node(plant)
    ex.add_node(probe)
    assert spin_until(ex, lambda: len(probe.received['motor/joint_state']) >= 5, timeout=5.0)
    pub.publish(torque_command(0, 'motor_joint', 1e-3))    # any stamp: held (ZOH)
    assert spin_until(ex, lambda: plant.finished, timeout=10.0)
    assert plant.tau == 1e-3 and plant.commands == 1
    stamps = [stamp_to_ns(m.header.stamp) for m in probe.received['motor/joint_state']]
    assert stamps == sorted(stamps) and stamps[0] > 1e15      # system time stamps
    assert plant.plant.x[0] > 0.0                             # the torque moved the motor
    assert plant.get_publishers_info_by_topic('/clock') == []


def test_parameters_profiles_and_qos(ros_context):
    with pytest.raises(ValueError, match='profile type'):
        _plant(ros_context, load_torque='{type: nope}')
    with pytest.raises(ValueError):
        _plant(ros_context, noise_std_deg=[-1.0, 0.0])
    plant = _plant(ros_context, load_torque=0.25, initial_state=[0.1, 0.0, 0.0, 0.0])
    assert plant.plant.external_load_torque(0.0) == 0.25 and plant.plant.x[0] == 0.1
    assert not plant.set_parameters([Parameter('sea.I_L', value=1.0)])[0].successful
    assert plant.set_parameters([Parameter('lockstep_timeout', value=1.0)])[0].successful
    assert plant.timeout == 1.0                           # takes effect, not only accepted
    assert plant.set_parameters([Parameter('republish_after', value=0.2)])[0].successful
    assert plant.republish_after == 0.2
    info = plant.get_publishers_info_by_topic('/motor/joint_state')
    assert info[0].qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT
    sub = plant.get_subscriptions_info_by_topic('/motor/torque_command')
    assert sub[0].qos_profile.reliability == ReliabilityPolicy.RELIABLE
