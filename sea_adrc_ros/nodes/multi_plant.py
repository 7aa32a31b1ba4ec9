"""
K simulated SEAs in one node: ``plant_node`` with ``actuators`` non-empty (issue 12, item 4).

Each actuator is an independent :class:`~sea_adrc_ros.core.plant.SeaPlant` with its own
``<actuator>.<setting>`` for every setting of
:data:`~sea_adrc_ros.nodes.plant_node.ACTUATOR_PLANT_SETTINGS` (the ``sea.*`` model, load and
motor torque profiles, noise, seed, initial state, friction, command delay, joint names); an
actuator without its own value takes the node-level one, except the joint names, which
default to ``<actuator>_motor`` and ``<actuator>_load``. The loop's settings (timing, rate,
duration, timeouts, ``publish_truth``, ...) are the node's.

Topics (ros2_control style, one message per period for all actuators)
--------------------------------------------------------------------
out ``joint_states``
    ``sensor_msgs/JointState`` with the 2K joints (motor and load joint of each actuator, in
    ``actuators`` order), position [rad] and velocity [rad/s], stamped t_k.
out ``plant/true_state``
    Named values ``<actuator>.<name>`` for the single plant's
    :data:`~sea_adrc_ros.nodes.plant_node.TRUTH_NAMES`, per actuator in order.
in ``torque_commands``
    ``sensor_msgs/JointState``: name = motor joints, effort = torque [N m]; one message may
    hold any subset of the actuators.
in ``effort_commands``
    ``std_msgs/Float64MultiArray``, one torque per actuator in ``actuators`` order. It has no
    stamp, so it cannot answer a lockstep sample: used in ``realtime`` timing only (the
    latest one is held), counted as ignored in lockstep.

A message with an unknown joint, a repeated joint, a non-finite torque, arrays of different
lengths or a malformed stamp is rejected whole (counted, a throttled WARN), never applied.

Lockstep: sample k is answered when every actuator has a command stamped t_k, from one
message or several (a second command for the same actuator and sample replaces the first);
then all K plants step once, each with its own torque, and sample k+1 is published. The
re-publication and timeout rules are the single plant's (:mod:`.plant_node`). Real time: the
steady timer steps all K plants holding each actuator's latest command.
"""
import math
from typing import Dict, Mapping, Tuple

from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from sea_adrc_ros.core.health import ERROR
from sea_adrc_ros.core.plant import SeaPlantBank
from sea_adrc_ros.nodes.parameters import declare_actuator_settings
from sea_adrc_ros.nodes.plant_node import (ACTUATOR_PLANT_SETTINGS, build_plant,
                                           plant_configuration, PlantNode, TRUTH_NAMES)
from sea_adrc_ros.ros import contract as topics
from sea_adrc_ros.ros.msgs import checked_stamp_ns, MessageRejected, named_values, set_stamp
from sea_adrc_ros.ros.qos import COMMAND_QOS, SENSOR_QOS
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

__all__ = ['MultiPlantNode', 'torques_from_commands', 'efforts_from_array',
           'actuator_configuration']

_SETTING_NAMES = tuple(s.name for s in ACTUATOR_PLANT_SETTINGS)


