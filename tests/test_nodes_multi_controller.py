"""
The controller node's K-actuator form (issue 12): one node, ``actuators: [hip, knee, ankle]``.

One node in an executor with a test-side probe over real DDS: per-actuator settings, the
batched step against K core controllers, per-actuator pairing, safety per actuator and for
all (``stop_all_on_fault``), setpoints, e-stop, runtime changes per actuator.
"""
import math
import subprocess
import sys

from diagnostic_msgs.msg import DiagnosticArray
from node_helpers import closing_factory, make_executor, Probe, spin_until
import numpy as np
import pytest
from rclpy.parameter import Parameter
from sea_adrc_ros.core.controllers import make_controller
from sea_adrc_ros.core.settings import check_actuator_names, setting
from sea_adrc_ros.nodes.controller_node import ControllerNode
from sea_adrc_ros.ros.msgs import configuration_from_message, stamp_to_ns
from sea_adrc_ros.ros.qos import (COMMAND_QOS, CONFIGURATION_QOS, DIAGNOSTICS_QOS,
                                  EMERGENCY_STOP_QOS, SENSOR_QOS, SETPOINT_QOS)
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool, Float64MultiArray, String

MS = 1_000_000
NAMES = ('hip', 'knee', 'ankle')
#: mixed modes and variants; the torque limits off, so the core twin sees the same numbers
LEG = {'actuators': list(NAMES), 'mode': 'position', 'ankle.mode': 'force',
       'knee.controller': 'model_eso', 'hip.model.I_L': 0.02, 'soft_engage': False,
       'torque_limit': math.inf, 'torque_rate_limit': math.inf}


class MultiRig:
    """The K-form controller node plus a probe publishing joint_states and setpoints."""

    def __init__(self, ctx, **params):
        self.node = ControllerNode(context=ctx, parameter_overrides=[
            Parameter(k, value=v) for k, v in params.items()])
        self.probe = p = Probe(ctx)
        self.joints = p.publisher('joint_states', JointState, SENSOR_QOS)
        self.setpoints = p.publisher('setpoints', Float64MultiArray, SETPOINT_QOS)
        self.estop = p.publisher('emergency_stop', Bool, EMERGENCY_STOP_QOS)
        p.listen('torque_commands', JointState, COMMAND_QOS)
        p.listen('effort_commands', Float64MultiArray, COMMAND_QOS)
        p.listen('controller/configuration', String, CONFIGURATION_QOS)
        p.listen('/diagnostics', DiagnosticArray, DIAGNOSTICS_QOS)
        self.ex = make_executor(ctx)
        self.ex.add_node(self.node)
        self.ex.add_node(p)
        assert spin_until(self.ex, lambda: self.joints.get_subscription_count()
                          and self.setpoints.get_subscription_count()
                          and self.estop.get_subscription_count(), timeout=5.0)

    @property
    def commands(self):
        return self.probe.received['torque_commands']

    def set_setpoints(self, values):
        self.setpoints.publish(Float64MultiArray(data=list(values)))
        assert spin_until(self.ex, lambda: [a.setpoint for a in self.node.actuators]
                          == list(values), timeout=5.0)

    def send(self, stamp_ns, joints, expect=1, timeout=0.5):
        """Publish one joint_states ({joint: position}); return the answers stamped so."""
        msg = JointState()
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 10**9)
        msg.name = list(joints)
        msg.position = [float(v) for v in joints.values()]
        self.joints.publish(msg)

        def answers():
            return [c for c in self.commands if stamp_to_ns(c.header.stamp) == stamp_ns]
        spin_until(self.ex, lambda: len(answers()) >= expect, timeout=timeout)
        return {n: e for c in answers() for n, e in zip(c.name, c.effort)}

    def close(self):
        self.ex.shutdown()
        self.node.destroy_node()
        self.probe.destroy_node()


@pytest.fixture
def rig(ros_context):
    yield from closing_factory(ros_context, MultiRig)


