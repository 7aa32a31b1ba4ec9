"""
The K-actuator topic binding of the controller node: ros2_control-style array topics.

``controller_node`` with a non-empty ``actuators`` parameter (``[hip, knee, ankle]``) binds
(docs/ros.md, "Many actuators"):

* in: ``joint_states`` (sensor_msgs/JointState with the motor and load joints of any
  actuators; a message may hold all 2K joints), ``setpoints`` (std_msgs/Float64MultiArray in
  ``actuators`` order, latched);
* out: ``torque_commands`` (sensor_msgs/JointState: name = motor joint, effort = torque, stamp
  = the answered sample's), ``effort_commands`` (std_msgs/Float64MultiArray in ``actuators``
  order, for a ros2_control forward_command_controller), ``controller/estimates`` (named
  values ``<actuator>.<name>``), one ``/diagnostics`` status per actuator.

Every controller setting can be given per actuator as ``<actuator>.<setting>``
(``hip.controller``, ``hip.model.I_L``, ``hip.torque_limit``); an actuator without its own
value takes the node-level one (:class:`~sea_adrc_ros.nodes.parameters.CandidateSettings`).
Joints default to ``<actuator>_motor`` / ``<actuator>_load``.
"""
import math
import time

from sea_adrc_ros.core.settings import (ACTUATOR_NODE_SETTINGS, check_actuator_names,
                                        MULTI_ACTUATOR_SETTINGS, NODE_SETTINGS, REALTIME_SETTINGS,
                                        setting, VARIANTS)
from sea_adrc_ros.nodes.controller_topics import (ACTUATOR_CONTROLLER_SETTINGS, ActuatorState,
                                                  COMMON_KEYS, EXTRA_ESTIMATES, RATE_KEYS,
                                                  TAIL_KEYS)
from sea_adrc_ros.nodes.parameters import declare_actuator_settings
from sea_adrc_ros.ros import contract as topics
from sea_adrc_ros.ros.msgs import (checked_stamp_ns, forward_command, joints_of, MessageRejected,
                                   named_values, REJECT_REASONS, set_stamp, setpoints_values,
                                   torque_commands)
from sea_adrc_ros.ros.qos import COMMAND_QOS, SENSOR_QOS, SETPOINT_QOS
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

__all__ = ['ArrayTopics']


