"""
Issue 12 item 4: ``plant_node`` with ``actuators`` simulates K SEAs (one node, real DDS).

A test-side probe answers ``joint_states`` on ``torque_commands`` (or ``effort_commands``);
the oracle is K offline :class:`SeaPlant` objects stepped with the same torques.
"""
import math
import time

from _bad_input_helpers import assert_one_line_error, run_console
from node_helpers import make_executor, Probe, spin_for, spin_until
import pytest
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sea_adrc_ros.core.params import SeaParameters
from sea_adrc_ros.core.plant import SeaPlant
from sea_adrc_ros.nodes.plant_node import LockstepTimeout, PlantNode
from sea_adrc_ros.nodes.plant_topics import TRUTH_NAMES
from sea_adrc_ros.ros.msgs import (actuator_configuration, configuration_from_message,
                                   efforts_from_array, MessageRejected, named_values_to_dict,
                                   ns_to_stamp, stamp_to_ns, torques_from_commands)
from sea_adrc_ros.ros.qos import (ANALYSIS_QOS, CLOCK_QOS, COMMAND_QOS, CONFIGURATION_QOS,
                                  SENSOR_QOS)
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String

ACTUATORS = ['hip', 'knee', 'ankle']
MOTORS = [f'{a}_motor' for a in ACTUATORS]
JOINTS = [j for a in ACTUATORS for j in (f'{a}_motor', f'{a}_load')]
LOAD = '[{type: sine, amplitude: 0.5, frequency: 3.0}, {type: step, time: 0.01, final: 0.1}]'
MS = 1_000_000


def torque_law(k, i):
    """Return the responder's torque for sample k of actuator i [N m] (arbitrary)."""
    return 1e-3 * (((k + 2 * i) % 7) - 3)


def command(stamp_ns, joints, torques):
    """Build a ``torque_commands`` message (``effort`` = torques [N m])."""
    msg = JointState(name=list(joints), effort=[float(t) for t in torques])
    msg.header.stamp = ns_to_stamp(stamp_ns)
    return msg


class MultiResponder:
    """
    Answers each ``joint_states`` sample with the torques of :func:`torque_law`.

    Even samples in one message, odd ones in two (``hip``, then ``ankle`` and ``knee``): the
    plant must gather one sample's commands across messages and joint orders.
    """

    def __init__(self, probe, law=torque_law):
        self.law = law
        self.pub = probe.publisher('torque_commands', JointState, COMMAND_QOS)
        probe.listen('joint_states', JointState, SENSOR_QOS, self.on_joints)
        probe.listen('plant/true_state', JointState, ANALYSIS_QOS)
        probe.listen('/clock', Clock, CLOCK_QOS)

    def on_joints(self, msg):
        stamp = stamp_to_ns(msg.header.stamp)
        k = round(stamp / MS)
        torques = [self.law(k, i) for i in range(len(MOTORS))]
        if k % 2 == 0:
            self.pub.publish(command(stamp, MOTORS, torques))
        else:
            self.pub.publish(command(stamp, MOTORS[:1], torques[:1]))
            self.pub.publish(command(stamp, MOTORS[:0:-1], torques[:0:-1]))


def _multi_plant(ctx, **params):
    base = {'actuators': ACTUATORS, 'duration': 0.05}
    base.update(params)
    return PlantNode(context=ctx, parameter_overrides=[Parameter(k, value=v)
                                                       for k, v in base.items()])


@pytest.fixture
def rig(ros_context):
    """Yield ``build(**params) -> (plant, probe, executor)``; destroy them afterwards."""
    built = []

    def build(**params):
        plant = _multi_plant(ros_context, **params)
        probe = Probe(ros_context)
        ex = make_executor(ros_context)
        ex.add_node(plant)
        ex.add_node(probe)
        built.append((ex, plant, probe))
        return plant, probe, ex
    yield build
    for ex, plant, probe in built:
        ex.shutdown()
        plant.destroy_node()
        probe.destroy_node()