def _all_joints(k):
    """Joint positions of period k for the three actuators (a smooth, distinct motion)."""
    return {'hip_motor': 0.02 * k, 'hip_load': 0.001 * k, 'knee_motor': -0.01 * k,
            'knee_load': 0.0005 * k, 'ankle_motor': 0.03 * k, 'ankle_load': 0.0}


def test_names_are_checked():
    assert check_actuator_names(['hip', 'knee_2']) == ('hip', 'knee_2')
    for bad in (['2nd'], ['a.b'], ['hip', 'hip'], ['']):
        with pytest.raises(ValueError, match='actuators'):
            check_actuator_names(bad)


def test_per_actuator_settings_modes_and_joints(rig):
    r = rig(**LEG)
    node = r.node
    assert isinstance(node, ControllerNode)
    assert [(a.name, a.mode) for a in node.actuators] == \
        [('hip', 'position'), ('knee', 'position'), ('ankle', 'force')]
    configs = [c.config for c in node.bank.controllers]
    assert configs[1].variant == 'model_eso'
    # hip's own model inertia; the others keep the node-level (paper) value
    assert configs[0].model.I_L == 0.02 and configs[1].model.I_L != 0.02
    assert configs[2].model.I_L == configs[1].model.I_L
    # ankle is in force mode: its variant and bandwidths are force mode's defaults (the
    # node-level ones are position mode's defaults, not chosen by the user)
    for name in ('controller', 'observer_bandwidth', 'control_bandwidth'):
        field = setting(name).field
        assert getattr(configs[2], field) == setting(name).node_default_for('force'), name
        assert getattr(configs[0], field) == setting(name).node_default_for('position'), name
    assert [(a.motor_joint, a.load_joint) for a in node.actuators] == \
        [(f'{n}_motor', f'{n}_load') for n in NAMES]
    # the latched configuration names every actuator
    assert spin_until(r.ex, lambda: r.probe.received['controller/configuration'], timeout=5.0)
    config = configuration_from_message(r.probe.received['controller/configuration'][-1])
    assert config['actuators'] == list(NAMES)
    assert config['hip']['model.I_L'] == 0.02 and config['ankle']['mode'] == 'force'


def test_one_joint_states_message_steps_all_three_like_three_core_controllers(rig):
    r = rig(**LEG)
    twins = [make_controller(c.config) for c in r.node.bank.controllers]
    setpoints = [0.5, -0.2, 0.3]
    r.set_setpoints(setpoints)
    for k in range(1, 30):
        joints = _all_joints(k)
        answer = r.send(k * MS, joints)
        assert set(answer) == {f'{n}_motor' for n in NAMES}, k
        for i, (name, twin) in enumerate(zip(NAMES, twins)):
            expected = twin.step((joints[f'{name}_motor'], joints[f'{name}_load']),
                                 setpoints[i])
            assert answer[f'{name}_motor'] == pytest.approx(expected, abs=1e-12), (k, name)
    # one command message per period, all three actuators, in actuator order
    assert all(list(c.name) == [f'{n}_motor' for n in NAMES] for c in r.commands)
    efforts = r.probe.received['effort_commands']
    assert spin_until(r.ex, lambda: len(efforts) >= len(r.commands), timeout=5.0)
    assert list(efforts[-1].data) == list(r.commands[-1].effort)


def test_pairs_are_matched_per_actuator_by_stamp(rig):
    r = rig(**LEG)
    # knee's motor and load come in separate messages; hip and ankle in one
    answer = r.send(5 * MS, {'hip_motor': 0.1, 'hip_load': 0.0, 'ankle_motor': 0.0,
                             'ankle_load': 0.0, 'knee_motor': 0.1})
    assert set(answer) == {'hip_motor', 'ankle_motor'}
    answer = r.send(5 * MS, {'knee_load': 0.0}, expect=2)   # a second message, this stamp
    assert set(answer) == {'hip_motor', 'ankle_motor', 'knee_motor'}
    # a knee load sample with another stamp does not pair with a waiting motor sample
    r.send(6 * MS, {'knee_motor': 0.1}, expect=0, timeout=0.1)
    assert r.send(7 * MS, {'knee_load': 0.0}, expect=1, timeout=0.2) == {}
    assert r.node.actuators[1].steps == 1