class ArrayTopics:
    """
    The K-actuator contract: array topics, ``<actuator>.<setting>``, a status per actuator.

    Parameters
    ----------
    node : ControllerNode
        The node it binds (its publishers and subscriptions are the node's).
    names : sequence of str
        The ``actuators`` parameter (checked here).

    """

    NODE_LEVEL = tuple(s for s in NODE_SETTINGS if s.name not in ACTUATOR_NODE_SETTINGS) + \
        REALTIME_SETTINGS + MULTI_ACTUATOR_SETTINGS[1:]
    CONFIGURATION_SETTINGS = frozenset()
    #: Topics whose publishers are counted: more than one is a WARN.
    WATCHED_TOPICS = {'joint_states': topics.JOINT_STATES, 'setpoints': topics.SETPOINTS,
                      'clock': topics.CLOCK}
    STATUS_KEYS = ('actuator',) + COMMON_KEYS + ('stop_all_on_fault',) + RATE_KEYS + TAIL_KEYS
    TORQUE_SCOPE = ' on every actuator'
    FAULT_LEVEL = 'warn'
    TEXTS = {
        'old': 'rejected {name} {role} sample: stamp {stamp_ns} ns is not newer than the last '
               'answered {last}',
        'reset': '{name}: time reset (stamp {stamp_s:.9f} s far behind the last answered one): '
                 'observer re-initialised, soft engage',
        'fault': '{name}: controller output not finite ({tau}); zero torque, controller reset',
        'fresh': '{name}: fresh measurements again',
        'stale': '{name}: no fresh measurement pair for {timeout} s: zero torque',
    }

    def __init__(self, node, names):
        self.node = node
        self.names = check_actuator_names(names)
        self.rejected = {'joint_states': dict.fromkeys(REJECT_REASONS, 0),
                         'setpoints': {'size_mismatch': 0, 'non_finite': 0}}
        # the joint layout of the last joint_states (its names) and, if it holds both joints
        # of each actuator it names, (actuator, motor index, load index) per actuator
        self._layout_names = None
        self._layout = None

    @staticmethod
    def throttle_key(role: str) -> str:
        """Return the throttle of a rejection warning of input ``role``."""
        return 'joint_states'

    def declare_actuators(self, node_mode, safety):
        """Declare each actuator's own settings; return the actuators and their own values."""
        node = self.node
        self.stop_all_on_fault = bool(node.get_parameter('stop_all_on_fault').value)
        joint_settings = [setting(n) for n in ACTUATOR_NODE_SETTINGS]
        actuators, owns = [], []
        for k, name in enumerate(self.names):
            own_mode = declare_actuator_settings(node, name, [setting('mode')])
            mode = own_mode.get('mode', node_mode)
            if mode not in VARIANTS:
                raise ValueError(f'{name}.mode must be one of {sorted(VARIANTS)}, got {mode!r}')
            owns.append(declare_actuator_settings(node, name, ACTUATOR_CONTROLLER_SETTINGS,
                                                  mode))
            joints = declare_actuator_settings(node, name, joint_settings, mode)
            actuators.append(ActuatorState(k, name, mode,
                                           joints.get('motor_joint', f'{name}_motor'),
                                           joints.get('load_joint', f'{name}_load'), safety()))
        joints = [j for a in actuators for j in (a.motor_joint, a.load_joint)]
        twice = sorted({j for j in joints if joints.count(j) > 1})
        if twice:
            raise ValueError(f'joints {twice} belong to more than one actuator')
        self._by_joint = {}
        for a in actuators:
            self._by_joint[a.motor_joint] = (a, 'motor')
            self._by_joint[a.load_joint] = (a, 'load')
        return actuators, owns

    def create_publishers(self):
        node = self.node
        self.actuators = node.actuators
        self._pub_cmd = node.create_publisher(JointState, topics.TORQUE_COMMANDS, COMMAND_QOS)
        self._cmd_all = torque_commands(0, [a.motor_joint for a in self.actuators],
                                        [0.0] * len(self.actuators))
        self._effort_msg = forward_command([0.0] * len(self.actuators), 'actuators')
        self._pub_effort = node.create_publisher(Float64MultiArray, topics.EFFORT_COMMANDS,
                                                 COMMAND_QOS)

    def create_subscriptions(self):
        node = self.node
        node.create_subscription(Float64MultiArray, topics.SETPOINTS, self._on_setpoints,
                                 SETPOINT_QOS)
        node.create_subscription(JointState, topics.JOINT_STATES, self._on_joint_states,
                                 SENSOR_QOS)

    # -- inputs --------------------------------------------------------------------------------
    def _on_setpoints(self, msg: Float64MultiArray):
        try:
            values = setpoints_values(msg, len(self.actuators))
        except MessageRejected as exc:
            self.rejected['setpoints'][exc.category] += 1
            self.node.warn_throttled('setpoints',
                                     f'rejected setpoints ({exc.category}): {exc.reason}')
            return
        for a, value in zip(self.actuators, values):
            a.setpoint = value
        self.node.has_setpoint = True

    def _on_joint_states(self, msg: JointState):
        names = msg.name
        if names != self._layout_names:
            self._layout_names, self._layout = list(names), self._pair_layout(names)
        # the usual message (the layout of the last one, both joints of each actuator, all
        # finite) is taken pair by pair: one classification per actuator instead of one per
        # joint; anything else goes joint by joint, with its rejections
        if self._layout is None or not self._take_pairs(msg):
            self._take_joints(msg)

    def _pair_layout(self, names):
        """
        Return ``[(actuator, motor index, load index)]`` for the joints ``names``, or None.

        None unless the names are unique and hold both joints of every actuator they name
        (at least one); the actuators in the order their first joint comes in ``names``, as
        :meth:`_take_joints` takes them.
        """
        index = {name: i for i, name in enumerate(names)}
        if len(index) != len(names):
            return None
        layout = []
        for a in self.actuators:
            i_motor, i_load = index.get(a.motor_joint), index.get(a.load_joint)
            if i_motor is None and i_load is None:
                continue
            if i_motor is None or i_load is None:
                return None
            layout.append((a, i_motor, i_load))
        layout.sort(key=lambda entry: min(entry[1], entry[2]))
        return layout or None

    def _take_pairs(self, msg: JointState) -> bool:
        """
        Take a message of the known layout pair by pair; False (nothing taken) if unusual.

        The same decisions as :meth:`_take_joints` for this message: one stamp for all its
        joints, so an actuator's second joint is classified as its first was (``new`` after
        ``new`` or ``reset``, ``old`` after ``old``).
        """
        positions, velocities = msg.position, msg.velocity
        size = len(self._layout_names)
        if len(positions) != size or len(velocities) not in (0, size) \
                or not math.isfinite(sum(positions)) \
                or (velocities and not math.isfinite(sum(velocities))):
            return False
        try:
            stamp_ns = checked_stamp_ns(msg.header.stamp)
        except MessageRejected:
            return False
        node = self.node
        now = time.monotonic()
        taken = []
        for a, i_motor, i_load in self._layout:
            verdict = a.safety.classify(stamp_ns)
            if verdict == 'old':
                node.reject_old(a, 'motor', stamp_ns)
                node.reject_old(a, 'load', stamp_ns)
                continue
            if verdict == 'reset':
                node.time_reset(a, 'motor', stamp_ns)
            a.store('motor', stamp_ns, positions[i_motor],
                    velocities[i_motor] if velocities else None, now)
            a.store('load', stamp_ns, positions[i_load],
                    velocities[i_load] if velocities else None, now)
            taken.append(a)
        if node.trigger == 'measurement':
            node.step_paired(taken)
        return True

    def _take_joints(self, msg: JointState):
        """Take a ``joint_states`` message joint by joint (any layout; rejections per joint)."""
        node = self.node
        try:
            stamp_ns, joints = joints_of(msg)
        except MessageRejected as exc:
            self.rejected['joint_states'][exc.category] += 1
            node.warn_throttled('joint_states',
                                f'rejected joint_states ({exc.category}): {exc.reason}')
            return
        now = time.monotonic()
        touched = []
        for joint, (position, velocity) in joints.items():
            entry = self._by_joint.get(joint)
            if entry is None:
                continue                  # another controller's joint: not ours
            actuator, role = entry
            if not math.isfinite(position):
                actuator.rejected[role]['non_finite'] += 1
                node.warn_throttled('joint_states', f'rejected {joint} ({actuator.name} {role}): '
                                    f'position {position!r}')
                continue
            if node.accept_sample(actuator, role, stamp_ns, position, velocity, now) \
                    and actuator not in touched:
                touched.append(actuator)
        if not touched and not any(j in self._by_joint for j in joints):
            self.rejected['joint_states']['unknown_joint'] += 1
            node.warn_throttled('joint_states',
                                f'joint_states holds none of our joints: {list(joints)}')
        if node.trigger == 'measurement':
            node.step_paired(touched)

    # -- outputs -------------------------------------------------------------------------------
    def own_rejections(self) -> int:
        """Return the rejections of whole messages (not of one actuator's joints)."""
        return sum(sum(c.values()) for c in self.rejected.values())

    def publish(self, stamp_ns, entries):
        """Publish one ``torque_commands`` for ``entries`` ((actuator, torque)), one stamp."""
        efforts = [tau for _, tau in entries]
        if len(entries) == len(self.actuators):
            # every actuator, in order (one joint_states per period): one message reused,
            # as building a rosidl message costs more than publishing it
            msg = self._cmd_all
            set_stamp(msg.header.stamp, stamp_ns)
            msg.effort = efforts
        else:
            msg = torque_commands(stamp_ns, [a.motor_joint for a, _ in entries], efforts)
        self._pub_cmd.publish(msg)

    def published(self):
        """Publish ``effort_commands``: every actuator's last torque, in actuator order."""
        msg = self._effort_msg
        msg.data = [a.sent_torque for a in self.actuators]
        self._pub_effort.publish(msg)

    def estimates_message(self, stamp_ns, rows):
        """Return the ``controller/estimates`` message of ``rows`` ((actuator, c, values))."""
        names, data = [], []
        for a, c, values in rows:
            names += [f'{a.name}.{n}' for n in c.estimate_names + EXTRA_ESTIMATES]
            data += values
        return named_values(stamp_ns, names=names, data=data)

    def configuration(self) -> dict:
        """Return each actuator's controller settings and joints, and the node's own."""
        node = self.node
        values = {'actuators': list(self.names), 'node': node.get_fully_qualified_name()}
        values.update({s.name: node.get_parameter(s.name).value for s in self.NODE_LEVEL})
        for a in self.actuators:
            entry = node.actuator_config(a.index).as_settings()
            entry.update(motor_joint=a.motor_joint, load_joint=a.load_joint)
            values[a.name] = entry
        return values

    # -- texts ---------------------------------------------------------------------------------
    def status_name(self, a) -> str:
        return f'{self.node.get_fully_qualified_name()}: {a.name} SEA {a.mode} controller'

    @staticmethod
    def status_tail(a) -> dict:
        return {}

    @staticmethod
    def reported_torque(a, controller) -> float:
        """Return the torque the diagnostics report (the last one commanded)."""
        return a.sent_torque

    def describe(self) -> str:
        node = self.node
        described = ', '.join(f'{a.name} ({a.mode}, {a.motor_joint}/{a.load_joint})'
                              for a in self.actuators)
        return (f'{len(self.actuators)} actuators at {node.rate:g} Hz, trigger '
                f'{node.trigger}: {described}; stop_all_on_fault '
                f'{str(self.stop_all_on_fault).lower()}')

    def configured_text(self, controllers) -> str:
        return 'configured: ' + ', '.join(f'{a.name} {c.config.variant!r}'
                                          for a, c in zip(self.actuators, controllers))

    @staticmethod
    def reconfigured_text(a, old, new, params) -> str:
        return f'{a.name}: controller reconfigured: {old.variant} -> {new.config.variant}'

    @staticmethod
    def activation_text() -> str:
        return 'active: soft engage of each actuator at its next pair'
