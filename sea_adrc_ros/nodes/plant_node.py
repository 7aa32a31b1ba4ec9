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
With the parameter ``actuators`` non-empty the same node simulates K independent SEAs on the
ros2_control-style topics. One class steps K >= 1 SEAs on one
:class:`~sea_adrc_ros.core.plant.SeaPlantBank` (for K = 1 bit for bit ``SeaPlant.step``);
which parameters build the plants and which topics carry their samples and commands is the
topic binding (:mod:`sea_adrc_ros.nodes.plant_topics`; the single-actuator topics are the
K = 1 binding). Sample k is answered when every actuator has a command stamped t_k; then all
plants step once, each with its own torque. Lockstep, re-publication, timeouts, publisher
counting and diagnostics (one status per SEA) are this module's, once.
"""
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.clock import Clock as RclpyClock, ClockType
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sea_adrc_ros.core.health import ERROR, OK, WARN
from sea_adrc_ros.core.plant import SeaPlant, SeaPlantBank
from sea_adrc_ros.core.settings import PLANT_SETTINGS, REALTIME_SETTINGS
from sea_adrc_ros.nodes.parameters import declare_settings, guard_parameters
from sea_adrc_ros.nodes.plant_topics import (ACTUATOR_PLANT_SETTINGS, bind_topics, build_plant,
                                             declare_actuators, measure_plants,
                                             plant_configuration, TRUTH_NAMES, truth_values)
from sea_adrc_ros.nodes.process import run_main, ThrottledLog
from sea_adrc_ros.nodes.realtime import apply_realtime, GcControl
from sea_adrc_ros.ros import contract as topics
from sea_adrc_ros.ros.msgs import (configuration_message, MessageRejected, named_values, sec_to_ns,
                                   set_stamp)
from sea_adrc_ros.ros.qos import ANALYSIS_QOS, CLOCK_QOS, CONFIGURATION_QOS, DIAGNOSTICS_QOS
from sensor_msgs.msg import JointState
from std_msgs.msg import String

__all__ = ['PlantNode', 'LockstepTimeout', 'TRUTH_NAMES', 'ACTUATOR_PLANT_SETTINGS',
           'declare_actuators', 'build_plant', 'plant_configuration', 'main']


class LockstepTimeout(RuntimeError):
    """The lockstep plant got no command answering its sample in time."""


class PlantNode(Node):
    """
    K >= 1 simulated series elastic actuators (see the module docstring for timing).

    ``binding`` is the topic binding, ``actuators`` the names (``()``: the single form),
    ``plants`` the K SEAs, ``taus`` the torques held per actuator [N m] and ``pending`` those
    answering lockstep sample k so far (None: not yet).
    """

    def __init__(self, **kwargs):
        super().__init__('plant_node', **kwargs)
        try:
            self._configure()
        except Exception:
            Node.destroy_node(self)     # refused settings leave no publisher on the graph
            raise

    def _configure(self):
        """Declare the parameters, build the plants, their topics and the loop."""
        actuators = declare_actuators(self)
        declare_settings(self, PLANT_SETTINGS + REALTIME_SETTINGS)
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

        self.binding = bind_topics(self, self.dt, actuators)
        self.actuators = self.binding.actuators
        self.plants = self.binding.plants
        self.motor_joints = self.binding.motor_joints
        self.load_joints = self.binding.load_joints
        guard_parameters(self)   # after every declaration: no parameter can be unset
        self._bank = SeaPlantBank(self.plants)   # each plant bit for bit its own step
        count = len(self.plants)
        self.taus = [0.0] * count                 # torque held / applied per actuator [N m]
        self.pending = [None] * count             # torques answering sample k so far [N m]
        self.actuator_commands = [0] * count      # commands accepted per actuator
        self._pub_truth = self.create_publisher(JointState, topics.TRUE_STATE, ANALYSIS_QOS)
        names = self.binding.truth_names
        self._truth_msg = named_values(0, names=names, data=[0.0] * len(names))
        # what is simulated, latched: a bag of this run says which plant and torques ran
        self._pub_config = self.create_publisher(String, topics.PLANT_CONFIGURATION,
                                                 CONFIGURATION_QOS)
        self._pub_config.publish(configuration_message(self.configuration()))
        self._pub_clock = (self.create_publisher(Clock, topics.CLOCK, CLOCK_QOS)
                           if self.timing == 'lockstep' and gp('publish_clock').value else None)
        self._clock_msg = Clock()

        # state of the loop
        self.k = 0                    # index of the sample published last
        self.finished = False
        self.started = False
        self.commands = 0             # commands applied
        self.ignored_commands = 0     # valid commands with a stamp not answering sample k
        self.rejected_commands = 0    # invalid commands
        self.republished = 0
        self._sample = None           # (stamp_ns, positions, velocities, truth) of sample k
        self._published_at = 0.0      # wall time of the (first) publication of sample k
        self._last_publish = 0.0      # wall time of the last publication
        self._republished_k = False
        self._log = ThrottledLog(self.get_logger(), 2.0)   # every repeated line, per key
        self.raise_errors = True      # False: record a LockstepTimeout in ``error`` and finish
        self.error = None
        steady = RclpyClock(clock_type=ClockType.STEADY_TIME)
        if self.timing == 'lockstep':
            self._autostart = bool(gp('autostart').value)
            self._created_at = time.monotonic()
            self._watchdog = self.create_timer(0.02, self._on_watchdog, clock=steady)
        else:
            self._timer = self.create_timer(self.dt, self._on_tick, clock=steady)
        self.publisher_counts = dict.fromkeys(self.binding.single_publisher_topics, 0)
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
            f'{self.binding.summary()}, real time {self.realtime}')
        self._gc.start()

    @property
    def plant(self) -> SeaPlant:
        """Return the first simulated SEA (the single-actuator form's only one)."""
        return self.plants[0]

    @property
    def tau(self) -> float:
        """Return the torque [N m] held / applied by the first (the only) SEA."""
        return self.taus[0]

    def configuration(self) -> dict:
        """Return what this plant simulates: its parameters, torques, noise and timing."""
        values = {name: self.get_parameter(name).value
                  for name in ('timing', 'rate', 'duration')}
        values.update(self.binding.configuration())
        values['node'] = self.get_fully_qualified_name()
        return values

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
        """Whether a controller subscribes to the samples and publishes commands."""
        return self.binding.controller_connected()

    def _sample_and_publish(self):
        """Sample the plants at their time t_k (lockstep) and publish the sample."""
        self._sample = self._take_sample(sec_to_ns(self.simulated_time()))
        self._republished_k = False
        self._publish_sample()

    def simulated_time(self) -> float:
        """Return the plants' common time [s] (simulated: ``steps / rate``)."""
        return self.plants[0].t

    def _take_sample(self, stamp_ns: int) -> tuple:
        """Measure every plant: ``(stamp [ns], 2K positions, 2K velocities, truth or None)``."""
        return (stamp_ns, *measure_plants(self.plants),
                [plant.truth() for plant in self.plants] if self.publish_truth else None)

    def _publish_sample(self):
        """Publish ``/clock`` (lockstep) and the stored sample (again, on a re-publication)."""
        if self._pub_clock is not None:
            set_stamp(self._clock_msg.clock, self._sample[0])
            self._pub_clock.publish(self._clock_msg)
        self._publish_measurements(self._sample)
        self._last_publish = time.monotonic()

    def _publish_measurements(self, sample):
        stamp_ns, positions, velocities, truth = sample
        self.binding.publish(stamp_ns, positions, velocities)
        if truth is not None:
            # plant/true_state: SeaPlant.truth() and the applied torque, per actuator
            msg = self._truth_msg
            set_stamp(msg.header.stamp, stamp_ns)
            msg.position = truth_values(truth, self.taus)
            self._pub_truth.publish(msg)

    # -- commands (called by the binding) ----------------------------------------------------
    def reject(self, what: str, exc: MessageRejected):
        """Count an invalid command message (``what``: its name in the throttled WARN)."""
        self.rejected_commands += 1
        self._log.log('rejected', f'rejected {what}: {exc.reason}')

    def apply_torques(self, stamp_ns: int, torques: dict):
        """
        Take a valid stamped command: ``{actuator index: torque [N m]}`` stamped ``stamp_ns``.

        Real time: held at once. Lockstep: kept if it answers sample k (else ignored); when
        every actuator has answered, the plants step and sample k+1 is published.
        """
        if self.timing == 'realtime':
            for i, tau in torques.items():
                self.taus[i] = tau
                self.actuator_commands[i] += 1
            self.commands += 1
            return
        if not self._answers_sample(stamp_ns):
            self.ignored_commands += 1
            return
        pending = self.pending
        for i, tau in torques.items():
            pending[i] = tau
            self.actuator_commands[i] += 1
        if None in pending:
            return                                # wait for the other actuators
        self.taus, self.pending = pending, [None] * len(pending)
        self._answer_sample()

    def hold_torques(self, torques) -> bool:
        """
        Hold an unstamped command, one torque [N m] per actuator; real time only.

        Returns False (counted as ignored) in lockstep: it cannot answer a sample.
        """
        if self.timing != 'realtime':
            self.ignored_commands += 1
            return False
        self.taus = list(torques)
        self.actuator_commands = [n + 1 for n in self.actuator_commands]
        self.commands += 1
        return True

    def _answers_sample(self, stamp_ns: int) -> bool:
        """Whether a command stamped ``stamp_ns`` answers the unanswered sample k."""
        return not self.finished and self._sample is not None and stamp_ns == self._sample[0]

    def _answer_sample(self):
        """Sample k is answered: step with the held torques, publish sample k+1 (or finish)."""
        self.commands += 1
        self._bank.step(self.taus)
        self.k += 1
        if self.n_steps is not None and self.k >= self.n_steps:
            self._sample = None
            self.finished = True
            return
        self._published_at = time.monotonic()
        self._sample_and_publish()

    def _waiting(self) -> list:
        """Return the indices of the actuators the current lockstep sample waits for."""
        if self.timing != 'lockstep' or self.finished or self._sample is None:
            return []
        return [i for i, tau in enumerate(self.pending) if tau is None]

    def waiting_for(self) -> list:
        """Return the actuators without a command answering the current lockstep sample."""
        return [self.actuators[i] for i in self._waiting()] if self.actuators else []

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
                    f'({self.binding.connection_needs()})'))
            return
        waited = now - self._published_at
        first = self.commands == 0
        limit = self.startup_timeout if first else self.timeout
        if waited > limit:
            t_k = self._sample[0] * 1e-9
            self._fail(LockstepTimeout(
                f'lockstep: no {self.binding.missing_answer()} stamped t={t_k:.9f} s (sample '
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

    def _fail(self, error: LockstepTimeout):
        """Raise ``error`` (in-process use) or record it and finish (``main``: one line)."""
        if self.raise_errors:
            raise error
        self.error = error
        self.finished = True

    # -- realtime ----------------------------------------------------------------------------
    def _on_tick(self):
        if self.started:
            self._bank.step(self.taus)
            self.k += 1
        self.started = True
        self._sample = self._take_sample(self.get_clock().now().nanoseconds)
        self._publish_measurements(self._sample)
        if self.n_steps is not None and self.k >= self.n_steps:
            self.finished = True

    # -- diagnostics -------------------------------------------------------------------------
    def _count_publishers(self):
        """Count the publishers of the binding's single-publisher topics; WARN on a second."""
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

    def diagnostic_statuses(self) -> list:
        """
        Return the statuses published on /diagnostics: one per SEA (in the single form, one).

        Each has the loop's level and message and its SEA's own values; a stalled lockstep
        sample is an ERROR on the SEAs whose command is missing only.
        """
        level, message = self._loop_status()
        stalled = self._waiting() if self._stalled() else []
        node = self.get_fully_qualified_name()
        statuses = []
        for i in range(len(self.plants)):
            own_level, own_message = level, message
            if i in stalled:
                own_level, own_message = ERROR, 'no command answering the current sample'
            elif stalled:
                names = ', '.join(sorted(self.actuators[j] for j in stalled))
                own_message = f'answered; sample {self.k} waits for {names}'
            values = self._status_values(self.binding.status_values(i))
            statuses.append(DiagnosticStatus(
                level=bytes([own_level]),
                name=f'{node}: simulated SEA{self.binding.status_suffix(i)}',
                message=own_message,
                hardware_id=f'{self.motor_joints[i]}+{self.load_joints[i]}',
                values=[KeyValue(key=k, value=v) for k, v in values.items()]))
        return statuses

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
        """Counters of the loop (for tests and tools), then the binding's own."""
        values = {'k': self.k, 't': self.simulated_time(), 'commands': self.commands,
                  'ignored_commands': self.ignored_commands,
                  'rejected_commands': self.rejected_commands,
                  'republished': self.republished, 'finished': self.finished}
        values.update(self.binding.describe())
        return values


def _main_node():
    node = PlantNode()
    node.raise_errors = False      # a LockstepTimeout ends main() with one line, exit code 1
    return node


def main(args=None):
    """Entry point of ``ros2 run sea_adrc_ros plant_node``."""
    return run_main(_main_node, args)


if __name__ == '__main__':
    raise SystemExit(main())