def test_a_nan_joint_is_rejected_for_its_actuator_only(rig):
    r = rig(**LEG)
    joints = _all_joints(1)
    joints['knee_load'] = math.nan
    answer = r.send(MS, joints, expect=1)
    assert set(answer) == {'hip_motor', 'ankle_motor'}
    assert r.node.actuators[1].rejected['load']['non_finite'] == 1
    assert r.node.actuators[1].steps == 0


def test_setpoints_of_the_wrong_length_or_not_finite_are_rejected(rig):
    r = rig(**LEG)
    r.set_setpoints([0.1, 0.2, 0.3])
    for n, bad in enumerate(([1.0, 2.0], [1.0, math.nan, 0.0]), start=1):
        r.setpoints.publish(Float64MultiArray(data=bad))   # latched, depth 1: one at a time
        assert spin_until(r.ex, lambda: sum(r.node.rejected['setpoints'].values()) == n, 5.0)
    assert r.node.rejected['setpoints'] == {'size_mismatch': 1, 'non_finite': 1}
    assert [a.setpoint for a in r.node.actuators] == [0.1, 0.2, 0.3]


@pytest.mark.parametrize('stop_all', [True, False])
def test_a_stale_actuator_zeroes_itself_or_every_actuator(rig, stop_all):
    params = dict(LEG, measurement_timeout=0.05, stop_all_on_fault=stop_all)
    r = rig(**params)
    r.set_setpoints([0.5, 0.5, 0.5])
    for k in range(1, 6):                    # all three run
        r.send(k * MS, _all_joints(k), timeout=0.3)
    # knee's driver goes silent; hip and ankle keep coming (until the watchdog has seen it,
    # then five periods more: a loaded machine may take long)
    import time
    knee = r.node.actuators[1]
    k, after = 6, None
    deadline = time.monotonic() + 20.0
    while time.monotonic() < deadline and (after is None or k < after):
        joints = {j: v for j, v in _all_joints(k).items() if not j.startswith('knee')}
        r.send(k * MS, joints, expect=1, timeout=0.2)
        time.sleep(0.002)
        k += 1
        if after is None and knee.safety.stale:
            after = k + 5
    assert knee.safety.stale and knee.stale_commands > 0
    last = {}
    for c in r.commands:          # each motor's latest command (the watchdog's zero for knee)
        last.update(zip(c.name, c.effort))
    assert last['knee_motor'] == 0.0
    if stop_all:
        assert last['hip_motor'] == 0.0 and last['ankle_motor'] == 0.0
        level = r.node.diagnostic_statuses()[0]
        assert 'another actuator faulted' in level.message
    else:
        assert last['hip_motor'] != 0.0 and last['ankle_motor'] != 0.0
    # knee comes back: every actuator is answered again with real torque (soft engage)
    for k in range(k, k + 40):
        r.send(k * MS, _all_joints(k), timeout=0.3)
    last = dict(zip(r.commands[-1].name, r.commands[-1].effort))
    assert all(v != 0.0 for v in last.values()), last
    assert not r.node.fault_hold


def test_the_emergency_stop_zeroes_every_actuator(rig):
    r = rig(**LEG)
    r.set_setpoints([0.5, 0.5, 0.5])
    assert all(v != 0.0 for v in r.send(MS, _all_joints(1)).values())
    r.estop.publish(Bool(data=True))
    assert spin_until(r.ex, lambda: r.node.estop_held, timeout=5.0)
    assert set(r.send(2 * MS, _all_joints(2)).values()) == {0.0}
    assert r.node.lifecycle_state == 'inactive'
    statuses = r.node.diagnostic_statuses()
    assert len(statuses) == 3 and all(s.level[0] == 2 for s in statuses)