def _first_per_stamp(messages, stamp=lambda m: stamp_to_ns(m.header.stamp)):
    """Drop re-publications (the same sample again): the first message of each stamp."""
    seen = {}
    for m in messages:
        seen.setdefault(stamp(m), m)
    return [seen[s] for s in sorted(seen)]


EXACT = {
    'hip.load_torque': LOAD, 'hip.noise_std_deg': [0.5, 0.2], 'hip.seed': 3,
    'knee.sea.I_L': 0.05, 'knee.noise_std_deg': [0.3, 0.1], 'knee.seed': 7,
    'knee.initial_state': [0.1, 0.0, 0.0, 0.0],
    'ankle.load_torque': 0.02, 'ankle.coulomb_friction': 1e-3, 'ankle.command_delay': 5e-4,
    'noise_std_deg': [0.1, 0.1], 'seed': 11,      # node level: ankle's noise and seed
}


def _offline_plants():
    """Build the three SEAs of :data:`EXACT` without the node."""
    return [
        SeaPlant(SeaParameters(), 1e-3, load_torque=[
            {'type': 'sine', 'amplitude': 0.5, 'frequency': 3.0},
            {'type': 'step', 'time': 0.01, 'final': 0.1}], noise_std_deg=(0.5, 0.2), seed=3),
        SeaPlant(SeaParameters.from_mapping({'I_L': 0.05}), 1e-3, noise_std_deg=(0.3, 0.1),
                 seed=7, x0=[0.1, 0.0, 0.0, 0.0]),
        SeaPlant(SeaParameters(), 1e-3, load_torque=0.02, coulomb_friction=1e-3,
                 command_delay=5e-4, noise_std_deg=(0.1, 0.1), seed=11)]


def test_lockstep_k3_reproduces_three_offline_plants_bit_exactly(rig):
    plant, probe, ex = rig(**EXACT)
    assert isinstance(plant, PlantNode) and plant.get_name() == 'plant_node'
    MultiResponder(probe)
    assert spin_until(ex, lambda: plant.finished, timeout=30.0), plant.describe()
    assert plant.k == 50 and plant.commands == 50
    joints = _first_per_stamp(probe.received['joint_states'])
    truth = _first_per_stamp(probe.received['plant/true_state'])
    clocks = sorted({stamp_to_ns(c.clock) for c in probe.received['/clock']})
    assert len(joints) == len(truth) == 50 and clocks == [k * MS for k in range(50)]
    refs = _offline_plants()
    for k in range(50):
        assert stamp_to_ns(joints[k].header.stamp) == k * MS
        assert list(joints[k].name) == JOINTS
        values = named_values_to_dict(truth[k])
        assert list(values) == [f'{a}.{n}' for a in ACTUATORS for n in TRUTH_NAMES]
        for i, (actuator, ref) in enumerate(zip(ACTUATORS, refs)):
            theta_m, theta_l = ref.measure()
            assert joints[k].position[2 * i] == theta_m, (k, actuator)
            assert joints[k].position[2 * i + 1] == theta_l, (k, actuator)
            assert list(joints[k].velocity[2 * i:2 * i + 2]) == [ref.x[2], ref.x[3]]
            expected = ref.truth()
            for name in TRUTH_NAMES[:-1]:
                assert values[f'{actuator}.{name}'] == expected[name], (k, actuator, name)
            applied = torque_law(k - 1, i) if k else 0.0
            assert values[f'{actuator}.tau_m'] == applied
            ref.step(torque_law(k, i))
    # the three differ (their own settings reached them): not one plant copied three times
    assert len({joints[-1].position[2 * i + 1] for i in range(3)}) == 3


