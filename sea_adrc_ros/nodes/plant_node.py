"""
Simulated SEA: publishes the motor and load joint states, applies the torque command.

The physics is :class:`sea_adrc_ros.core.plant.SeaPlant` (exact ZOH stepping); this node only
wires it to topics. It never imports python-control (start-up time).

Timing modes
------------
``lockstep`` (default)
    The plant owns time. For sample k it publishes ``/clock`` = t_k, then the measurements
    stamped t_k, waits for the ``motor/torque_command`` stamped t_k, then advances one exact
    step of ``1/rate`` s with that torque and publishes sample k+1. Commands with another stamp
    are ignored. If no answer arrives within ``republish_after`` [s, wall] the step-k samples
    are published once more (the same values: a lost best-effort message must not change the
    noise sequence); after ``lockstep_timeout`` it raises :class:`LockstepTimeout`.
``realtime``
    A steady-clock timer at ``rate``: each tick advances one step holding the latest command
    (zero-order hold), then publishes samples stamped with the node clock.

K actuators
-----------
With the parameter ``actuators`` non-empty the same node (name ``plant_node``, executable
``plant_node``) simulates K independent SEAs on the ros2_control-style topics:
:class:`sea_adrc_ros.nodes.multi_plant.MultiPlantNode`. :class:`PlantNode` re-classes itself
into it right after declaring the parameters; the loop (lockstep watchdog, timeouts,
re-publication, diagnostics timer) is this module's, shared.
"""
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.clock import Clock as RclpyClock, ClockType
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sea_adrc_ros.core.health import ERROR, OK, WARN
from sea_adrc_ros.core.params import SEA_FIELDS, SeaParameters
from sea_adrc_ros.core.plant import SeaPlant
from sea_adrc_ros.core.profiles import profile_from_spec
from sea_adrc_ros.core.settings import (ACTUATORS_SETTING, check_actuator_names,
                                        PLANT_SETTINGS, REALTIME_SETTINGS)
from sea_adrc_ros.nodes.parameters import declare_settings, parse_spec
from sea_adrc_ros.nodes.process import run_main, Throttle
from sea_adrc_ros.nodes.realtime import apply_realtime, GcControl
from sea_adrc_ros.ros import contract as topics
from sea_adrc_ros.ros.msgs import (configuration_message, joint_state, MessageRejected,
                                   named_values, sec_to_ns, set_stamp, torque_from_command)
from sea_adrc_ros.ros.qos import (ANALYSIS_QOS, CLOCK_QOS, COMMAND_QOS, CONFIGURATION_QOS,
                                  DIAGNOSTICS_QOS, SENSOR_QOS)
from sensor_msgs.msg import JointState
from std_msgs.msg import String

__all__ = ['PlantNode', 'LockstepTimeout', 'TRUTH_NAMES', 'ACTUATOR_PLANT_SETTINGS',
           'declare_actuators', 'build_plant', 'plant_configuration', 'main']

#: Names (in order) of the values in ``plant/true_state``.
TRUTH_NAMES = ('theta_m', 'theta_l', 'omega_m', 'omega_l', 'tau_spring', 'tau_load',
               'tau_motor_disturbance', 'f1', 'f2', 'tau_m')


#: The plant settings each actuator may set as ``<actuator>.<setting>`` (the K form); the
#: other plant settings (timing, rate, duration, timeouts, ...) belong to the node.
ACTUATOR_PLANT_SETTINGS = tuple(
    s for s in PLANT_SETTINGS
    if s.name.startswith('sea.') or s.name in (
        'motor_joint', 'load_joint', 'load_torque', 'motor_torque', 'coulomb_friction',
        'command_delay', 'noise_std_deg', 'seed', 'initial_state'))


class LockstepTimeout(RuntimeError):
    """The lockstep plant got no command answering its sample in time."""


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