def test_a_runtime_change_of_one_actuator_swaps_only_its_controller(rig):
    r = rig(**LEG)
    before = list(r.node.bank.controllers)
    result = r.node.set_parameters([Parameter('knee.observer_bandwidth', value=40.0)])[0]
    assert result.successful, result.reason
    after = r.node.bank.controllers
    assert after[0] is before[0] and after[2] is before[2] and after[1] is not before[1]
    assert after[1].config.observer_bandwidth == 40.0
    # a bad value names the actuator and changes nothing
    result = r.node.set_parameters([Parameter('hip.observer_bandwidth', value=1e9)])[0]
    assert not result.successful and result.reason.startswith('hip')
    assert r.node.bank.controllers[0] is before[0]


def test_a_node_level_change_reaches_the_actuators_without_their_own_value(rig):
    r = rig(**dict(LEG, **{'hip.control_bandwidth': 15.0}))
    result = r.node.set_parameters([Parameter('control_bandwidth', value=12.0)])[0]
    assert result.successful, result.reason
    bandwidths = [c.config.control_bandwidth for c in r.node.bank.controllers]
    assert bandwidths[0] == 15.0 and bandwidths[1] == 12.0


def test_a_runtime_change_is_bumpless_for_that_actuator(rig):
    r = rig(**LEG)
    r.set_setpoints([0.5, -0.2, 0.3])
    torques = []
    for k in range(1, 40):
        if k == 20:
            assert r.node.set_parameters([Parameter('hip.observer_bandwidth',
                                                    value=60.0)])[0].successful
        torques.append(r.send(k * MS, _all_joints(k))['hip_motor'])
    steps = np.abs(np.diff(torques))
    assert steps[18] <= 3 * max(steps[10:18].max(), 1e-6), steps[15:22]


def test_the_executable_refuses_bad_actuator_settings_in_one_line(ros_env):
    for args, text in ((['-p', 'actuators:=[hip,hip]'], 'more than once'),
                       (['-p', 'actuators:=[hip,knee]', '-p', 'knee.observer_bandwidth:=-1.0'],
                        'knee'),
                       (['-p', 'actuators:=[hip]', '-p', 'hip.mode:=speed'], 'hip.mode')):
        done = subprocess.run([sys.executable, '-m', 'sea_adrc_ros.nodes.controller_node',
                               '--ros-args', *args], capture_output=True, text=True,
                              timeout=60, env=ros_env)
        assert done.returncode == 1, (args, done.stderr)
        lines = [line for line in done.stderr.splitlines() if line.strip()]
        assert len(lines) == 1 and 'error' in lines[0] and text in lines[0], done.stderr
        assert 'Traceback' not in done.stderr


def test_an_empty_actuators_list_is_the_single_actuator_node(ros_context):
    node = ControllerNode(context=ros_context)
    try:
        assert type(node) is ControllerNode and node.has_parameter('actuators')
        assert node.has_parameter('motor_joint') and not node.has_parameter('hip.mode')
    finally:
        node.destroy_node()


