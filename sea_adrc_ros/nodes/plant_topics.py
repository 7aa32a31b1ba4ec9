"""
The plant node's two topic bindings: one SEA on its own topics, or K SEAs on array topics.

:class:`~sea_adrc_ros.nodes.plant_node.PlantNode` is one loop for K >= 1 simulated SEAs; what
differs between the two forms is only which parameters build the plants and which topics
carry their samples and commands. Each form is one small object built by :func:`bind_topics`:

:class:`SingleTopics` (``actuators`` empty, K = 1)
    The node-level settings build one SEA; out ``motor/joint_state`` and ``load/joint_state``
    (one joint each), in ``motor/torque_command`` (the motor joint's ``effort``).
:class:`ArrayTopics` (``actuators`` non-empty, the K form, ros2_control style)
    Each actuator has its own ``<actuator>.<setting>`` for every setting of
    :data:`ACTUATOR_PLANT_SETTINGS`; an actuator without its own value takes the node-level
    one, except the joint names, which default to ``<actuator>_motor`` and
    ``<actuator>_load``. Out ``joint_states`` (the 2K joints, motor and load joint of each
    actuator in ``actuators`` order, position [rad] and velocity [rad/s], stamped t_k); in
    ``torque_commands`` (``name`` = motor joints, any subset of the actuators per message,
    ``effort`` = torques [N m]) and ``effort_commands`` (``std_msgs/Float64MultiArray``, one
    torque per actuator in order; it has no stamp, so it cannot answer a lockstep sample: held
    in ``realtime`` timing only, counted as ignored in lockstep). A bad message (an unknown or
    repeated joint, a non-finite torque, arrays of different lengths, a malformed stamp) is
    rejected whole, never applied.

A binding calls back into the node's loop with what it read (``apply_torques``,
``hold_torques``, ``reject``); the loop (lockstep, real time, watchdog, diagnostics) is the
node's and exists once.
"""
from typing import Sequence

from sea_adrc_ros.core.params import SEA_FIELDS, SeaParameters
from sea_adrc_ros.core.plant import SeaPlant
from sea_adrc_ros.core.profiles import profile_from_spec
from sea_adrc_ros.core.settings import ACTUATORS_SETTING, check_actuator_names, PLANT_SETTINGS
from sea_adrc_ros.nodes.parameters import declare_actuator_settings, declare_settings, parse_spec
from sea_adrc_ros.ros import contract as topics
from sea_adrc_ros.ros.msgs import (efforts_from_array, joint_state, MessageRejected, set_stamp,
                                   torque_from_command, torques_from_commands)
from sea_adrc_ros.ros.qos import COMMAND_QOS, SENSOR_QOS
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

__all__ = ['TRUTH_NAMES', 'ACTUATOR_PLANT_SETTINGS', 'declare_actuators', 'build_plant',
           'plant_configuration', 'measure_plants', 'truth_values', 'SingleTopics',
           'ArrayTopics', 'bind_topics']

#: Names (in order) of the values in ``plant/true_state`` (per actuator in the K form).
TRUTH_NAMES = ('theta_m', 'theta_l', 'omega_m', 'omega_l', 'tau_spring', 'tau_load',
               'tau_motor_disturbance', 'f1', 'f2', 'tau_m')

#: The plant settings each actuator may set as ``<actuator>.<setting>`` (the K form); the
#: other plant settings (timing, rate, duration, timeouts, ...) belong to the node.
ACTUATOR_PLANT_SETTINGS = tuple(
    s for s in PLANT_SETTINGS
    if s.name.startswith('sea.') or s.name in (
        'motor_joint', 'load_joint', 'load_torque', 'motor_torque', 'coulomb_friction',
        'command_delay', 'noise_std_deg', 'seed', 'initial_state'))

_SETTING_NAMES = tuple(s.name for s in ACTUATOR_PLANT_SETTINGS)
_OWN_TRUTH = TRUTH_NAMES[:-1]          # from SeaPlant.truth(); the last, tau_m, is the node's


def declare_actuators(node) -> list:
    """
    Declare ``actuators`` (:data:`~sea_adrc_ros.core.settings.ACTUATORS_SETTING`) on ``node``.

    Returns its value (a list of names; empty: the single-actuator form), checked.

    Raises
    ------
    SettingError
        Not a list of strings, an empty or repeated name, or a name that cannot prefix a ROS
        parameter (letters, digits and ``_``, starting with a letter).

    """
    return list(check_actuator_names(
        declare_settings(node, (ACTUATORS_SETTING,))[ACTUATORS_SETTING.name]))


