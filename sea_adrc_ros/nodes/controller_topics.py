"""
The controller node's topic bindings: what differs between one actuator and K (docs/ros.md).

:class:`~sea_adrc_ros.nodes.controller_node.ControllerNode` handles K >= 1 actuators
(:class:`ActuatorState` each) on one controller bank; a binding subscribes to its inputs and
decodes them into per-actuator samples and setpoints (handed to the node's ``accept_sample`` and
``step_paired``), and encodes and publishes the torques, the estimates, the configuration
and the diagnostics extras:

* :class:`SingleTopics` (``actuators`` empty, K = 1): ``motor/joint_state``,
  ``load/joint_state``, ``setpoint`` (std_msgs/Float64) in; ``motor/torque_command`` and the
  optional ``forward_command`` out; parameters at top level (``motor_joint``, ...);
* :class:`ArrayTopics` (``actuators: [hip, knee, ...]``): ``joint_states`` (any layout),
  ``setpoints`` (std_msgs/Float64MultiArray) in; ``torque_commands``, ``effort_commands``
  out; ``<actuator>.<setting>`` parameters, one diagnostics status per actuator, in
  :mod:`sea_adrc_ros.nodes.controller_arrays`.
"""
import time

from sea_adrc_ros.core.health import Counters, HealthWindow
from sea_adrc_ros.core.safety import Sample
from sea_adrc_ros.core.settings import CONTROLLER_SETTINGS, NODE_SETTINGS, REALTIME_SETTINGS
from sea_adrc_ros.ros import contract as topics
from sea_adrc_ros.ros.msgs import (forward_command, MessageRejected, named_values, pick_joint,
                                   REJECT_REASONS, set_stamp, setpoint_value, stamp_to_ns,
                                   torque_command)
from sea_adrc_ros.ros.qos import COMMAND_QOS, SENSOR_QOS, SETPOINT_QOS
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, Float64MultiArray

__all__ = ['ActuatorState', 'SingleTopics', 'EXTRA_ESTIMATES', 'JOINT_REJECTIONS',
           'ACTUATOR_CONTROLLER_SETTINGS']

#: Values appended to an actuator's estimates after its controller's own estimates.
EXTRA_ESTIMATES = ('setpoint', 'tau_m', 'tau_unsaturated', 'tau_load_hat')
#: The rejection counters that can happen, per joint input (diagnostics list only these).
JOINT_REJECTIONS = REJECT_REASONS + ('old_stamp',)
#: Every controller setting an actuator has (node level, and ``<actuator>.<name>`` in K form).
ACTUATOR_CONTROLLER_SETTINGS = tuple(s for s in CONTROLLER_SETTINGS
                                     if s.name not in ('mode', 'rate'))
#: The diagnostics keys every status has, in their order (a binding picks and orders them).
COMMON_KEYS = ('mode', 'controller', 'lifecycle_state', 'trigger', 'emergency_stop')
RATE_KEYS = ('time_resets', 'command_rate_hz', 'motor_rate_hz', 'load_rate_hz')
TAIL_KEYS = ('steps', 'stale', 'stale_zero_commands', 'saturated_fraction', 'output_faults',
             'last_torque_nm', 'setpoint', 'torque_limit_nm')


class ActuatorState:
    """
    One actuator of the controller node: its joints, safety monitor, setpoint and counters.

    Its controller lives in the node's :class:`~sea_adrc_ros.core.bank.ControllerBank`
    (index ``index``). ``inputs`` are the topics counted per actuator ('motor', 'load', and
    'setpoint' when the actuator has its own setpoint topic).
    """

    def __init__(self, index, name, mode, motor_joint, load_joint, safety,
                 inputs=('motor', 'load')):
        self.index, self.name, self.mode = index, name, mode
        self.motor_joint, self.load_joint = motor_joint, load_joint
        self.safety = safety
        self.setpoint = 0.0
        self.engage_pending = False
        self.velocities = {'motor': None, 'load': None}
        self.rejected = {role: dict.fromkeys(JOINT_REJECTIONS, 0) for role in ('motor', 'load')}
        if 'setpoint' in inputs:
            self.rejected['setpoint'] = {'non_finite': 0}
        self.received = dict.fromkeys(inputs, 0)
        self.steps = 0
        self.saturated_steps = 0
        self.stale_commands = 0
        self.output_faults = 0
        self.sent_torque = 0.0          # the last torque commanded [N m]
        self.health = HealthWindow(time.monotonic(), self.counters())

    def counters(self) -> Counters:
        """Return the counters the health window rates."""
        return Counters(self.steps, self.saturated_steps,
                        sum(sum(c.values()) for c in self.rejected.values()),
                        dict(self.received))

    def store(self, role, stamp_ns, position, velocity, now):
        """Hold an accepted sample of ``role`` ('motor' or 'load') and count it."""
        self.received[role] += 1
        self.velocities[role] = velocity
        sample = Sample(stamp_ns, position, now)
        if role == 'motor':
            self.safety.motor = sample
        else:
            self.safety.load = sample