def test_a_controller_process_controls_an_external_six_joint_driver_per_actuator(
        ros_context, ros_env):
    """The installed form, as a process: the test's own driver publishes one /joint_states."""
    import time

    from sea_adrc_ros.core.config import ControllerConfig

    process = subprocess.Popen(
        [sys.executable, '-m', 'sea_adrc_ros.nodes.controller_node', '--ros-args',
         '-p', 'actuators:=[hip, knee, ankle]', '-p', 'mode:=position', '-p', 'ankle.mode:=force',
         '-p', 'knee.controller:=model_eso', '-p', 'hip.model.I_L:=0.02',
         '-p', 'soft_engage:=false', '-p', 'torque_limit:=.inf', '-p', 'torque_rate_limit:=.inf',
         '-p', 'measurement_timeout:=5.0', '-r', 'joint_states:=/joint_states'],
        env=ros_env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    probe = Probe(ros_context, 'six_joint_driver')
    joints = probe.publisher('/joint_states', JointState, SENSOR_QOS)
    setpoints = probe.publisher('setpoints', Float64MultiArray, SETPOINT_QOS)
    listener = probe.listen('torque_commands', JointState, COMMAND_QOS)
    probe.listen('controller/configuration', String, CONFIGURATION_QOS)
    ex = make_executor(ros_context)
    ex.add_node(probe)
    try:
        assert spin_until(ex, lambda: joints.get_subscription_count() > 0
                          and listener.get_publisher_count() > 0
                          and probe.received['controller/configuration'], timeout=60.0), \
            process.stderr.read() if process.poll() is not None else 'no controller'
        config = configuration_from_message(probe.received['controller/configuration'][-1])
        twins = []
        for name in NAMES:
            values = {k: v for k, v in config[name].items()
                      if k not in ('motor_joint', 'load_joint')}
            twins.append(make_controller(ControllerConfig.from_settings(values)))
        assert [t.config.mode for t in twins] == ['position', 'position', 'force']
        setpoints.publish(Float64MultiArray(data=[0.2, -0.1, 0.5]))
        time.sleep(0.5)        # latched: the controller has it before the first sample
        spin_until(ex, lambda: False, timeout=0.3)
        for k in range(1, 41):
            positions = _all_joints(k)
            msg = JointState(name=list(positions), position=list(positions.values()))
            msg.header.stamp.nanosec = k * MS
            joints.publish(msg)
            assert spin_until(ex, lambda: any(stamp_to_ns(c.header.stamp) == k * MS
                                              for c in probe.received['torque_commands']),
                              timeout=5.0), k
            answer = [c for c in probe.received['torque_commands']
                      if stamp_to_ns(c.header.stamp) == k * MS][0]
            for name, twin, r in zip(NAMES, twins, (0.2, -0.1, 0.5)):
                expected = twin.step((positions[f'{name}_motor'], positions[f'{name}_load']), r)
                got = dict(zip(answer.name, answer.effort))[f'{name}_motor']
                assert got == pytest.approx(expected, abs=1e-12), (k, name)
    finally:
        ex.shutdown()
        probe.destroy_node()
        process.send_signal(2)
        try:
            process.wait(timeout=20)
        except subprocess.TimeoutExpired:
            process.kill()
    assert process.returncode in (0, -2), process.stderr.read()


def test_saturation_is_counted_per_actuator_from_the_batched_step(rig):
    """Only the knee's torque limit is tiny: its saturated steps count, the others' do not."""
    r = rig(**dict(LEG, **{'knee.torque_limit': 1e-4}))
    r.set_setpoints([0.5, 0.5, 0.5])
    for k in range(1, 11):
        answer = r.send(k * MS, _all_joints(k))
        assert abs(answer['knee_motor']) <= 1e-4
    hip, knee, ankle = r.node.actuators
    assert knee.saturated_steps == 10 and hip.saturated_steps == ankle.saturated_steps == 0
    values = {kv.key: kv.value for kv in r.node.diagnostic_statuses()[1].values}
    assert values['actuator'] == 'knee' and float(values['saturated_fraction']) > 0.9


def _joint_states(stamp_ns, joints, velocities=None, nanosec=None):
    msg = JointState()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 10**9)
    if nanosec is not None:
        msg.header.stamp.nanosec = nanosec
    msg.name = list(joints)
    msg.position = [float(v) for v in joints.values()]
    if velocities is not None:
        msg.velocity = [float(velocities.get(n, 0.0)) for n in joints]
    return msg