def test_a_command_for_two_of_three_actuators_does_not_step_the_third_does(rig):
    plant, probe, ex = rig(republish_after=5.0, duration=0.01)
    pub = probe.publisher('torque_commands', JointState, COMMAND_QOS)
    probe.listen('joint_states', JointState, SENSOR_QOS)
    assert spin_until(ex, lambda: probe.received['joint_states'], timeout=10.0)
    pub.publish(command(0, ['knee_motor', 'hip_motor'], [2e-3, 1e-3]))
    spin_for(ex, 0.2)
    assert plant.k == 0 and plant.waiting_for() == ['ankle']
    assert plant.describe()['waiting_for'] == 'ankle'
    pub.publish(command(3 * MS, ['ankle_motor'], [3e-3]))        # answers no sample
    spin_for(ex, 0.2)
    assert plant.k == 0 and plant.ignored_commands == 1
    pub.publish(command(0, ['ankle_motor'], [3e-3]))
    assert spin_until(ex, lambda: plant.k == 1, timeout=5.0)
    assert plant.taus == [1e-3, 2e-3, 3e-3] and plant.waiting_for() == ACTUATORS
    assert [p.t for p in plant.plants] == [1e-3] * 3
    omegas = [p.x[2] for p in plant.plants]       # from rest: proportional to each torque
    assert 0.0 < omegas[0] < omegas[1] < omegas[2]


def test_a_stalled_sample_is_an_error_on_the_missing_actuator_only(rig):
    plant, probe, ex = rig(republish_after=5.0, lockstep_timeout=0.2)
    pub = probe.publisher('torque_commands', JointState, COMMAND_QOS)
    probe.listen('joint_states', JointState, SENSOR_QOS)
    assert spin_until(ex, lambda: probe.received['joint_states'], timeout=10.0)
    pub.publish(command(0, MOTORS, [0.0, 0.0, 0.0]))
    assert spin_until(ex, lambda: plant.k == 1, timeout=5.0)
    pub.publish(command(MS, ['hip_motor', 'ankle_motor'], [0.0, 0.0]))
    assert spin_until(ex, lambda: plant.waiting_for() == ['knee'], timeout=5.0)
    time.sleep(0.3)            # not spinning: sample 1 waits past lockstep_timeout unraised
    levels = {s.name.rsplit(' ', 1)[1]: (s.level[0], s.message)
              for s in plant.diagnostic_statuses()}
    assert levels['knee'] == (2, 'no command answering the current sample')
    assert levels['hip'][0] == levels['ankle'][0] == 0 and 'waits for knee' in levels['hip'][1]
    with pytest.raises(LockstepTimeout, match=r'no torque_commands for knee stamped '
                                              r't=0.001000000 s \(sample 1\)'):
        spin_until(ex, lambda: plant.finished, timeout=5.0)


@pytest.mark.parametrize('bad, category', [
    (command(0, ['hip_motor', 'knee_motor'], [1e-3, math.nan]), 'non_finite'),
    (command(0, ['hip_motor', 'toe_motor'], [1e-3, 1e-3]), 'unknown_joint'),
    (command(0, ['hip_load'], [1e-3]), 'unknown_joint'),        # a load joint: no motor
    (command(0, ['hip_motor', 'knee_motor'], [1e-3]), 'size_mismatch'),
    (command(0, ['hip_motor', 'hip_motor'], [1e-3, 2e-3]), 'duplicate_joint'),
    (JointState(name=['hip_motor'], effort=[]), 'empty'),
])
def test_torques_from_commands_rejects_a_bad_message_whole(bad, category):
    index = {m: i for i, m in enumerate(MOTORS)}
    with pytest.raises(MessageRejected) as info:
        torques_from_commands(bad, index)
    assert info.value.category == category
    stamp, torques = torques_from_commands(command(7, ['ankle_motor', 'hip_motor'],
                                                   [3.0, -1.0]), index)
    assert stamp == 7 and torques == {2: 3.0, 0: -1.0}


def test_efforts_from_array_needs_one_finite_torque_per_actuator():
    assert efforts_from_array(Float64MultiArray(data=[1.0, 2.0, 3.0]), 3) == (1.0, 2.0, 3.0)
    for data, category in (([1.0, 2.0], 'size_mismatch'), ([1.0, math.inf, 0.0], 'non_finite')):
        with pytest.raises(MessageRejected) as info:
            efforts_from_array(Float64MultiArray(data=data), 3)
        assert info.value.category == category