def torques_from_commands(msg: JointState,
                          joint_index: Mapping[str, int]) -> Tuple[int, Dict[int, float]]:
    """
    Stamp [ns] and torques of a K-form ``torque_commands`` message, validated whole.

    Parameters
    ----------
    msg : sensor_msgs.msg.JointState
        ``name`` = motor joints (any subset of the actuators), ``effort`` = torques [N m].
    joint_index : mapping
        ``{motor joint: actuator index}``.

    Returns
    -------
    stamp_ns : int
        The answered sample's stamp [ns].
    torques : dict
        ``{actuator index: torque [N m]}``.

    Raises
    ------
    MessageRejected
        No names or efforts, ``effort`` not as long as ``name``, a joint that is not a motor
        joint of this plant or is given twice, a non-finite torque, a malformed stamp.

    """
    names = list(msg.name)
    if not names or len(msg.effort) == 0:
        raise MessageRejected('empty', 'torque_commands has no name or no effort')
    if len(msg.effort) != len(names):
        raise MessageRejected('size_mismatch', f'torque_commands has {len(names)} name(s) but '
                                               f'{len(msg.effort)} effort(s)')
    unknown = [n for n in names if n not in joint_index]
    if unknown:
        raise MessageRejected('unknown_joint', f'joints {unknown} are not motor joints of '
                                               f'this plant {sorted(joint_index)}')
    if len(set(names)) != len(names):
        twice = sorted({n for n in names if names.count(n) > 1})
        raise MessageRejected('duplicate_joint', f'joints {twice} appear more than once')
    torques = {}
    for name, effort in zip(names, msg.effort):
        torque = float(effort)
        if not math.isfinite(torque):
            raise MessageRejected('non_finite', f'commanded torque of {name!r} is {torque!r}')
        torques[joint_index[name]] = torque
    return checked_stamp_ns(msg.header.stamp), torques


def efforts_from_array(msg: Float64MultiArray, count: int) -> Tuple[float, ...]:
    """
    Torques [N m] of an ``effort_commands`` message, one per actuator in order; validated.

    Raises
    ------
    MessageRejected
        ``size_mismatch`` unless it holds exactly ``count`` values, ``non_finite`` for NaN
        or inf.

    """
    torques = tuple(float(v) for v in msg.data)
    if len(torques) != count:
        raise MessageRejected('size_mismatch', f'effort_commands holds {len(torques)} '
                                               f'value(s), expected one per actuator ({count})')
    if not all(math.isfinite(t) for t in torques):
        raise MessageRejected('non_finite', f'effort_commands {list(torques)} are not all '
                                            'finite')
    return torques


def actuator_configuration(configuration: Mapping, actuator: str) -> dict:
    """
    One actuator's part of a K-form ``plant/configuration``, keyed like a single plant's.

    ``configuration`` holds ``<actuator>.<key>`` for each actuator; the node's own keys
    (``timing``, ``rate``, ``duration``, ``node``) are copied.
    """
    prefix = actuator + '.'
    own = {key[len(prefix):]: value for key, value in configuration.items()
           if key.startswith(prefix)}
    if not own:
        raise KeyError(f'no actuator {actuator!r} in the configuration (actuators: '
                       f'{configuration.get("actuators")})')
    shared = {key: configuration[key] for key in ('timing', 'rate', 'duration', 'node')
              if key in configuration}
    return {**shared, **own}


def _naming_actuator(actuator: str, exc: ValueError) -> ValueError:
    """Return ``exc`` as a ValueError naming the actuator (``a.seed ...`` or ``a: ...``)."""
    text = str(exc)
    named = any(text.startswith(name + ' ') or text.startswith(name + ':')
                for name in _SETTING_NAMES)
    return ValueError(f'{actuator}.{text}' if named else f'{actuator}: {text}')