def build_plant(values: dict, dt: float) -> SeaPlant:
    """
    Build the simulated SEA from its settings.

    Parameters
    ----------
    values : dict
        ``{setting name: value}`` for :data:`ACTUATOR_PLANT_SETTINGS` (``sea.*`` model,
        profiles as parameter values, ``seed`` -1 for a nondeterministic one).
    dt : float > 0
        Step [s].

    Raises
    ------
    ValueError
        A value the plant refuses (the message names the setting).

    """
    params = SeaParameters.from_mapping({f: values['sea.' + f] for f in SEA_FIELDS})
    profiles = {}
    for name in ('load_torque', 'motor_torque'):
        try:
            profiles[name] = profile_from_spec(parse_spec(values[name]))
        except ValueError as exc:
            raise ValueError(f'{name}: {exc}') from None
    return SeaPlant(
        params, dt, load_torque=profiles['load_torque'], motor_torque=profiles['motor_torque'],
        noise_std_deg=tuple(values['noise_std_deg']),
        seed=None if values['seed'] < 0 else int(values['seed']),
        x0=list(values['initial_state']), t0=0.0,
        coulomb_friction=float(values['coulomb_friction']),
        command_delay=float(values['command_delay']))


def plant_configuration(values: dict, plant: SeaPlant) -> dict:
    """Return what one simulated SEA is: its settings, true parameters and torque events."""
    config = {name: values[name] for name in ('motor_joint', 'load_joint', 'seed',
                                              'coulomb_friction', 'command_delay')}
    config.update({'sea.' + f: getattr(plant.params, f) for f in SEA_FIELDS})
    config['load_torque'] = parse_spec(values['load_torque'])
    config['motor_torque'] = parse_spec(values['motor_torque'])
    config['noise_std_deg'] = list(values['noise_std_deg'])
    config['initial_state'] = list(values['initial_state'])
    config['events'] = sorted(set(plant.load_torque.breakpoints())
                              | set(plant.motor_torque.breakpoints()))
    return config


def measure_plants(plants) -> tuple:
    """
    Sample the plants now: ``(positions, velocities)``, 2K values each, in plant order.

    ``positions`` holds ``theta_m, theta_l`` [rad] of each plant (its noise drawn here),
    ``velocities`` its ``omega_m, omega_l`` [rad/s] (true).
    """
    positions, velocities = [], []
    for plant in plants:
        positions.extend(plant.measure())
        x = plant.x
        velocities.extend((float(x[2]), float(x[3])))
    return positions, velocities


def truth_values(truths, taus) -> list:
    """Return ``plant/true_state``'s values: each plant's ``truth()``, then its torque [N m]."""
    values = []
    for own, tau in zip(truths, taus):
        values += map(own.__getitem__, _OWN_TRUTH)
        values.append(tau)
    return values


def _naming_actuator(actuator: str, exc: ValueError) -> ValueError:
    """Return ``exc`` as a ValueError naming the actuator (``a.seed ...`` or ``a: ...``)."""
    text = str(exc)
    named = any(text.startswith(name + ' ') or text.startswith(name + ':')
                for name in _SETTING_NAMES)
    return ValueError(f'{actuator}.{text}' if named else f'{actuator}: {text}')