def test_nan_unknown_joint_and_wrong_lengths_are_rejected_and_never_applied(rig):
    plant, probe, ex = rig(republish_after=5.0, duration=0.01)
    pub = probe.publisher('torque_commands', JointState, COMMAND_QOS)
    efforts = probe.publisher('effort_commands', Float64MultiArray, COMMAND_QOS)
    probe.listen('joint_states', JointState, SENSOR_QOS)
    assert spin_until(ex, lambda: probe.received['joint_states'] and
                      efforts.get_subscription_count(), timeout=10.0)
    bad = [command(0, ['hip_motor', 'knee_motor', 'ankle_motor'], [9.0, math.nan, 9.0]),
           command(0, ['hip_motor', 'knee_motor', 'toe_motor'], [9.0, 9.0, 9.0]),
           command(0, MOTORS, [9.0, 9.0])]
    for msg in bad:
        pub.publish(msg)
    efforts.publish(Float64MultiArray(data=[9.0, 9.0]))
    assert spin_until(ex, lambda: plant.rejected_commands == 4, timeout=5.0)
    spin_for(ex, 0.1)
    # none of them counted for the sample: hip's 9.0 of the NaN message is not pending
    assert plant.k == 0 and plant.waiting_for() == ACTUATORS
    pub.publish(command(0, MOTORS, [1e-3, 2e-3, 3e-3]))
    assert spin_until(ex, lambda: plant.k == 1, timeout=5.0)
    assert plant.taus == [1e-3, 2e-3, 3e-3] and plant.rejected_commands == 4
    # a valid effort_commands has no stamp: ignored in lockstep, never applied
    efforts.publish(Float64MultiArray(data=[9.0, 9.0, 9.0]))
    assert spin_until(ex, lambda: plant.ignored_commands == 1, timeout=5.0)
    assert plant.taus == [1e-3, 2e-3, 3e-3] and plant.k == 1
    level, message = plant.diagnostic_statuses()[0].level[0], \
        plant.diagnostic_statuses()[0].message
    assert level == 1 and message == '4 invalid torque commands'


def test_realtime_holds_effort_commands_and_per_actuator_torque_commands(rig):
    plant, probe, ex = rig(timing='realtime', rate=200.0, duration=0.4)
    efforts = probe.publisher('effort_commands', Float64MultiArray, COMMAND_QOS)
    torques = probe.publisher('torque_commands', JointState, COMMAND_QOS)
    probe.listen('joint_states', JointState, SENSOR_QOS)
    assert spin_until(ex, lambda: len(probe.received['joint_states']) >= 3
                      and efforts.get_subscription_count(), timeout=10.0)
    efforts.publish(Float64MultiArray(data=[1e-3, 0.0, -1e-3]))
    assert spin_until(ex, lambda: plant.commands == 1, timeout=5.0)
    assert plant.taus == [1e-3, 0.0, -1e-3]
    torques.publish(command(0, ['knee_motor'], [2e-3]))    # any stamp: held (ZOH)
    assert spin_until(ex, lambda: plant.commands == 2, timeout=5.0)
    assert plant.taus == [1e-3, 2e-3, -1e-3]
    assert spin_until(ex, lambda: plant.finished, timeout=10.0)
    hip, knee, ankle = (p.x[0] for p in plant.plants)
    assert hip > 0.0 > ankle and knee > 0.0 and math.isclose(hip, -ankle, rel_tol=1e-12)
    messages = probe.received['joint_states']
    assert all(list(m.name) == JOINTS for m in messages)
    stamps = [stamp_to_ns(m.header.stamp) for m in messages]
    assert stamps == sorted(stamps) and stamps[0] > 1e15      # system time stamps
    assert plant.get_publishers_info_by_topic('/clock') == []