def _decisions(node):
    """Return what the node decided so far: counters, stamps and torques, per actuator."""
    return [node.rejected] + [
        (a.received, a.rejected, a.steps, a.sent_torque, a.velocities, a.engage_pending,
         a.safety.last_stamp_ns, a.safety.time_resets,
         a.safety.motor and a.safety.motor[:2], a.safety.load and a.safety.load[:2])
        for a in node.actuators]


def test_the_pair_path_decides_as_the_joint_path(ros_context):
    """
    The usual message (one layout, all finite) is taken pair by pair; others joint by joint.

    Both paths must decide alike: a twin node whose pair layout is switched off takes every
    message joint by joint, and after each message of a hostile sequence (old and future
    stamps, a clock that jumps back, a malformed stamp, a NaN angle or velocity, a foreign
    joint, a partial message) both nodes hold the same counters, stamps, samples and torques.
    """
    params = [Parameter(k, value=v) for k, v in {**LEG, 'soft_engage': True}.items()]
    pairs = ControllerNode(context=ros_context, parameter_overrides=params)
    joints_only = ControllerNode(context=ros_context, parameter_overrides=params)
    joints_only.binding._pair_layout = lambda names: None
    published = {}
    for node in (pairs, joints_only):
        # every torque_commands message, in order (still published)
        sent = published[id(node)] = []
        publish = node.binding._pub_cmd.publish
        node.binding._pub_cmd.publish = lambda msg, sent=sent, publish=publish: (
            sent.append((list(msg.name), list(msg.effort))), publish(msg))
    try:
        base = 1_700_000_000 * 10**9
        velocity = {'hip_motor': 0.5, 'hip_load': 0.1, 'knee_motor': -0.2}
        hostile = {
            7: {'stamp_ns': base + 5 * MS},                              # old: answered
            9: {'stamp_ns': base + 10**9 * 10**8},                       # far future
            10: {'stamp_ns': base + 10 * MS},                            # back: time reset
            12: {'nanosec': 4294967295},                                 # malformed stamp
            13: {'joints': {'knee_load': math.nan}},                     # NaN angle
            14: {'velocities': {'hip_motor': math.inf}},                 # inf velocity
            15: {'joints': {'elbow_motor': 1.0}},                        # a foreign joint
            16: {'only': ('knee_motor', 'hip_load', 'hip_motor')},       # partial
            20: {'only': ('ankle_load', 'hip_motor', 'ankle_motor', 'hip_load')},  # reversed
            18: {'stamp_ns': base + 17 * MS},                            # old again
        }
        used = {'pairs': 0}
        for k in range(1, 25):
            case = hostile.get(k, {})
            joints = {**_all_joints(k), **case.get('joints', {})}
            if 'only' in case:
                joints = {n: joints[n] for n in case['only']}
            msg = _joint_states(case.get('stamp_ns', base + k * MS), joints,
                                {**velocity, **case.get('velocities', {})}, case.get('nanosec'))
            for node in (pairs, joints_only):
                node.binding._on_joint_states(msg)
            used['pairs'] += pairs.binding._layout is not None and \
                pairs.binding._layout_names == msg.name
            assert _decisions(pairs) == _decisions(joints_only), k
            assert published[id(pairs)] == published[id(joints_only)], k
        # the sequence did exercise what it is for
        hip = pairs.actuators[0]
        assert hip.safety.time_resets == 1 and hip.rejected['motor']['old_stamp'] == 2
        assert pairs.rejected['joint_states']['malformed_stamp'] == 1
        assert pairs.actuators[1].rejected['load']['non_finite'] == 1
        assert all(a.steps >= 15 for a in pairs.actuators)
        assert used['pairs'] >= 17          # most messages went pair by pair
        # the reversed partial message is answered in its own order (unbatched)
        assert ['ankle_motor', 'hip_motor'] in [names for names, _ in published[id(pairs)]]
    finally:
        pairs.destroy_node()
        joints_only.destroy_node()