class MultiPlantNode(PlantNode):
    """
    K simulated SEAs behind one ``joint_states`` (see the module docstring).

    Built by :class:`~sea_adrc_ros.nodes.plant_node.PlantNode` when ``actuators`` is not
    empty (``PlantNode(**kwargs)`` re-classes itself); constructing this class directly
    requires ``actuators`` too.
    """

    # more than one torque_commands publisher is allowed: each may hold some actuators
    single_publisher_topics = (topics.CLOCK,)

    def _build(self, actuators):
        """Build the K plants, the joint_states publisher and the two command inputs."""
        if not actuators:
            raise ValueError('MultiPlantNode needs the parameter actuators (a non-empty list '
                             'of names)')
        self.actuators = tuple(actuators)
        gp = self.get_parameter
        node_values = {name: gp(name).value for name in _SETTING_NAMES}
        self._plant_values, self.plants = [], []
        for actuator in self.actuators:
            values = dict(node_values, motor_joint=f'{actuator}_motor',
                          load_joint=f'{actuator}_load')
            values.update(declare_actuator_settings(self, actuator, ACTUATOR_PLANT_SETTINGS))
            try:
                self.plants.append(build_plant(values, self.dt))
            except ValueError as exc:
                raise _naming_actuator(actuator, exc) from None
            self._plant_values.append(values)
        self._plant_bank = SeaPlantBank(self.plants)   # each plant bit for bit its own step
        self.motor_joints = tuple(v['motor_joint'] for v in self._plant_values)
        self.load_joints = tuple(v['load_joint'] for v in self._plant_values)
        joints = [j for pair in zip(self.motor_joints, self.load_joints) for j in pair]
        repeated = sorted({j for j in joints if joints.count(j) > 1})
        if repeated:
            raise ValueError(f'joint names must differ across actuators: {repeated} given '
                             'more than once (motor_joint/load_joint)')
        self._motor_index = {joint: i for i, joint in enumerate(self.motor_joints)}
        count = len(self.actuators)
        self.taus = [0.0] * count                 # torque held / applied per actuator [N m]
        self._pending = [None] * count            # torques answering sample k so far [N m]
        self.actuator_commands = [0] * count      # commands accepted per actuator
        self._pub_joints = self.create_publisher(JointState, topics.JOINT_STATES, SENSOR_QOS)
        self.create_subscription(JointState, topics.TORQUE_COMMANDS, self._on_torque_commands,
                                 COMMAND_QOS)
        self.create_subscription(Float64MultiArray, topics.EFFORT_COMMANDS,
                                 self._on_effort_commands, COMMAND_QOS)
        # messages are reused: building rosidl messages costs more than publishing them
        self._msg_joints = JointState()
        self._msg_joints.name = joints
        truth_names = [f'{a}.{n}' for a in self.actuators for n in TRUTH_NAMES]
        self._truth_msg = named_values(0, names=truth_names, data=[0.0] * len(truth_names))

    def _summary(self) -> str:
        return (f'{len(self.actuators)} actuators {list(self.actuators)} on '
                f'{topics.JOINT_STATES} ({2 * len(self.actuators)} joints)')

    def configuration(self) -> dict:
        """Return what is simulated: the loop, then ``<actuator>.<key>`` per actuator."""
        values = {name: self.get_parameter(name).value
                  for name in ('timing', 'rate', 'duration')}
        values['actuators'] = list(self.actuators)
        for actuator, own, plant in zip(self.actuators, self._plant_values, self.plants):
            values.update({f'{actuator}.{key}': value
                           for key, value in plant_configuration(own, plant).items()})
        values['node'] = self.get_fully_qualified_name()
        return values

    # -- samples -----------------------------------------------------------------------------
    def simulated_time(self) -> float:
        """Return the plants' common time [s]."""
        return self.plants[0].t

    def _take_sample(self, stamp_ns: int) -> tuple:
        """Measure every plant: ``(stamp [ns], 2K positions, 2K velocities, truth or None)``."""
        positions, velocities = [], []
        for plant in self.plants:
            positions.extend(plant.measure())     # (theta_m, theta_l), noise drawn here
            velocities.extend((float(plant.x[2]), float(plant.x[3])))
        truth = [plant.truth() for plant in self.plants] if self.publish_truth else None
        return stamp_ns, positions, velocities, truth

    def _publish_measurements(self, sample):
        stamp_ns, positions, velocities, truth = sample
        msg = self._msg_joints
        set_stamp(msg.header.stamp, stamp_ns)
        msg.position = positions
        msg.velocity = velocities
        self._pub_joints.publish(msg)
        if truth is not None:
            msg = self._truth_msg
            set_stamp(msg.header.stamp, stamp_ns)
            msg.position = [value for own, tau in zip(truth, self.taus)
                            for value in [own[n] for n in TRUTH_NAMES[:-1]] + [tau]]
            self._pub_truth.publish(msg)

    def _step_plants(self):
        """Advance every plant one period, each holding its actuator's torque (batched)."""
        self._plant_bank.step(self.taus)

    # -- commands ----------------------------------------------------------------------------
    def _reject(self, topic: str, exc: MessageRejected):
        self.rejected_commands += 1
        if self._throttle.ready():
            self.get_logger().warn(f'rejected {topic}: {exc.reason}')

    def _on_torque_commands(self, msg: JointState):
        try:
            stamp_ns, torques = torques_from_commands(msg, self._motor_index)
        except MessageRejected as exc:
            self._reject(topics.TORQUE_COMMANDS, exc)
            return
        if self.timing == 'realtime':
            for i, tau in torques.items():
                self.taus[i] = tau
                self.actuator_commands[i] += 1
            self.commands += 1
            return
        if not self._answers_sample(stamp_ns):
            self.ignored_commands += 1
            return
        for i, tau in torques.items():
            self._pending[i] = tau
            self.actuator_commands[i] += 1
        if any(tau is None for tau in self._pending):
            return                                # wait for the other actuators
        self.taus, self._pending = self._pending, [None] * len(self.actuators)
        self._answer_sample()

    def _on_effort_commands(self, msg: Float64MultiArray):
        try:
            torques = efforts_from_array(msg, len(self.actuators))
        except MessageRejected as exc:
            self._reject(topics.EFFORT_COMMANDS, exc)
            return
        if self.timing != 'realtime':
            # the K controller publishes both: normal, so said once (INFO), not warned
            self.ignored_commands += 1
            if self.ignored_commands == 1:
                self.get_logger().info(f'{topics.EFFORT_COMMANDS} carries no stamp: ignored '
                                       f'in lockstep timing ({topics.TORQUE_COMMANDS} answers '
                                       'each sample)')
            return
        self.taus = list(torques)
        self.actuator_commands = [n + 1 for n in self.actuator_commands]
        self.commands += 1

    def waiting_for(self) -> list:
        """Return the actuators without a command answering the current lockstep sample."""
        if self.timing != 'lockstep' or self.finished or self._sample is None:
            return []
        return [a for a, tau in zip(self.actuators, self._pending) if tau is None]

    # -- lockstep texts and connection -------------------------------------------------------
    def controller_connected(self) -> bool:
        return (self._pub_joints.get_subscription_count() > 0
                and self.count_publishers(self.resolve_topic_name(topics.TORQUE_COMMANDS)) > 0)

    def _connection_needs(self) -> str:
        return (f'need a subscriber on {self._pub_joints.topic_name} and a publisher on '
                f'{topics.TORQUE_COMMANDS}')

    def _missing_answer(self) -> str:
        return f'{topics.TORQUE_COMMANDS} for {", ".join(self.waiting_for())}'

    # -- diagnostics -------------------------------------------------------------------------
    def diagnostic_statuses(self) -> list:
        """
        Return one status per actuator: the loop's level and message, its own values.

        A stalled lockstep sample is an ERROR on the actuators whose command is missing only.
        """
        level, message = self._loop_status()
        stalled = set(self.waiting_for()) if self._stalled() else set()
        node = self.get_fully_qualified_name()
        statuses = []
        for i, actuator in enumerate(self.actuators):
            own_level, own_message = level, message
            if actuator in stalled:
                own_level, own_message = ERROR, 'no command answering the current sample'
            elif stalled:
                own_message = f'answered; sample {self.k} waits for {", ".join(sorted(stalled))}'
            values = self._status_values({
                'actuator': actuator, 'tau_m_nm': repr(self.taus[i]),
                'actuator_commands': str(self.actuator_commands[i]),
                'answered_current_sample': str(self._pending[i] is not None)})
            statuses.append(DiagnosticStatus(
                level=bytes([own_level]),
                name=f'{node}: simulated SEA {actuator}', message=own_message,
                hardware_id=f'{self.motor_joints[i]}+{self.load_joints[i]}',
                values=[KeyValue(key=k, value=v) for k, v in values.items()]))
        return statuses

    def describe(self) -> dict:
        """Counters of the loop, and the actuators the current sample waits for."""
        values = super().describe()
        values['waiting_for'] = ','.join(self.waiting_for())
        return values