class SingleTopics:
    """
    The single-actuator contract (K = 1): its topics, parameters, texts and diagnostics.

    Parameters
    ----------
    node : ControllerNode
        The node it binds (its publishers and subscriptions are the node's).

    """

    #: Declared at node level besides the controller settings (none per actuator).
    NODE_LEVEL = NODE_SETTINGS + REALTIME_SETTINGS
    #: Node-level settings whose change republishes the configuration.
    CONFIGURATION_SETTINGS = frozenset(s.name for s in NODE_SETTINGS)
    #: Topics whose publishers are counted: more than one is a WARN and a diagnostics entry.
    WATCHED_TOPICS = {'motor': topics.MOTOR_STATE, 'load': topics.LOAD_STATE,
                      'setpoint': topics.SETPOINT, 'clock': topics.CLOCK}
    STATUS_KEYS = COMMON_KEYS + ('emergency_stop_events',) + RATE_KEYS + \
        ('setpoint_rate_hz',) + TAIL_KEYS
    TORQUE_SCOPE = ''
    FAULT_LEVEL = 'error'
    TEXTS = {
        'old': 'rejected {role} message (old_stamp): stamp {stamp_ns} ns is not newer than '
               'the last answered {last}',
        'reset': 'time reset on {role}: stamp {stamp_s:.9f} s is more than {threshold:g} s '
                 'behind the last answered one (driver restart or looping replay): observer '
                 're-initialised, soft engage',
        'fault': 'controller output not finite ({detail}); commanding zero torque and '
                 'resetting the controller',
        'fresh': 'fresh measurements again: control resumed',
        'stale': 'no fresh measurement pair for {timeout} s: commanding zero torque',
    }
    stop_all_on_fault = False

    def __init__(self, node):
        self.node = node
        self._est_msg = None   # reused named-value message of controller self._est_for
        self._est_for = None

    @staticmethod
    def throttle_key(role: str) -> str:
        """Return the throttle of a rejection warning of input ``role``."""
        return role

    def declare_actuators(self, mode, safety):
        """Return the one actuator (its joints are the node's ``motor_joint``/``load_joint``)."""
        gp = self.node.get_parameter
        actuator = ActuatorState(0, '', mode, gp('motor_joint').value, gp('load_joint').value,
                                 safety(), inputs=('motor', 'load', 'setpoint'))
        self.rejected = actuator.rejected    # the node's counters are the actuator's
        return [actuator], [{}]

    def create_publishers(self):
        node = self.node
        self.actuator = node.actuators[0]
        self._pub_cmd = node.create_publisher(JointState, topics.TORQUE_COMMAND, COMMAND_QOS)
        self._cmd_msg = torque_command(0, self.actuator.motor_joint, 0.0)
        self._pub_fwd = (node.create_publisher(Float64MultiArray, topics.FORWARD_COMMAND,
                                               COMMAND_QOS)
                         if node.get_parameter('forward_command').value else None)

    def create_subscriptions(self):
        node = self.node
        node.create_subscription(Float64, topics.SETPOINT, self._on_setpoint, SETPOINT_QOS)
        node.create_subscription(JointState, topics.MOTOR_STATE, self._on_motor, SENSOR_QOS)
        node.create_subscription(JointState, topics.LOAD_STATE, self._on_load, SENSOR_QOS)

    # -- inputs: decode, then the node validates and stores -----------------------------------
    def _reject(self, role, exc: MessageRejected):
        self.actuator.rejected[role][exc.category] += 1
        self.node.warn_throttled(role, f'rejected {role} message ({exc.category}): {exc.reason}')

    def _on_setpoint(self, msg: Float64):
        try:
            value = setpoint_value(msg)
        except MessageRejected as exc:
            self._reject('setpoint', exc)
            return
        self.actuator.setpoint = value
        self.node.has_setpoint = True
        self.actuator.received['setpoint'] += 1

    def _on_motor(self, msg: JointState):
        self._take('motor', msg, self.actuator.motor_joint)

    def _on_load(self, msg: JointState):
        self._take('load', msg, self.actuator.load_joint)

    def _take(self, role, msg, joint):
        try:
            position, velocity = pick_joint(msg, joint)
            stamp_ns = stamp_to_ns(msg.header.stamp)
        except MessageRejected as exc:
            self._reject(role, exc)
            return
        node = self.node
        if node.accept_sample(self.actuator, role, stamp_ns, position, velocity,
                              time.monotonic()) and node.trigger == 'measurement':
            node.step_paired([self.actuator])

    # -- outputs -------------------------------------------------------------------------------
    def own_rejections(self) -> int:
        """Return the rejections counted outside the actuators (none here)."""
        return 0

    def publish(self, stamp_ns, entries):
        """Publish the torque of ``entries`` (the one (actuator, torque)) at ``stamp_ns``."""
        (_, tau), = entries
        # one message reused (rosidl message construction costs more than publishing)
        msg = self._cmd_msg
        set_stamp(msg.header.stamp, stamp_ns)
        msg.effort = [tau]
        self._pub_cmd.publish(msg)
        if self._pub_fwd is not None:
            self._pub_fwd.publish(forward_command([tau], self.actuator.motor_joint))

    def published(self):
        """Publish what follows every command (nothing here: the forward command is inline)."""

    def estimates_message(self, stamp_ns, rows):
        """Return the ``controller/estimates`` message of ``rows`` ((actuator, c, values))."""
        (_, ctrl, values), = rows
        msg = self._est_msg
        if msg is None or self._est_for is not ctrl:   # names change with the controller
            msg = self._est_msg = named_values(
                stamp_ns, names=ctrl.estimate_names + EXTRA_ESTIMATES, data=values)
            self._est_for = ctrl
        else:
            set_stamp(msg.header.stamp, stamp_ns)
            msg.position = values
        return msg

    def configuration(self) -> dict:
        """Return the controller's settings and the node's own."""
        node = self.node
        values = node.actuator_config(0).as_settings()
        values.update({s.name: node.get_parameter(s.name).value for s in self.NODE_LEVEL})
        values['node'] = node.get_fully_qualified_name()
        return values

    # -- texts ---------------------------------------------------------------------------------
    def status_name(self, a) -> str:
        return f'{self.node.get_fully_qualified_name()}: SEA {a.mode} controller'

    def status_tail(self, a) -> dict:
        node = self.node
        return {f'publishers.{node.resolve_topic_name(topic)}': str(node.publisher_counts[key])
                for key, topic in self.WATCHED_TOPICS.items()}

    @staticmethod
    def reported_torque(a, controller) -> float:
        """Return the torque the diagnostics report (the controller's last one)."""
        return controller.last_torque if controller else 0.0

    def describe(self) -> str:
        gp = self.node.get_parameter
        a = self.node.actuators[0]
        return (f'{self.node.mode} controller at {self.node.rate:g} Hz, trigger '
                f'{self.node.trigger}, joints {a.motor_joint!r}/{a.load_joint!r}, torque limit '
                f'{gp("torque_limit").value:g} N m, rate limit {gp("torque_rate_limit").value:g} '
                f'N m/s, real time {self.node.realtime}')

    def configured_text(self, controllers) -> str:
        return f'configured: {self.node.mode} {controllers[0].config.variant!r}'

    def reconfigured_text(self, a, old, new, params) -> str:
        return (f'controller reconfigured: {old.variant} -> {new.config.variant} '
                f'({", ".join(p.name for p in params)})')

    def activation_text(self) -> str:
        return ('active: soft engage at the next measurement pair '
                f'(ramp {self.node.get_parameter("engage_ramp_time").value:g} s)')