class SingleTopics:
    """
    K = 1 on the single-actuator topics (see the module docstring).

    Attributes
    ----------
    actuators : tuple
        ``()``: the single form names no actuator.
    plants, values : list
        The one simulated SEA and its settings (:data:`ACTUATOR_PLANT_SETTINGS`).
    motor_joints, load_joints : tuple of str
        Its joint names.
    single_publisher_topics : tuple of str
        Topics on which a second publisher is a WARN (a second plant, controller or replay).
    truth_names : list of str
        The names of ``plant/true_state``.

    """

    single_publisher_topics = (topics.CLOCK, topics.TORQUE_COMMAND)
    actuators = ()

    def __init__(self, node, dt: float):
        gp = node.get_parameter
        self.node = node
        values = {s.name: gp(s.name).value for s in ACTUATOR_PLANT_SETTINGS}
        self.values = [values]
        self.plants = [build_plant(values, dt)]
        self.motor_joints = (values['motor_joint'],)
        self.load_joints = (values['load_joint'],)
        self.truth_names = list(TRUTH_NAMES)
        self._pub_motor = node.create_publisher(JointState, topics.MOTOR_STATE, SENSOR_QOS)
        self._pub_load = node.create_publisher(JointState, topics.LOAD_STATE, SENSOR_QOS)
        node.create_subscription(JointState, topics.TORQUE_COMMAND, self._on_command,
                                 COMMAND_QOS)
        # messages are reused: building rosidl messages costs more than publishing them
        self._msg_motor = joint_state(0, self.motor_joints[0], 0.0, 0.0)
        self._msg_load = joint_state(0, self.load_joints[0], 0.0, 0.0)

    def publish(self, stamp_ns: int, positions: list, velocities: list):
        """Publish ``(theta_m, theta_l)`` [rad] and ``(omega_m, omega_l)`` [rad/s]."""
        for i, (pub, msg) in enumerate(((self._pub_motor, self._msg_motor),
                                        (self._pub_load, self._msg_load))):
            set_stamp(msg.header.stamp, stamp_ns)
            msg.position = [positions[i]]
            msg.velocity = [velocities[i]]
            pub.publish(msg)

    def _on_command(self, msg: JointState):
        try:
            stamp_ns, tau = torque_from_command(msg, self.motor_joints[0])
        except MessageRejected as exc:
            self.node.reject('torque command', exc)
            return
        self.node.apply_torques(stamp_ns, {0: tau})

    def controller_connected(self) -> bool:
        """Whether both joint states have a subscriber and the command a publisher."""
        node = self.node
        return (self._pub_motor.get_subscription_count() > 0
                and self._pub_load.get_subscription_count() > 0
                and node.count_publishers(node.resolve_topic_name(topics.TORQUE_COMMAND)) > 0)

    def connection_needs(self) -> str:
        """Say what :meth:`controller_connected` waits for (the start-up timeout's text)."""
        return (f'need subscribers on {self._pub_motor.topic_name} and '
                f'{self._pub_load.topic_name} and a publisher on {topics.TORQUE_COMMAND}')

    def missing_answer(self) -> str:
        """Name the command the lockstep loop waits for (the timeout's text)."""
        return topics.TORQUE_COMMAND

    def summary(self) -> str:
        """Describe the simulated SEA in the start-up log line."""
        values = self.values[0]
        return (f'joints {self.motor_joints[0]!r}/{self.load_joints[0]!r}, load torque '
                f'{values["load_torque"] or "none"}, noise '
                f'{list(values["noise_std_deg"])} deg')

    def configuration(self) -> dict:
        """Return the simulated SEA's part of ``plant/configuration``."""
        return plant_configuration(self.values[0], self.plants[0])

    def status_suffix(self, i: int) -> str:
        """Return the end of the diagnostics name (none: one status)."""
        return ''

    def status_values(self, i: int) -> dict:
        """Return the key/values of the SEA's own status."""
        return {'tau_m_nm': repr(self.node.taus[0])}

    def describe(self) -> dict:
        """Return the counters this form adds to the loop's (none)."""
        return {}