class PlantNode(Node):
    """Simulated series elastic actuator node (see the module docstring for timing)."""

    #: Topics on which a second publisher is a WARN (a second plant, controller or replay).
    single_publisher_topics = (topics.CLOCK, topics.TORQUE_COMMAND)

    def __init__(self, **kwargs):
        super().__init__('plant_node', **kwargs)
        try:
            self._configure()
        except Exception:
            Node.destroy_node(self)     # refused settings leave no publisher on the graph
            raise

    def _configure(self):
        """Declare the parameters, build the plant(s) and the loop (the K form if asked)."""
        actuators = declare_actuators(self)
        self._declare()
        if actuators:
            from sea_adrc_ros.nodes.multi_plant import MultiPlantNode
            self.__class__ = MultiPlantNode      # the K form: same node, same name
        gp = self.get_parameter
        self.timing = gp('timing').value
        if self.timing not in ('lockstep', 'realtime'):
            raise ValueError(f"timing must be 'lockstep' or 'realtime', got {self.timing!r}")
        self.rate = float(gp('rate').value)
        self.dt = 1.0 / self.rate
        duration = float(gp('duration').value)
        self.n_steps = int(round(duration * self.rate)) if duration > 0 else None
        self.timeout = float(gp('lockstep_timeout').value)
        self.republish_after = float(gp('republish_after').value)
        self.startup_timeout = float(gp('startup_timeout').value)
        self.publish_truth = bool(gp('publish_truth').value)
        # the three lockstep timeouts are the plant's only parameters that change at runtime
        # (their descriptor ranges validate them; everything else is read-only)
        self.add_post_set_parameters_callback(self._on_parameters_set)

        self._build(actuators)
        self._pub_truth = self.create_publisher(JointState, topics.TRUE_STATE, ANALYSIS_QOS)
        # what is simulated, latched: a bag of this run says which plant and torques ran
        self._pub_config = self.create_publisher(String, topics.PLANT_CONFIGURATION,
                                                 CONFIGURATION_QOS)
        self._pub_config.publish(configuration_message(self.configuration()))
        self._pub_clock = (self.create_publisher(Clock, topics.CLOCK, CLOCK_QOS)
                           if self.timing == 'lockstep' and gp('publish_clock').value else None)
        self._clock_msg = Clock()

        # state of the loop
        self.k = 0                    # index of the sample published last
        self.tau = 0.0                # torque held / applied [N m]
        self.finished = False
        self.started = False
        self.commands = 0             # commands applied
        self.ignored_commands = 0     # valid commands with a stamp not answering sample k
        self.rejected_commands = 0    # invalid commands
        self.republished = 0
        self._sample = None           # (stamp_ns, theta_m, theta_l, truth values) of sample k
        self._published_at = 0.0      # wall time of the (first) publication of sample k
        self._last_publish = 0.0      # wall time of the last publication
        self._republished_k = False
        self._throttle = Throttle(2.0)
        self.raise_errors = True      # False: record a LockstepTimeout in ``error`` and finish
        self.error = None
        steady = RclpyClock(clock_type=ClockType.STEADY_TIME)
        if self.timing == 'lockstep':
            self._autostart = bool(gp('autostart').value)
            self._created_at = time.monotonic()
            self._watchdog = self.create_timer(0.02, self._on_watchdog, clock=steady)
        else:
            self._timer = self.create_timer(self.dt, self._on_tick, clock=steady)
        self.publisher_counts = dict.fromkeys(self.single_publisher_topics, 0)
        self._pub_diag = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS,
                                               DIAGNOSTICS_QOS)
        self._diag_timer = self.create_timer(float(gp('diagnostics_period').value),
                                             self._on_diagnostics_tick, clock=steady)
        self.realtime = apply_realtime(self.get_logger(), gp('realtime_priority').value,
                                       gp('lock_memory').value, gp('cpu_affinity').value)
        self._gc = GcControl(gp('gc_control').value)
        duration_text = f'{duration:g} s' if self.n_steps else 'unbounded'
        self.get_logger().info(
            f'{self.timing} SEA plant at {self.rate:g} Hz, duration {duration_text}, '
            f'{self._summary()}, real time {self.realtime}')
        self._gc.start()

    def _build(self, actuators):
        """Build the simulated SEA, its joint-state publishers and command subscription."""
        gp = self.get_parameter
        self.motor_joint = gp('motor_joint').value
        self.load_joint = gp('load_joint').value
        self._plant_values = {s.name: gp(s.name).value for s in ACTUATOR_PLANT_SETTINGS}
        self.plant = build_plant(self._plant_values, self.dt)
        self._pub_motor = self.create_publisher(JointState, topics.MOTOR_STATE, SENSOR_QOS)
        self._pub_load = self.create_publisher(JointState, topics.LOAD_STATE, SENSOR_QOS)
        self.create_subscription(JointState, topics.TORQUE_COMMAND, self._on_command,
                                 COMMAND_QOS)
        self._msg_motor = joint_state(0, self.motor_joint, 0.0, 0.0)
        self._msg_load = joint_state(0, self.load_joint, 0.0, 0.0)
        self._truth_msg = named_values(0, names=TRUTH_NAMES, data=[0.0] * len(TRUTH_NAMES))

    def _summary(self) -> str:
        """Describe the simulated SEA in the start-up log line."""
        gp = self.get_parameter
        return (f'joints {self.motor_joint!r}/{self.load_joint!r}, load torque '
                f'{gp("load_torque").value or "none"}, noise '
                f'{list(gp("noise_std_deg").value)} deg')

    def configuration(self) -> dict:
        """Return what this plant simulates: its parameters, torques, noise and timing."""
        values = {name: self.get_parameter(name).value
                  for name in ('timing', 'rate', 'duration')}
        values.update(plant_configuration(self._plant_values, self.plant))
        values['node'] = self.get_fully_qualified_name()
        return values

    def _declare(self):
        """Declare every parameter from the one table (core.settings.PLANT_SETTINGS)."""
        declare_settings(self, PLANT_SETTINGS + REALTIME_SETTINGS)

    # -- lockstep ----------------------------------------------------------------------------
    def _on_parameters_set(self, params):
        for p in params:
            if p.name == 'lockstep_timeout':
                self.timeout = float(p.value)
            elif p.name == 'republish_after':
                self.republish_after = float(p.value)
            elif p.name == 'startup_timeout':
                self.startup_timeout = float(p.value)

    def start(self):
        """Publish sample 0 (lockstep) now; idempotent."""
        if not self.started:
            self.started = True
            self._published_at = time.monotonic()
            self._sample_and_publish()

    def controller_connected(self) -> bool:
        return (self._pub_motor.get_subscription_count() > 0
                and self._pub_load.get_subscription_count() > 0
                and self.count_publishers(self.resolve_topic_name(topics.TORQUE_COMMAND)) > 0)

    def _sample_and_publish(self):
        """Sample the plant at its time t_k (lockstep) and publish the sample."""
        self._sample = self._take_sample(sec_to_ns(self.simulated_time()))
        self._republished_k = False
        self._publish_sample()

    def simulated_time(self) -> float:
        """Return the plant's time [s] (simulated: ``steps / rate``)."""
        return self.plant.t

    def _take_sample(self, stamp_ns: int) -> tuple:
        """Measure now: ``(stamp [ns], theta_m [rad], theta_l [rad], truth or None)``."""
        theta_m, theta_l = self.plant.measure()
        truth = self.plant.truth() if self.publish_truth else None
        return stamp_ns, theta_m, theta_l, truth

    def _publish_sample(self):
        """Publish ``/clock`` (lockstep) and the stored sample (again, on a re-publication)."""
        if self._pub_clock is not None:
            set_stamp(self._clock_msg.clock, self._sample[0])
            self._pub_clock.publish(self._clock_msg)
        self._publish_measurements(self._sample)
        self._last_publish = time.monotonic()

    def _publish_measurements(self, sample):
        stamp_ns, theta_m, theta_l, truth = sample
        self._publish_joints(stamp_ns, theta_m, theta_l, self.plant.x)
        if truth is not None:
            self._publish_truth(stamp_ns, truth)

    def _publish_truth(self, stamp_ns, truth):
        """Publish ``plant/true_state`` (``SeaPlant.truth()``), reusing one message."""
        msg = self._truth_msg
        set_stamp(msg.header.stamp, stamp_ns)
        msg.position = [truth[n] for n in TRUTH_NAMES[:-1]] + [self.tau]
        self._pub_truth.publish(msg)

    def _publish_joints(self, stamp_ns, theta_m, theta_l, x):
        # messages are reused: building rosidl messages costs more than publishing them
        for pub, msg, theta, omega in ((self._pub_motor, self._msg_motor, theta_m, x[2]),
                                       (self._pub_load, self._msg_load, theta_l, x[3])):
            set_stamp(msg.header.stamp, stamp_ns)
            msg.position = [theta]
            msg.velocity = [float(omega)]
            pub.publish(msg)

    def _on_command(self, msg: JointState):
        try:
            stamp_ns, tau = torque_from_command(msg, self.motor_joint)
        except MessageRejected as exc:
            self.rejected_commands += 1
            if self._throttle.ready():
                self.get_logger().warn(f'rejected torque command: {exc.reason}')
            return
        if self.timing == 'realtime':
            self.tau = tau
            self.commands += 1
            return
        if not self._answers_sample(stamp_ns):
            self.ignored_commands += 1
            return
        self.tau = tau
        self._answer_sample()

    def _answers_sample(self, stamp_ns: int) -> bool:
        """Whether a command stamped ``stamp_ns`` answers the unanswered sample k."""
        return not self.finished and self._sample is not None and stamp_ns == self._sample[0]

    def _answer_sample(self):
        """Sample k is answered: step with the held torque, publish sample k+1 (or finish)."""
        self.commands += 1
        self._step_plants()
        self.k += 1
        if self.n_steps is not None and self.k >= self.n_steps:
            self._sample = None
            self.finished = True
            return
        self._published_at = time.monotonic()
        self._sample_and_publish()

    def _step_plants(self):
        """Advance the simulated SEA one period holding the torque ``tau``."""
        self.plant.step(self.tau)

    def _on_watchdog(self):
        if self.finished:
            return
        now = time.monotonic()
        if not self.started:
            if self._autostart and self.controller_connected():
                self.start()
            elif now - self._created_at > self.startup_timeout:
                self._fail(LockstepTimeout(
                    f'no controller connected within startup_timeout={self.startup_timeout} s '
                    f'({self._connection_needs()})'))
            return
        waited = now - self._published_at
        first = self.commands == 0
        limit = self.startup_timeout if first else self.timeout
        if waited > limit:
            t_k = self._sample[0] * 1e-9
            self._fail(LockstepTimeout(
                f'lockstep: no {self._missing_answer()} stamped t={t_k:.9f} s (sample '
                f'{self.k}) within {limit} s; the controller is not answering (ignored '
                f'commands with other stamps: {self.ignored_commands}, rejected: '
                f'{self.rejected_commands})'))
            return
        since_last = now - self._last_publish
        if first and since_last > self.republish_after or \
                not first and not self._republished_k and waited > self.republish_after:
            # a lost best-effort sample: publish the same values again, once per sample
            # (before the first command: repeatedly, while the controller discovers us)
            self._republished_k = True
            self.republished += 1
            self._publish_sample()

    def _connection_needs(self) -> str:
        """Say what :meth:`controller_connected` waits for (the start-up timeout's text)."""
        return (f'need subscribers on {self._pub_motor.topic_name} and '
                f'{self._pub_load.topic_name} and a publisher on {topics.TORQUE_COMMAND}')

    def _missing_answer(self) -> str:
        """Name the command the lockstep loop waits for (the timeout's text)."""
        return topics.TORQUE_COMMAND

    def _fail(self, error: LockstepTimeout):
        """Raise ``error`` (in-process use) or record it and finish (``main``: one line)."""
        if self.raise_errors:
            raise error
        self.error = error
        self.finished = True

    # -- realtime ----------------------------------------------------------------------------
    def _on_tick(self):
        if self.started:
            self._step_plants()
            self.k += 1
        self.started = True
        self._sample = self._take_sample(self.get_clock().now().nanoseconds)
        self._publish_measurements(self._sample)
        if self.n_steps is not None and self.k >= self.n_steps:
            self.finished = True

    # -- diagnostics -------------------------------------------------------------------------
    def _count_publishers(self):
        """Count the publishers of :attr:`single_publisher_topics`; WARN on a second one."""
        for topic in self.publisher_counts:
            n = self.count_publishers(topic)
            if n > 1 and n != self.publisher_counts[topic]:
                self.get_logger().warn(f'{n} publishers on {topic}: a second plant, controller '
                                       'or replay on this graph? (one is expected)')
            self.publisher_counts[topic] = n

    def _loop_status(self):
        """Return the loop's ``(level, message)`` (before the lockstep stall check)."""
        extra = [t for t, n in self.publisher_counts.items() if n > 1]
        if self.finished:
            return OK, f'finished after {self.k} steps'
        if not self.started:
            return OK, 'waiting for a controller'
        if extra:
            return WARN, f'more than one publisher on {", ".join(extra)}'
        if self.rejected_commands:
            return WARN, f'{self.rejected_commands} invalid torque commands'
        return OK, f'{self.timing} at step {self.k}'

    def _stalled(self) -> bool:
        """Whether the lockstep sample k has waited longer than ``lockstep_timeout``."""
        return self.timing == 'lockstep' and self.started and not self.finished and \
            time.monotonic() - self._published_at > self.timeout

    def _status_values(self, own: dict) -> dict:
        """Return the key/values of a status: the loop's, then ``own``, then publishers."""
        values = {'timing': self.timing, 'rate_hz': f'{self.rate:g}'}
        values.update({key: str(value) for key, value in self.describe().items()})
        values.update(own)
        values.update({f'publishers.{t}': str(n) for t, n in self.publisher_counts.items()})
        values.update({f'realtime.{k}': v for k, v in self.realtime.items()})
        return values

    def diagnostic_status(self) -> DiagnosticStatus:
        """Return the plant's status (also published on /diagnostics)."""
        level, message = self._loop_status()
        if self._stalled():
            level, message = ERROR, 'no command answering the current sample'
        values = self._status_values({'tau_m_nm': repr(self.tau)})
        return DiagnosticStatus(
            level=bytes([level]), name=f'{self.get_fully_qualified_name()}: simulated SEA',
            message=message, hardware_id=f'{self.motor_joint}+{self.load_joint}',
            values=[KeyValue(key=k, value=v) for k, v in values.items()])

    def diagnostic_statuses(self) -> list:
        """Return the statuses published on /diagnostics (one: this SEA)."""
        return [self.diagnostic_status()]

    def _on_diagnostics_tick(self):
        self._count_publishers()
        msg = DiagnosticArray()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.status = self.diagnostic_statuses()
        self._pub_diag.publish(msg)
        self._gc.collect()          # the safe point: between command callbacks

    def destroy_node(self):
        """Destroy the node and give automatic garbage collection back to the process."""
        self._gc.stop()
        super().destroy_node()

    def describe(self) -> dict:
        """Counters of the loop (for tests and tools)."""
        return {'k': self.k, 't': self.simulated_time(), 'commands': self.commands,
                'ignored_commands': self.ignored_commands,
                'rejected_commands': self.rejected_commands, 'republished': self.republished,
                'finished': self.finished}


def _main_node():
    node = PlantNode()
    node.raise_errors = False      # a LockstepTimeout ends main() with one line, exit code 1
    return node


def main(args=None):
    """Entry point of ``ros2 run sea_adrc_ros plant_node``."""
    return run_main(_main_node, args)


if __name__ == '__main__':
    raise SystemExit(main())