def test_a_per_actuator_override_changes_that_actuator_only(rig):
    plant, probe, ex = rig(**{'knee.sea.I_L': 0.05, 'sea.k': 0.5,
                              'ankle.motor_joint': 'foot_motor', 'duration': 0.03})
    assert [p.params.I_L for p in plant.plants] == [0.0225, 0.05, 0.0225]
    assert [p.params.k for p in plant.plants] == [0.5] * 3      # the node-level value
    assert plant.motor_joints == ('hip_motor', 'knee_motor', 'foot_motor')
    probe.listen('plant/configuration', String, CONFIGURATION_QOS)
    pub = probe.publisher('torque_commands', JointState, COMMAND_QOS)

    def answer(msg):        # the same torque for every actuator
        stamp = stamp_to_ns(msg.header.stamp)
        pub.publish(command(stamp, plant.motor_joints, [1e-3 * (1 + round(stamp / MS) % 3)] * 3))
    probe.listen('joint_states', JointState, SENSOR_QOS, answer)
    assert spin_until(ex, lambda: plant.finished and probe.received['plant/configuration'],
                      timeout=30.0), plant.describe()
    last = _first_per_stamp(probe.received['joint_states'])[-1]
    assert list(last.name)[4:] == ['foot_motor', 'ankle_load']
    hip, knee, ankle = (last.position[2 * i + 1] for i in range(3))
    assert hip == ankle != knee and hip != 0.0      # the same plant but for knee's I_L
    config = configuration_from_message(probe.received['plant/configuration'][-1])
    assert config['actuators'] == ACTUATORS
    assert config['knee.sea.I_L'] == 0.05 and config['hip.sea.I_L'] == 0.0225
    knee_config = actuator_configuration(config, 'knee')
    assert knee_config['sea.I_L'] == 0.05 and knee_config['motor_joint'] == 'knee_motor'
    assert knee_config['rate'] == 1000.0 and 'hip.sea.I_L' not in knee_config


def test_empty_actuators_is_the_single_actuator_plant(ros_context):
    plant = PlantNode(context=ros_context)
    try:
        assert type(plant) is PlantNode and plant.has_parameter('actuators')
        assert plant.describe_parameter('actuators').read_only
        assert not plant.has_parameter('hip.seed') and plant.actuators == ()
        assert len(plant.plants) == 1 and plant.plant is plant.plants[0]
        assert plant.get_publishers_info_by_topic('/motor/joint_state')
        assert plant.get_publishers_info_by_topic('/joint_states') == []
        assert plant.get_subscriptions_info_by_topic('/torque_commands') == []
    finally:
        plant.destroy_node()


@pytest.mark.parametrize('args, words', [
    (['-p', 'actuators:=[a,b]', '-p', 'a.noise_std_deg:=[-1.0, 0.0]'],
     'a.noise_std_deg must be two finite values >= 0'),
    (['-p', 'actuators:=[a,b]', '-p', 'b.seed:=1.5'], 'b.seed must be a whole number'),
    (['-p', 'actuators:=[a,b]', '-p', "b.load_torque:='{type: nope}'"],
     'b.load_torque: profile type must be one of'),
    (['-p', 'actuators:=[a,b]', '-p', 'a.motor_joint:=b_motor'],
     "joint names must differ across actuators: ['b_motor']"),
    (['-p', 'actuators:=[a,a]'], 'actuators: a given more than once'),
    (['-p', 'actuators:=[a,b]', '-p', 'a.sea.I_L:=0.0'],     # rclpy's range check's text
     'Parameter a.sea.I_L out of range'),
])
def test_a_bad_per_actuator_value_is_one_line_and_exit_code_1(ros_env, tmp_path, args, words):
    done = run_console('plant_node', '--ros-args', *args, cwd=tmp_path, env=ros_env)
    assert done.returncode == 1, done.stderr
    assert done.stderr.strip().splitlines() == [done.stderr.strip()], done.stderr
    assert done.stderr.startswith('plant_node: error: ') and words in done.stderr, done.stderr


def test_a_setting_of_an_actuator_not_listed_is_an_unknown_parameter(ros_env, tmp_path):
    done = run_console('plant_node', '--ros-args', '-p', 'actuators:=[a,b]', '-p',
                       'c.seed:=1', cwd=tmp_path, env=ros_env)
    line = assert_one_line_error(done.returncode, done.stderr, 'unknown parameter(s) c.seed')
    assert line.startswith('plant_node: error: ') and done.returncode == 1