class ArrayTopics:
    """
    K SEAs behind one ``joint_states`` (see the module docstring).

    Attributes as :class:`SingleTopics`, with ``actuators`` the K names.
    """

    # more than one torque_commands publisher is allowed: each may hold some actuators
    single_publisher_topics = (topics.CLOCK,)

    def __init__(self, node, dt: float, actuators: Sequence[str]):
        self.node = node
        self.actuators = tuple(actuators)
        gp = node.get_parameter
        node_values = {name: gp(name).value for name in _SETTING_NAMES}
        self.values, self.plants = [], []
        for actuator in self.actuators:
            values = dict(node_values, motor_joint=f'{actuator}_motor',
                          load_joint=f'{actuator}_load')
            values.update(declare_actuator_settings(node, actuator, ACTUATOR_PLANT_SETTINGS))
            try:
                self.plants.append(build_plant(values, dt))
            except ValueError as exc:
                raise _naming_actuator(actuator, exc) from None
            self.values.append(values)
        self.motor_joints = tuple(v['motor_joint'] for v in self.values)
        self.load_joints = tuple(v['load_joint'] for v in self.values)
        joints = [j for pair in zip(self.motor_joints, self.load_joints) for j in pair]
        repeated = sorted({j for j in joints if joints.count(j) > 1})
        if repeated:
            raise ValueError(f'joint names must differ across actuators: {repeated} given '
                             'more than once (motor_joint/load_joint)')
        self._motor_index = {joint: i for i, joint in enumerate(self.motor_joints)}
        self.truth_names = [f'{a}.{n}' for a in self.actuators for n in TRUTH_NAMES]
        self._pub_joints = node.create_publisher(JointState, topics.JOINT_STATES, SENSOR_QOS)
        node.create_subscription(JointState, topics.TORQUE_COMMANDS, self._on_torque_commands,
                                 COMMAND_QOS)
        node.create_subscription(Float64MultiArray, topics.EFFORT_COMMANDS,
                                 self._on_effort_commands, COMMAND_QOS)
        # messages are reused: building rosidl messages costs more than publishing them
        self._msg_joints = JointState()
        self._msg_joints.name = joints

    def publish(self, stamp_ns: int, positions: list, velocities: list):
        """Publish the 2K positions [rad] and velocities [rad/s] as one ``joint_states``."""
        msg = self._msg_joints
        set_stamp(msg.header.stamp, stamp_ns)
        msg.position = positions
        msg.velocity = velocities
        self._pub_joints.publish(msg)

    def _on_torque_commands(self, msg: JointState):
        try:
            stamp_ns, torques = torques_from_commands(msg, self._motor_index)
        except MessageRejected as exc:
            self.node.reject(topics.TORQUE_COMMANDS, exc)
            return
        self.node.apply_torques(stamp_ns, torques)

    def _on_effort_commands(self, msg: Float64MultiArray):
        node = self.node
        try:
            torques = efforts_from_array(msg, len(self.actuators))
        except MessageRejected as exc:
            node.reject(topics.EFFORT_COMMANDS, exc)
            return
        if not node.hold_torques(torques) and node.ignored_commands == 1:
            # the K controller publishes both: normal, so said once (INFO), not warned
            node.get_logger().info(f'{topics.EFFORT_COMMANDS} carries no stamp: ignored in '
                                   f'lockstep timing ({topics.TORQUE_COMMANDS} answers each '
                                   'sample)')

    def controller_connected(self) -> bool:
        """Whether ``joint_states`` has a subscriber and ``torque_commands`` a publisher."""
        node = self.node
        return (self._pub_joints.get_subscription_count() > 0
                and node.count_publishers(node.resolve_topic_name(topics.TORQUE_COMMANDS)) > 0)

    def connection_needs(self) -> str:
        """Say what :meth:`controller_connected` waits for (the start-up timeout's text)."""
        return (f'need a subscriber on {self._pub_joints.topic_name} and a publisher on '
                f'{topics.TORQUE_COMMANDS}')

    def missing_answer(self) -> str:
        """Name the commands the lockstep loop waits for (the timeout's text)."""
        return f'{topics.TORQUE_COMMANDS} for {", ".join(self.node.waiting_for())}'

    def summary(self) -> str:
        """Describe the simulated SEAs in the start-up log line."""
        return (f'{len(self.actuators)} actuators {list(self.actuators)} on '
                f'{topics.JOINT_STATES} ({2 * len(self.actuators)} joints)')

    def configuration(self) -> dict:
        """Return ``actuators``, then ``<actuator>.<key>`` per actuator."""
        values = {'actuators': list(self.actuators)}
        for actuator, own, plant in zip(self.actuators, self.values, self.plants):
            values.update({f'{actuator}.{key}': value
                           for key, value in plant_configuration(own, plant).items()})
        return values

    def status_suffix(self, i: int) -> str:
        """Return the end of actuator ``i``'s diagnostics name."""
        return f' {self.actuators[i]}'

    def status_values(self, i: int) -> dict:
        """Return the key/values of actuator ``i``'s own status."""
        node = self.node
        return {'actuator': self.actuators[i], 'tau_m_nm': repr(node.taus[i]),
                'actuator_commands': str(node.actuator_commands[i]),
                'answered_current_sample': str(node.pending[i] is not None)}

    def describe(self) -> dict:
        """Return the actuators the current sample waits for."""
        return {'waiting_for': ','.join(self.node.waiting_for())}


def bind_topics(node, dt: float, actuators: Sequence[str]):
    """
    Build the plants of ``node`` and bind them to their topics.

    Parameters
    ----------
    node : rclpy.node.Node
        The plant node, its parameters declared.
    dt : float > 0
        Step [s].
    actuators : list of str
        Empty: :class:`SingleTopics`; else :class:`ArrayTopics` for these actuators.

    Raises
    ------
    ValueError
        A setting the plant refuses (the message names it, and the actuator in the K form).

    """
    return ArrayTopics(node, dt, actuators) if actuators else SingleTopics(node, dt)
